"""Behaviour cloning: team score against the number of BC steps and the BC settings (MAGAIL's BC pretraining).

python benchmarks/bc_steps.py                  # coop-comm, 200 demonstrations, 500/2000/5000 steps, seed 0
python benchmarks/bc_steps.py --task coop-nav --steps 10000 40000 --magail-kwargs '{"augment": "symmetries"}'
python benchmarks/bc_steps.py --task coop-nav --steps 100000 --seeds 0 1 2 --magail-kwargs \
    '{"augment": "symmetries", "bc_lr_decay": "linear", "policy_kwargs": {"net_arch": {"pi": [256, 256]}}}'
python benchmarks/bc_steps.py --demos 100 200 400 --seeds 0 1 2 --steps 500 10000 --release-steps 500

Each row is one BC run of a fresh model with that seed, evaluated on the same ``--episodes`` games (evaluation
seed 1000) with stochastic and with deterministic actions. ``--steps`` runs ``MAGAIL.pretrain_bc`` (Adam, the
class's BC); ``--release-steps`` runs the cloning of the authors' release instead, on the same actors: per policy
group, K-FAC steps on the negative log-likelihood of 1000 demonstrated rows per group member (the release's
``nenvs * nsteps``), with the release's K-FAC settings (learning rate 0.1 divided by the group's size, momentum
0.9, damping 0.01, KL clip 0.001, statistics decay 0.99, 10 cold momentum-SGD steps, gradient-norm clip 0.5 in
those) and the Fisher statistics of the same loss on the demonstrated actions, as the release's clone optimizer
gathers them. Its default is 500 steps (``bc_iters``). With several seeds, a summary gives each setting's mean
normalized score with its 95% interval, and its paired per-seed difference from the first setting listed.
``--expert mack`` clones the MACK experts' bundled demonstrations and normalizes with that expert.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch as th

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python benchmarks/X.py and python -m benchmarks.X
from benchmarks._common import json_object
from sb3_magail import MAGAIL
from sb3_magail.common.kfac import KFAC
from sb3_magail.common.stats import mean_interval, paired_difference, verdict
from sb3_magail.data import load_demonstrations
from sb3_magail.envs import make_vec_env
from sb3_magail.evaluation import evaluate, normalized_score
from sb3_magail.experts import make_expert


def release_clone(model: MAGAIL, steps: int, rows_per_agent: int = 1000, lr: float = 0.1) -> list[float]:
    """The release's BC: K-FAC steps on each group's demonstrated negative log-likelihood (see the module doc)."""
    expert = model._resolve_demonstrations()
    n_agents = model.agent_layout.n_agents
    n_samples = len(expert) // n_agents
    generator = th.Generator(device="cpu").manual_seed(int(model.seed or 0) + 17)
    losses = []
    model.policy.set_training_mode(True)
    for g, nets in enumerate(model.policy.group_nets):
        size = len(model.policy.groups[g])
        opt = KFAC(
            nets,
            lr=lr / size,
            momentum=0.9,
            damping=0.01,
            kl_clip=0.001,
            stats_decay=0.99,
            cold_iters=10,
            max_grad_norm=0.5,
            params=model._actor_parameters(nets),
        )
        for _ in range(steps):
            batch = expert.select(th.randint(0, n_samples, (rows_per_agent,), generator=generator), n_agents)
            with opt.accumulate_stats():
                model._expert_nll(g, nets, batch).backward()
            loss = model._expert_nll(g, nets, batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
        opt.remove_hooks()
        losses.append(float(loss.item()))
    model.bc_done = True
    return losses


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-comm")
    parser.add_argument("--demos", type=int, nargs="+", default=[200])
    parser.add_argument("--expert", choices=["default", "mack"], default="default", help="whose demonstrations")
    parser.add_argument("--steps", type=int, nargs="*", default=[500, 2000, 5000], help="Adam BC steps")
    parser.add_argument("--release-steps", type=int, nargs="*", default=[], help="the release's K-FAC BC steps")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="BC seeds (networks and minibatches)")
    parser.add_argument("--magail-kwargs", type=json_object, default={}, help="JSON of MAGAIL keywords (e.g. augment)")
    args = parser.parse_args(argv)
    settings = [("Adam", s) for s in args.steps] + [("release K-FAC", s) for s in args.release_steps]
    if not settings:
        parser.error("give --steps or --release-steps")
    if any(steps < 1 for _, steps in settings):
        parser.error(f"BC steps must be >= 1, got --steps {args.steps} --release-steps {args.release_steps}")
    th.set_num_threads(1)
    expert_kind = None if args.expert == "default" else args.expert

    def score(policy, deterministic=False) -> float:
        return evaluate(
            policy, args.task, n_episodes=args.episodes, seed=1000, backend="batched", deterministic=deterministic
        ).team_mean

    random, expert = score("random"), score(make_expert(args.task, backend="batched", expert=expert_kind))
    print(f"random {random:.2f}, expert ({args.expert}) {expert:.2f}")
    print(
        "| demonstrations | BC | steps | seed | NLL per policy group | team score | normalized "
        "| normalized (deterministic) |"
    )
    print("| ---: | --- | ---: | ---: | --- | ---: | ---: | ---: |")
    scores: dict[tuple, list[float]] = {}
    for demos_n in args.demos:
        demos = load_demonstrations(args.task, n_episodes=demos_n, expert=expert_kind)
        for kind, steps in settings:
            for seed in args.seeds:
                venv = make_vec_env(args.task, n_envs=4, seed=seed, backend="batched")
                model = MAGAIL("MlpPolicy", venv, demonstrations=demos, seed=seed, **args.magail_kwargs)
                nll = model.pretrain_bc(steps) if kind == "Adam" else release_clone(model, steps)
                r, rd = score(model), score(model, deterministic=True)
                normalized = normalized_score(r, random, expert)
                scores.setdefault((demos_n, kind, steps), []).append(normalized)
                print(
                    f"| {demos_n} | {kind} | {steps} | {seed} | {', '.join(f'{x:.3g}' for x in nll)} | {r:.2f} | "
                    f"{normalized:.3f} | {normalized_score(rd, random, expert):.3f} |",
                    flush=True,
                )
    if len(args.seeds) < 2:
        return
    first = settings[0]
    print(f"\n| demonstrations | BC | steps | normalized, mean [95%] | - {first[0]} {first[1]} (paired) | |")
    print("| ---: | --- | ---: | --- | --- | --- |")
    for demos_n in args.demos:
        base = scores[(demos_n, *first)]
        for kind, steps in settings:
            values = scores[(demos_n, kind, steps)]
            mean = mean_interval(values)
            if (kind, steps) == first:
                print(f"| {demos_n} | {kind} | {steps} | {mean.mean:.3f} [{mean.low:.3f}, {mean.high:.3f}] | | |")
                continue
            diff = paired_difference(values, base)
            print(
                f"| {demos_n} | {kind} | {steps} | {mean.mean:.3f} [{mean.low:.3f}, {mean.high:.3f}] | "
                f"{diff.mean:+.3f} [{diff.low:+.3f}, {diff.high:+.3f}] | {verdict(diff)} |"
            )


if __name__ == "__main__":
    main()
