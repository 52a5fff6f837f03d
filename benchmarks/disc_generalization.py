"""Does MAGAIL's discriminator learn what makes the expert an expert, or memorize the demonstrations?

The discriminator is trained exactly as in ``MAGAIL.learn()`` (same rollouts, minibatches and optimizer) but
against a *frozen* generator (``learning_rate=0``: the actors never move), and is measured at a few points of
that training on data it has never seen:

- accuracy on the training expert episodes, on **held-out expert episodes** (same expert, other initial
  states) and on **fresh generator episodes** (the frozen generator, other initial states);
- AUC of its logit between held-out expert and fresh generator samples (0.5: no better than chance; "train AUC"
  uses the training expert episodes instead, so the gap between the two measures memorization);
- the Pearson correlation, over fresh generator samples, between the generator reward it hands out
  (``reward_transform``) and the true per-step team reward: how much the reward the RL climbs says about the
  task.

``--generator expert`` (with ``--expert-model``) puts the expert's own weights into the frozen generator: then
nothing but memorization can separate the two, and every accuracy above 0.5 on held-out data is over-fitting::

    python benchmarks/disc_generalization.py --task coop-nav --demos 200 --checkpoints 2e4 6e4 2e5
    python benchmarks/disc_generalization.py ... --magail-kwargs '{"n_disc_updates": 1}'
    python benchmarks/disc_generalization.py ... --expert-model runs/mack-coop-nav-5e6.zip --generator expert

Held-out expert episodes: for the shipped (bundled) demonstrations, episodes ``demos .. demos + heldout`` of
the bundled 400-episode set, which training never sees; with ``--expert-model``, episodes collected from that
expert with another seed. Fresh generator episodes are collected with seed 6000 + seed on the batched backend.
Torch, BLAS and OpenMP use one thread.
"""

from __future__ import annotations

import argparse
import os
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
from sb3_magail.data import Demonstrations, collect_demonstrations, load_demonstrations, to_flat_arrays  # noqa: E402
from sb3_magail.data.bundled import BUNDLED_EPISODES, BUNDLED_SEEDS  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.magail.discriminators import JointSamples  # noqa: E402

FRESH_SEED_OFFSET = 6000


def joint_samples(model: MAGAIL, demos: Demonstrations) -> tuple[JointSamples, np.ndarray]:
    """Slot-form samples of a demonstration set (as MAGAIL builds its expert batch) and the team reward."""
    flat = to_flat_arrays(demos)
    team = np.mean([flat.rewards[a] for a in flat.agent_ids], axis=0)
    return JointSamples.from_flat(flat, device=model.device), team


def auc(pos: th.Tensor, neg: th.Tensor) -> float:
    """P(pos > neg) + 0.5 P(pos = neg), by ranks."""
    scores = th.cat([pos, neg]).double()
    ranks = th.empty_like(scores)
    ranks[scores.argsort()] = th.arange(1, len(scores) + 1, dtype=th.float64)
    # average the ranks of ties
    uniq, inverse = th.unique(scores, return_inverse=True)
    if len(uniq) < len(scores):
        sums = th.zeros(len(uniq), dtype=th.float64).index_add_(0, inverse, ranks)
        counts = th.zeros(len(uniq), dtype=th.float64).index_add_(0, inverse, th.ones_like(ranks))
        ranks = (sums / counts)[inverse]
    n_pos, n_neg = len(pos), len(neg)
    return float((ranks[:n_pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


class Probe(BaseCallback):
    """Measures the discriminator at the first rollout start at or after each checkpoint."""

    def __init__(self, checkpoints: list[int], measure) -> None:
        super().__init__()
        self.pending = sorted(checkpoints)
        self.measure = measure

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        while self.pending and self.model.num_timesteps >= self.pending[0]:
            self.pending.pop(0)
            self.measure(self.model.num_timesteps)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-nav", choices=("coop-nav", "coop-comm"))
    parser.add_argument("--demos", type=int, default=200, help="training expert episodes")
    parser.add_argument("--heldout", type=int, default=100, help="held-out expert and fresh generator episodes")
    parser.add_argument("--checkpoints", type=float, nargs="+", default=[2e4, 6e4, 2e5], help="joint steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=20)
    parser.add_argument("--discriminator", default="centralized")
    parser.add_argument("--magail-kwargs", type=json_object, default={}, help="JSON of further MAGAIL(...) keywords")
    add_earlier_defaults(parser)
    parser.add_argument("--expert-model", type=Path, default=None, help="a MACK checkpoint as the expert")
    parser.add_argument("--generator", choices=("bc", "expert"), default="bc", help="frozen generator")
    args = parser.parse_args(argv)
    extra = magail_keywords(args, args.magail_kwargs)
    if "learning_rate" in extra:
        parser.error("--magail-kwargs may not set learning_rate: the generator is frozen (learning_rate=0)")
    if args.generator == "expert" and args.expert_model is None:
        parser.error("--generator expert needs --expert-model (the shipped navigation expert is not a network)")
    if args.expert_model is not None and not args.expert_model.is_file():
        parser.error(f"--expert-model {args.expert_model} is not a file")
    th.set_num_threads(1)

    expert = None
    if args.expert_model is None:
        if args.demos + args.heldout > BUNDLED_EPISODES:
            parser.error(f"--demos + --heldout must be at most the bundled {BUNDLED_EPISODES} episodes")
        bundled = load_demonstrations(args.task, n_episodes=args.demos + args.heldout)
        demos, heldout = bundled[: args.demos], bundled[args.demos :]
    else:
        expert = MACK.load(args.expert_model, device="cpu")
        seed = BUNDLED_SEEDS[args.task]

        # deterministic demonstrations, as collected for MAGAIL; but when the frozen generator plays the
        # expert's stochastic policy, demonstrations of that same stochastic policy
        deterministic = args.generator != "expert"

        def collect(n: int, s: int) -> Demonstrations:
            return collect_demonstrations(expert, args.task, n, seed=s, backend="batched", deterministic=deterministic)

        demos, heldout = collect(args.demos, seed), collect(args.heldout, seed + 1000)

    venv = make_vec_env(args.task, n_envs=args.n_envs, seed=args.seed, backend="batched")
    model = MAGAIL(
        "MlpPolicy",
        venv,
        demonstrations=demos,
        discriminator=args.discriminator,
        seed=args.seed,
        learning_rate=0.0,
        **extra,
    )
    if args.generator == "expert":
        model.policy.load_state_dict(expert.policy.state_dict())
        model.bc_done = True
    else:
        model.pretrain_bc()
    fresh = collect_demonstrations(
        model, args.task, args.heldout, seed=FRESH_SEED_OFFSET + args.seed, backend="batched"
    )
    train_s, _ = joint_samples(model, demos)
    held_s, _ = joint_samples(model, heldout)
    fresh_s, fresh_team = joint_samples(model, fresh)
    n_agents = model.agent_layout.n_agents
    print(
        f"{args.task}: {args.demos} training / {args.heldout} held-out expert episodes, frozen {args.generator} "
        f"generator, {args.discriminator} discriminator, MAGAIL keywords {extra}"
    )
    print(
        "| joint steps | seconds | acc train expert | acc held-out expert | acc fresh generator | "
        "AUC held-out | AUC train | Pearson(reward, true) |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    start = time.perf_counter()

    def measure(steps: int) -> None:
        disc = model.discriminator
        was_training = disc.training
        disc.eval()
        with th.no_grad():
            lt, lh, lf = (disc.logits(s).mean(dim=1) for s in (train_s, held_s, fresh_s))
            reward = disc.reward(fresh_s, model.reward_transform).reshape(-1, n_agents).mean(dim=1).cpu().numpy()
        disc.train(was_training)
        pearson = float(np.corrcoef(reward, fresh_team)[0, 1]) if reward.std() > 0 else float("nan")
        print(
            f"| {steps:,} | {time.perf_counter() - start:.0f} | {(lt > 0).float().mean():.3f} | "
            f"{(lh > 0).float().mean():.3f} | {(lf <= 0).float().mean():.3f} | {auc(lh, lf):.3f} | "
            f"{auc(lt, lf):.3f} | {pearson:.3f} |",
            flush=True,
        )

    checkpoints = [int(c) for c in args.checkpoints]
    probe = Probe(checkpoints, measure)
    model.learn(max(checkpoints), callback=probe)
    if probe.pending:  # the last checkpoint falls on the end of training
        measure(model.num_timesteps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
