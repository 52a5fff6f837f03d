"""Does MAGAIL's generator improve the policy it is given? The env-reward oracle, variant by variant.

Each run is ``MAGAIL(..., reward="env")`` (or the discriminator's reward with ``--reward discriminator``) on the
task's ``zoo_configs/magail.yml`` entry as these studies started from it (``STUDY_BASE`` in
:mod:`benchmarks._oracle_variants`),
with a named variant's keywords laid over it, evaluated right after BC and
every ``--eval-every`` joint steps (``evaluate(model, task, n_episodes, seed=10_000 + seed, backend="batched")``,
stochastic actions drawn from torch's generator seeded with the same seed at every evaluation of a run, and torch's
random state saved and restored around it, so evaluation does not change training).
The BC start of each (task, demonstrations and their file's content, seed, BC keywords) is computed once and cached
under ``--cache`` (a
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
``--kwargs '{"demo_subsample": K}'`` keeps every K-th transition of each demonstrated episode
(``load_demonstrations(..., subsample=K)``), for BC and the discriminator alike; its BC starts are cached apart.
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
from benchmarks._oracle_table import BC_KEYS, SUBSAMPLE_KEY, table  # noqa: E402  (the records' tables; the BC cache's keys)
from benchmarks._oracle_variants import STUDY_BASE, VARIANTS  # noqa: E402  (the configurations it runs)
from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.common.config import split_env_keys  # noqa: E402
from sb3_magail.common.pages import replace_section  # noqa: E402
from sb3_magail.data import bundled_path, load_demonstrations  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experiments.bundle import FIRST_BUNDLE, file_digest, package_name  # noqa: E402
from sb3_magail.experiments.grid import RECOVERY_SEED_OFFSET  # noqa: E402
from sb3_magail.experiments.recovery import reward_recovery  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

EVAL_SEED_OFFSET = 10_000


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
    # a study switch, not a MAGAIL keyword: every K-th demonstrated transition of each episode (load_demonstrations
    # refuses a K that is not a positive integer)
    subsample = hp.pop(SUBSAMPLE_KEY, 1)
    demos = load_demonstrations(args.task, n_episodes=args.demos, expert="mack" if mack else None, subsample=subsample)
    if hp.pop("observation_only", False):
        demos = demos.without_actions()
    venv = make_vec_env(args.task, n_envs=env.n_envs, seed=seed, backend=env.backend)
    # a variant's "reward" is the discriminator's transform (logd, gail, logit, ...): --reward env replaces it
    transform = hp.pop("reward", None)
    reward = "env" if args.reward == "env" else transform
    cls = TeamRewardMAGAIL if hp.pop("team_reward", False) else MAGAIL
    model = cls("MlpPolicy", venv, demonstrations=demos, reward=reward, seed=seed, **hp)
    model.set_logger(configure(None, [""]))
    bc = {k: hp.get(k, getattr(model, k, None)) for k in BC_KEYS}
    if subsample != 1:  # other demonstrations, another BC start (the unsubsampled starts keep their cache keys)
        bc[SUBSAMPLE_KEY] = subsample
    bc_seconds = 0.0
    bc_seed = seed if args.bc_seed is None else args.bc_seed
    if model.bc_pretrain_steps > 0:
        # the set's content is in the key: a rebundled set (a new MACK expert) never reuses the old set's starts
        bc["demonstrations_sha256"] = file_digest(demonstration_file(args))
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
        "demonstrations_sha256": file_digest(demonstration_file(args)),
        "stamp": run_stamp("benchmarks/generator_oracle.py", argv),
    }


def demonstration_file(args) -> Path:
    """The bundled set a run's demonstrations come from (the analytic expert's, or the MACK expert's)."""
    return bundled_path(args.task, "mack" if args.expert == "mack" else None)


def planned(args) -> set[Path]:
    """The records a ``run`` writes."""
    return {record_path(args, variant, seed) for variant in args.variants for seed in args.seeds}


def stale_record(path: Path, args) -> str | None:
    """Why an existing record of the run's task and expert protocol was measured on other demonstrations than the
    bundled set now holds (``None`` when it was not, or is of another protocol). Records written before they kept
    the digest were all measured on the first bundle's files."""
    record = json.loads(path.read_text())
    if record.get("task") != args.task or record.get("expert_protocol", "analytic") != args.expert:
        return None
    name = package_name(demonstration_file(args))
    recorded = record.get("demonstrations_sha256", FIRST_BUNDLE.get(name))
    now = file_digest(demonstration_file(args))
    if recorded == now:
        return None
    return (
        f"{path} was measured on other demonstrations ({name}: {recorded}, now {now}; the set was rebundled). "
        "Give the new runs another --out (a folder's table pairs and pools its records), or rerun that record with "
        "--overwrite"
    )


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
    # one folder's rows pair and pool its records: none of them may be of a set since rebundled
    for path in sorted(args.out.glob(f"{args.task}-*.json")):
        problem = stale_record(path, args)
        if problem is not None and not (args.overwrite and path in planned(args)):
            raise SystemExit(problem)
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
