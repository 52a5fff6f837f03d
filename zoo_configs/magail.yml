# MAGAIL per task, in rl-baselines3-zoo's format (sb3_magail/common/hyperparams.py reads the values): the games,
# backend and budget `MAGAIL("MlpPolicy", "<task>").learn()`, `sb3-magail train --algo magail` and
# `python -m sb3_magail.zoo train --algo magail` use.
# The other keys are the task's tuned MAGAIL keywords: MAGAIL("MlpPolicy", "<task>") takes each one it is not passed.
coop-comm:
  backend: batched
  n_envs: 20
  n_timesteps: !!float 1e6
  policy: MlpPolicy

coop-nav:
  # the "wider actor" configuration of docs/magail.md ("Symmetry augmentation"), measured at 3e5 steps:
  # symmetry augmentation, a longer BC of a wider actor with a decaying step, and a BC term in the generator's loss
  backend: batched
  n_envs: 20
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  augment: symmetries
  bc_pretrain_steps: 100000
  bc_lr_decay: linear
  bc_coef: 1.0
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256]))"

keep-away:
  # measured in docs/competitive.md (python benchmarks/competitive.py; cross-play against BC, with centralized and
  # zero-sum run at the same budget by passing discriminator=): decentralized MAGAIL, the paper's best on this
  # task, at 5e4 joint steps, a budget cut for the shared 2-core machine (the paper: 5.5e7); the benchmark passes
  # bc_pretrain_steps=5000 (half the class default) to every MAGAIL run and to BC.
  # The cross-play numbers, and which differences from BC the 95% intervals show, are in that page.
  backend: batched
  n_envs: 20
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  discriminator: decentralized

predator-prey:
  # measured in docs/competitive.md (python benchmarks/competitive.py; cross-play against BC, with centralized and
  # zero-sum run at the same budget by passing discriminator=): decentralized MAGAIL, the paper's best on this
  # task, at 5e4 joint steps, a budget cut for the shared 2-core machine (the paper: 5.5e7); the benchmark passes
  # bc_pretrain_steps=5000 (half the class default) to every MAGAIL run and to BC.
  # The cross-play numbers, and which differences from BC the 95% intervals show, are in that page.
  backend: batched
  n_envs: 20
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  discriminator: decentralized

multiwalker-hard:
  # the configuration of docs/multiwalker.md (python benchmarks/multiwalker.py run): imitation on bumpy ground
  # from the bundled multiwalker-easy demonstrations; longer rollouts and a shorter critic warm-up than the
  # particle defaults, to fit the budget of that run
  n_envs: 8
  n_timesteps: !!float 3e4
  policy: MlpPolicy
  n_steps: 25
  vf_warmup_updates: 10
  bc_pretrain_steps: 2000
  demonstrations: multiwalker-easy

reproduce-quick:
  # not a task: the MAGAIL budgets of `sb3-magail reproduce --quick` (docs/reproduction.md), each replacing a task's
  # value above where it is smaller. At the particle entries' update size (20 games x 10 steps = 200 joint steps),
  # 4e4 joint steps are the 100 critic-only warm-up updates (vf_warmup_updates) and then 100 adversarial updates.
  n_timesteps: !!float 4e4
  bc_pretrain_steps: 1000
