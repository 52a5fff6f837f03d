"""BC against centralized MAGAIL under the paper's expert protocol: demonstrations sampled from MACK experts.

For ``coop-nav`` and ``coop-comm``, 100 and 200 demonstrations of ``load_demonstrations(task, expert="mack")``
and each seed: ``sb3_magail.baselines.BC`` (imitation's BC, its default budget) and
``MAGAIL("MlpPolicy", task, demonstrations=..., discriminator="centralized")`` (the task's
``zoo_configs/magail.yml`` keywords, ``--budget`` joint steps, ``--magail-kwargs`` on top). Every model is
evaluated on 100 episodes (stochastic actions, batched simulator, evaluation seed ``10000 + seed``) with the
MACK expert (stochastic, as it produced the demonstrations) and the random policy on the same episodes; the
normalized score is ``(R - R_random) / (R_expert - R_random)``. The table gives, per task and number of
demonstrations, both methods' scores and the paired per-seed difference MAGAIL - BC with its 95% t-interval.
Writes ``docs/mack-protocol.json`` (after every run, so ``--resume`` continues) and the "paper's protocol"
section of ``docs/magail.md``.

    python benchmarks/mack_protocol.py --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import cpu_name, json_object  # noqa: E402
from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.baselines import BC  # noqa: E402
from sb3_magail.common.stats import paired_difference, verdict  # noqa: E402
from sb3_magail.data import load_demonstrations  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

TASKS = ("coop-nav", "coop-comm")
#: the paper's normalized scores at 100 / 200 demonstrations (BC, centralized MAGAIL)
PAPER = {"coop-nav": {100: (0.62, 0.71), 200: (0.74, 0.92)}, "coop-comm": {100: (0.73, 0.83), 200: (0.88, 0.98)}}
BEGIN, END = "<!-- mack-protocol: begin -->", "<!-- mack-protocol: end -->"


def run(task: str, n_demos: int, seed: int, method: str, args) -> float:
    """Team score of one trained model."""
    demos = load_demonstrations(task, n_episodes=n_demos, expert="mack")
    if method == "BC":
        model = BC(task, demos, seed=seed, n_batches=args.bc_batches).learn()
    else:
        model = MAGAIL("MlpPolicy", task, demonstrations=demos, discriminator="centralized", seed=seed, **args.kw)
        model.learn(int(args.budget))
    kw = {"n_episodes": 100, "seed": 10_000 + seed, "backend": "batched", "n_envs": 20}
    return evaluate(model, task, **kw).team_mean


def references(task: str, seed: int) -> tuple[float, float]:
    kw = {"n_episodes": 100, "seed": 10_000 + seed, "backend": "batched", "n_envs": 20}
    expert = evaluate(make_expert(task, expert="mack"), task, deterministic=False, **kw).team_mean
    return expert, evaluate("random", task, **kw).team_mean


def section(data: dict, args, stamp: dict) -> str:
    lines = [
        BEGIN,
        "## BC against MAGAIL under the paper's expert protocol (MACK experts)",
        "",
        "Demonstrations sampled from the MACK experts trained on the true reward (`load_demonstrations(task,",
        'expert="mack")`, `docs/experts.md`), as the paper collected them. BC is `sb3_magail.baselines.BC`',
        f"(imitation's BC, {args.bc_batches} minibatches per policy group); MAGAIL is centralized, with the task's",
        f"`zoo_configs/magail.yml` keywords, {args.budget:.0e} joint steps, extra keywords {args.kw}. Normalized",
        "score against the MACK expert (stochastic) and random play on the same 100 evaluation episodes per seed.",
        "Difference = MAGAIL - BC, paired by seed, mean [95% t-interval].",
        "",
        "| task | demos | seeds | BC | centralized MAGAIL | MAGAIL - BC | above BC? | paper BC | paper MAGAIL |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for task in TASKS:
        for n in (100, 200):
            seeds = [s for s in args.seeds if all(f"{task}|{n}|{s}|{m}" in data["runs"] for m in ("BC", "MAGAIL"))]
            if not seeds:
                lines.append(
                    f"| {task} | {n} | 0 | not measured | not measured | | | "
                    f"{PAPER[task][n][0]:.2f} | {PAPER[task][n][1]:.2f} |"
                )
                continue
            scores = {
                m: np.array([data["runs"][f"{task}|{n}|{s}|{m}"]["normalized"] for s in seeds])
                for m in ("BC", "MAGAIL")
            }
            diff = paired_difference(scores["MAGAIL"], scores["BC"])
            mean, low, high, shown = diff.mean, diff.low, diff.high, verdict(diff)
            lines.append(
                f"| {task} | {n} | {len(seeds)} | {scores['BC'].mean():.3f} +- {scores['BC'].std():.3f} | "
                f"{scores['MAGAIL'].mean():.3f} +- {scores['MAGAIL'].std():.3f} | {mean:+.3f} [{low:+.3f}, "
                f"{high:+.3f}] | {shown} | {PAPER[task][n][0]:.2f} | {PAPER[task][n][1]:.2f} |"
            )
    lines += [
        "",
        f"Generated by `{stamp['command']}` on {stamp['date']} (commit {stamp['commit']}, {stamp['machine']}).",
        END,
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--demos", nargs="+", type=int, default=[100, 200], choices=[100, 200])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--budget", type=float, default=1e5, help="MAGAIL joint environment steps")
    parser.add_argument("--bc-batches", type=int, default=10000, help="BC minibatches per policy group")
    parser.add_argument("--magail-kwargs", dest="kw", type=json_object, default={})
    parser.add_argument("--resume", action="store_true", help="keep the runs recorded in docs/mack-protocol.json")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    json_path = ROOT / "docs" / "mack-protocol.json"
    config = {"budget": args.budget, "magail_kwargs": args.kw, "bc_batches": args.bc_batches}
    data = {"config": config, "runs": {}, "references": {}}
    if args.resume and json_path.exists():
        previous = json.loads(json_path.read_text())
        if previous["config"] == config:
            data = previous
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    stamp = {
        "command": "python benchmarks/mack_protocol.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "commit": commit.stdout.strip() or "unknown",
        "machine": f"{cpu_name()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
    }
    for seed in args.seeds:
        for task in args.tasks:
            ref_key = f"{task}|{seed}"
            if ref_key not in data["references"]:
                data["references"][ref_key] = references(task, seed)
            expert, rand = data["references"][ref_key]
            for n in args.demos:
                for method in ("BC", "MAGAIL"):
                    key = f"{task}|{n}|{seed}|{method}"
                    if key in data["runs"]:
                        continue
                    t0 = time.time()
                    score = run(task, n, seed, method, args)
                    data["runs"][key] = {
                        "team": score,
                        "normalized": normalized_score(score, rand, expert),
                        "seconds": round(time.time() - t0, 1),
                    }
                    print(key, data["runs"][key], flush=True)
                    data["stamp"] = stamp
                    json_path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
                    doc = ROOT / "docs" / "magail.md"
                    text = doc.read_text()
                    block = section(data, args, stamp)
                    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
                    match = pattern.search(text)
                    if match:
                        text = text[: match.start()] + block + text[match.end() :]
                    else:
                        text = text.rstrip() + "\n\n" + block + "\n"
                    doc.write_text(text)


if __name__ == "__main__":
    main()
