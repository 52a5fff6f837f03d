# MAGAIL per task, in rl-baselines3-zoo's format (sb3_magail/common/hyperparams.py reads the values): the games,
# backend and budget `MAGAIL("MlpPolicy", "<task>").learn()`, `sb3-magail train --algo magail` and
# `python -m sb3_magail.zoo train --algo magail` use.
# The other keys are the task's tuned MAGAIL keywords: MAGAIL("MlpPolicy", "<task>") takes each one it is not passed.
coop-comm:
  # Generator and discriminator (docs/generator.md, variant comm-gp1-q-na of benchmarks/generator_oracle.py):
  # coop-nav's below, its critic refits on a quarter of a policy group's 25600 samples, with each policy group's
  # advantages scaled to unit standard deviation. On the discriminator's reward it ends above its BC start from 10
  # demonstrations (5 BC starts) and just below it from 200, within the 0.005 docs/generator.md allows on coop-comm
  # (5 seeds); it runs faster than MACK's expert configuration (benchmarks/generator_speed.py). The records:
  # benchmarks/generator_oracle.py table --task coop-comm --out docs/generator/magail. BC: the class defaults.
  # The reproduction grid's cells (docs/reproduction.md) were run with the earlier entry (20 games x 10 steps).
  backend: batched
  n_envs: 512
  n_timesteps: !!float 1.6e6
  policy: MlpPolicy
  bc_coef: 0.0
  n_steps: 50
  vf_warmup_updates: 30
  gae_lambda: 0.9
  critic_updates: 5
  critic_refit_batch_size: 6400
  normalize_advantage: true
  gradient_penalty: 1.0
  kfac_kwargs:
    kl_clip: 0.01
  max_policy_kl: 0.01
  critic_kl_clip: 0.1

coop-nav:
  # BC: the "wider actor" configuration of docs/magail.md ("Symmetry augmentation"): symmetry augmentation and a long
  # BC of a wider actor with a decaying step.
  # Generator and discriminator (docs/generator.md, variant huge-l9-c5-w30-gp1-q of benchmarks/generator_oracle.py):
  # 512 games x 50 steps = 25600 joint samples per update, steps bounded at KL 0.01 (K-FAC's clip and the measured
  # bound), the critics' own KL block, GAE lambda 0.9, five critic steps per rollout (the four refits each on a
  # random quarter of the rollout), 30 critic-only updates, no BC term, and a gradient penalty of 1 on the
  # discriminator. On the discriminator's reward it ends above its BC start from 10 demonstrations (5 BC starts) and
  # holds it from 200 (5 seeds); without the penalty the learned reward turns against the game's at 200
  # (benchmarks/generator_oracle.py table --task coop-nav --out docs/generator/magail).
  # The reproduction grid's cells (docs/reproduction.md) were run with earlier generators.
  backend: batched
  n_envs: 512
  n_timesteps: !!float 1.6e6
  policy: MlpPolicy
  augment: symmetries
  bc_pretrain_steps: 100000
  bc_lr_decay: linear
  bc_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256]))"
  n_steps: 50
  vf_warmup_updates: 30
  gae_lambda: 0.9
  critic_updates: 5
  critic_refit_batch_size: 19200
  gradient_penalty: 1.0
  kfac_kwargs:
    kl_clip: 0.01
  max_policy_kl: 0.01
  critic_kl_clip: 0.1

keep-away:
  # Decentralized MAGAIL, the paper's best on this task, with coop-comm's generator and discriminator above (not
  # tuned here): 512 games x 50 steps (one episode per game) per update, 30 critic-only updates after BC, then 40
  # adversarial updates: 1.02e6 adversarial joint steps, 20x the 5e4 of the earlier entry (20 games x 10 steps, the
  # cells of docs/reproduction/competitive). The paper: 5.5e7. BC: the class defaults. The cross-play results:
  # docs/reproduction/competitive-long (sb3-magail reproduce --tasks keep-away predator-prey --demos 200).
  backend: batched
  n_envs: 512
  n_timesteps: !!float 1.792e6
  policy: MlpPolicy
  discriminator: decentralized
  bc_coef: 0.0
  n_steps: 50
  vf_warmup_updates: 30
  gae_lambda: 0.9
  critic_updates: 5
  critic_refit_batch_size: 6400
  normalize_advantage: true
  gradient_penalty: 1.0
  kfac_kwargs:
    kl_clip: 0.01
  max_policy_kl: 0.01
  critic_kl_clip: 0.1

predator-prey:
  # as keep-away above (coop-comm's generator and discriminator, 1.02e6 adversarial joint steps, decentralized)
  backend: batched
  n_envs: 512
  n_timesteps: !!float 1.792e6
  policy: MlpPolicy
  discriminator: decentralized
  bc_coef: 0.0
  n_steps: 50
  vf_warmup_updates: 30
  gae_lambda: 0.9
  critic_updates: 5
  critic_refit_batch_size: 6400
  normalize_advantage: true
  gradient_penalty: 1.0
  kfac_kwargs:
    kl_clip: 0.01
  max_policy_kl: 0.01
  critic_kl_clip: 0.1

multiwalker-hard:
  # the configuration of docs/multiwalker.md (python benchmarks/multiwalker.py run): imitation on bumpy ground
  # from the bundled multiwalker-easy demonstrations; longer rollouts and a shorter critic warm-up than the
  # particle defaults of that time, to fit the budget of that run. Its records ran on MAGAIL's class defaults before
  # 2026-12-25 for the other generator keys, written out here (gae_lambda ... gradient_penalty) since they changed.
  n_envs: 8
  n_timesteps: !!float 3e4
  policy: MlpPolicy
  n_steps: 25
  vf_warmup_updates: 10
  gae_lambda: 1.0
  critic_kl_clip: joint
  critic_updates: 1
  gradient_penalty: 0.0
  bc_pretrain_steps: 2000
  demonstrations: multiwalker-easy

multiwalker-bumpy:
  # the calibrated bumpy ground (docs/multiwalker-calibration.md), multiwalker-hard's BC, and the particle tasks'
  # generator settings (GAE lambda 0.9, KL 0.01 with the critics' own block, five critic steps per rollout,
  # normalized advantages, a gradient penalty of 1) on 16 games x 50 steps: 1.2e5 joint steps are 150 updates, the
  # first 10 critic-only. On the true reward (reward="env", 3 seeds) no seed fell more than 0.02 above its BC with
  # these, where multiwalker-hard's settings fell 0.55 and 0.22 above it on two seeds (neither mean beyond noise;
  # docs/multiwalker-calibration.md, "MAGAIL on the calibrated ground").
  n_envs: 16
  n_timesteps: !!float 1.2e5
  policy: MlpPolicy
  n_steps: 50
  vf_warmup_updates: 10
  bc_pretrain_steps: 2000
  demonstrations: multiwalker-easy
  gae_lambda: 0.9
  critic_kl_clip: 0.1
  kfac_kwargs:
    kl_clip: 0.01
  critic_updates: 5
  normalize_advantage: true
  gradient_penalty: 1.0

reproduce-quick:
  # not a task: the MAGAIL budgets of `sb3-magail reproduce --quick` (docs/reproduction.md), each replacing a task's
  # value above (or the class default) where it is smaller; a task's own sub-entry replaces these for that task.
  # coop-comm's and keep-away's entries make updates of 25600 joint steps: 2 critic-only updates, then 3
  # adversarial ones. coop-nav is not in the quick grid.
  n_timesteps: !!float 4e4
  bc_pretrain_steps: 1000
  coop-comm:
    n_timesteps: !!float 1.28e5
    vf_warmup_updates: 2
  keep-away:
    n_timesteps: !!float 1.28e5
    vf_warmup_updates: 2
