# mack_generator.yml's coop-comm entry with an entropy bonus of 0.01 (see mack_coop_comm_explore.yml)
#   sb3-magail train-expert coop-comm --hyperparams benchmarks/mack_coop_comm_explore_generator.yml --timesteps 5e6 \
#       --seed 0 --out runs/mack-comm-explore-generator-0.zip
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
  ent_coef: 0.01
