"""Does adversarial training keep a near-perfect BC start? The README's one-liner over many seeds.

For each seed, ``MAGAIL("MlpPolicy", task, seed=seed, **kwargs)`` (the task's zoo keywords, bundled
demonstrations), scored right after ``pretrain_bc()`` and again after ``learn(budget)``; the per-seed change and
its 95% t-interval (:mod:`sb3_magail.common.stats`) say whether every run stays within ``--margin`` of its BC
start::

    python benchmarks/magail_bc_start.py --seeds 0 1 2 3 4 5 7 8 9 10 --budget 4e4
    python benchmarks/magail_bc_start.py --seeds 7 10 --magail-kwargs '{"max_policy_kl": null}'   # before the fix
    python benchmarks/magail_bc_start.py --seeds 7 --magail-kwargs '{"max_policy_kl": null}' --trace 100 125

``--trace FIRST LAST`` prints one JSON line per update in that range: per policy group, the KL between the actors
before and after the update measured on the rollout's observations (``measured_kl``, mean over samples), K-FAC's
quadratic estimate of the step it took (``kfac_kl``: ``last_kl * last_scale**2``, actor and critic together, the
quantity the KL clip bounds), the actors' mean entropy after the update, and the normalized score.

Scores: ``evaluate(model, task, n_episodes, seed=--eval-seed, backend="batched")`` with stochastic actions,
normalized with the expert and the random policy on the same evaluation seed (issue 12 used seed 1234 and 50
episodes). Evaluation saves and restores torch's random state, so the run trains as it would without it.
Results go to ``--out`` (JSON, one record per seed, rewritten after every seed) and a markdown table on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch as th

from sb3_magail import MAGAIL
from sb3_magail.common.stats import paired_difference, verdict
from sb3_magail.evaluation import evaluate, normalized_score
from sb3_magail.experiments.provenance import git_commit
from sb3_magail.experts import make_expert
from sb3_magail.mack.policies import policy_kl


def _score(policy, args) -> float:
    state = th.get_rng_state()
    try:
        return evaluate(policy, args.task, n_episodes=args.episodes, seed=args.eval_seed, backend="batched").team_mean
    finally:
        th.set_rng_state(state)


def table(records: list[dict], margin: float) -> str:
    lines = [
        "| seed | BC start | after MAGAIL | change | max measured KL | smallest step fraction | minutes |",
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in records:
        kl = "-" if r["max_policy_kl"] is None else f"{r['max_policy_kl']:.3g}"
        frac = "-" if r["min_step_fraction"] is None else f"{r['min_step_fraction']:.3g}"
        lines.append(
            f"| {r['seed']} | {r['bc']:.3f} | {r['final']:.3f} | {r['final'] - r['bc']:+.3f} | {kl} | {frac} | "
            f"{r['seconds'] / 60:.1f} |"
        )
    if len(records) >= 2:
        diff = paired_difference([r["final"] for r in records], [r["bc"] for r in records])
        worst = min(r["final"] - r["bc"] for r in records)
        lines += [
            "",
            f"After minus BC start, per seed: {diff}; worst seed {worst:+.3f}; "
            f"within {margin} of the BC start or above on {sum(r['final'] - r['bc'] >= -margin for r in records)} "
            f"of {len(records)} seeds; mean within {margin}: {verdict(diff, margin=margin, passed='met')}.",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-comm")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5, 7, 8, 9, 10])
    parser.add_argument("--budget", type=float, default=4e4, help="joint environment steps of learn() per seed")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--eval-seed", type=int, default=1234)
    parser.add_argument("--margin", type=float, default=0.02)
    parser.add_argument("--magail-kwargs", type=json.loads, default={}, help="JSON keywords for MAGAIL")
    parser.add_argument("--out", type=Path, default=None, help="JSON results (refused if it exists)")
    parser.add_argument("--trace", type=int, nargs=2, default=None, metavar=("FIRST", "LAST"), help="trace updates")
    args = parser.parse_args(argv)
    if args.out is not None and args.out.exists():
        parser.error(f"{args.out} exists; choose another --out")
    th.set_num_threads(1)
    command = "python benchmarks/magail_bc_start.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    commit = git_commit()  # the code this run imported (HEAD may move while it runs)
    expert = _score(make_expert(args.task, backend="batched"), args)
    random = _score("random", args)
    records: list[dict] = []
    for seed in args.seeds:
        t0 = time.time()
        model = MAGAIL("MlpPolicy", args.task, seed=seed, **args.magail_kwargs)
        model.pretrain_bc()
        bc = normalized_score(_score(model, args), random, expert)
        kls: list[float] = []
        fractions: list[float] = []
        train = model.train

        def traced_train(model=model, train=train, kls=kls, fractions=fractions, seed=seed) -> None:
            update = model._n_updates + 1
            traced = args.trace is not None and args.trace[0] <= update <= args.trace[1]
            if traced:
                obs = model.rollout_samples()[0]
                with th.no_grad():
                    before = [d.distribution for d in model.policy.distributions(obs)]
            train()
            values = model.logger.name_to_value
            if "train/policy_kl" in values:
                kls.append(values["train/policy_kl"])
                fractions.append(values["train/policy_step_fraction"])
            if traced:
                with th.no_grad():
                    after = [d.distribution for d in model.policy.distributions(obs)]
                opts = model.policy.optimizer.optimizers
                row = {
                    "seed": seed,
                    "update": update,
                    "joint_steps": model.num_timesteps,
                    "measured_kl": [float(policy_kl(b, a).mean()) for b, a in zip(before, after)],
                    "kfac_kl": [o.last_kl * o.last_scale**2 for o in opts],
                    "entropy": [float(a.entropy().mean()) for a in after],
                    "normalized": normalized_score(_score(model, args), random, expert),
                }
                print(json.dumps(row), flush=True)

        model.train = traced_train  # type: ignore[method-assign]
        model.learn(int(args.budget))
        final = normalized_score(_score(model, args), random, expert)
        records.append(
            {
                "seed": seed,
                "bc": bc,
                "final": final,
                "max_policy_kl": max(kls) if kls else None,
                "min_step_fraction": min(fractions) if fractions else None,
                "n_shrunk": int(sum(f < 1.0 for f in fractions)),
                "seconds": time.time() - t0,
            }
        )
        print(f"seed {seed}: BC {bc:.3f} -> {final:.3f} ({time.time() - t0:.0f} s)", flush=True)
        if args.out is not None:
            args.out.write_text(
                json.dumps(
                    {
                        "command": command,
                        "commit": commit,
                        "task": args.task,
                        "budget": args.budget,
                        "episodes": args.episodes,
                        "eval_seed": args.eval_seed,
                        "magail_kwargs": args.magail_kwargs,
                        "expert": expert,
                        "random": random,
                        "records": records,
                    },
                    indent=1,
                )
            )
    print(f"\n`{command}` (commit {commit}; expert {expert:.2f}, random {random:.2f})\n")
    print(table(records, args.margin))
    return 0


if __name__ == "__main__":
    sys.exit(main())
