# MAGAIL per task (rl-zoo style): the games, backend and budget `MAGAIL("MlpPolicy", "<task>").learn()` uses.
# The other keys are the task's tuned MAGAIL keywords: MAGAIL("MlpPolicy", "<task>") takes each one it is not passed.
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
