"""Multiwalker throughput: the bare PettingZoo game, our task variant, our VecEnv adapter and subprocess workers.

Joint steps/s = game steps x games per second (one joint step moves the three walkers of one game), actions
uniform in [-1, 1], games reset when they end (random walkers fall after ~60 steps, so resets - which rebuild the
terrain - are part of the cost). BLAS/OpenMP/torch threads are set to 1; rows are measured in interleaved rounds
and each figure is the best round. A cProfile of the adapter row splits its time by layer::

    python benchmarks/multiwalker_throughput.py    # rewrites the multiwalker section of docs/performance.md
    python benchmarks/multiwalker_throughput.py --seconds 1 --no-write

Rows:

- ``stock multiwalker_v10``: ``pettingzoo.sisl.multiwalker_v10.parallel_env(n_walkers=3)``, stepped with action dicts;
- ``task game through PettingZoo's AEC path``: ``get_task(task).make_parallel_env(direct=False)``: our variant
  (terrain and package density settable, the ``info["failure"]`` flag) through PettingZoo's AEC game, wrappers and
  AEC-to-parallel conversion, as the stock game;
- ``task game (direct)``: ``get_task(task).make_parallel_env()``, the default: the same game stepped directly as a
  parallel game (identical steps, ``tests/test_multiwalker.py``), which removes the AEC round trip;
- ``VecEnv, k games``: ``make_vec_env(task, n_envs=k)`` (our adapter, in process);
- ``VecEnv, k games, num_cpus=2``: the same games in two subprocesses.

``--pause-pid PID`` stops a process of yours (e.g. a background training) while measuring and resumes it after.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import os
import platform
import pstats
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(
    0, str(ROOT)
)  # python benchmarks/multiwalker_throughput.py as well as python -m benchmarks.multiwalker_throughput

from sb3_magail.common.pages import replace_section  # noqa: E402
from sb3_magail.envs import get_task, make_vec_env  # noqa: E402
from sb3_magail.experiments.provenance import cpu_name, git_commit  # noqa: E402

DOC = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
SECTION = "multiwalker-throughput"


def parallel_stepper(env) -> Callable[[], int]:
    """One step of a PettingZoo parallel game (reset when it ends); returns the joint steps done (1)."""
    rng = np.random.default_rng(0)
    env.reset(seed=0)

    def step() -> int:
        actions = {a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.agents}
        _, _, terms, truncs, _ = env.step(actions)
        if any(terms.values()) or any(truncs.values()):
            env.reset()
        return 1

    return step


def vec_stepper(venv) -> Callable[[], int]:
    rng = np.random.default_rng(0)
    venv.reset()
    games = venv.agent_layout.n_games

    def step() -> int:
        venv.step(rng.uniform(-1, 1, (venv.num_envs, 4)).astype(np.float32))
        return games

    return step


def rate(step: Callable[[], int], seconds: float) -> tuple[float, float]:
    """Joint steps per wall-clock second and per CPU second of this process (the machine may be shared: the CPU
    rate is the cost of a step; subprocess workers' CPU time is not counted, so use the wall rate for those)."""
    for _ in range(3):
        step()
    n, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        n += step()
    return n / (time.perf_counter() - start), n / max(time.process_time() - cpu, 1e-9)


def _layer(filename: str) -> str:
    if filename.startswith("~") or "Box2D" in filename:
        return "Box2D (physics, lidar ray casts)"
    if "pettingzoo/sisl" in filename:
        return "multiwalker game logic (Python)"
    if "pettingzoo/utils" in filename:
        return "PettingZoo wrappers and AEC-to-parallel conversion"
    if "sb3_magail" in filename:
        return "sb3-magail (task variant, failure flag, VecEnv adapter)"
    if "numpy" in filename or "gymnasium" in filename:
        return "numpy / gymnasium (space checks, clipping)"
    return "other"


def profile_layers(task: str, games: int, seconds: float, **env_kwargs) -> dict[str, float]:
    """Share of the adapter's time spent in each layer (cProfile self time grouped by source file)."""
    venv = make_vec_env(task, n_envs=games, seed=0, **env_kwargs)
    step = vec_stepper(venv)
    profiler = cProfile.Profile()
    profiler.enable()
    rate(step, seconds)
    profiler.disable()
    venv.close()
    stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
    shares: dict[str, float] = {}
    for (filename, _, name), (_, _, tottime, _, _) in stats.items():
        key = _layer(filename if filename != "~" else name)
        if filename == "~" and "Box2D" not in name and "b2" not in name:
            key = "numpy / gymnasium (space checks, clipping)" if "numpy" in name else "other"
        shares[key] = shares.get(key, 0.0) + tottime
    total = sum(shares.values())
    return {k: v / total for k, v in sorted(shares.items(), key=lambda kv: -kv[1])}


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="length of one measurement")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--games", type=int, default=16, help="games of the larger VecEnv rows")
    parser.add_argument("--pause-pid", type=int, help="SIGSTOP this process while measuring (SIGCONT after)")
    parser.add_argument("--no-write", action="store_true", help=f"print only, do not write {DOC}")
    args = parser.parse_args(argv)
    start, load = time.time(), os.getloadavg()[0]

    from pettingzoo.sisl import multiwalker_v10

    rows: dict[str, Callable[[], Callable[[], int]]] = {
        "stock multiwalker_v10, 1 game": lambda: parallel_stepper(
            multiwalker_v10.parallel_env(n_walkers=3, max_cycles=500)
        ),
    }
    for task in ("multiwalker-easy", "multiwalker-hard"):
        rows[f"{task}: task game through PettingZoo's AEC path, 1 game"] = lambda t=task: parallel_stepper(
            get_task(t).make_parallel_env(direct=False)
        )
        rows[f"{task}: task game (direct), 1 game"] = lambda t=task: parallel_stepper(get_task(t).make_parallel_env())
        for k in (1, args.games):
            rows[f"{task}: VecEnv, {k} game{'s' if k > 1 else ''}"] = lambda t=task, k=k: vec_stepper(
                make_vec_env(t, n_envs=k, seed=0)
            )
        rows[f"{task}: VecEnv, {args.games} games, num_cpus=2"] = lambda t=task: vec_stepper(
            make_vec_env(t, n_envs=args.games, seed=0, num_cpus=2)
        )
    if args.pause_pid:
        os.kill(args.pause_pid, signal.SIGSTOP)
    try:
        steppers = {name: build() for name, build in rows.items()}
        best = {name: 0.0 for name in rows}
        best_cpu = {name: 0.0 for name in rows}
        for _ in range(args.rounds):
            for name, step in steppers.items():
                wall, cpu = rate(step, args.seconds)
                best[name], best_cpu[name] = max(best[name], wall), max(best_cpu[name], cpu)
                print(f"{name}: {best[name]:,.0f} per s, {best_cpu[name]:,.0f} per CPU s", flush=True)
        layers = {
            path: profile_layers("multiwalker-easy", 1, args.seconds * 2, direct=direct)
            for path, direct in (("PettingZoo's AEC path", False), ("direct (default)", True))
        }
    finally:
        if args.pause_pid:
            os.kill(args.pause_pid, signal.SIGCONT)

    stock = best_cpu["stock multiwalker_v10, 1 game"]
    lines = [
        "## Multiwalker",
        "",
        "Joint steps per second (game steps x games / s) of the multiwalker tasks, actions uniform in [-1, 1], games "
        "reset when they end (random walkers fall within ~60 steps, so terrain rebuilding at reset is part of the "
        "cost); best of the interleaved rounds. The machine is shared, so the main figure is per CPU second of the "
        "measuring process (the cost of a step); the wall-clock rate is given too and is the one that counts for "
        "subprocess workers. Generated by `benchmarks/multiwalker_throughput.py`; do not edit by hand.",
        "",
        "- command: `"
        + " ".join(["python benchmarks/multiwalker_throughput.py", *(sys.argv[1:] if argv is None else argv)])
        + "`",
        f"- machine: {cpu_name()}, nproc {os.cpu_count()}; Python {platform.python_version()}, numpy "
        f"{np.__version__}; commit {git_commit()}; load average {load:.1f} when the run started",
        f"- date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC ({time.time() - start:.0f} s)",
        "",
        "| path | joint steps per CPU second | vs stock game | joint steps per wall-clock second |",
        "| --- | ---: | ---: | ---: |",
    ]
    for name, value in best.items():
        if "num_cpus" in name:
            lines.append(f"| {name} | n/a (workers) | | {value:,.0f} |")
        else:
            cpu = best_cpu[name]
            lines.append(f"| {name} | {cpu:,.0f} | {cpu / stock:.2f}x | {value:,.0f} |")
    names = sorted(
        {k for sh in layers.values() for k in sh}, key=lambda k: -max(sh.get(k, 0) for sh in layers.values())
    )
    lines += [
        "",
        'Where the time of `make_vec_env("multiwalker-easy", n_envs=1)` goes through each path (cProfile self '
        "time by source; profiling inflates the Python layers):",
        "",
        "| layer | " + " | ".join(layers) + " |",
        "| --- |" + " ---: |" * len(layers),
    ]
    lines += [f"| {k} | " + " | ".join(f"{sh.get(k, 0):.0%}" for sh in layers.values()) + " |" for k in names]
    lines += [""]
    section = "\n".join(lines) + "\n"
    print(section)
    if not args.no_write:
        write_section(section)
    return section


def write_section(section: str) -> None:
    """Replace the multiwalker section of docs/performance.md (appended when absent); the rest is kept."""
    replace_section(DOC, SECTION, section)
    print(f"wrote the multiwalker section of {DOC}")


if __name__ == "__main__":
    main()
