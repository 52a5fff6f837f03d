"""Does a longer K-FAC eigendecomposition period cost MAGAIL score? A paired per-seed check, and its speed.

For each seed: centralized MAGAIL at the task's ``zoo_configs/magail.yml`` entry (the reproduction grid's
configuration), on the first ``--demos`` bundled demonstrations. BC runs once per seed; from those same actors, two
generators are trained with the same seed, one with K-FAC's eigendecompositions every update (``Tf=1``, the
default) and one every ``--tf`` updates (``kfac_kwargs={"Tf": ...}``). Each is evaluated as the grid evaluates
(100 episodes, stochastic actions, seed ``10000 + seed``) and normalized with the expert and random scores of that
seed. The paired difference (``Tf`` - default) over seeds has a 95% t-interval (:mod:`sb3_magail.common.stats`)::

    python benchmarks/magail_kfac_period.py --task coop-nav --tf 10 --seeds 0 1 2 --out docs/magail-kfac-period.json

The JSON is rewritten after every seed (an interrupted run keeps its seeds); the table is printed at the end.
The numbers are in docs/performance.md ("MAGAIL generator").
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.common.config import split_env_keys  # noqa: E402
from sb3_magail.common.stats import paired_difference, verdict  # noqa: E402
from sb3_magail.evaluation import evaluate  # noqa: E402
from sb3_magail.experiments.cells import demonstrations, expert_policy  # noqa: E402
from sb3_magail.experiments.grid import EVAL_SEED_OFFSET, METHODS, method_hyperparams  # noqa: E402
from sb3_magail.experiments.provenance import git_commit, machine  # noqa: E402
from sb3_magail.experts import expert_spec  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _team_mean(policy, task: str, seed: int, episodes: int) -> float:
    return float(evaluate(policy, task, n_episodes=episodes, seed=EVAL_SEED_OFFSET + seed, backend="batched").team_mean)


def run_seed(task: str, seed: int, n_demos: int, periods: list[int], budget: int | None, episodes: int) -> dict:
    expert = expert_spec(task).kind
    demos = demonstrations(task, expert, n_demos)
    env, hp = split_env_keys(method_hyperparams(METHODS["centralized"], task, quick=False))
    steps = int(budget or env.n_timesteps)

    def build(tf: int) -> MAGAIL:
        th.manual_seed(seed)
        np.random.seed(seed)  # noqa: NPY002  (as the grid's cells)
        venv = env.make_vec_env(task, seed=seed)
        kwargs = dict(hp)
        if tf != 1:
            kwargs["kfac_kwargs"] = {**kwargs.get("kfac_kwargs", {}), "Tf": tf}
        return MAGAIL(env.policy, venv, demonstrations=demos, seed=seed, **kwargs)

    start = time.perf_counter()
    bc_model = build(1)
    bc_model.pretrain_bc()
    bc_state = copy.deepcopy(bc_model.policy.state_dict())
    row = {"seed": seed, "bc_seconds": round(time.perf_counter() - start, 1)}
    row["expert"] = _team_mean(expert_policy(task, expert), task, seed, episodes)
    row["random"] = _team_mean("random", task, seed, episodes)

    def normalized(score: float) -> float:
        return (score - row["random"]) / (row["expert"] - row["random"])

    row["bc"] = normalized(_team_mean(bc_model, task, seed, episodes))
    for tf in periods:
        model = build(tf)  # the same seed, then the same BC actors: only Tf differs
        model.policy.load_state_dict(bc_state)
        model.bc_done = True
        start = time.perf_counter()
        model.learn(steps)
        row[f"tf{tf}_seconds"] = round(time.perf_counter() - start, 1)
        row[f"tf{tf}"] = normalized(_team_mean(model, task, seed, episodes))
    row["steps"] = steps
    return row


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-nav")
    parser.add_argument("--tf", type=int, default=10, help="the longer eigendecomposition period compared with 1")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--demos", type=int, default=200)
    parser.add_argument("--budget", type=float, default=None, help="joint steps (default: the zoo entry's)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--out", default=None, help="JSON file rewritten after every seed")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    report = {
        "command": "python benchmarks/magail_kfac_period.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "commit": git_commit(),
        "machine": machine(),
        "task": args.task,
        "demos": args.demos,
        "tf": args.tf,
        "started": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "seeds": [],
    }
    for seed in args.seeds:
        row = run_seed(args.task, seed, args.demos, [1, args.tf], args.budget, args.episodes)
        row["load_average"] = " ".join(f"{x:.1f}" for x in os.getloadavg())
        report["seeds"].append(row)
        print(json.dumps(row), flush=True)
        if args.out:
            Path(args.out).write_text(json.dumps(report, indent=1) + "\n")
    rows = report["seeds"]
    diff = paired_difference([r[f"tf{args.tf}"] for r in rows], [r["tf1"] for r in rows])
    speed = [r["tf1_seconds"] / r[f"tf{args.tf}_seconds"] for r in rows]
    print(f"\n{args.task}, {args.demos} demonstrations, {rows[0]['steps']} joint steps, seeds {args.seeds}")
    print(f"\n| seed | BC start | Tf=1 | Tf={args.tf} | Tf={args.tf} - Tf=1 | learn() time ratio |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: |")
    for r, ratio in zip(rows, speed):
        new = r[f"tf{args.tf}"]
        print(f"| {r['seed']} | {r['bc']:.3f} | {r['tf1']:.3f} | {new:.3f} | {new - r['tf1']:+.3f} | {ratio:.2f} |")
    within = verdict(diff, margin=0.02, passed="loss of 0.02 or more excluded", failed="loss of 0.02 or more")
    print(f"\npaired difference Tf={args.tf} - Tf=1: {diff} ({verdict(diff)}; {within})")
    print(f"learn() time ratio Tf=1 / Tf={args.tf}: median {float(np.median(speed)):.2f}")


if __name__ == "__main__":
    main()
