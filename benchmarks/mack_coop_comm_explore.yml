# coop-comm's MACK with an entropy bonus, to keep the speaker's messages varied until the listener reads them: the
# larger natural steps of mack_coop_comm_fast.yml (which learned a two-message code on every seed tried in 2e6
# steps, docs/experts.md) with ent_coef 0.01 (mack_coop_comm_explore_generator.yml: the same bonus on
# mack_generator.yml's settings, whose speaker stays mute without it).
# Measured (docs/experts.md, "Candidate MACK experts"; benchmarks/expert_candidates.py): this file's
# settings at 5e6 steps give a full code on seeds 0, 1 and 2 (1.067, 1.091 and 1.086 nats; 0.998-0.999 of the
# analytic expert); mack_coop_comm_explore_generator.yml's leave the speaker mute (0.000 nats, 0.825).
#   sb3-magail train-expert coop-comm --hyperparams benchmarks/mack_coop_comm_explore.yml --timesteps 5e6 --seed 0 \
#       --out runs/mack-comm-explore-fast-0.zip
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
