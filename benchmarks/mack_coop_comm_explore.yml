# coop-comm's MACK with an entropy bonus, to keep the speaker's messages varied until the listener reads them: the
# larger natural steps of mack_coop_comm_fast.yml (which learned a two-message code on every seed tried,
# docs/experts.md) and the from-scratch generator settings of mack_generator.yml (a mute speaker), each with
# ent_coef 0.01. Does either speaker learn a full code (I(goal; message) near ln 3)?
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
