"""MAGAIL's joint steps per second against MACK's expert configuration, side by side in one run.

For each task, MACK at its ``zoo_configs/mack.yml`` entry (the configuration the MACK experts train with) and
centralized MAGAIL at its ``zoo_configs/magail.yml`` entry (discriminator updates and reward relabelling included,
BC skipped, 200 bundled demonstrations; ``--magail-kwargs`` lays keywords over it) are timed alternately,
``--repeats`` times, each in a fresh process with one thread, over at least ``--steps`` joint steps (whole
updates) after ``--skip`` untimed updates (MAGAIL's come after its critic warm-up, so the timed updates are
adversarial updates that move the actors)::

    python benchmarks/generator_speed.py --tasks coop-nav coop-comm --repeats 3

Prints a markdown table: medians over repeats of joint environment steps per second, and their ratio MAGAIL / MACK
(the ratio of each repeat's pair is what the machine's load cancels out of; the median of those ratios is shown).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def worker(algo: str, task: str, steps: int, skip: int, magail_kwargs: dict) -> dict:
    import torch as th

    th.set_num_threads(1)
    from sb3_magail import MACK, MAGAIL
    from sb3_magail.common.config import load_hyperparams, split_env_keys
    from sb3_magail.data import load_demonstrations
    from sb3_magail.envs import make_vec_env

    hp = load_hyperparams(algo, task)
    if algo == "magail":
        hp.update(magail_kwargs)
    env, hp = split_env_keys(hp)
    hp.pop("demonstrations", None)
    venv = make_vec_env(task, n_envs=env.n_envs, seed=0, backend=env.backend)
    if algo == "mack":
        model = MACK("MlpPolicy", venv, seed=0, **hp)
        first = skip
    else:
        hp["bc_pretrain_steps"] = 0
        model = MAGAIL("MlpPolicy", venv, demonstrations=load_demonstrations(task, n_episodes=200), seed=0, **hp)
        first = model.vf_warmup_updates + skip
    per_update = model.n_steps * model.n_games
    updates = max(1, -(-steps // per_update))  # whole updates covering at least `steps` joint steps
    model.learn(first * per_update)
    start = time.perf_counter()
    model.learn(updates * per_update, reset_num_timesteps=False)
    seconds = time.perf_counter() - start
    return {"joint_steps": updates * per_update, "seconds": seconds, "batch": per_update}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--tasks", nargs="+", default=["coop-nav", "coop-comm"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=float, default=1e5, help="timed joint steps per process (whole updates)")
    parser.add_argument("--skip", type=int, default=3, help="untimed updates first (MAGAIL: after its warm-up)")
    parser.add_argument(
        "--magail-kwargs", type=json.loads, default={}, help="JSON keywords laid over MAGAIL's entry (n_envs too)"
    )
    parser.add_argument("--doc", type=Path, default=None, help="splice the table into this page")
    parser.add_argument(
        "--section", default="generator-speed", help="the page's marked section the table replaces (with --doc)"
    )
    parser.add_argument("--worker", nargs=2, metavar=("ALGO", "TASK"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.worker[0], args.worker[1], int(args.steps), args.skip, args.magail_kwargs)))
        return 0
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    rows = []
    for task in args.tasks:
        rates: dict[str, list[float]] = {"mack": [], "magail": []}
        batches: dict[str, int] = {}
        for _ in range(args.repeats):
            for algo in ("mack", "magail"):
                out = subprocess.run(
                    [
                        sys.executable,
                        __file__,
                        "--worker",
                        algo,
                        task,
                        "--steps",
                        str(args.steps),
                        "--skip",
                        str(args.skip),
                        "--magail-kwargs",
                        json.dumps(args.magail_kwargs),
                    ],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                )
                result = json.loads(out.stdout.strip().splitlines()[-1])
                rates[algo].append(result["joint_steps"] / result["seconds"])
                batches[algo] = result["batch"]
        ratios = [g / m for g, m in zip(rates["magail"], rates["mack"])]
        rows.append(
            f"| {task} | {batches['mack']} | {statistics.median(rates['mack']):,.0f} | {batches['magail']} | "
            f"{statistics.median(rates['magail']):,.0f} | {statistics.median(ratios):.2f} "
            f"({min(ratios):.2f}-{max(ratios):.2f}) |"
        )
    shown = [a for a in (argv if argv is not None else sys.argv[1:])]
    for flag in ("--doc", "--section"):  # where the block goes, not part of the measurement
        if flag in shown:
            i = shown.index(flag)
            del shown[i : i + 2]
    block = "\n".join(
        [
            "| task | MACK batch | MACK joint steps/s | MAGAIL batch | MAGAIL joint steps/s | MAGAIL / MACK (range) |",
            "| --- | ---: | ---: | ---: | ---: | --- |",
            *rows,
            "",
            f"Generated by `python benchmarks/generator_speed.py {shlex.join(shown)}` on {time.strftime('%Y-%m-%d')}, "
            f"load average {os.getloadavg()[0]:.2f} at the end, one thread per process.",
        ]
    )
    print(block)
    if args.doc is not None:
        from sb3_magail.common.pages import replace_section

        replace_section(args.doc, args.section, block)
        print(f"wrote {args.doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
