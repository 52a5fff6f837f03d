"""Which reward transform of the discriminator's logits trains MAGAIL best (writes docs/reward-transforms.md).

Centralized MAGAIL on one task from the bundled demonstrations, the same seeds and budget for each transform
(``gail`` = -log(1 - D), ``logd`` = log D, ``2d-1`` = the authors' release, ``logit`` = the raw logit), evaluated
over 100 episodes with the expert and random measured in the same run; each transform is compared with the
default (``logd``) by the paired per-seed difference and its 95% t-interval (:mod:`sb3_magail.common.stats`)::

    python benchmarks/reward_transforms.py                       # coop-comm, 100 demos, 3 seeds, 2e5 steps
    python benchmarks/reward_transforms.py --quick --no-write    # smoke run
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch as th

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python benchmarks/X.py and python -m benchmarks.X
from benchmarks._common import add_earlier_defaults, magail_keywords
from sb3_magail import MAGAIL
from sb3_magail.common.stats import paired_difference, verdict
from sb3_magail.data import load_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import evaluate, normalized_score
from sb3_magail.experiments.provenance import git_commit
from sb3_magail.experts import make_expert
from sb3_magail.magail import REWARD_TRANSFORMS

DOC = Path(__file__).resolve().parents[1] / "docs" / "reward-transforms.md"


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-comm")
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--budget", type=float, default=2e5, help="joint environment steps per run")
    parser.add_argument("--n-envs", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--quick", action="store_true", help="tiny budget, for a smoke run")
    parser.add_argument("--no-write", action="store_true")
    add_earlier_defaults(parser)
    args = parser.parse_args(argv)
    if args.quick:
        args.budget, args.seeds, args.episodes = 2000, [0], 10
    th.set_num_threads(1)
    t0 = time.time()
    demos = load_demonstrations(args.task, n_episodes=args.demos)
    keywords = magail_keywords(args, {})

    def score(policy, seed: int) -> float:
        return evaluate(policy, args.task, n_episodes=args.episodes, seed=10_000 + seed, backend="batched").team_mean

    refs = {s: (score("random", s), score(make_expert(args.task), s)) for s in args.seeds}
    per_seed: dict[str, list[float]] = {}
    team: dict[str, list[float]] = {}
    for transform in REWARD_TRANSFORMS:
        scores, normalized = [], []
        for seed in args.seeds:
            venv = make_vec_env(args.task, n_envs=args.n_envs, seed=seed, backend="batched")
            model = MAGAIL("MlpPolicy", venv, demonstrations=demos, reward=transform, seed=seed, **keywords)
            model.learn(int(args.budget))
            r = score(model, seed)
            scores.append(r)
            normalized.append(normalized_score(r, *refs[seed]))
            print(f"{transform} seed {seed}: {r:.2f} ({normalized[-1]:.3f}) at {time.time() - t0:.0f}s", flush=True)
        per_seed[transform], team[transform] = normalized, scores
    rows: list[str] = []
    for transform in REWARD_TRANSFORMS:
        scores, normalized = team[transform], per_seed[transform]
        if transform == "logd":
            versus = "(the default)"
        else:
            diff = paired_difference(normalized, per_seed["logd"])
            versus = f"{diff}: {verdict(diff)}"
        rows.append(
            f"| `{transform}` | {np.mean(scores):.2f} +- {np.std(scores):.2f} | {np.mean(normalized):.3f} +- "
            f"{np.std(normalized):.3f} | {', '.join(f'{n:.3f}' for n in normalized)} | {versus} |"
        )
    commit = git_commit()
    command = "python benchmarks/reward_transforms.py " + " ".join(argv if argv is not None else sys.argv[1:])
    doc = "\n".join(
        [
            "# Reward transforms",
            "",
            f"Centralized MAGAIL on `{args.task}` from {args.demos} bundled demonstrations, {args.budget:,.0f} joint "
            f"environment steps per run, seeds {args.seeds}, team score over {args.episodes} evaluation episodes "
            "(mean +- std over seeds); normalized with random and expert measured on the same evaluation episodes.",
            "Every other hyperparameter is MAGAIL's default.",
            "",
            "| transform | team score | normalized | per seed | minus `logd`, per seed (95% interval) |",
            "| --- | --- | --- | --- | --- |",
            *rows,
            "",
            "A transform is 'above'/'below' the default only when the 95% interval of its paired per-seed",
            "difference excludes 0 (`sb3_magail.common.stats`); otherwise the difference is not shown beyond noise.",
            "The zero-sum discriminator defaults to `2d-1` instead (its side 2 gets the negated reward; see the",
            "`reward` parameter of `MAGAIL`).",
            "",
            f"Generated by `{command.strip()}` on {datetime.date.today().isoformat()} at commit {commit} "
            f"({os.cpu_count()} CPUs, {time.time() - t0:.0f} s).",
            "",
        ]
    )
    print(doc)
    if not args.no_write:
        DOC.write_text(doc)
    return doc


if __name__ == "__main__":
    main()
