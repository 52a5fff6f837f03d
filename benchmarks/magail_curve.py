"""MAGAIL's team score along training: how the normalized score grows with the joint-step budget.

One MAGAIL run (task, demonstrations, seed, hyperparameters), evaluated right after behaviour cloning and then
every ``--eval-every`` joint steps, so the budget of ``sb3-magail reproduce`` can be chosen from a curve
rather than guessed::

    python benchmarks/magail_curve.py --task coop-nav --demos 200 --budget 2e6 --eval-every 2e5
    python benchmarks/magail_curve.py ... --magail-kwargs '{"learning_rate": 0.25, "n_steps": 10}'
    python benchmarks/magail_curve.py ... --out docs/curves/magail-coop-nav-200.csv

Each evaluation is ``evaluate(model, task, n_episodes, seed=10_000 + seed, backend="batched")`` with
stochastic actions, the same protocol as ``sb3-magail reproduce``; the expert and the random policy are
evaluated on the same seed once, at the start, and every row carries its normalized score. Evaluation does not
touch the training env or torch's global random state (it is saved and restored around each evaluation), so a
run with a curve trains exactly as one without. Torch, BLAS and OpenMP use one thread.

``--true-reward`` is the oracle diagnostic, ``MAGAIL(..., reward="env")``: the same model, BC, critic warm-up,
batches and K-FAC steps, trained on the environment's own reward instead of the discriminator's. If that curve
climbs where MAGAIL's does not, the learned reward is what limits MAGAIL; if both stall, the generator's RL is.
(Until December 2026 this flag handed the BC actors to a plain MACK with MACK's defaults, which is not MAGAIL's
generator; conclusions drawn from it are withdrawn in docs/magail.md.)

``--expert-model PATH`` is the paper's protocol for a task whose shipped expert is analytic: the expert is a
MACK checkpoint (e.g. from ``sb3-magail train-expert coop-nav --out runs/mack-coop-nav.zip``), its ``--demos``
demonstrations are collected here (deterministic actions, batched backend, the bundled set's collection seed)
instead of loading the bundled ones, and normalized scores use that expert's score with the same deterministic
actions (as ``docs/experts.md`` measures the shipped MACK experts).

The CSV (``--out``) has one row per evaluation: ``joint_steps, seconds, team_score, team_std, normalized``
(``seconds`` is training wall time, evaluations excluded) and a comment header with the command, the
hyperparameters and the references. An existing output is refused unless ``--overwrite`` is given.
"""

from __future__ import annotations

import argparse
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
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # python benchmarks/X.py and python -m benchmarks.X
from benchmarks._common import add_earlier_defaults, json_object, magail_keywords  # noqa: E402
from sb3_magail import MACK, MAGAIL  # noqa: E402
from sb3_magail.data import collect_demonstrations, load_demonstrations  # noqa: E402
from sb3_magail.data.bundled import BUNDLED_SEEDS  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.evaluation import evaluate, normalized_score  # noqa: E402
from sb3_magail.experts import make_expert  # noqa: E402

EVAL_SEED_OFFSET = 10_000


class Curve(BaseCallback):
    """Evaluates the model every ``every`` joint steps (at rollout ends) and prints/records the rows."""

    def __init__(self, every: int, measure) -> None:
        super().__init__()
        self.every = every
        self.measure = measure
        self.next_at = every
        self.train_seconds = 0.0
        self._since = 0.0

    def _on_training_start(self) -> None:
        self._since = time.perf_counter()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # rollout_start follows the previous update: a due evaluation then sees the updated actors
        if self.model.num_timesteps >= self.next_at:
            self.train_seconds += time.perf_counter() - self._since
            self.measure(self.model, self.model.num_timesteps, self.train_seconds)
            self.next_at += self.every
            self._since = time.perf_counter()

    def _on_training_end(self) -> None:
        self.train_seconds += time.perf_counter() - self._since


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-nav", choices=("coop-nav", "coop-comm"))
    parser.add_argument("--demos", type=int, default=200)
    parser.add_argument("--budget", type=float, default=2e6, help="joint environment steps")
    parser.add_argument("--eval-every", type=float, default=2e5, help="joint steps between evaluations")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=20, help="games per training VecEnv")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--discriminator", default="centralized")
    parser.add_argument("--magail-kwargs", type=json_object, default={}, help="JSON of further MAGAIL(...) keywords")
    add_earlier_defaults(parser)
    parser.add_argument(
        "--true-reward", action="store_true", help='oracle: MAGAIL(..., reward="env"), the environment\'s reward'
    )
    parser.add_argument(
        "--expert-model", type=Path, default=None, help="a MACK checkpoint as the expert (demos collected from it)"
    )
    parser.add_argument("--out", type=Path, default=None, help="CSV output (default: print only)")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    if args.out is not None and args.out.exists() and not args.overwrite:
        parser.error(f"{args.out} exists; pass --overwrite to replace it")
    extra = magail_keywords(args, args.magail_kwargs)
    th.set_num_threads(1)

    eval_seed = EVAL_SEED_OFFSET + args.seed

    def score(policy, deterministic=False):
        return evaluate(
            policy, args.task, n_episodes=args.episodes, seed=eval_seed, backend="batched", deterministic=deterministic
        )

    if args.expert_model is not None:
        if not args.expert_model.is_file():
            parser.error(f"--expert-model {args.expert_model} is not a file")
        expert = MACK.load(args.expert_model, device="cpu")
        demos = collect_demonstrations(
            expert, args.task, args.demos, seed=BUNDLED_SEEDS[args.task], backend="batched", deterministic=True
        )
    else:
        expert = make_expert(args.task)
        demos = load_demonstrations(args.task, n_episodes=args.demos)
    random_score, expert_score = score("random").team_mean, score(expert, deterministic=True).team_mean
    rows: list[tuple[int, float, float, float, float]] = []

    def measure(model, steps: int, seconds: float) -> None:
        state = th.get_rng_state()
        result = score(model)
        th.set_rng_state(state)
        norm = normalized_score(result.team_mean, random_score, expert_score)
        rows.append((int(steps), seconds, result.team_mean, result.team_std, norm))
        print(f"{steps:>9,} steps {seconds:7.1f} s  team {result.team_mean:7.2f}  normalized {norm:.3f}", flush=True)

    venv = make_vec_env(args.task, n_envs=args.n_envs, seed=args.seed, backend="batched")
    if args.true_reward:
        extra = {**extra, "reward": "env"}
    model = MAGAIL("MlpPolicy", venv, demonstrations=demos, discriminator=args.discriminator, seed=args.seed, **extra)
    print(
        f"{args.task}, {args.demos} demonstrations, seed {args.seed}: random {random_score:.2f}, "
        f"expert {expert_score:.2f}; MAGAIL keywords {extra}",
        flush=True,
    )
    start = time.perf_counter()
    model.pretrain_bc()
    print(f"BC ({model.bc_pretrain_steps} steps) took {time.perf_counter() - start:.1f} s", flush=True)
    measure(model, 0, 0.0)
    curve = Curve(int(args.eval_every), measure)
    model.learn(int(args.budget), callback=curve)
    measure(model, model.num_timesteps, curve.train_seconds)

    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        header = [
            f"# command: python benchmarks/magail_curve.py {shlex.join(sys.argv[1:] if argv is None else argv)}",
            f"# {args.task}, {args.demos} demonstrations, seed {args.seed}, "
            f"{'true reward (oracle)' if args.true_reward else args.discriminator + ' discriminator'}, "
            f"{args.n_envs} games, batched backend; MAGAIL keywords {json.dumps(extra)}; expert "
            f"{args.expert_model or 'shipped'}",
            f"# references on evaluation seed {eval_seed} ({args.episodes} episodes): random {random_score:.4f}, "
            f"expert {expert_score:.4f}; joint_steps 0 = right after BC",
            "joint_steps,seconds,team_score,team_std,normalized",
        ]
        body = [f"{s},{t:.1f},{r:.4f},{sd:.4f},{n:.4f}" for s, t, r, sd, n in rows]
        args.out.write_text("\n".join(header + body) + "\n")
        print(f"wrote {args.out}")
    best = int(np.argmax([r[4] for r in rows]))
    print(f"best: {rows[best][4]:.3f} at {rows[best][0]:,} steps; final {rows[-1][4]:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
