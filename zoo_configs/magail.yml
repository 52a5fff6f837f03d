# MAGAIL per task (rl-zoo style): the games, backend and budget `MAGAIL("MlpPolicy", "<task>").learn()` uses.
# Keys other than n_envs / n_timesteps / backend / policy go to MAGAIL(...) when trained from this file.
coop-comm:
  backend: batched
  n_envs: 20
  n_timesteps: !!float 1e6
  policy: MlpPolicy

coop-nav:
  backend: batched
  n_envs: 20
  n_timesteps: !!float 2e6
  policy: MlpPolicy

keep-away:
  backend: batched
  n_envs: 20
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  discriminator: decentralized

predator-prey:
  backend: batched
  n_envs: 20
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  discriminator: decentralized
