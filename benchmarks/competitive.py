"""The competitive tasks (the paper's Table 2): imitate keep-away and predator-prey from the bundled demonstrations
with BC, GAIL and centralized, decentralized and zero-sum MAGAIL, then cross-play every method against BC.

Each cell is :func:`sb3_magail.evaluation.cross_play`: the agent side's mean episode return (keep-away's agent,
predator-prey's prey) over ``--episodes`` episodes on the batched simulator, with "BC agent vs X adversary" and
"X agent vs BC adversary" per seed, next to expert-vs-expert and random-vs-random. Models go to ``--runs``
(existing ones are reused, so an interrupted run resumes); the tables to ``docs/competitive.md`` and the
numbers to ``docs/competitive.json``.

    python benchmarks/competitive.py --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import run_stamp  # noqa: E402
from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.baselines import BC, GAIL  # noqa: E402
from sb3_magail.common.stats import paired_difference, verdict  # noqa: E402
from sb3_magail.evaluation import cross_play  # noqa: E402
from sb3_magail.experiments.paper import CROSS_PLAY  # noqa: E402

TASKS = ("keep-away", "predator-prey")
METHODS = ("GAIL", "C", "D", "ZS")
DISCRIMINATORS = {"C": "centralized", "D": "decentralized", "ZS": "zero-sum"}
NAMES = {"BC": "BC", "GAIL": "GAIL", "C": "centralized MAGAIL", "D": "decentralized MAGAIL", "ZS": "zero-sum MAGAIL"}
#: the paper's Table 2, agent reward: (BC agent vs X adversary, X agent vs BC adversary); BC is BC vs BC. One copy of
#: the figures, in the reproduction harness; here keyed by this script's method labels
_LABELS = {"BC": "bc", "GAIL": "gail", "C": "centralized", "D": "decentralized", "ZS": "zero-sum"}
PAPER = {task: {label: CROSS_PLAY[task][method] for label, method in _LABELS.items()} for task in TASKS}


def train(task: str, seed: int, args, runs: Path) -> None:
    """Train (or reuse) every method's model for one task and seed."""
    folder = runs / task
    folder.mkdir(parents=True, exist_ok=True)
    bc_path = folder / f"BC-s{seed}.zip"
    if bc_path.exists():
        bc = BC.load(bc_path)
    else:
        t0 = time.time()
        bc = BC(task, seed=seed, n_batches=args.bc_batches).learn()
        bc.save(bc_path)
        print(f"[{task} s{seed}] BC {time.time() - t0:.0f}s", flush=True)
    path = folder / f"GAIL-s{seed}.zip"
    if not path.exists():
        t0 = time.time()
        GAIL(task, seed=seed, bc=bc, total_timesteps=args.gail_steps).learn().save(path)
        print(f"[{task} s{seed}] GAIL {time.time() - t0:.0f}s", flush=True)
    bc_actors = None  # MAGAIL's own BC start, shared by its three variants (pretrain_bc ignores the discriminator)
    for method, kind in DISCRIMINATORS.items():
        path = folder / f"{method}-s{seed}.zip"
        if path.exists():
            continue
        t0 = time.time()
        model = MAGAIL("MlpPolicy", task, discriminator=kind, seed=seed, bc_pretrain_steps=args.bc_batches)
        if bc_actors is None:
            model.pretrain_bc()
            bc_actors = {k: v.clone() for k, v in model.policy.state_dict().items()}
        else:
            model.policy.load_state_dict(bc_actors)
            model.bc_done = True
        model.learn(args.magail_steps)
        model.save(path)
        print(f"[{task} s{seed}] MAGAIL {kind} {time.time() - t0:.0f}s", flush=True)


def _load(method: str, path: Path):
    if method == "BC":
        return BC.load(path)
    if method == "GAIL":
        return GAIL.load(path)
    return MAGAIL.load(path, device="cpu")


def seed_cells(task: str, seed: int, args, runs: Path) -> tuple[dict[str, float], dict[str, float]] | None:
    """Every cell of one task and seed (``None`` until all its models exist), and the references."""
    paths = {m: runs / task / f"{m}-s{seed}.zip" for m in ("BC", *METHODS)}
    if not all(p.exists() for p in paths.values()):
        return None
    models = {m: _load(m, p) for m, p in paths.items()}
    kw = {"n_episodes": args.episodes, "seed": args.eval_seed, "backend": "batched", "n_envs": 20}
    base = cross_play(models["BC"], models["BC"], task, **kw)
    row = {"BC|BC": base.agent_return}
    for m in METHODS:
        row[f"BC|{m}"] = cross_play(models["BC"], models[m], task, **kw).agent_return
        row[f"{m}|BC"] = cross_play(models[m], models["BC"], task, **kw).agent_return
    row_refs = {"expert": base.expert_return, "random": base.random_return}
    row_refs["reward_transforms"] = {m: models[m].reward_transform for m in DISCRIMINATORS}
    row_refs["max_policy_kl"] = {m: getattr(models[m], "max_policy_kl", None) for m in DISCRIMINATORS}
    return row, row_refs


def _negated(diff):
    from dataclasses import replace

    return replace(diff, mean=-diff.mean, low=-diff.high, high=-diff.low)


def _oriented(cells: dict, seeds: list[str], better: str, worse: str, column: str):
    """Paired difference oriented so that a positive value is the paper's claim that ``better`` beats ``worse``:
    as an agent (``column="agent"``: higher agent return against BC's adversary) or as an adversary
    (``column="adversary"``: lower agent return for BC's agent against it)."""
    if column == "agent":
        return paired_difference([cells[s][f"{better}|BC"] for s in seeds], [cells[s][f"{worse}|BC"] for s in seeds])
    return paired_difference([cells[s][f"BC|{worse}"] for s in seeds], [cells[s][f"BC|{better}"] for s in seeds])


def _count(items: list, one: str, many: str) -> str:
    return f"{len(items)} {one if len(items) == 1 else many}"


def _orderings(task: str, cells: dict, seeds: list[str]) -> list[str]:
    """The paper's directions (each method against BC) and pairwise orderings, each checked with its paired
    95% interval: "holds" only when the interval excludes 0 on the paper's side."""
    p = PAPER[task]
    rows, tally = [], {"holds": [], "reversed": [], "not shown": []}
    for column, index, sign in (("agent", 1, 1), ("adversary", 0, -1)):
        ranked = sorted(("BC", *METHODS), key=lambda m: -sign * p[m][index])  # the paper's best first
        column_of = {m: [cells[s][f"{m}|BC" if column == "agent" else f"BC|{m}"] for s in seeds] for m in ranked}
        here = sorted(ranked, key=lambda m: -sign * np.mean(column_of[m]))
        plural = {"agent": "agents", "adversary": "adversaries"}[column]
        rows.append(
            f"- as {plural} (best first), paper: {' > '.join(NAMES[m] for m in ranked)}; "
            f"here (means): {' > '.join(NAMES[m] for m in here)}"
        )
        for i, better in enumerate(ranked):
            for worse in ranked[i + 1 :]:
                diff = _oriented(cells, seeds, better, worse, column)
                shown = verdict(diff, passed="holds", failed="reversed") if diff.n > 1 else "not shown"
                tally[shown].append(
                    f"{NAMES[better]} over {NAMES[worse]} as {column} "
                    f"({diff.mean:+.2f} [{diff.low:+.2f}, {diff.high:+.2f}])"
                )
    n = sum(len(v) for v in tally.values())
    lines = [
        "",
        "The paper's orderings: each pair of methods (BC included) that the paper ranks, as agents against BC's",
        "adversary and as adversaries against BC's agent, checked with the paired per-seed difference oriented so",
        'that a positive value is the paper\'s ordering, mean [95% t-interval]; "holds" only when the interval',
        "excludes 0.",
        "",
        *rows,
        "",
        f"Of the paper's {n} orderings, {_count(tally['holds'], 'holds', 'hold')} here, "
        f"{_count(tally['reversed'], 'is reversed', 'are reversed')} and "
        f"{_count(tally['not shown'], 'is not shown', 'are not shown')} on {len(seeds)} seed(s).",
    ]
    for key in ("holds", "reversed"):
        if tally[key]:
            lines.append(f"{key.capitalize()}: " + "; ".join(tally[key]) + ".")
    return [*lines, ""]


def _per_method(ref: dict, key: str) -> str:
    return ", ".join(f"{m} {v}" for m, v in ref.get(key, {}).items()) or "not recorded"


def _fmt(values: list[float]) -> str:
    arr = np.asarray(values)
    return f"{arr.mean():.2f} +- {arr.std():.2f}" if len(arr) > 1 else f"{arr.mean():.2f}"


def markdown(results: dict, args, stamp: dict) -> str:
    lines = [
        "# Competitive tasks: cross-play against BC",
        "",
        "The paper's Table 2 protocol on keep-away (`simple_push_v3`) and predator-prey (`simple_tag_v4`, 3 predators",
        "against 1 prey). Every method imitates the bundled demonstrations (200 episodes of the MACK experts in",
        "`sb3_magail/experts/checkpoints/`); its policies are then played against BC's: **BC agent vs X adversary**",
        "(BC plays the agent side, method X the adversary side) and **X agent vs BC adversary**. The number is the",
        "agent side's mean episode return (keep-away: the agent; predator-prey: the prey), from",
        "`sb3_magail.evaluation.cross_play`. Higher is better for the agent side, so a stronger imitated agent",
        "raises the right column above BC-vs-BC and a stronger imitated adversary lowers the left one.",
        "",
        "Budgets, chosen for this shared 2-core machine, far below the paper's (5.5e7 steps per MAGAIL run):",
        f"BC {args.bc_batches} minibatches of 256 per policy group (MAGAIL's own BC pretraining the same); GAIL",
        f"{args.gail_steps:.0e} environment steps per agent (PPO generator from the agent's BC policy, other",
        f"agents fixed to BC); MAGAIL {args.magail_steps:.0e} joint steps (`zoo_configs/magail.yml` entry of the",
        "task, discriminator as named, 20 batched games). Cells: mean +- std over seeds of the per-seed values",
        f"({args.episodes} episodes each, evaluation seed {args.eval_seed}, stochastic actions, batched simulator).",
        "",
        "The paper's environment fork differs from mpe2 (its rewards are on another scale: predator-prey agent",
        "rewards near -90, keep-away near +24, where mpe2 gives the numbers below), so compare directions and",
        "orderings, not raw values.",
        "",
        f"Seeds asked for: {', '.join(map(str, args.seeds))}; a task lists the seeds whose five models all exist in",
        "`--runs` (models found there are reused, so the tables can come from an earlier training run: the MAGAIL",
        "keywords whose defaults changed during the project, the reward transform and max_policy_kl, are read from",
        "the models themselves).",
        "",
    ]
    for task in TASKS:
        res = results.get(task)
        if not res or not res["seeds"]:
            lines += [f"## {task}", "", "Not measured (no seed finished).", ""]
            continue
        seeds = [str(s) for s in res["seeds"]]
        cells = res["cells"]
        ref = res["references"]
        lines += [
            f"## {task}",
            "",
            f"Seeds {', '.join(seeds)}. References (agent side's return, same episodes): expert vs expert "
            f"{ref['expert']:.2f}, random vs random {ref['random']:.2f}. MAGAIL keywords read from the models: "
            f"reward transform {_per_method(ref, 'reward_transforms')}; "
            f"max_policy_kl {_per_method(ref, 'max_policy_kl')}.",
            "",
            "| method X | BC agent vs X adversary | X agent vs BC adversary | paper: BC agent vs X adv. | "
            "paper: X agent vs BC adv. |",
            "| --- | --- | --- | --- | --- |",
        ]
        bcbc = [cells[s]["BC|BC"] for s in seeds]
        p = PAPER[task]
        lines.append(f"| BC | {_fmt(bcbc)} | {_fmt(bcbc)} | {p['BC'][0]:.2f} | {p['BC'][1]:.2f} |")
        for m in METHODS:
            left = [cells[s][f"BC|{m}"] for s in seeds]
            right = [cells[s][f"{m}|BC"] for s in seeds]
            lines.append(f"| {NAMES[m]} | {_fmt(left)} | {_fmt(right)} | {p[m][0]:.2f} | {p[m][1]:.2f} |")
        lines += [
            "",
            "Paired per-seed differences from BC vs BC, mean [95% t-interval]; the paper's direction is a negative",
            "left difference (X's adversary beats BC's) and a positive right one (X's agent beats BC's):",
            "",
            "| method X | BC agent vs X adv. - BC vs BC | holds here? | X agent vs BC adv. - BC vs BC | holds here? |",
            "| --- | --- | --- | --- | --- |",
        ]
        for m in METHODS:
            row = [f"| {NAMES[m]} "]
            for key, sign in ((f"BC|{m}", -1), (f"{m}|BC", 1)):
                diff = paired_difference([cells[s][key] for s in seeds], [cells[s]["BC|BC"] for s in seeds])
                # the paper's direction: left column below BC vs BC, right column above
                shown = verdict(diff if sign > 0 else _negated(diff), passed="yes", failed="no, reversed")
                mean, low, high = diff.mean, diff.low, diff.high
                if diff.n < 2:
                    shown = "one seed: no interval"
                row.append(f"| {mean:+.2f} [{low:+.2f}, {high:+.2f}] | {shown} ")
            lines.append("".join(row) + "|")
        lines += _orderings(task, cells, seeds)
    lines += [
        f"Generated by `{stamp['command']}` on {stamp['date']} (commit {stamp['commit']}, {stamp['machine']}).",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--bc-batches", type=int, default=5000)
    parser.add_argument("--gail-steps", type=int, default=10_000)
    parser.add_argument("--magail-steps", type=int, default=50_000)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--eval-seed", type=int, default=1000)
    parser.add_argument("--runs", type=Path, default=ROOT / "runs" / "competitive")
    parser.add_argument("--doc", type=Path, default=ROOT / "docs" / "competitive.md")
    parser.add_argument("--tables-only", action="store_true", help="do not train; tabulate the finished seeds")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    results = {task: {"seeds": [], "cells": {}, "references": None} for task in args.tasks}
    for seed in args.seeds:  # seed-major: both tables get their first seed early; the doc is rewritten per seed
        for task in args.tasks:
            if not args.tables_only:
                train(task, seed, args, args.runs)
            cells = seed_cells(task, seed, args, args.runs)
            if cells is not None:
                results[task]["seeds"].append(seed)
                results[task]["cells"][str(seed)] = cells[0]
                results[task]["references"] = cells[1]
        write(results, args, argv)


def write(results: dict, args, argv) -> None:
    stamp = run_stamp("competitive.py", argv)
    config = {k: v for k, v in vars(args).items() if k not in ("runs", "doc")}
    args.doc.write_text(markdown(results, args, stamp))
    args.doc.with_suffix(".json").write_text(
        json.dumps({"config": config, "stamp": stamp, "results": results}, indent=1, sort_keys=True) + "\n"
    )
    print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
