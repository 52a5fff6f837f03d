"""``collect`` and ``collect-bundled``: expert demonstrations into ``.npz`` files."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from typing import Any

from sb3_magail.cli.common import (
    Command,
    add_backend_arg,
    add_game_args,
    game_name,
    refuse_existing,
    steps,
    task_id,
)
from sb3_magail.data.bundled import BUNDLED_EPISODES, BUNDLED_N_ENVS, BUNDLED_SEEDS
from sb3_magail.errors import UsageError


def collect_one(
    game: str | Callable[..., Any],
    episodes: int,
    seed: int,
    out: str,
    overwrite: bool,
    n_envs: int,
    backend: str,
    model: str | None = None,
) -> int:
    """Collect ``episodes`` of ``game`` played by its registered expert (or ``model``) into ``out``.

    :return: 0, or 1 when the task's expert checkpoint is missing (said on stderr; nothing is written)
    """
    from sb3_magail.data import collect_demonstrations, save_demonstrations

    refuse_existing(out, overwrite=overwrite)
    if model is not None:
        from sb3_magail.models import load_model

        expert, name = load_model(model), os.path.basename(model)
    else:
        from sb3_magail.experts import expert_spec, make_expert

        spec = expert_spec(game)
        try:
            expert = make_expert(game, backend=backend)
        except FileNotFoundError as exc:
            print(f"sb3-magail collect: skipping {spec.task_id}: {exc}", file=sys.stderr)
            return 1
        name = spec.name
    options: dict[str, Any] = {"backend": backend} if isinstance(game, str) else {}
    demos = collect_demonstrations(
        expert, game, episodes, seed=seed, n_envs=n_envs, deterministic=True, expert_name=name, **options
    )
    path = save_demonstrations(out, demos, overwrite=overwrite)
    team = demos.team_returns()
    print(
        f"{game_name(game)}: {len(demos)} episodes, {demos.n_transitions} joint steps, team return "
        f"{team.mean():.2f} +- {team.std():.2f} -> {path} ({os.path.getsize(path) / 1e6:.2f} MB)",
        flush=True,
    )
    return 0


def _collect_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "task_positional",
        nargs="?",
        type=task_id,
        default=None,
        metavar="TASK",
        help="deprecated: the task id as a positional argument; write --task TASK",
    )
    add_game_args(p, required=False, task_help="task id (its registered expert plays)", env_help="; --model plays it")
    p.add_argument(
        "--model", default=None, help="a saved model .zip that plays instead of the task's registered expert"
    )
    p.add_argument("--episodes", type=steps, default=BUNDLED_EPISODES, help="episodes to collect")
    p.add_argument("--seed", type=int, default=None, help="collection seed (default: the bundled set's seed)")
    p.add_argument("--out", default=None, help="destination .npz (default: <task>.npz in the current folder)")
    p.add_argument("--n-envs", type=steps, default=BUNDLED_N_ENVS, help="game copies stepped together")
    add_backend_arg(p, "pettingzoo")
    p.add_argument("--overwrite", action="store_true", help="replace an existing file")


def collect_cmd(args: argparse.Namespace) -> int:
    """Collect expert demonstrations of a task into an .npz file."""
    if args.task_positional is not None:
        if args.task is not None or args.env is not None:
            raise UsageError("give the game once: --task TASK (or --env MODULE:FACTORY), not also a positional TASK")
        print(
            f"sb3-magail collect: the positional TASK is deprecated; write `sb3-magail collect --task "
            f"{args.task_positional}`",
            file=sys.stderr,
        )
        args.task = args.task_positional
    if args.env is not None:
        if args.model is None:
            raise UsageError("--env names a game without a registered expert: pass --model MODEL.zip to play it")
        game: str | Callable[..., Any] = args.env
        default_out = "demonstrations.npz"
    elif args.task is not None:
        game = args.task
        default_out = f"{args.task}.npz"
    else:
        raise UsageError("name the game: --task TASK (a registered task) or --env MODULE:FACTORY")
    seed = args.seed if args.seed is not None else BUNDLED_SEEDS.get(game_name(game), 0)
    out = args.out or default_out
    return collect_one(game, args.episodes, seed, out, args.overwrite, args.n_envs, args.backend, args.model)


def _collect_bundled_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tasks", nargs="*", type=task_id, default=None, help="task ids (default: the four particle tasks)")
    p.add_argument("--overwrite", action="store_true", help="regenerate sets that already exist")


def collect_bundled_cmd(args: argparse.Namespace) -> int:
    """Regenerate the bundled demonstration sets (400 episodes of 50 steps per particle task)."""
    from sb3_magail.data import bundled_path
    from sb3_magail.envs import PARTICLE_TASKS

    for task in args.tasks or PARTICLE_TASKS:
        out = str(bundled_path(task))
        if os.path.exists(out) and not args.overwrite:
            print(f"{task}: {out} exists; skipping (pass --overwrite to regenerate)", flush=True)
            continue
        seed = BUNDLED_SEEDS.get(task, 0)
        collect_one(task, BUNDLED_EPISODES, seed, out, args.overwrite, BUNDLED_N_ENVS, "pettingzoo")
    return 0


COMMANDS = [
    Command(
        "collect",
        _collect_args,
        collect_cmd,
        "sb3-magail collect --task coop-comm --episodes 50 --out coop-comm-50.npz\n"
        "  sb3-magail collect --env mygame.py:parallel_env --model runs/mack-mygame/model.zip --episodes 50",
    ),
    Command(
        "collect-bundled",
        _collect_bundled_args,
        collect_bundled_cmd,
        "sb3-magail collect-bundled --tasks coop-comm --overwrite",
    ),
]
