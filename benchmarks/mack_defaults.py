"""Do MACK's class defaults learn? Normalized coop-nav score against joint steps, as a new user would run it.

Issue 12's "Defaults that work": ``MACK("MlpPolicy", make_vec_env("coop-nav", n_envs=16, seed=s,
backend="batched")).learn(budget)`` with the class defaults, or with the keyword overrides of ``--config``, for
several seeds. Every ``--eval-every`` joint steps (a callback), the model plays ``--episodes`` episodes with
:func:`sb3_magail.evaluation.evaluate` (batched backend, stochastic actions, evaluation seed 1234), and the
score is normalized with the random policy's and the analytic expert's scores measured the same way in this
run. The callback also records K-FAC's diagnostics (``train/kl``, ``train/kfac_step_scale``,
``train/grad_norm``), the policy entropy and the critic's explained variance at each evaluation, which is
what tells *why* a configuration fails. ::

    python benchmarks/mack_defaults.py --seeds 0 1 2                       # the class defaults
    python benchmarks/mack_defaults.py --name lr1 --config '{"learning_rate": 1.0}' --seeds 0
    python benchmarks/mack_defaults.py --task coop-comm --seeds 0          # the other cooperative task

Each run appends its rows to ``--out`` (default ``docs/curves/mack-defaults.csv``): one row per (name, seed,
evaluation) with the command, the commit and the diagnostics. ``python benchmarks/mack_defaults.py --summary [CSV]``
prints the mean normalized score over seeds per name and evaluation point.
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from sb3_magail import MACK
from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import evaluate, normalized_score
from sb3_magail.experiments.provenance import git_commit
from sb3_magail.experts import make_expert

FIELDS = [
    "task",
    "name",
    "config",
    "seed",
    "steps",
    "team_score",
    "normalized",
    "random_score",
    "expert_score",
    "kl",
    "kfac_step_scale",
    "grad_norm",
    "entropy",
    "explained_variance",
    "value_loss",
    "seconds",
    "commit",
    "command",
]


class CurveCallback(BaseCallback):
    """Evaluates every ``every`` joint steps and keeps the last logged K-FAC diagnostics."""

    def __init__(self, every: int, score, row_base: dict, rows: list, out: Path) -> None:
        super().__init__()
        self.every = every
        self.score = score
        self.row_base = row_base
        self.rows = rows
        self.out = out
        self.next_eval = every
        self.start = time.time()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        # the logger still holds the previous update's values here
        if self.model.num_timesteps >= self.next_eval:
            self.next_eval += self.every
            self.record()

    def record(self) -> None:
        values = self.model.logger.name_to_value
        team, normalized = self.score(self.model)
        row = dict(self.row_base)
        row.update(
            steps=self.model.num_timesteps,
            team_score=round(team, 3),
            normalized=round(normalized, 4),
            kl=values.get("train/kl", float("nan")),
            kfac_step_scale=values.get("train/kfac_step_scale", float("nan")),
            grad_norm=values.get("train/grad_norm", float("nan")),
            entropy=-values.get("train/entropy_loss", float("nan")),
            explained_variance=values.get("train/explained_variance", float("nan")),
            value_loss=values.get("train/value_loss", float("nan")),
            seconds=round(time.time() - self.start, 1),
        )
        self.rows.append(row)
        new_file = not self.out.exists()
        with self.out.open("a", newline="") as f:  # row by row: an interrupted run keeps what it measured
            writer = csv.DictWriter(f, fieldnames=FIELDS)
            if new_file:
                writer.writeheader()
            writer.writerow(row)
        print(
            f"{row['name']} seed {row['seed']} {row['steps']:>8d} steps: {team:8.2f} ({normalized:+.3f}) "
            f"kl {row['kl']:.2e} scale {row['kfac_step_scale']:.3f} |g| {row['grad_norm']:.1f} "
            f"H {row['entropy']:.3f} ev {row['explained_variance']:.2f}",
            flush=True,
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="coop-nav")
    parser.add_argument("--name", default="defaults", help="label of this configuration in the CSV")
    parser.add_argument("--config", default="{}", help="JSON keywords passed to MACK(...) (default: none)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--budget", type=int, default=500_000, help="joint steps of learn()")
    parser.add_argument("--eval-every", type=int, default=50_000)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", default="docs/curves/mack-defaults.csv")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    config = json.loads(args.config)

    def play(policy) -> float:
        return evaluate(policy, args.task, n_episodes=args.episodes, seed=1234, backend="batched").team_mean

    random_score = play("random")
    expert_score = play(make_expert(args.task, backend="batched"))
    print(f"{args.task}: random {random_score:.2f}, analytic expert {expert_score:.2f}", flush=True)

    def score(model) -> tuple[float, float]:
        team = play(model)
        return team, normalized_score(team, random_score, expert_score)

    command = shlex.join(["python", "benchmarks/mack_defaults.py", *(sys.argv[1:] if argv is None else argv)])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        rows: list[dict] = []
        base = dict(
            task=args.task,
            name=args.name,
            config=json.dumps(config, sort_keys=True),
            seed=seed,
            random_score=round(random_score, 3),
            expert_score=round(expert_score, 3),
            commit=git_commit(),
            command=command,
        )
        venv = make_vec_env(args.task, n_envs=args.n_envs, seed=seed, backend="batched")
        model = MACK("MlpPolicy", venv, seed=seed, **config)
        callback = CurveCallback(args.eval_every, score, base, rows, out)
        model.learn(args.budget, callback=callback)
        if not rows or rows[-1]["steps"] < model.num_timesteps:
            callback.record()
        venv.close()
    print(f"appended to {out}")


def summary(path: str, task: str = "coop-nav") -> dict[str, dict[int, list[float]]]:
    """``{name: {steps: [normalized score per seed]}}`` from a CSV written by :func:`main`."""
    table: dict[str, dict[int, list[float]]] = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            if row["task"] == task:
                table.setdefault(row["name"], {}).setdefault(int(row["steps"]), []).append(float(row["normalized"]))
    return {name: dict(sorted(curve.items())) for name, curve in table.items()}


def print_summary(path: str, task: str) -> None:
    for name, curve in summary(path, task).items():
        cells = [f"{steps // 1000}k {np.mean(v):+.2f} (n={len(v)})" for steps, v in curve.items()]
        print(f"{name}: " + ", ".join(cells))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--summary":
        print_summary(sys.argv[2] if len(sys.argv) > 2 else "docs/curves/mack-defaults.csv", "coop-nav")
    else:
        main()
