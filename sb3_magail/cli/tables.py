"""``tasks``, ``random-scores`` and ``experts-table``: the registry and the reference tables
(:mod:`sb3_magail.experiments.reference` measures and writes them)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys

from sb3_magail.cli.common import (
    Command,
    add_backend_arg,
    refuse_existing,
    steps,
    task_id,
    write_json,
    write_text_safely,
)
from sb3_magail.errors import InputNotFoundError, UsageError


def _command_line() -> str:
    return "sb3-magail " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def _tasks_args(p: argparse.ArgumentParser) -> None:
    pass


def tasks_cmd(args: argparse.Namespace) -> int:
    """List the registered tasks."""
    from sb3_magail.envs import TASKS

    for name, spec in TASKS.items():
        print(f"{name:<18} {spec.title:<60} aliases: {', '.join(spec.aliases)}")
    return 0


def _table_args(p: argparse.ArgumentParser, name: str) -> None:
    p.add_argument("--tasks", nargs="*", type=task_id, default=None, help="task ids (default: the four particle tasks)")
    p.add_argument("--episodes", type=steps, default=100, help="evaluation episodes per task")
    p.add_argument("--seed", type=int, default=0, help="environment seed (and the random policy's)")
    add_backend_arg(p, "pettingzoo")
    p.add_argument("--out", default=f"{name}.md", help="markdown table to write")
    p.add_argument("--json", default=f"{name}.json", help="machine-readable copy ('' writes none)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")


def _write(args: argparse.Namespace, text: str, data: dict) -> None:
    write_text_safely(args.out, text, args.overwrite)
    if args.json:
        write_json(args.json, data, args.overwrite)


def random_scores_cmd(args: argparse.Namespace) -> int:
    """Measure the uniform-random policy's team score on each task (the normalized score's zero)."""
    from sb3_magail.envs import PARTICLE_TASKS
    from sb3_magail.experiments.reference import random_scores, random_scores_page

    refuse_existing(args.out, args.json, overwrite=args.overwrite)
    data = random_scores(args.tasks or list(PARTICLE_TASKS), args.episodes, args.seed, args.backend)
    _write(args, random_scores_page(data, args.episodes, _command_line()), data)
    return 0


def _experts_table_args(p: argparse.ArgumentParser) -> None:
    _table_args(p, "experts")
    p.add_argument(
        "--random-json",
        default=None,
        help="read the random scores from this `sb3-magail random-scores` JSON instead of measuring them",
    )
    p.add_argument(
        "--mack-dir",
        default="runs",
        help="where `sb3-magail train-expert <task> --out <dir>/mack-<task>.zip` left MACK policies trained on the "
        "true reward of the cooperative tasks (compared with the analytic experts when present)",
    )


def _read_random_json(path: str) -> dict:
    try:
        with open(path) as f:
            data = json.load(f)
    except FileNotFoundError:
        raise InputNotFoundError(f"no file {path!r}; --random-json is what `sb3-magail random-scores` writes") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"{path} is not valid JSON ({exc}); --random-json is a `random-scores` JSON") from None
    if not isinstance(data, dict):
        raise UsageError(f"{path} must map task ids to scores, as `sb3-magail random-scores` writes it")
    return data


def experts_table_cmd(args: argparse.Namespace) -> int:
    """Evaluate every available expert and the random policy; write the expert quality table."""
    from sb3_magail.common.pages import keep_marked_sections
    from sb3_magail.envs import PARTICLE_TASKS
    from sb3_magail.experiments.reference import expert_quality, experts_page

    refuse_existing(args.out, args.json, overwrite=args.overwrite)
    reference = _read_random_json(args.random_json) if args.random_json else None
    data = expert_quality(
        args.tasks or list(PARTICLE_TASKS),
        args.episodes,
        args.seed,
        args.backend,
        random_reference=reference,
        random_source=args.random_json,
        mack_dir=args.mack_dir,
    )
    text = experts_page(data, args.episodes, args.seed, args.backend, args.mack_dir, _command_line())
    _write(args, keep_marked_sections(args.out, text), data)
    return 0


COMMANDS = [
    Command("tasks", _tasks_args, tasks_cmd, "sb3-magail tasks"),
    Command(
        "random-scores",
        lambda p: _table_args(p, "random-scores"),
        random_scores_cmd,
        "sb3-magail random-scores --episodes 100 --out docs/random-scores.md --json docs/random-scores.json",
    ),
    Command(
        "experts-table",
        _experts_table_args,
        experts_table_cmd,
        "sb3-magail experts-table --random-json docs/random-scores.json --out docs/experts.md --json docs/experts.json",
    ),
]
