# MACK with settings taken from the MAGAIL oracle that reaches 0.855 of the analytic expert (5 seeds) from scratch on
# coop-nav's true reward in 2e6 joint steps (docs/generator.md, "From scratch": benchmarks/generator_oracle.py's variant
# scratch-1600-l95-g95): 64 games x 25 steps, discount 0.95, GAE lambda 0.95, K-FAC steps clipped at KL 0.01 with the
# critics' own block of 0.1, a constant learning rate of 0.25, a 256-256 actor. It is not that oracle's code path: MACK
# has no max_policy_kl (the oracle's bound on each update's measured KL, 0.01) and trains no discriminator beside the
# policy, so the oracle's 0.855 is not this file's figure. zoo_configs/mack.yml's coop-nav entry (learning rate 1.0, KL
# clip 0.1, one KL budget for actor and critic, GAE lambda 1) trains the bundled MACK expert (docs/experts.md). Measured
# by benchmarks/expert_candidates.py (docs/experts.md, "Candidate MACK experts"), seed 0, 5e6 steps: coop-nav 0.935 of
# the analytic expert (the bundled MACK expert 0.761); coop-comm 0.827, its speaker mute (0.000 nats), as the bundled.
#   sb3-magail train-expert coop-nav --hyperparams benchmarks/mack_generator.yml --timesteps 5e6 --seed 0 \
#       --out runs/mack-generator-coop-nav-0.zip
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
coop-comm:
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
