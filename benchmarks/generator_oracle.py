"""Does MAGAIL's generator improve the policy it is given? The env-reward oracle, variant by variant.

Each run is ``MAGAIL(..., reward="env")`` (or the discriminator's reward with ``--reward discriminator``) on the
task's ``zoo_configs/magail.yml`` entry as these studies started from it (:data:`STUDY_BASE`),
with a named variant's keywords laid over it, evaluated right after BC and
every ``--eval-every`` joint steps (``evaluate(model, task, n_episodes, seed=10_000 + seed, backend="batched")``,
stochastic actions drawn from torch's generator seeded with the same seed at every evaluation of a run, and torch's
random state saved and restored around it, so evaluation does not change training).
The BC start of each (task, demonstrations, seed, BC keywords) is computed once and cached under ``--cache`` (a
policy state dict, loaded with ``weights_only=True``); every run then reseeds with its seed, so a cached start and a
fresh one train alike. Torch, BLAS and OpenMP use one thread::

    python benchmarks/generator_oracle.py run --task coop-nav --variants zoo big --seeds 0 1 2 3 4 --budget 3e5
    python benchmarks/generator_oracle.py table --task coop-nav            # paired intervals against the BC start
    python benchmarks/generator_oracle.py list                             # the variants and their keywords

Demonstrations are the analytic expert's bundled episodes, or the MACK expert's with ``--expert mack`` (the paper's
protocol; scores are still normalized against the analytic expert). One JSON record per (task, demonstrations,
expert, reward, variant, seed, budget) under ``--out`` (default ``docs/generator/``); an existing record is kept and
skipped (``--overwrite`` replaces it). ``table`` prints, per variant, the BC start, the final score, the lowest
score after the critic warm-up, the paired per-seed differences (final - BC start, lowest - BC start) with 95%
t-intervals, and training joint steps per second. Each run ends with the final discriminator's held-out reward
recovery (``--recovery-episodes`` of the final policy and of the demonstrator,
:func:`sb3_magail.experiments.recovery.reward_recovery`), which ``table`` reports in a section of its own.
Normalized scores: 0 the random policy, 1 the task's analytic expert (deterministic), on the same evaluation seed.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import shlex
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # python benchmarks/X.py and python -m benchmarks.X

from benchmarks import magail_curve  # noqa: E402  (the benchmark whose evaluation schedule this reuses)
from benchmarks._common import json_object, run_stamp  # noqa: E402
from benchmarks._oracle_table import table  # noqa: E402  (the records' tables)
from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.common.config import split_env_keys  # noqa: E402
from sb3_magail.common.pages import replace_section  # noqa: E402
from sb3_magail.data import load_demonstrations  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experiments.grid import RECOVERY_SEED_OFFSET  # noqa: E402
from sb3_magail.experiments.recovery import reward_recovery  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

EVAL_SEED_OFFSET = 10_000
#: each task's zoo entry as every record here was run on, kept after the entry itself became one of the variants
#: (:data:`ENTRIES`): each variant is laid over this, so a record's command reruns its configuration
STUDY_BASE = {
    "coop-nav": {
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
    "coop-comm": {"backend": "batched", "n_envs": 20, "n_timesteps": 1000000, "policy": "MlpPolicy"},
}
#: the (variant, budget) a task's zoo entry now is, over its STUDY_BASE (tests/test_studies.py checks it); coop-comm's
#: entry is still its STUDY_BASE
ENTRIES = {"coop-nav": ("huge-l9-c5-w30-gp1-q", 1_600_000)}

#: MAGAIL keywords that decide the BC start (the cache key)
BC_KEYS = ("bc_pretrain_steps", "bc_batch_size", "bc_learning_rate", "bc_lr_decay", "augment", "policy_kwargs")

BIG = {"n_envs": 128, "n_steps": 25, "vf_warmup_updates": 12}
OLD_ENTRY = {
    "n_envs": 20,
    "n_steps": 10,
    "vf_warmup_updates": 100,
    "kfac_kwargs": {"kl_clip": 0.01},
    "max_policy_kl": 0.01,
    "critic_kl_clip": "joint",
}
#: the generator of coop-nav's zoo entry since 2026-12-24: 512 games x 50 steps, KL 0.01 steps, the critics' own block
HUGE = {
    "n_envs": 512,
    "n_steps": 50,
    "vf_warmup_updates": 10,
    "kfac_kwargs": {"kl_clip": 0.01},
    "max_policy_kl": 0.01,
    "critic_kl_clip": 0.1,
}
#: from scratch (no BC, no warm-up) at 25-step rollouts with GAE lambda 0.95 and the entry's KL 0.01 steps
SCRATCH_L95 = {
    "bc_coef": 0.0,
    "bc_pretrain_steps": 0,
    **HUGE,
    "n_steps": 25,
    "vf_warmup_updates": 0,
    "gae_lambda": 0.95,
}
#: the generator that climbs from the BC start on the true reward (docs/generator.md): the HUGE batch with GAE lambda
#: 0.9, five critic steps per rollout and 30 critic-only updates
CLIMB = {**HUGE, "critic_updates": 5, "gae_lambda": 0.9, "vf_warmup_updates": 30}
#: that generator without a BC term, on a discriminator with a gradient penalty of 1 (docs/generator.md)
GP1 = {"bc_coef": 0.0, **CLIMB, "gradient_penalty": 1.0}
LONG = {"n_envs": 64, "n_steps": 50, "vf_warmup_updates": 12}
KL05 = {"kfac_kwargs": {"kl_clip": 0.05}, "max_policy_kl": 0.05}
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
    "huge-kl05-own": {"bc_coef": 0.0, **HUGE, "kfac_kwargs": {"kl_clip": 0.05}, "max_policy_kl": 0.05},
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
    "huge-l9-c5-w30-gp1-q": {**GP1, "critic_refit_batch_size": 19200},
    # that entry with each policy group's advantages scaled to unit standard deviation (comm-gp1-q-na's remedy)
    "huge-l9-c5-w30-gp1-q-na": {**GP1, "critic_refit_batch_size": 19200, "normalize_advantage": True},
    # that entry with a penalty of 3, between the 1 that holds the 200-demonstration start and the 10 that stalls
    "huge-l9-c5-w30-gp3-q": {**GP1, "critic_refit_batch_size": 19200, "gradient_penalty": 3.0},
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
    "scratch-1600-l95": {**SCRATCH_L95, "n_envs": 64},
    # the same on the discriminator's reward with the entry's gradient penalty of 1 (issue: MAGAIL from scratch
    # against the oracle at the same budget)
    "scratch-1600-l95-gp1": {**SCRATCH_L95, "n_envs": 64, "gradient_penalty": 1.0},
    # the same from the demonstrations' observations only (demos.without_actions()), on a state-only discriminator
    # ("observation_only" is the study's switch, not a MAGAIL keyword)
    "scratch-1600-l95-gp1-obs": {
        **SCRATCH_L95,
        "n_envs": 64,
        "gradient_penalty": 1.0,
        "disc_kwargs": {"use_actions": False},
        "observation_only": True,
    },
    "scratch-big-own": {
        "bc_coef": 0.0,
        "bc_pretrain_steps": 0,
        "vf_warmup_updates": 0,
        "n_envs": 128,
        "n_steps": 25,
        "critic_kl_clip": 0.1,
    },
}


class TeamRewardMAGAIL(MAGAIL):
    """Diagnostic (``"team_reward": True`` in a variant): with ``reward="env"``, every agent of a game is trained on
    the game's mean reward, the per-step terms of the team score, instead of its own."""

    def _update_info_buffer(self, infos, dones=None) -> None:
        super()._update_info_buffer(infos, dones)
        if self._rollout_env_rewards:
            n = self.agent_layout.n_agents
            own = self._rollout_env_rewards[-1]
            self._rollout_env_rewards[-1] = np.repeat(own.reshape(-1, n).mean(axis=1), n).astype(np.float32)


def cache_key(task: str, demos: int, seed: int, bc: dict) -> str:
    blob = json.dumps({"task": task, "demos": demos, "seed": seed, **bc}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


class Curve(magail_curve.Curve):
    """``magail_curve``'s evaluation schedule, also keeping the ``train/`` diagnostics logged before each rollout."""

    def __init__(self, every: int, measure) -> None:
        super().__init__(every, measure)
        self.diagnostics: list[dict] = []

    def _on_rollout_start(self) -> None:
        values = self.model.logger.name_to_value
        if "train/entropy_loss" in values:
            keep = (
                "entropy_loss",
                "reward_env_corr",
                "policy_kl",
                "kl",
                "actor_kl",
                "explained_variance",
                "disc_acc_expert",
                "disc_acc_gen",
                "disc_reward_mean",
            )
            self.diagnostics.append(
                {
                    "steps": int(self.model.num_timesteps),
                    **{k: float(values[f"train/{k}"]) for k in keep if f"train/{k}" in values},
                }
            )
        super()._on_rollout_start()


def references(task: str, episodes: int, seed: int, cache: Path) -> tuple[float, float]:
    """(random, analytic expert) team scores on the evaluation seed, cached."""
    path = cache / f"references-{task}-{episodes}-{seed}.json"
    if path.exists():
        ref = json.loads(path.read_text())
        return ref["random"], ref["expert"]
    random_score = evaluate("random", task, n_episodes=episodes, seed=seed, backend="batched").team_mean
    expert_score = evaluate(
        make_expert(task), task, n_episodes=episodes, seed=seed, backend="batched", deterministic=True
    ).team_mean
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"random": random_score, "expert": expert_score}))
    return random_score, expert_score


def run_one(args, variant: str, seed: int, argv: list[str]) -> dict | None:
    th.set_num_threads(1)
    hp = copy.deepcopy(STUDY_BASE[args.task])
    over = {**VARIANTS[variant], **args.kwargs}
    hp.update(over)
    env, hp = split_env_keys(hp)
    hp.pop("demonstrations", None)
    budget = int(args.budget or env.n_timesteps or 3e5)
    eval_seed = EVAL_SEED_OFFSET + seed
    random_score, expert_score = references(args.task, args.episodes, eval_seed, args.cache)
    mack = args.expert == "mack"
    demos = load_demonstrations(args.task, n_episodes=args.demos, expert="mack" if mack else None)
    if hp.pop("observation_only", False):
        demos = demos.without_actions()
    venv = make_vec_env(args.task, n_envs=env.n_envs, seed=seed, backend=env.backend)
    reward = "env" if args.reward == "env" else None
    cls = TeamRewardMAGAIL if hp.pop("team_reward", False) else MAGAIL
    model = cls("MlpPolicy", venv, demonstrations=demos, reward=reward, seed=seed, **hp)
    model.set_logger(configure(None, [""]))
    bc = {k: hp.get(k, getattr(model, k, None)) for k in BC_KEYS}
    bc_seconds = 0.0
    bc_seed = seed if args.bc_seed is None else args.bc_seed
    if model.bc_pretrain_steps > 0:
        key = cache_key(args.task, args.demos, bc_seed, {**bc, "expert": "mack"} if mack else bc)
        path = args.cache / f"bc-{args.task}-{args.demos}{'-mack' if mack else ''}-s{bc_seed}-{key}.pt"
        if path.exists():
            model.policy.load_state_dict(th.load(path, weights_only=True))
            model.bc_done = True
        else:
            if bc_seed != seed:
                raise SystemExit(f"no cached BC start of seed {bc_seed} at {path}: run --seeds {bc_seed} first")
            start = time.perf_counter()
            model.pretrain_bc()
            bc_seconds = time.perf_counter() - start
            path.parent.mkdir(parents=True, exist_ok=True)
            th.save(model.policy.state_dict(), path)
    if args.bc_only:
        return None
    model.set_random_seed(seed)  # a cached and a fresh BC start train alike
    rows: list[dict] = []

    def measure(m, steps: int, seconds: float) -> None:
        state = th.get_rng_state()
        th.manual_seed(eval_seed)  # common random numbers: every evaluation of a run samples its actions alike
        result = evaluate(m, args.task, n_episodes=args.episodes, seed=eval_seed, backend="batched")
        th.set_rng_state(state)
        norm = normalized_score(result.team_mean, random_score, expert_score)
        rows.append({"steps": int(steps), "seconds": round(seconds, 2), "team": result.team_mean, "normalized": norm})
        print(f"  {variant} seed {seed}: {steps:>9,} steps {seconds:7.1f} s  normalized {norm:.3f}", flush=True)

    measure(model, 0, 0.0)
    curve = Curve(int(args.eval_every), measure)
    model.learn(budget, callback=curve)
    if rows[-1]["steps"] != model.num_timesteps:
        measure(model, model.num_timesteps, curve.train_seconds)
    warmup_steps = model.vf_warmup_updates * model.n_steps * model.n_games
    after = [r["normalized"] for r in rows if r["steps"] > warmup_steps]
    recovery = None
    if args.recovery_episodes > 0:
        # the final discriminator on fresh rollouts of the final policy and of the demonstrator (the analytic expert's
        # mean actions, or the MACK expert's sampled ones, as its bundled episodes were made), on the reproduction
        # grid's recovery seed (sb3_magail.experiments.recovery)
        recovery = reward_recovery(
            model,
            args.task,
            make_expert(args.task, expert="mack" if mack else None),
            args.recovery_episodes,
            RECOVERY_SEED_OFFSET + seed,
            expert_deterministic=not mack,
        )
    return {
        "task": args.task,
        "demos": args.demos,
        "expert_protocol": args.expert,
        "reward": args.reward,
        "variant": variant,
        "keywords": over,
        "seed": seed,
        "bc_seed": bc_seed,
        "budget": budget,
        "episodes": args.episodes,
        "games": model.n_games,
        "n_steps": model.n_steps,
        "warmup_steps": warmup_steps,
        "bc_seconds": round(bc_seconds, 1),
        "train_seconds": round(curve.train_seconds, 1),
        "steps_per_second": model.num_timesteps / max(curve.train_seconds, 1e-9),
        "random": random_score,
        "expert": expert_score,
        "bc_start": rows[0]["normalized"],
        "final": rows[-1]["normalized"],
        "lowest_after_warmup": min(after) if after else rows[-1]["normalized"],
        "curve": rows,
        "diagnostics": curve.diagnostics[:: max(1, len(curve.diagnostics) // 50)],
        **({"recovery": recovery} if recovery is not None else {}),
        "stamp": run_stamp("benchmarks/generator_oracle.py", argv),
    }


def record_path(args, variant: str, seed: int) -> Path:
    budget = f"{float(args.budget):g}" if args.budget else "zoo"
    extra = (
        ""
        if not args.kwargs
        else "-" + hashlib.sha256(json.dumps(args.kwargs, sort_keys=True).encode()).hexdigest()[:8]
    )
    start = "" if args.bc_seed is None or args.bc_seed == seed else f"-bc{args.bc_seed}"
    demos = f"{args.demos}-mack" if args.expert == "mack" else f"{args.demos}"
    return args.out / f"{args.task}-{demos}-{args.reward}-{variant}{extra}-{budget}-s{seed}{start}.json"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("run", "table", "list"):
        p = sub.add_parser(name)
        p.add_argument("--task", default="coop-nav", choices=("coop-nav", "coop-comm"))
        p.add_argument("--out", type=Path, default=ROOT / "docs" / "generator")
        if name == "table":
            p.add_argument("--doc", type=Path, default=None, help="splice the table into this page")
        if name == "run":
            p.add_argument("--variants", nargs="+", default=["zoo"])
            p.add_argument("--seeds", nargs="+", type=int, default=[0])
            p.add_argument("--demos", type=int, default=200)
            p.add_argument(
                "--expert",
                choices=("analytic", "mack"),
                default="analytic",
                help="whose bundled demonstrations: the analytic expert's, or the MACK expert's (the paper's protocol)",
            )
            p.add_argument("--reward", choices=("env", "discriminator"), default="env")
            p.add_argument("--budget", type=float, default=None, help="joint steps (default: STUDY_BASE's)")
            p.add_argument("--eval-every", type=float, default=5e4)
            p.add_argument("--episodes", type=int, default=100)
            p.add_argument("--kwargs", type=json_object, default={}, help="JSON keywords over the variant's")
            p.add_argument("--cache", type=Path, default=ROOT / "runs" / "generator-cache")
            p.add_argument(
                "--recovery-episodes",
                type=int,
                default=100,
                help="episodes per source of the final held-out reward recovery (0: none)",
            )
            p.add_argument("--overwrite", action="store_true")
            p.add_argument("--bc-only", action="store_true", help="only compute and cache the BC starts")
            p.add_argument(
                "--bc-seed", type=int, default=None, help="start every seed's run from this seed's cached BC start"
            )
    args = parser.parse_args(argv)
    if args.command == "list":
        for name, kw in VARIANTS.items():
            print(f"{name}: {json.dumps(kw)}")
        return 0
    if args.command == "table":
        block = table(args, VARIANTS)
        print(block)
        if args.doc is not None:
            stamp = run_stamp("generator_oracle.py", argv)
            made = f"Generated by `{stamp['command']}` on {stamp['date']} (commit {stamp['commit']})."
            # one section per records folder and task
            replace_section(args.doc, f"oracle-{args.out.name}-{args.task}", f"{block}\n\n{made}")
            print(f"wrote {args.doc}")
        return 0
    unknown = sorted(set(args.variants) - set(VARIANTS))
    if unknown:
        parser.error(f"unknown variants {unknown}; known: {sorted(VARIANTS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    for variant in args.variants:
        for seed in args.seeds:
            path = record_path(args, variant, seed)
            if path.exists() and not args.overwrite:
                print(f"{path.name} exists; skipped (--overwrite replaces it)")
                continue
            record = run_one(args, variant, seed, argv)
            if record is None:
                print(f"BC start of seed {seed} cached under {args.cache}", flush=True)
                continue
            record["command"] = "python benchmarks/generator_oracle.py " + shlex.join(argv)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(record, indent=1) + "\n")
            tmp.replace(path)
            print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
