"""Where a MAGAIL generator spends its time: ``cProfile`` of ``learn()`` at a task's zoo configuration.

The centralized MAGAIL of the reproduction grid (``sb3_magail.experiments``: the task's ``zoo_configs/magail.yml``
entry), on 200 bundled demonstrations, seed 0, BC skipped; prints steps/s and the cumulative profile::

    python benchmarks/magail_profile.py --task coop-nav --steps 2e4
    python benchmarks/magail_profile.py --task coop-nav --steps 2e4 --kfac-tf 10   # eigendecompositions every 10 steps
    python benchmarks/magail_profile.py --task coop-nav --after 2e4 --steps 2e4    # the adversarial stage only

Torch, BLAS and OpenMP use one thread. The numbers are in docs/reproduction.md ("Time").
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import torch as th  # noqa: E402

from sb3_magail import MAGAIL  # noqa: E402
from sb3_magail.envs import make_vec_env  # noqa: E402
from sb3_magail.experiments.cells import demonstrations  # noqa: E402
from sb3_magail.experiments.grid import METHODS, method_hyperparams  # noqa: E402
from sb3_magail.experts import expert_spec  # noqa: E402
from sb3_magail.training import _ENV_KEYS  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-nav")
    parser.add_argument("--steps", type=float, default=2e4, help="joint environment steps of learn()")
    parser.add_argument("--kfac-tf", type=int, default=1, help="K-FAC eigendecomposition period (zoo: every step)")
    parser.add_argument(
        "--after", type=float, default=0, help="joint steps run before profiling (e.g. 2e4: past the critic warm-up)"
    )
    parser.add_argument("--lines", type=int, default=25, help="profile lines printed")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    hp = method_hyperparams(METHODS["centralized"], args.task, quick=False)
    env = {k: hp.pop(k) for k in _ENV_KEYS if k in hp}
    hp["bc_pretrain_steps"] = 0
    if args.kfac_tf > 1:
        hp["kfac_kwargs"] = {**hp.get("kfac_kwargs", {}), "Tf": args.kfac_tf}
    venv = make_vec_env(args.task, n_envs=int(env["n_envs"]), seed=0, backend=env["backend"])
    demos = demonstrations(args.task, expert_spec(args.task).kind, 200)
    model = MAGAIL("MlpPolicy", venv, demonstrations=demos, seed=0, **hp)
    if args.after > 0:
        model.learn(int(args.after))
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    model.learn(int(args.steps), reset_num_timesteps=args.after <= 0)
    profile.disable()
    seconds = time.perf_counter() - start
    print(
        f"{args.task}, Tf={args.kfac_tf}: {int(args.steps)} steps in {seconds:.1f} s, "
        f"{args.steps / seconds:.0f} steps/s"
    )
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("cumulative").print_stats(args.lines)
    print(out.getvalue())


if __name__ == "__main__":
    main()
