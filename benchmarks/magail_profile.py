"""Where a MAGAIL generator spends its time: ``cProfile`` of ``learn()`` at a task's zoo configuration.

The centralized MAGAIL of the reproduction grid (``sb3_magail.experiments``: the task's ``zoo_configs/magail.yml``
entry), on 200 bundled demonstrations, seed 0, BC skipped; prints steps/s and the cumulative profile::

    python benchmarks/magail_profile.py --task coop-nav --steps 2e4
    python benchmarks/magail_profile.py --task coop-nav --steps 2e4 --kfac-tf 10   # eigendecompositions every 10 steps
    python benchmarks/magail_profile.py --task coop-nav --after 2e4 --steps 2e4    # the adversarial stage only
    python benchmarks/magail_profile.py --task coop-comm --after 2e4 --eigh-dtypes  # eigh in float64 vs float32

``--eigh-dtypes`` profiles nothing: after ``--after`` steps it decomposes every K-FAC factor the model holds (the
generator's groups, and the discriminator's if it uses K-FAC), once per round in float64 (what K-FAC does) and
once in float32 (what OpenAI Baselines' K-FAC does), alternating, and prints the time of one update's
decompositions in each.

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
from sb3_magail.common.config import split_env_keys  # noqa: E402
from sb3_magail.common.kfac import KFAC  # noqa: E402
from sb3_magail.experiments.cells import demonstrations  # noqa: E402
from sb3_magail.experiments.grid import METHODS, method_hyperparams  # noqa: E402
from sb3_magail.experts import expert_spec  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--task", default="coop-nav")
    parser.add_argument("--steps", type=float, default=2e4, help="joint environment steps of learn()")
    parser.add_argument("--kfac-tf", type=int, default=1, help="K-FAC eigendecomposition period (zoo: every step)")
    parser.add_argument(
        "--after", type=float, default=0, help="joint steps run before profiling (e.g. 2e4: past the critic warm-up)"
    )
    parser.add_argument("--lines", type=int, default=25, help="profile lines printed")
    parser.add_argument("--eigh-dtypes", action="store_true", help="time eigh of the factors in float64 and float32")
    parser.add_argument("--rounds", type=int, default=50, help="rounds of --eigh-dtypes")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    env, hp = split_env_keys(method_hyperparams(METHODS["centralized"], args.task, quick=False))
    hp["bc_pretrain_steps"] = 0
    if args.kfac_tf > 1:
        hp["kfac_kwargs"] = {**hp.get("kfac_kwargs", {}), "Tf": args.kfac_tf}
    venv = env.make_vec_env(args.task, seed=0)
    demos = demonstrations(args.task, expert_spec(args.task).kind, 200)
    model = MAGAIL("MlpPolicy", venv, demonstrations=demos, seed=0, **hp)
    if args.after > 0:
        model.learn(int(args.after))
    if args.eigh_dtypes:
        eigh_dtypes(model, args.rounds)
        return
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


def eigh_dtypes(model: MAGAIL, rounds: int) -> None:
    """Time ``torch.linalg.eigh`` of every factor the model's K-FAC optimizers hold, float64 against float32."""
    optimizers = [opt for opt in (*model.policy.optimizer.optimizers, model.disc_optimizer) if isinstance(opt, KFAC)]
    factors = [f for opt in optimizers for name in opt.layer_names for f in opt.factors(name) if f is not None]
    if not factors:
        raise SystemExit("no K-FAC factors yet: pass --after (e.g. 2e4) so that some updates have run")
    times: dict[th.dtype, list[float]] = {th.float64: [], th.float32: []}
    mats = {dtype: [f.to(dtype) for f in factors] for dtype in times}
    for _ in range(rounds):
        for dtype in times:  # alternating, so that the machine's load falls on both alike
            start = time.perf_counter()
            for matrix in mats[dtype]:
                th.linalg.eigh(matrix)
            times[dtype].append(time.perf_counter() - start)
    sizes = sorted((f.shape[0] for f in factors), reverse=True)
    f64, f32 = (float(th.tensor(times[d]).median()) for d in (th.float64, th.float32))
    worst = max(
        float((th.linalg.eigvalsh(f.to(th.float32)).double() - th.linalg.eigvalsh(f)).abs().max() / f.diagonal().max())
        for f in factors
    )
    print(f"{len(factors)} factors (sizes {sizes}); median over {rounds} rounds of decomposing all of them:")
    print(f"  float64 {f64 * 1e3:.1f} ms, float32 {f32 * 1e3:.1f} ms: float32 is {f64 / f32:.2f}x faster")
    print(f"  largest eigenvalue difference, relative to the largest diagonal entry: {worst:.1e}")
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
