"""Raw environment throughput of the particle tasks: bare mpe2, the PettingZoo VecEnv and the batched backend.

Joint steps/s = game steps x games per second (one joint step moves every agent of one game), random actions
uniform over each agent's own action space, episodes of the task's protocol (50 steps, autoreset), all on one
core (BLAS/OpenMP/torch threads set to 1 and the process pinned to one CPU) and all in the same run::

    python benchmarks/env_throughput.py                # writes docs/performance.md
    python benchmarks/env_throughput.py --seconds 0.5 --tasks coop-nav --no-write

Rows:

- ``mpe2``: plain ``parallel_env`` games stepped in a Python loop (action dicts, reset at the time limit);
- ``PettingZoo VecEnv``: ``make_vec_env(task, n_envs=k)``, the same games behind our adapter; its overhead over
  bare mpe2 is issue 2's figure (target < 20%);
- ``batched``: ``make_vec_env(task, n_envs=k, backend="batched")``.

Every mpe2 game allocates a 700x700 pygame surface (2 MB), so mpe2 and the PettingZoo VecEnv are run with at
most ``--max-mpe-games`` real games (64); their cost is one Python step per game whatever the number of games,
so the larger rows reuse that figure (marked in the table).

The end-to-end MACK section (issue 6, ``--mack``, on by default) trains MACK on coop-nav on both backends with
the zoo's networks and with SB3's default 64-64 widths, at 64 and 1024 games (``--mack-games``); PettingZoo
rows at 1024 games hold 1024 real mpe2 games (about 2 GB).
"""

from __future__ import annotations

import argparse
import copy
import datetime
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

# one thread for BLAS/OpenMP, set before numpy (and torch, through stable-baselines3) is imported
for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # python benchmarks/env_throughput.py as well as python -m benchmarks.env_throughput

from sb3_magail.envs import PARTICLE_TASKS, get_task, make_vec_env  # noqa: E402
from sb3_magail.experiments.provenance import cpu_name, git_commit  # noqa: E402

GAME_COUNTS = (1, 64, 1024, 4096)
#: issue 6 targets: batched / mpe2 speed-up at 1024 games
TARGETS = {"coop-nav": 100, "coop-comm": 100, "keep-away": 20, "predator-prey": 20}
DOC = Path(__file__).resolve().parents[1] / "docs" / "performance.md"


#: one step of every game of a measured environment, given the step number
Stepper = Callable[[int], None]


@dataclass
class Rate:
    """A throughput measurement: ``joint_steps`` game steps done in ``seconds``."""

    joint_steps: int
    seconds: float
    games: int

    @property
    def per_second(self) -> float:
        return self.joint_steps / self.seconds


def time_box(step: Callable[[int], None], games: int, seconds: float, warmup: int = 3) -> Rate:
    """Call ``step(k)`` (one step of every game) until ``seconds`` have passed, after a few warm-up calls."""
    for k in range(warmup):
        step(k)
    n, start = 0, time.perf_counter()
    while True:
        step(n)
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return Rate(n * games, elapsed, games)


def best_rates(steppers: dict[str, Stepper], games: dict[str, int], seconds: float, repeats: int) -> dict[str, Rate]:
    """Time every stepper in ``repeats`` interleaved rounds of ``seconds / repeats``; the best round of each.

    Interleaving and best-of-rounds make the ratios robust to other load on the machine.
    """
    best: dict[str, Rate] = {}
    for _ in range(repeats):
        for name, step in steppers.items():
            rate = time_box(step, games[name], seconds / repeats)
            if name not in best or rate.per_second > best[name].per_second:
                best[name] = rate
    return best


def random_action_table(action_dims: tuple[int, ...], games: int, n: int = 64, seed: int = 0) -> np.ndarray:
    """``n`` steps of uniform random actions over each agent's own space, (n, games, n_agents) int64."""
    rng = np.random.default_rng(seed)
    return (rng.random((n, games, len(action_dims))) * np.asarray(action_dims)).astype(np.int64)


def mpe2_stepper(task: str, games: int) -> Stepper:
    """Plain mpe2 parallel games stepped one after the other (reset at the episode end)."""
    spec = get_task(task)
    envs = [spec.make_parallel_env() for _ in range(games)]
    for g, env in enumerate(envs):
        env.reset(seed=g)
    agents = list(envs[0].possible_agents)
    dims = tuple(int(envs[0].action_space(a).n) for a in agents)
    table = random_action_table(dims, games)

    def step(k: int) -> None:
        acts = table[k % len(table)].tolist()
        for env, act in zip(envs, acts):
            _, _, terms, truncs, _ = env.step(dict(zip(agents, act)))
            if any(terms.values()) or any(truncs.values()):
                env.reset()

    return step


def vec_env_stepper(task: str, games: int, backend: str) -> Stepper:
    """A multi-agent VecEnv of ``games`` games (PettingZoo adapter or batched backend)."""
    venv = make_vec_env(task, n_envs=games, seed=0, backend=backend)
    venv.reset()
    layout = venv.agent_layout
    table = random_action_table(layout.action_dims, games).reshape(-1, layout.n_slots)

    def step(k: int) -> None:
        venv.step(table[k % len(table)])

    return step


def _fmt(x: float) -> str:
    return f"{x:,.0f}"


def throughput_section(
    tasks: list[str], counts: tuple[int, ...], seconds: float, max_mpe_games: int, repeats: int
) -> str:
    """Measure every task and game count; the markdown tables."""
    lines = [
        "| task | games | mpe2 | PettingZoo VecEnv | wrapper overhead | batched | batched / mpe2 |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    speedups: dict[str, float] = {}
    for task in tasks:
        mpe_cache: dict[int, dict[str, Rate]] = {}
        for games in counts:
            real = min(games, max_mpe_games)
            steppers = {"batched": vec_env_stepper(task, games, "batched")}
            sizes = {"batched": games, "mpe2": real, "pettingzoo": real}
            if real not in mpe_cache:
                steppers["mpe2"] = mpe2_stepper(task, real)
                steppers["pettingzoo"] = vec_env_stepper(task, real, "pettingzoo")
            rates = best_rates(steppers, sizes, seconds, repeats)
            if real not in mpe_cache:
                mpe_cache[real] = {"mpe2": rates["mpe2"], "pettingzoo": rates["pettingzoo"]}
            mpe, pz = mpe_cache[real]["mpe2"], mpe_cache[real]["pettingzoo"]
            batched = rates["batched"]
            speedup = batched.per_second / mpe.per_second
            overhead = 1.0 - pz.per_second / mpe.per_second
            mark = "" if real == games else " †"
            lines.append(
                f"| {task} | {games} | {_fmt(mpe.per_second)}{mark} | {_fmt(pz.per_second)}{mark} | "
                f"{overhead:+.1%} | {_fmt(batched.per_second)} | {speedup:,.0f}x |"
            )
            print(lines[-1], flush=True)
            if games == 1024:
                speedups[task] = speedup
    lines += [
        "",
        f"† measured on {max_mpe_games} real mpe2 games (one Python step per game: the per-game cost does not "
        "depend on the number of games, and every mpe2 game holds a 2 MB pygame surface).",
        "Wrapper overhead = 1 - PettingZoo VecEnv / mpe2 (issue 2's target: < 20%). Each figure is the best of "
        f"{repeats} interleaved rounds; differences of a few percent either way are noise.",
    ]
    if speedups:
        lines += ["", "Targets at 1024 games (issue 6):", "", "| task | target | measured | met |"]
        lines.append("| --- | ---: | ---: | --- |")
        for task, speedup in speedups.items():
            target = TARGETS.get(task)
            met = "yes" if target is not None and speedup >= target else "no"
            lines.append(f"| {task} | >= {target}x | {speedup:,.0f}x | {met} |")
    return "\n".join(lines)


#: network widths of the end-to-end MACK rows: the zoo's (the authors') and SB3's default MlpPolicy widths
MACK_NETS = {"authors' 128-128 / 256-256": None, "SB3's 64-64": {"pi": [64, 64], "vf": [64, 64]}}


def mack_section(game_counts: tuple[int, ...], seconds: float, repeats: int) -> str:
    """End-to-end MACK training on coop-nav (rollouts + K-FAC updates): PettingZoo vs batched backend, for the
    zoo's networks and SB3's default widths, at each number of games."""
    from benchmarks._common import FIRST_COOP_MACK
    from sb3_magail import MACK

    hp = copy.deepcopy(FIRST_COOP_MACK["coop-nav"])  # the authors' networks (the cooperative entries' until 2026-12-25)
    for key in ("backend", "n_envs", "n_timesteps", "policy", "env_kwargs"):
        hp.pop(key, None)
    n_steps = int(hp.get("n_steps", 25))
    lines = [
        "| networks | games | PettingZoo | batched | batched / PettingZoo |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    ratios = []
    for net_name, net_arch in MACK_NETS.items():
        kwargs = dict(hp)
        if net_arch is not None:
            kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), "net_arch": net_arch}
        for games in game_counts:
            models = {
                backend: MACK(
                    "MlpPolicy", make_vec_env("coop-nav", n_envs=games, seed=0, backend=backend), seed=0, **kwargs
                )
                for backend in ("pettingzoo", "batched")
            }
            for model in models.values():  # K-FAC's cold-start SGD updates (cheaper) and first eigh untimed
                warmup = model.policy.optimizer.optimizers[0].cold_iters + 1
                model.learn(n_steps * games * warmup)
            steppers = {}
            for backend, model in models.items():

                def one_update(_: int, model=model, games=games) -> None:
                    model.learn(n_steps * games, reset_num_timesteps=False)

                steppers[backend] = one_update
            # each "step" is one rollout of n_steps per game plus one update: n_steps * games joint steps
            rates = best_rates(steppers, {b: n_steps * games for b in models}, seconds, repeats)
            for model in models.values():
                model.env.close()
            ratio = rates["batched"].per_second / rates["pettingzoo"].per_second
            ratios.append((ratio, net_name, games))
            lines.append(
                f"| {net_name} | {games} | {_fmt(rates['pettingzoo'].per_second)} | "
                f"{_fmt(rates['batched'].per_second)} | {ratio:,.1f}x |"
            )
    best, best_net, best_games = max(ratios)
    lines += [
        "",
        "Joint steps/s including learning: MACK with the coop-nav zoo hyperparameters "
        f"(`zoo_configs/mack.yml`: {n_steps}-step rollouts, one K-FAC update per rollout), one CPU core, each "
        "figure the best of the interleaved rounds. The PettingZoo backend steps the real mpe2 games one by "
        "one, so its rate is bounded by the PettingZoo VecEnv row of the table above whatever MACK costs; the "
        "batched backend's rate is bounded by MACK's own learning cost.",
        "",
        f"Issue 6's target, batched / PettingZoo >= 20x: best {best:,.1f}x ({best_net}, {best_games} games); "
        f"{'met' if best >= 20 else 'not met'} there, "
        + (
            "not met by every configuration above."
            if min(r for r, _, _ in ratios) < 20
            else "and by every configuration above."
        ),
    ]
    return "\n".join(lines)


def machine() -> str:
    return (
        f"{cpu_name()}, nproc {os.cpu_count()}, pinned to 1 CPU; Python {platform.python_version()}, numpy "
        f"{np.__version__}; {platform.system()} {platform.release()}; commit {git_commit()}"
    )


def pin_to_one_cpu() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--tasks", nargs="+", default=list(PARTICLE_TASKS), choices=list(PARTICLE_TASKS))
    parser.add_argument("--games", nargs="+", type=int, default=list(GAME_COUNTS), help="game counts")
    parser.add_argument("--seconds", type=float, default=1.5, help="time spent on each measurement")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds per measurement (best kept)")
    parser.add_argument("--max-mpe-games", type=int, default=64, help="real mpe2 games at most (memory)")
    parser.add_argument("--no-write", action="store_true", help=f"print only, do not write {DOC}")
    parser.add_argument(
        "--mack",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also measure end-to-end MACK training on coop-nav on both backends",
    )
    parser.add_argument(
        "--mack-games", type=int, nargs="+", default=[64, 1024], help="game counts of the MACK measurement"
    )
    parser.add_argument("--mack-seconds", type=float, default=30.0, help="time spent on each MACK measurement")
    args = parser.parse_args(argv)
    pin_to_one_cpu()
    started = datetime.datetime.now().astimezone()
    t0 = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    table = throughput_section(args.tasks, tuple(args.games), args.seconds, args.max_mpe_games, args.repeats)
    command = "python benchmarks/env_throughput.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    doc = "\n".join(
        [
            "# Environment throughput",
            "",
            "Joint steps per second (game steps x games / s) of the particle tasks, random actions, the task's",
            "protocol (50-step episodes with autoreset), one CPU core, all rows measured in the same run.",
            "Generated by `benchmarks/env_throughput.py`; do not edit by hand.",
            "",
            f"- command: `{command.strip()}`",
            f"- machine: {machine()}; load average {load:.1f} when the run started",
            f"- date: {started.strftime('%Y-%m-%d %H:%M %Z')} ({time.perf_counter() - t0:.0f} s)",
            "",
            "## Raw environment steps",
            "",
            table,
            "",
        ]
    )
    if args.mack:
        doc += "\n".join(
            [
                "",
                "## End-to-end MACK training (coop-nav)",
                "",
                mack_section(tuple(args.mack_games), args.mack_seconds, 2),
                "",
            ]
        )
    print()
    print(doc)
    if not args.no_write:
        DOC.parent.mkdir(parents=True, exist_ok=True)
        DOC.write_text(doc)
        print(f"wrote {DOC}")
    return doc


if __name__ == "__main__":
    main()
