# MACK hyperparameters per task, in rl-baselines3-zoo's format (sb3_magail/common/hyperparams.py reads the values).
# One source of truth for `sb3-magail train-expert <task>`, `sb3-magail train --algo mack` and
# `python -m sb3_magail.zoo train --algo mack`. n_envs = games, n_timesteps = joint env steps; `backend` is ours;
# every other key goes to MACK(...). Schedules: `learning_rate: lin_0.1`; policy_kwargs as the zoo writes it.
#
# Competitive experts (the paper's protocol): MACK on the true reward, all sides trained together,
# gamma 0.95 as the authors' experts, K-FAC lr 0.1 with linear decay, ent_coef 0.
# critic_kl_clip: joint in the competitive entries: the authors' joint actor + critic KL clip, the setting their
# curves in docs/curves/mack-*.csv and their bundled experts were trained with (MACK's class default is a separate
# critic block, docs/mack.md; these entries keep the measured configuration).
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

# Cooperative tasks: MACK on the true reward, the paper's expert protocol (the bundled MACK experts and their
# demonstrations: python benchmarks/mack_experts.py --tasks coop-nav coop-comm --retrain --overwrite --episodes 200;
# docs/experts.md, "MACK experts"). Until 2026-12-25 both entries were the competitive ones' settings with
# learning rate 1.0 / KL clip 0.1 on coop-nav, 0.1 on coop-comm (benchmarks/_common.py FIRST_COOP_MACK keeps them;
# the first bundle, 2e6 steps: 0.76 and 0.80 of the analytic experts, coop-comm's speaker mute).
#
# coop-nav: the settings of MAGAIL's from-scratch oracle (docs/generator.md, "From scratch"): discount and GAE
# lambda 0.95, K-FAC steps clipped at KL 0.01 with the critics' own block of 0.1, a constant learning rate of 0.25,
# a 256-256 actor. benchmarks/expert_candidates.py measured 0.935 of the analytic expert at 5e6 steps (seed 0).
coop-nav:
  backend: batched
  n_envs: 64
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256]))"
  n_steps: 25
  gamma: 0.95
  gae_lambda: 0.95
  learning_rate: 0.25
  lr_decay: constant
  kfac_kwargs:
    kl_clip: 0.01
  critic_kl_clip: 0.1
  ent_coef: 0.0

# coop-comm: large natural steps (learning rate 1.0, one KL clip of 0.1 for actor and critic) with an entropy bonus
# of 0.01, which keeps the speaker's messages varied until the listener reads them. Without the bonus the speaker
# stays mute (0.000 nats about the goal); with it, seeds 0-2 at 5e6 steps name the goal (1.07-1.09 of ln 3 = 1.10
# nats) and score 0.998-0.999 of the analytic expert (benchmarks/expert_candidates.py, docs/experts.md).
coop-comm:
  backend: batched
  n_envs: 64
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  n_steps: 25
  gamma: 0.95
  learning_rate: 1.0
  kfac_kwargs:
    kl_clip: 0.1
  critic_kl_clip: joint
  ent_coef: 0.01
