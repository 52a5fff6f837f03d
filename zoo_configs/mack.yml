# MACK hyperparameters per task, in rl-baselines3-zoo's format (sb3_magail/common/hyperparams.py reads the values).
# One source of truth for `sb3-magail train-expert <task>`, `sb3-magail train --algo mack` and
# `python -m sb3_magail.zoo train --algo mack`. n_envs = games, n_timesteps = joint env steps; `backend` is ours;
# every other key goes to MACK(...). Schedules: `learning_rate: lin_0.1`; policy_kwargs as the zoo writes it.
#
# Competitive experts (the paper's protocol): MACK on the true reward, all sides trained together,
# gamma 0.95 as the authors' experts, K-FAC lr 0.1 with linear decay, ent_coef 0.
# critic_kl_clip: joint in every entry: the authors' joint actor + critic KL clip, the setting every curve in
# docs/curves/mack-*.csv and the bundled experts were trained with (MACK's class default is now a separate critic
# block, docs/mack.md; these entries keep the measured configuration).
keep-away:
  backend: batched
  n_envs: 64
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  n_steps: 25
  gamma: 0.95
  learning_rate: 0.1
  critic_kl_clip: joint
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[256, 256]))"

predator-prey:
  backend: batched
  n_envs: 64
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  n_steps: 25
  gamma: 0.95
  learning_rate: 0.1
  critic_kl_clip: joint
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[256, 256]))"

# Cooperative tasks: MACK on the true reward, the comparison point for the analytic experts (issue 4)
coop-nav:
  backend: batched
  n_envs: 64
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  n_steps: 25
  gamma: 0.95
  # larger natural steps than the authors' lr 0.1 / KL clip 0.001 (meant for 5.5e7-step runs), which learn
  # markedly slower within the 1e6 steps of benchmarks/mack_vs_a2c.py (rerun it with these two keys removed)
  learning_rate: 1.0
  kfac_kwargs:
    kl_clip: 0.1
  critic_kl_clip: joint
  ent_coef: 0.0

coop-comm:
  backend: batched
  n_envs: 64
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  n_steps: 25
  gamma: 0.95
  learning_rate: 0.1
  critic_kl_clip: joint
  ent_coef: 0.0
