# coop-comm MACK with coop-nav's larger natural steps (learning rate 1.0, KL clip 0.1) in place of the authors'
# lr 0.1 / KL clip 0.001 of zoo_configs/mack.yml: does the speaker learn to name the goal? (docs/experts.md)
#   sb3-magail train-expert coop-comm --hyperparams benchmarks/mack_coop_comm_fast.yml --timesteps 2e6 \
#       --seed 0 --out runs/mack-coop-comm-fast-0.zip
#   python benchmarks/speaker_information.py --model runs/mack-coop-comm-fast-0.zip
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
  ent_coef: 0.0
