"""The configurations :mod:`benchmarks.generator_oracle` runs: each task's base (:data:`STUDY_BASE`), the variant a
task's zoo entry now is (:data:`ENTRIES`), and the named variants laid over the base (:data:`VARIANTS`;
``python benchmarks/generator_oracle.py list`` prints them). Data only, so that the runner stays about running."""

from __future__ import annotations

from sb3_magail.magail.magail import DEFAULTS_BEFORE_2026_12_25

#: each task's zoo entry as every record here was run on, kept after the entry itself became one of the variants
#: (:data:`ENTRIES`): each variant is laid over this, so a record's command reruns its configuration. Each starts from
#: MAGAIL's class defaults as they were when the studies ran (until 2026-12-25), written out since they changed
STUDY_BASE = {
    "coop-nav": {
        **DEFAULTS_BEFORE_2026_12_25,
        "backend": "batched",
        "n_envs": 512,
        "n_timesteps": 1000000,
        "policy": "MlpPolicy",
        "augment": "symmetries",
        "bc_pretrain_steps": 100000,
        "bc_lr_decay": "linear",
        "bc_coef": 1.0,
        "policy_kwargs": {"net_arch": {"pi": [256, 256]}},
        "n_steps": 50,
        "vf_warmup_updates": 10,
        "kfac_kwargs": {"kl_clip": 0.01},
        "max_policy_kl": 0.01,
        "critic_kl_clip": 0.1,
    },
    "coop-comm": {
        **DEFAULTS_BEFORE_2026_12_25,
        "backend": "batched",
        "n_envs": 20,
        "n_timesteps": 1000000,
        "policy": "MlpPolicy",
    },
}
#: the (variant, budget) a task's zoo entry now is, over its STUDY_BASE (tests/test_studies.py checks it)
ENTRIES = {"coop-nav": ("huge-l9-c5-w30-gp1-q", 1_600_000), "coop-comm": ("comm-gp1-q-na", 1_600_000)}

BIG = {"n_envs": 128, "n_steps": 25, "vf_warmup_updates": 12}
#: steps bounded at KL 0.01 (K-FAC's clip and the measured bound), and five times larger
KL01 = {"kfac_kwargs": {"kl_clip": 0.01}, "max_policy_kl": 0.01}
KL05 = {"kfac_kwargs": {"kl_clip": 0.05}, "max_policy_kl": 0.05}
OLD_ENTRY = {"n_envs": 20, "n_steps": 10, "vf_warmup_updates": 100, **KL01, "critic_kl_clip": "joint"}
#: the generator of coop-nav's zoo entry since 2026-12-24: 512 games x 50 steps, KL 0.01 steps, the critics' own block
HUGE = {"n_envs": 512, "n_steps": 50, "vf_warmup_updates": 10, **KL01, "critic_kl_clip": 0.1}
#: from scratch (no BC, no warm-up) at 25-step rollouts with GAE lambda 0.95 and the entry's KL 0.01 steps
SCRATCH_L95 = {
    "bc_coef": 0.0,
    "bc_pretrain_steps": 0,
    **HUGE,
    "n_steps": 25,
    "vf_warmup_updates": 0,
    "gae_lambda": 0.95,
}
#: that at MACK's expert batch (64 games x 25 steps), with discount 0.95, and on the discriminator's reward with a
#: gradient penalty of 1 (docs/generator.md, "From scratch")
SCRATCH_1600 = {**SCRATCH_L95, "n_envs": 64}
SCRATCH_G95 = {**SCRATCH_1600, "gamma": 0.95}
SCRATCH_G95_GP1 = {**SCRATCH_G95, "gradient_penalty": 1.0}
#: the generator that climbs from the BC start on the true reward (docs/generator.md): the HUGE batch with GAE lambda
#: 0.9, five critic steps per rollout and 30 critic-only updates
CLIMB = {**HUGE, "critic_updates": 5, "gae_lambda": 0.9, "vf_warmup_updates": 30}
#: that generator without a BC term, on a discriminator with a gradient penalty of 1 (docs/generator.md)
GP1 = {"bc_coef": 0.0, **CLIMB, "gradient_penalty": 1.0}
#: coop-nav's zoo entry (the variant huge-l9-c5-w30-gp1-q): GP1 with each critic refit on a quarter of the rollout
ENTRY_Q = {**GP1, "critic_refit_batch_size": 19200}
LONG = {"n_envs": 64, "n_steps": 50, "vf_warmup_updates": 12}
#: named keyword sets laid over the zoo entry; "n_envs" and "backend" go to the VecEnv
VARIANTS: dict[str, dict] = {
    # the zoo entry as it is, without the BC term: the generator's RL alone
    "zoo": {"bc_coef": 0.0},
    "zoo-bc": {},
    # coop-nav's generator before 2026-12-24 (20 games x 10 steps, 100 critic-only updates, one KL clip of 0.01
    # for actor and critic), without and with the entry's BC term
    "old-entry": {"bc_coef": 0.0, **OLD_ENTRY},
    "old-entry-bc": OLD_ENTRY,
    # one suspect at a time, at the zoo batch of 20 games x 10 steps
    "lambda95": {"bc_coef": 0.0, "gae_lambda": 0.95},
    "critic-own": {"bc_coef": 0.0, "critic_kl_clip": 0.1},
    "ent01": {"bc_coef": 0.0, "ent_coef": 0.01},
    # bigger batches: 128 games x 25 steps = 3200 joint samples per update (16x), warm-up past K-FAC's 10 cold SGD steps
    "big": {"bc_coef": 0.0, "n_envs": 128, "n_steps": 25, "vf_warmup_updates": 12},
    "big-lambda95": {"bc_coef": 0.0, "n_envs": 128, "n_steps": 25, "vf_warmup_updates": 12, "gae_lambda": 0.95},
    "big-critic-own": {"bc_coef": 0.0, "n_envs": 128, "n_steps": 25, "vf_warmup_updates": 12, "critic_kl_clip": 0.1},
    # bigger batches with bigger steps: 16x fewer updates, each bounded at KL 0.05 instead of 0.01
    "big-kl05": {"bc_coef": 0.0, **BIG, **KL05},
    "big-kl05-own": {"bc_coef": 0.0, **BIG, **KL05, "critic_kl_clip": 0.1},
    "big-kl05-own-l95": {"bc_coef": 0.0, **BIG, **KL05, "critic_kl_clip": 0.1, "gae_lambda": 0.95},
    "big-kl05-own-ent": {"bc_coef": 0.0, **BIG, **KL05, "critic_kl_clip": 0.1, "ent_coef": 0.01},
    "big-kl05-team": {"bc_coef": 0.0, **BIG, **KL05, "team_reward": True},
    "big-kl05-own-team": {"bc_coef": 0.0, **BIG, **KL05, "critic_kl_clip": 0.1, "team_reward": True},
    # whole-episode rollouts (64 games x 50 steps, the episode length): returns lean on the critic only at the end
    "long-kl05": {"bc_coef": 0.0, **LONG, **KL05},
    "long-kl05-own": {"bc_coef": 0.0, **LONG, **KL05, "critic_kl_clip": 0.1},
    "long-kl05-own-team": {"bc_coef": 0.0, **LONG, **KL05, "critic_kl_clip": 0.1, "team_reward": True},
    # a much bigger batch (512 games x 50 steps = 25600 joint samples) with small steps: a test of the gradient's
    # signal to noise near a good policy
    "huge-kl01-own": {"bc_coef": 0.0, **HUGE},
    # the 25600-sample batch with steps five times larger (measured KL bound 0.05)
    "huge-kl05-own": {"bc_coef": 0.0, **HUGE, **KL05},
    # the 25600-sample batch with GAE lambda below 1: with lambda 1 two independent 25600-sample policy gradients at the
    # BC start are nearly orthogonal (cosine 0.03), with 0.9 their cosine is 0.42 (benchmarks/generator_snr.py)
    "huge-l95": {"bc_coef": 0.0, **HUGE, "gae_lambda": 0.95},
    "huge-l9": {"bc_coef": 0.0, **HUGE, "gae_lambda": 0.9},
    "huge-l9-kl03": {
        "bc_coef": 0.0,
        **HUGE,
        "gae_lambda": 0.9,
        "kfac_kwargs": {"kl_clip": 0.03},
        "max_policy_kl": 0.03,
    },
    # K-FAC's damping (0.01 in the entry, Baselines' value): larger damping keeps the step nearer the plain gradient in
    # the directions where the policy's Fisher is small, which the natural gradient amplifies
    "huge-d1": {"bc_coef": 0.0, **HUGE, "kfac_kwargs": {"kl_clip": 0.01, "damping": 0.1}},
    "huge-d10": {"bc_coef": 0.0, **HUGE, "kfac_kwargs": {"kl_clip": 0.01, "damping": 1.0}},
    # critics refitted on every rollout (critic_updates: the joint step and 4 more value-only steps), lambda 1 and 0.9
    "huge-c5": {"bc_coef": 0.0, **HUGE, "critic_updates": 5},
    "huge-l9-c5": {"bc_coef": 0.0, **HUGE, "critic_updates": 5, "gae_lambda": 0.9},
    # the same with 30 critic-only updates (150 critic steps) before the actors move, against the early dip
    "huge-l9-c5-w30": {"bc_coef": 0.0, **CLIMB},
    # the same with the entry's BC term kept (coop-nav: bc_coef 1.0), for the discriminator's reward
    "huge-l9-c5-w30-bc": CLIMB,
    # the same generator on the discriminator's reward with a zero-centred gradient penalty on interpolates
    # (gradient_penalty=10), against a discriminator whose reward turns against the game's (docs/generator.md)
    "huge-l9-c5-w30-gp10": {"bc_coef": 0.0, **CLIMB, "gradient_penalty": 10.0},
    "huge-l9-c5-w30-gp1": GP1,
    # the same with each of the 4 critic refits on a fresh quarter of the rollout's 76800 agent samples (19200):
    # together one pass over the rollout instead of four, for the speed the refits cost (coop-nav's entry now)
    "huge-l9-c5-w30-gp1-q": ENTRY_Q,
    # the coop-nav entry at discount 0.95 (the from-scratch generator's best change) from the BC start
    "huge-l9-c5-w30-gp1-q-g95": {**ENTRY_Q, "gamma": 0.95},
    # that entry with each policy group's advantages scaled to unit standard deviation (comm-gp1-q-na's remedy)
    "huge-l9-c5-w30-gp1-q-na": {**ENTRY_Q, "normalize_advantage": True},
    # that entry with a state-only discriminator D(o_1..o_N) (BC still clones the demonstrated actions): does the
    # discriminator key on the MACK expert's sampled actions, which a near-deterministic BC policy's do not match?
    "huge-l9-c5-w30-gp1-q-so": {**ENTRY_Q, "disc_kwargs": {"use_actions": False}},
    # that entry with a penalty of 3, between the 1 that holds the 200-demonstration start and the 10 that stalls
    "huge-l9-c5-w30-gp3-q": {**ENTRY_Q, "gradient_penalty": 3.0},
    # remedies screened from the BC start of the MACK expert bundled since 2026-12-25 (10 demonstrations, where the
    # entry holds its start, its discriminator near chance): an entropy bonus, a ten times smaller and larger penalty
    "huge-l9-c5-w30-gp1-q-ent": {**ENTRY_Q, "ent_coef": 0.01},
    "huge-l9-c5-w30-gp01-q": {**ENTRY_Q, "gradient_penalty": 0.1},
    "huge-l9-c5-w30-gp10-q": {**ENTRY_Q, "gradient_penalty": 10.0},
    # coop-comm (2 agents, one per policy group): coop-nav's entry generator, its refits on a quarter of a group's 25600
    "comm-gp1-q": {**GP1, "critic_refit_batch_size": 6400},
    # the same with the task's symmetry augmentation (landmark and message relabelling, the plane's rotations and
    # reflections) of every BC and discriminator minibatch, so its BC starts are its own
    "comm-gp1-q-aug": {**GP1, "critic_refit_batch_size": 6400, "augment": "symmetries"},
    # comm-gp1-q with each policy group's advantages scaled to unit standard deviation: the actors' step no longer
    # depends on the discriminator's reward scale, and, unlike a larger learning_rate, the critics' steps stay put
    "comm-gp1-q-na": {**GP1, "critic_refit_batch_size": 6400, "normalize_advantage": True},
    # discriminator remedies against that turn: 25 minibatch steps per rollout instead of 5 (each of the rollout's
    # 25600 samples drawn about once; the 20 x 10 entry drew each of its 200 about 5 times), a FIFO of the last
    # 10 rollouts for half of each generator minibatch, and the generator's reward from the discriminator before
    # this rollout's updates (relabel_rewards=False)
    "huge-l9-c5-w30-d25": {"bc_coef": 0.0, **CLIMB, "n_disc_updates": 25},
    "huge-l9-c5-w30-buf05": {"bc_coef": 0.0, **CLIMB, "gen_buffer_freshness": 0.5},
    "huge-l9-c5-w30-norelabel": {"bc_coef": 0.0, **CLIMB, "relabel_rewards": False},
    # the same with the entry's BC term kept (coop-nav: bc_coef 1.0), for the discriminator's reward
    "huge-kl01-own-bc": HUGE,
    # from scratch: no BC, no BC term, no critic-only warm-up
    "scratch": {"bc_coef": 0.0, "bc_pretrain_steps": 0, "vf_warmup_updates": 0},
    "scratch-big": {"bc_coef": 0.0, "bc_pretrain_steps": 0, "vf_warmup_updates": 0, "n_envs": 128, "n_steps": 25},
    # from scratch at the 25600-sample batch, with the large steps a start far from the optimum can afford
    "scratch-huge-kl1": {
        "bc_coef": 0.0,
        "bc_pretrain_steps": 0,
        **HUGE,
        "vf_warmup_updates": 0,
        "kfac_kwargs": {"kl_clip": 0.1},
        "max_policy_kl": 0.1,
    },
    # from scratch at 128 games x 25 steps with GAE lambda 0.95, KL 0.01 steps and the critics' own block, without and
    # with critic refits (far from the optimum the gradient's signal is large, and lambda's bias is cheap there)
    "scratch-mid-l95": {**SCRATCH_L95, "n_envs": 128},
    "scratch-mid-l95-c3": {**SCRATCH_L95, "n_envs": 128, "critic_updates": 3},
    # from scratch at MACK's expert batch (64 games x 25 steps = 1600 joint samples): more, smaller updates
    "scratch-1600-l95": SCRATCH_1600,
    # the same with a KL clip of 0.03 (its realized KL per update was 0.003, a third of the 0.01 clip: K-FAC's
    # quadratic model overstates the step's KL there), and with the MACK experts' discount of 0.95 (50-step games)
    "scratch-1600-l95-kl03": {**SCRATCH_1600, "kfac_kwargs": {"kl_clip": 0.03}, "max_policy_kl": 0.03},
    "scratch-1600-l95-g95": SCRATCH_G95,
    # that oracle's curve still rises linearly at 2e6 (update-limited): twice the updates at half the batch (32 games x
    # 25 steps), and the MAGAIL runs' entropy bonus of 0.01 on the true reward
    "scratch-800-l95-g95": {**SCRATCH_G95, "n_envs": 32},
    "scratch-1600-l95-g95-ent": {**SCRATCH_G95, "ent_coef": 0.01},
    # the same on the discriminator's reward with the entry's gradient penalty of 1 (issue: MAGAIL from scratch
    # against the oracle at the same budget)
    "scratch-1600-l95-gp1": {**SCRATCH_1600, "gradient_penalty": 1.0},
    # MAGAIL from scratch on the discount-0.95 generator (the oracle's best from scratch), gradient penalty of 1
    "scratch-1600-l95-g95-gp1": SCRATCH_G95_GP1,
    # remedies for the discriminator's reward from scratch, each on that run (issue: a discriminator that keeps
    # teaching): an entropy bonus (the policy's entropy ends at 0.32 nats against the oracle's 0.49), one
    # discriminator step per update instead of 5, a ten times larger penalty, and a replay of past policy samples
    # (half of each discriminator batch from the last 10 rollouts)
    "scratch-1600-l95-g95-gp1-ent": {**SCRATCH_G95_GP1, "ent_coef": 0.01},
    "scratch-1600-l95-g95-gp1-d1": {**SCRATCH_G95_GP1, "n_disc_updates": 1},
    "scratch-1600-l95-g95-gp10": {**SCRATCH_G95, "gradient_penalty": 10.0},
    "scratch-1600-l95-g95-gp1-buf": {**SCRATCH_G95_GP1, "gen_buffer_freshness": 0.5},
    # the discriminator's reward transform, on the entropy-bonus run: the raw logit log D - log(1 - D) (unbounded
    # both ways) and GAIL's -log(1 - D) (>= 0) in place of the default log D (<= 0, a cost at every step)
    "scratch-1600-l95-g95-gp1-ent-logit": {**SCRATCH_G95_GP1, "ent_coef": 0.01, "reward": "logit"},
    "scratch-1600-l95-g95-gp1-ent-gail": {**SCRATCH_G95_GP1, "ent_coef": 0.01, "reward": "gail"},
    # the same from the demonstrations' observations only (demos.without_actions()), on a state-only discriminator
    # ("observation_only" is the study's switch, not a MAGAIL keyword)
    "scratch-1600-l95-gp1-obs": {
        **SCRATCH_1600,
        "gradient_penalty": 1.0,
        "disc_kwargs": {"use_actions": False},
        "observation_only": True,
    },
    # the same on the discount-0.95 generator with the entropy bonus (MAGAIL's best from scratch with actions)
    "scratch-1600-l95-g95-gp1-ent-obs": {
        **SCRATCH_G95_GP1,
        "ent_coef": 0.01,
        "disc_kwargs": {"use_actions": False},
        "observation_only": True,
    },
    # MAGAIL's class defaults on a VecEnv of 64 games (a model built without the task's zoo entry): today's (the GP1
    # generator, since 2026-12-25) and the earlier ones (this base's); docs/generator.md, "The class defaults"
    "defaults-64": {**GP1, "n_envs": 64},
    "defaults-before-64": {"n_envs": 64},
    "scratch-big-own": {
        "bc_coef": 0.0,
        "bc_pretrain_steps": 0,
        "vf_warmup_updates": 0,
        "n_envs": 128,
        "n_steps": 25,
        "critic_kl_clip": 0.1,
    },
}
