"""Behaviour cloning: team score against the number of BC steps and the BC settings (MAGAIL's BC pretraining).

python benchmarks/bc_steps.py                  # coop-comm, 200 demonstrations, 500/2000/5000 steps, seed 0
python benchmarks/bc_steps.py --task coop-nav --steps 10000 40000 --magail-kwargs '{"augment": "symmetries"}'
python benchmarks/bc_steps.py --task coop-nav --steps 100000 --seeds 0 1 2 --magail-kwargs \
    '{"augment": "symmetries", "bc_lr_decay": "linear", "policy_kwargs": {"net_arch": {"pi": [256, 256]}}}'

Each row is one BC run (``MAGAIL.pretrain_bc``) of a fresh model with that seed, evaluated on the same
``--episodes`` games (evaluation seed 1000) with stochastic and with deterministic actions.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch as th
from _common import json_object  # sibling module of the benchmark scripts

from sb3_magail import MAGAIL
from sb3_magail.data import load_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import evaluate, normalized_score
from sb3_magail.experts import make_expert


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-comm")
    parser.add_argument("--demos", type=int, default=200)
    parser.add_argument("--steps", type=int, nargs="+", default=[500, 2000, 5000])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="BC seeds (networks and minibatches)")
    parser.add_argument("--magail-kwargs", type=json_object, default={}, help="JSON of MAGAIL keywords (e.g. augment)")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    demos = load_demonstrations(args.task, n_episodes=args.demos)

    def score(policy, deterministic=False) -> float:
        return evaluate(
            policy, args.task, n_episodes=args.episodes, seed=1000, backend="batched", deterministic=deterministic
        ).team_mean

    random, expert = score("random"), score(make_expert(args.task))
    print(f"random {random:.2f}, expert {expert:.2f}")
    print("| BC steps | seed | NLL per policy group | team score | normalized | normalized (deterministic) |")
    print("| ---: | ---: | --- | ---: | ---: | ---: |")
    for steps in args.steps:
        for seed in args.seeds:
            venv = make_vec_env(args.task, n_envs=4, seed=seed, backend="batched")
            model = MAGAIL("MlpPolicy", venv, demonstrations=demos, seed=seed, **args.magail_kwargs)
            nll = model.pretrain_bc(steps)
            r, rd = score(model), score(model, deterministic=True)
            print(
                f"| {steps} | {seed} | {', '.join(f'{x:.3g}' for x in nll)} | {r:.2f} | "
                f"{normalized_score(r, random, expert):.3f} | {normalized_score(rd, random, expert):.3f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
