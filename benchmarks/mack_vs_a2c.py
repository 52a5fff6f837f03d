"""MACK vs SB3 A2C and PPO (one shared policy) on ``coop-nav`` with the true reward: team score and env-steps/s.

Issue 3's acceptance benchmark. Every method trains on the same multi-agent VecEnv,
``make_vec_env("coop-nav", n_envs=G, seed=s, backend=...)`` (G games x 3 agents = 3G SB3 slots), for the same
number of *joint* environment steps, for every seed, all in one run::

    python benchmarks/mack_vs_a2c.py                  # 3 seeds x 1e6 joint steps, writes docs/results-mack.md
    python benchmarks/mack_vs_a2c.py --quick          # smoke check: tiny budget, prints only

Methods and the choices that make them comparable:

- ``MACK``: ``zoo_configs/mack.yml``'s ``coop-nav`` entry until 2026-12-25 (``benchmarks/_common.py``
  ``FIRST_COOP_MACK``, the configuration of every record here: the authors' gamma 0.95, n_steps 25,
  ent_coef 0, actor 128-128 and centralized critic 256-256; K-FAC lr 1.0 with linear decay and KL clip 0.1),
  role sharing (one actor for the three identical agents), MACK's other defaults (e.g. the sampled Fisher on
  1024 random agent samples per update). ``num_timesteps`` counts joint steps, so it learns ``budget``.
- ``MACK-small``: MACK as above with actor and critic of SB3's default ``MlpPolicy`` widths (64-64), so that
  its speed ratio to A2C isolates the cost of K-FAC and the centralized critic from the cost of the authors'
  wider networks.
- ``A2C``: SB3's A2C, one ``MlpPolicy`` shared by every slot (each agent slot is an SB3 env, the critic sees only
  the agent's own observation), SB3 defaults except ``n_steps=25``: one update then sees
  ``25 x 3G`` agent samples, exactly MACK's batch (``25 x G`` joint samples x 3 agents).
- ``MACK-Tf5``: MACK as above with K-FAC's eigendecompositions every 5 updates (``Tf=5``). The class default,
  like the authors' MACK (``kfac_update=1``), decomposes at every update. This row measures what amortizing
  the decompositions gains in speed and costs in score.
- ``A2C-wide``: A2C as above with MACK's widths (actor 128-128, critic 256-256), the like-for-like speed
  reference for MACK.
- ``PPO``: SB3's PPO, the same sharing, SB3 defaults except ``n_steps=25`` (the same 4,800-sample rollout at
  G = 64) and ``batch_size`` = a quarter of the rollout (4 minibatches per epoch; 10 epochs as SB3's
  default). SB3's default ``batch_size=64`` would take 750 Adam steps per rollout and runs at ~1,200 joint
  steps/s, far too slow for a 30-minute benchmark.

SB3's ``num_timesteps`` counts VecEnv slots (agent steps), so A2C and PPO are given ``budget x n_agents``
slot steps: every method then sees ``budget`` joint environment steps (``joint`` column of the table).
A2C and PPO keep SB3's ``gamma=0.99`` (the brief: SB3 defaults); coop-nav's 25-step episodes make this
a small difference.

Measurements per (method, seed):

- team score: :func:`sb3_magail.evaluation.evaluate` (100 episodes on the PettingZoo backend, i.e. the real
  mpe2 games, stochastic actions, seed 1000 + seed), the mean over agents of their true episode returns;
- normalized score ``(R - R_random) / (R_expert - R_random)`` with ``docs/random-scores.json`` and the analytic
  expert of ``docs/experts.json``;
- env-steps/s: joint steps learned / wall time of ``learn()``, split into rollout and update time by a callback.

Methods run interleaved within each seed (MACK, A2C, PPO, MACK-small, A2C-wide, MACK-Tf5 for seed 0, then seed 1,
...), so slow phases of a shared machine hit them alike; torch, BLAS and OpenMP use one thread.
"""

from __future__ import annotations

import argparse
import copy
import datetime
import json
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

# one thread for BLAS/OpenMP, set before numpy and torch are imported
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import stable_baselines3  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import A2C, PPO  # noqa: E402
from stable_baselines3.common.base_class import BaseAlgorithm  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python benchmarks/X.py and python -m benchmarks.X
from benchmarks._common import FIRST_COOP_MACK, cpu_name  # noqa: E402
from sb3_magail.common.config import split_env_keys  # noqa: E402
from sb3_magail.common.stats import paired_difference, verdict  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experiments.provenance import git_commit  # noqa: E402
from sb3_magail.mack import MACK  # noqa: E402

TASK = "coop-nav"
ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "results-mack.md"
METHODS = ("MACK", "A2C", "PPO", "MACK-small", "A2C-wide", "MACK-Tf5")
#: MACK-small: SB3's default MlpPolicy widths (64-64) for actor and critic, A2C's networks
SMALL_NET_ARCH = {"pi": [64, 64], "vf": [64, 64]}
#: A2C-wide: the authors' MACK widths (actor 128-128, critic 256-256), MACK's networks
WIDE_NET_ARCH = {"pi": [128, 128], "vf": [256, 256]}
#: issue 3 targets
SCORE_TARGET = "MACK team score >= A2C team score"
SPEED_TARGET = 0.8  # MACK env-steps/s >= 0.8 x A2C's
#: paired per-seed differences of the normalized score printed on the page (first minus second)
PAIRED = (
    ("MACK", "A2C"),
    ("MACK", "PPO"),
    ("MACK", "A2C-wide"),
    ("MACK-small", "A2C"),
    ("MACK-Tf5", "MACK"),
)
#: steps per game between updates for every method (the zoo's MACK value; A2C and PPO are matched to it)
N_STEPS = 25
#: PPO minibatches per epoch
PPO_MINIBATCHES = 4
EVAL_SEED_OFFSET = 1000


class PhaseTimer(BaseCallback):
    """Wall time spent collecting rollouts (the rest of ``learn()`` is updates and bookkeeping)."""

    def __init__(self) -> None:
        super().__init__()
        self.rollout_seconds = 0.0
        self._start = 0.0

    def _on_rollout_start(self) -> None:
        self._start = time.perf_counter()

    def _on_rollout_end(self) -> None:
        self.rollout_seconds += time.perf_counter() - self._start

    def _on_step(self) -> bool:
        return True


@dataclass
class Run:
    """One trained model: ``joint_steps`` learned in ``learn_seconds``, then evaluated."""

    method: str
    seed: int
    joint_steps: int
    learn_seconds: float
    rollout_seconds: float
    team_score: float
    team_std: float
    normalized: float

    @property
    def steps_per_second(self) -> float:
        return self.joint_steps / self.learn_seconds


#: MACK keywords replacing the zoo's (``--mack-kwargs``; ``kfac_kwargs`` and ``policy_kwargs`` merged key by key)
MACK_OVERRIDES: dict = {}


def mack_kwargs() -> tuple[int, dict]:
    """The zoo's coop-nav games per VecEnv and MACK keywords (environment keys removed), with ``MACK_OVERRIDES``."""
    env, hp = split_env_keys(copy.deepcopy(FIRST_COOP_MACK[TASK]))
    n_envs = env.n_envs
    for key, value in MACK_OVERRIDES.items():
        if key in ("kfac_kwargs", "policy_kwargs") and isinstance(value, dict):
            hp[key] = {**hp.get(key, {}), **value}
        else:
            hp[key] = value
    return n_envs, hp


def build(method: str, venv, seed: int, n_games: int) -> tuple[BaseAlgorithm, int]:
    """The model of ``method`` on ``venv`` and its ``learn()`` budget factor (slots per joint step)."""
    n_agents = venv.agent_layout.n_agents
    if method in ("MACK", "MACK-small", "MACK-Tf5"):
        _, hp = mack_kwargs()
        if method == "MACK-small":
            hp["policy_kwargs"] = {**hp.get("policy_kwargs", {}), "net_arch": SMALL_NET_ARCH}
        if method == "MACK-Tf5":
            hp["kfac_kwargs"] = {**hp.get("kfac_kwargs", {}), "Tf": 5}
        return MACK("MlpPolicy", venv, seed=seed, **hp), 1
    if method == "A2C":
        return A2C("MlpPolicy", venv, n_steps=N_STEPS, seed=seed), n_agents
    if method == "A2C-wide":
        kwargs = {"net_arch": WIDE_NET_ARCH}
        return A2C("MlpPolicy", venv, n_steps=N_STEPS, seed=seed, policy_kwargs=kwargs), n_agents
    if method == "PPO":
        rollout = N_STEPS * n_games * n_agents
        return PPO("MlpPolicy", venv, n_steps=N_STEPS, batch_size=rollout // PPO_MINIBATCHES, seed=seed), n_agents
    raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")


def references() -> tuple[float, float]:
    """Random and expert team scores of coop-nav from ``docs/random-scores.json`` and ``docs/experts.json``."""
    random_score = json.loads((ROOT / "docs" / "random-scores.json").read_text())[TASK]["team_mean"]
    expert_score = json.loads((ROOT / "docs" / "experts.json").read_text())[TASK]["team_mean"]
    return float(random_score), float(expert_score)


def train_and_evaluate(
    method: str, seed: int, budget: int, n_games: int, backend: str, n_episodes: int, refs: tuple[float, float]
) -> Run:
    venv = make_vec_env(TASK, n_envs=n_games, seed=seed, backend=backend)
    model, slots_per_step = build(method, venv, seed, n_games)
    timer = PhaseTimer()
    start = time.perf_counter()
    model.learn(budget * slots_per_step, callback=timer)
    learn_seconds = time.perf_counter() - start
    result = evaluate(model, TASK, n_episodes=n_episodes, seed=EVAL_SEED_OFFSET + seed)
    venv.close()
    return Run(
        method=method,
        seed=seed,
        joint_steps=model.num_timesteps // slots_per_step,
        learn_seconds=learn_seconds,
        rollout_seconds=timer.rollout_seconds,
        team_score=result.team_mean,
        team_std=result.team_std,
        normalized=normalized_score(result.team_mean, *refs),
    )


def _mean_std(values: list[float]) -> tuple[float, float]:
    return float(np.mean(values)), float(np.std(values))


def summary(runs: list[Run], methods: list[str]) -> dict[str, dict[str, float]]:
    """Per method: mean and std over seeds of the scores; joint steps per second over all its ``learn()`` time."""
    out = {}
    for method in methods:
        mine = [r for r in runs if r.method == method]
        score, score_std = _mean_std([r.team_score for r in mine])
        norm, norm_std = _mean_std([r.normalized for r in mine])
        seconds = sum(r.learn_seconds for r in mine)
        out[method] = {
            "score": score,
            "score_std": score_std,
            "normalized": norm,
            "normalized_std": norm_std,
            "steps_per_second": sum(r.joint_steps for r in mine) / seconds,
            "rollout_share": sum(r.rollout_seconds for r in mine) / seconds,
        }
    return out


def per_seed(runs: list[Run], method: str, field: str) -> dict[int, float]:
    """``field`` of every run of ``method``, by seed."""
    return {r.seed: getattr(r, field) for r in runs if r.method == method}


def paired(runs: list[Run], first: str, second: str, field: str = "normalized"):
    """``first - second`` on the seeds both ran (:func:`paired_difference`), or None without a common seed."""
    a, b = per_seed(runs, first, field), per_seed(runs, second, field)
    seeds = sorted(set(a) & set(b))
    if not seeds:
        return None
    return paired_difference([a[s] for s in seeds], [b[s] for s in seeds])


def report(runs: list[Run], methods: list[str], refs: tuple[float, float], header: list[str], n_episodes: int) -> str:
    stats = summary(runs, methods)
    seeds = sorted({r.seed for r in runs})
    lines = [*header, "", "## Results", ""]
    lines += [
        "| method | team score | normalized | env-steps/s | rollout share | per-seed team score |",
        "| --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for method in methods:
        s = stats[method]
        per_seed = ", ".join(f"{r.team_score:.2f}" for r in runs if r.method == method)
        lines.append(
            f"| {method} | {s['score']:.2f} ± {s['score_std']:.2f} | {s['normalized']:.3f} ± {s['normalized_std']:.3f} "
            f"| {s['steps_per_second']:,.0f} | {s['rollout_share']:.0%} | {per_seed} |"
        )
    lines += [
        "",
        f"Mean ± std (ddof 0) over seeds {seeds}. Team score: mean over agents of the true episode return, "
        f"{n_episodes}-episode evaluation per seed (seed {EVAL_SEED_OFFSET} + seed). Normalized: 0 = random "
        f"({refs[0]:.2f}), 1 = analytic expert ({refs[1]:.2f}). env-steps/s: joint steps over the method's total "
        "`learn()` wall time; rollout share: the part of it spent collecting rollouts (the rest is updates).",
        "",
        "Per seed:",
        "",
        "| method | seed | joint steps | learn s | env-steps/s | team score (± std over episodes) | normalized |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in runs:
        lines.append(
            f"| {r.method} | {r.seed} | {r.joint_steps:,} | {r.learn_seconds:.1f} | {r.steps_per_second:,.0f} | "
            f"{r.team_score:.2f} ± {r.team_std:.2f} | {r.normalized:.3f} |"
        )
    rows = [(a, b, paired(runs, a, b)) for a, b in PAIRED if a in stats and b in stats]
    rows = [(a, b, diff) for a, b, diff in rows if diff is not None]
    if rows:
        lines += [
            "",
            "## Paired differences",
            "",
            "Normalized score, first method minus second on each seed, mean with a 95% Student-t interval over the "
            'seeds (`sb3_magail.common.stats.paired_difference`). "above" or "below" only when the interval '
            "excludes zero.",
            "",
            "| difference | seeds | mean [95% interval] | verdict |",
            "| --- | ---: | --- | --- |",
        ]
        for a, b, diff in rows:
            lines.append(
                f"| {a} - {b} | {diff.n} | {diff.mean:+.3f} [{diff.low:+.3f}, {diff.high:+.3f}] | {verdict(diff)} |"
            )
    if "MACK" in stats and "A2C" in stats:
        mack, a2c = stats["MACK"], stats["A2C"]
        score_diff = paired(runs, "MACK", "A2C", field="team_score")
        if score_diff is None:
            paired_text, score_met = "no seed that both ran", "not shown"
        else:
            paired_text = f"MACK - A2C {score_diff.mean:+.2f} [{score_diff.low:+.2f}, {score_diff.high:+.2f}]"
            score_met = verdict(score_diff, passed="yes", failed="no")
        ppo = f" (PPO: {stats['PPO']['score']:.2f})" if "PPO" in stats else ""
        lines += [
            "",
            "## Targets (issue 3)",
            "",
            "The speed target compares MACK with A2C on networks of the same widths, as ACKTR's claim of 10-25% "
            "per-update overhead does: MACK (authors' widths) against A2C-wide, and MACK-small against A2C (SB3's "
            "widths). The last row, MACK against SB3's default A2C, mixes the cost of K-FAC with that of about "
            "4x (actor) and 15x (critic) more multiply-adds per sample.",
            "",
            "| target | measured | met |",
            "| --- | --- | --- |",
            f"| {SCORE_TARGET} (paired over seeds, 95% interval) | MACK {mack['score']:.2f} vs A2C "
            f"{a2c['score']:.2f}{ppo}; {paired_text} | {score_met} |",
        ]
        pairs = [("MACK", "A2C-wide", "authors' widths"), ("MACK-small", "A2C", "SB3's 64-64 widths")]
        for mine, theirs, widths in pairs:
            if mine in stats and theirs in stats:
                ratio = stats[mine]["steps_per_second"] / stats[theirs]["steps_per_second"]
                lines.append(
                    f"| env-steps/s >= {SPEED_TARGET} x A2C's, {widths}: {mine} / {theirs} | "
                    f"{stats[mine]['steps_per_second']:,.0f} / {stats[theirs]['steps_per_second']:,.0f} = "
                    f"{ratio:.2f}x | {'yes' if ratio >= SPEED_TARGET else 'no'} |"
                )
        ratio = mack["steps_per_second"] / a2c["steps_per_second"]
        lines.append(
            f"| (not a like-for-like speed comparison) MACK / A2C | {mack['steps_per_second']:,.0f} / "
            f"{a2c['steps_per_second']:,.0f} = {ratio:.2f}x | - |"
        )
    return "\n".join(lines) + "\n"


def machine() -> str:
    cpu = cpu_name()
    return (
        f"{cpu}, nproc {os.cpu_count()}, one torch/BLAS thread; Python {platform.python_version()}, torch "
        f"{torch.__version__}, stable-baselines3 {stable_baselines3.__version__}; {platform.system()} "
        f"{platform.release()}"
    )


def code_version() -> str:
    """The commit the library code comes from (``+dirty`` with uncommitted changes to ``sb3_magail/``)."""
    return f"commit {git_commit()}"


def load_average() -> str:
    return f"{os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else "n/a"


def main(argv: list[str] | None = None, log: Callable[[str], None] = print) -> str:
    default_games, _ = mack_kwargs()
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--budget", type=float, default=1e6, help="joint environment steps per method and seed")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--n-envs", type=int, default=default_games, help="games per VecEnv (the zoo's MACK value)")
    parser.add_argument("--backend", default="batched", choices=["batched", "pettingzoo"], help="training simulator")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    parser.add_argument("--n-episodes", type=int, default=100, help="evaluation episodes per trained model")
    parser.add_argument("--out", default=None, help=f"markdown output ('-': print only; default {DOC.name})")
    parser.add_argument("--quick", action="store_true", help="smoke check: 4 updates, 10 episodes, print only")
    parser.add_argument(
        "--mack-kwargs",
        default="{}",
        help="JSON MACK keywords replacing the zoo entry's, e.g. the authors' "
        '\'{"learning_rate": 0.1, "kfac_kwargs": {"kl_clip": 0.001}}\'',
    )
    args = parser.parse_args(argv)
    MACK_OVERRIDES.clear()
    MACK_OVERRIDES.update(json.loads(args.mack_kwargs))
    if args.quick:
        args.budget = 4 * N_STEPS * args.n_envs
        args.n_episodes = 10
    out = args.out if args.out is not None else ("-" if args.quick else str(DOC))
    budget = int(args.budget)
    torch.set_num_threads(1)

    refs = references()
    started = datetime.datetime.now().astimezone()
    version = code_version()  # before training: the code that runs is the code imported now
    load_start = load_average()
    t0 = time.perf_counter()
    runs: list[Run] = []
    for seed in args.seeds:
        for method in args.methods:
            run = train_and_evaluate(method, seed, budget, args.n_envs, args.backend, args.n_episodes, refs)
            runs.append(run)
            log(
                f"seed {seed} {method}: {run.joint_steps:,} joint steps in {run.learn_seconds:.1f} s "
                f"({run.steps_per_second:,.0f}/s), team score {run.team_score:.2f} (normalized {run.normalized:.3f})"
            )
    total = time.perf_counter() - t0

    command = "python benchmarks/mack_vs_a2c.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    header = [
        "# MACK vs A2C and PPO on coop-nav",
        "",
        "MACK (zoo settings, centralized critics, role sharing) against SB3 A2C and PPO with one policy shared by",
        "all agent slots of the same multi-agent VecEnv, true reward, the same joint env-step budget, all in one",
        "run. Generated by `benchmarks/mack_vs_a2c.py` (its docstring documents every choice); do not edit by hand.",
        "",
        f"- command: `{command.strip()}`",
        f"- date: {started.strftime('%Y-%m-%d %H:%M %Z')}; whole run {total / 60:.1f} min",
        f"- machine: {machine()}; {version}; load average {load_start} at the start, {load_average()} at the end",
        f"- budget: {budget:,} joint env steps per method and seed ({TASK}, {args.n_envs} games x 3 agents, "
        f"backend `{args.backend}`); A2C/PPO get {budget * 3:,} SB3 slot steps (SB3 counts agent slots)",
        f"- settings: MACK {mack_kwargs()[1]} (MACK-small: net_arch {SMALL_NET_ARCH}); A2C SB3 defaults, "
        f"n_steps={N_STEPS}; PPO SB3 defaults, "
        f"n_steps={N_STEPS}, batch_size={N_STEPS * args.n_envs * 3 // PPO_MINIBATCHES}",
    ]
    doc = report(runs, args.methods, refs, header, args.n_episodes)
    log("")
    log(doc)
    if out != "-":
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(doc)
        log(f"wrote {path}")
    return doc


if __name__ == "__main__":
    main()
