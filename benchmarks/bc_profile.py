"""Where MAGAIL's behaviour cloning spends its time: a cProfile of the zoo entry's BC steps on one thread.

    python benchmarks/bc_profile.py --task coop-nav --demos 100 --steps 2000

Builds MAGAIL with the task's ``zoo_configs/magail.yml`` entry on ``--demos`` bundled demonstrations (``--expert
mack`` for the MACK expert's), runs ``--steps`` of its BC (``pretrain_bc``) under cProfile, and prints seconds per
step and the shares of the step taken by the backward pass, the networks' forward pass (``torch`` linear layers),
the symmetry augmentation, the Adam step and the minibatch selection. The reproduction grid's coop-nav cells spend
most of their time in this BC (docs/reproduction.md, "Status").
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.common.config import load_hyperparams, split_env_keys  # noqa: E402
from sb3_magail.data import load_demonstrations  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402

#: (label, a text in the profiled function's ``file:name``)
PARTS = (
    ("backward pass", "run_backward"),
    ("forward: linear layers", "_nn.linear"),
    ("symmetry augmentation", "symmetries.py:__call__"),
    ("Adam step", "adam.py:step"),
    ("minibatch selection", "discriminators.py:select"),
)


def profile(task: str, demos: int, expert: str | None, steps: int) -> tuple[float, dict[str, float]]:
    _, hp = split_env_keys(load_hyperparams("magail", task))
    hp.update(bc_pretrain_steps=steps)
    data = load_demonstrations(task, n_episodes=demos, expert=expert)
    model = MAGAIL("MlpPolicy", make_vec_env(task, n_envs=8, backend="batched"), demonstrations=data, seed=0, **hp)
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.runcall(model.pretrain_bc)
    total = time.perf_counter() - start
    stats = pstats.Stats(profiler).stats  # (file, line, name) -> (calls, primitive calls, tottime, cumtime, callers)
    shares = {}
    for label, suffix in PARTS:
        cum = [v[3] for (f, _, name), v in stats.items() if suffix in f"{Path(f).name}:{name}"]
        shares[label] = max(cum, default=0.0) / total
    return total / steps, shares


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="coop-nav")
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--expert", default=None, help="'mack' for the MACK expert's demonstrations")
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    per_step, shares = profile(args.task, args.demos, args.expert, args.steps)
    print(f"{args.task}, {args.demos} demonstrations: {per_step * 1000:.2f} ms per BC step ({args.steps} steps)")
    for label, share in shares.items():
        print(f"  {label}: {share:.0%}")


if __name__ == "__main__":
    main()
