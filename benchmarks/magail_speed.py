"""MAGAIL generator speed against an earlier commit, in the same run: joint environment steps per second.

Each task's centralized MAGAIL at its ``zoo_configs/magail.yml`` entry (the reproduction grid's configuration, 200
bundled demonstrations, seed 0, BC skipped) is trained by this checkout and by the package as it was at
``--baseline`` (exported with ``git archive`` into a temporary folder), alternately, ``--repeats`` times, each in
its own process with one thread. Two segments are timed: the critic warm-up (``vf_warmup_updates`` updates, whose
actors do not move) and the ``--steps`` joint steps after it (the adversarial stage). Every process also prints a
hash of its final policy and discriminator parameters: the same hash means the two versions trained the same
networks, bit for bit::

    python benchmarks/magail_speed.py --baseline 13a1a2a --tasks coop-nav coop-comm --repeats 3

Prints a markdown table (medians over repeats; the ratio is baseline time over this checkout's time) and the load
average. The numbers are in docs/performance.md ("MAGAIL generator").
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def worker(task: str, steps: int) -> dict:
    """Train one MAGAIL generator with whatever ``sb3_magail`` is importable; return timings and a hash."""
    import torch as th

    th.set_num_threads(1)
    import sb3_magail
    from sb3_magail import MAGAIL
    from sb3_magail.common.config import split_env_keys
    from sb3_magail.experiments.cells import demonstrations
    from sb3_magail.experiments.grid import METHODS, method_hyperparams
    from sb3_magail.experts import expert_spec

    env, hp = split_env_keys(method_hyperparams(METHODS["centralized"], task, quick=False))
    hp["bc_pretrain_steps"] = 0
    venv = env.make_vec_env(task, seed=0)
    model = MAGAIL("MlpPolicy", venv, demonstrations=demonstrations(task, expert_spec(task).kind, 200), seed=0, **hp)
    warmup = model.vf_warmup_updates * model.n_steps * model.n_games
    start = time.perf_counter()
    model.learn(warmup)
    middle = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    end = time.perf_counter()
    digest = hashlib.sha256()
    for module in (model.policy, model.discriminator):
        for name, tensor in sorted(module.state_dict().items()):
            digest.update(name.encode())
            digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return {
        "package": str(Path(sb3_magail.__file__).parent),
        "warmup_steps": warmup,
        "warmup_seconds": middle - start,
        "steps": steps,
        "seconds": end - middle,
        "hash": digest.hexdigest()[:16],
    }


def export(ref: str, into: Path) -> str:
    """The package at ``ref`` (``git archive``), unpacked under ``into``; returns the full commit hash."""
    commit = subprocess.run(
        ["git", "rev-parse", "--verify", f"{ref}^{{commit}}"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.strip()
    archive = into / "baseline.tar"
    with open(archive, "wb") as out:
        subprocess.run(["git", "archive", commit], cwd=ROOT, check=True, stdout=out)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return commit


def run(tree: Path, task: str, steps: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    env.pop("SB3_MAGAIL_ZOO_CONFIGS", None)
    out = subprocess.run(
        [sys.executable, __file__, "--worker", "--tasks", task, "--steps", str(steps)],
        cwd=tree,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    result = json.loads(out.strip().splitlines()[-1])
    expected = (tree / "sb3_magail").resolve()
    if Path(result["package"]).resolve() != expected:
        raise RuntimeError(f"the worker imported {result['package']}, not {expected}")
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--baseline", default="HEAD", help="the commit to compare with (default HEAD)")
    parser.add_argument("--tasks", nargs="+", default=["coop-nav", "coop-comm"])
    parser.add_argument("--steps", type=int, default=20_000, help="joint steps timed after the critic warm-up")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.tasks[0], args.steps)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        commit = export(args.baseline, Path(tmp))
        trees = {"baseline": Path(tmp) / "tree", "this checkout": ROOT}
        results: dict[tuple[str, str], list[dict]] = {}
        for repeat in range(args.repeats):
            for task in args.tasks:
                # alternate which version goes first, so that a load change hits both alike
                order = list(trees) if repeat % 2 == 0 else list(reversed(trees))
                for version in order:
                    result = run(trees[version], task, args.steps)
                    results.setdefault((task, version), []).append(result)
                    print(
                        f"# {task} {version} repeat {repeat}: warm-up {result['warmup_seconds']:.1f} s, "
                        f"then {result['seconds']:.1f} s, hash {result['hash']}",
                        flush=True,
                    )
    print(
        f"\nbaseline {commit[:7]}; {args.repeats} repeats; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}"
    )
    print("\n| task | segment | baseline steps/s | this checkout steps/s | ratio (per repeat) | same parameters |")
    print("| --- | --- | ---: | ---: | ---: | --- |")
    for task in args.tasks:
        old, new = results[(task, "baseline")], results[(task, "this checkout")]
        same = (
            "yes"
            if {r["hash"] for r in old} == {r["hash"] for r in new} and len({r["hash"] for r in old}) == 1
            else "no"
        )
        for label, steps_key, seconds_key in (
            ("critic warm-up", "warmup_steps", "warmup_seconds"),
            ("adversarial", "steps", "seconds"),
        ):
            old_t = [r[seconds_key] for r in old]
            new_t = [r[seconds_key] for r in new]
            n_steps = old[0][steps_key]
            ratios = ", ".join(f"{a / b:.2f}" for a, b in zip(old_t, new_t))
            print(
                f"| {task} | {label} ({n_steps} steps) | {n_steps / statistics.median(old_t):.0f} | "
                f"{n_steps / statistics.median(new_t):.0f} | "
                f"**{statistics.median(old_t) / statistics.median(new_t):.2f}** ({ratios}) | {same} |"
            )


if __name__ == "__main__":
    main()
