"""What the command groups share: the :class:`Command` record, argument types, ``--task``/``--env``, ``--backend``,
output files that are never replaced unasked, and progress bars.

An argument type turns a bad value into one line naming what was expected (argparse prints it, exit 2); a check
after parsing raises a :class:`~sb3_magail.errors.UserError`, which the dispatcher prints the same way.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_magail.errors import OutputExistsError, UsageError

#: torch's intra-op threads unless ``--threads`` says otherwise (see ``add_threads_arg``)
DEFAULT_THREADS = 1


@dataclass(frozen=True)
class Command:
    """One sub-command: its arguments, what runs it (``run(args) -> exit code``; the first line of its docstring
    is the command's summary) and an example shown in its ``--help``."""

    name: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    example: str

    @property
    def summary(self) -> str:
        return (self.run.__doc__ or "").strip().splitlines()[0]


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (``KeyError`` quotes its argument; unquote it)."""
    text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
    return " ".join(text.split()) or type(exc).__name__


# --- argument types
def task_id(text: str) -> str:
    """A registered task id or alias -> its id."""
    from sb3_magail.envs import get_task

    try:
        return get_task(text).task_id
    except KeyError as exc:
        raise argparse.ArgumentTypeError(one_line(exc)) from None


def env_factory(text: str) -> Callable[..., Any]:
    """``module:factory`` or ``path/to/game.py:factory`` -> the callable building a PettingZoo game."""
    from sb3_magail.envs.factory import resolve_factory

    try:
        factory = resolve_factory(text)
    except (ValueError, TypeError, ImportError, AttributeError, FileNotFoundError) as exc:
        raise argparse.ArgumentTypeError(one_line(exc)) from None
    factory.__cli_spec__ = text  # type: ignore[attr-defined]  # the name an entry of --hyperparams is looked up by
    return factory


def steps(text: str) -> int:
    """A positive whole number; ``3e5`` is accepted."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number such as 1000 or 3e5, got {text!r}") from None
    if not np.isfinite(value) or value < 1 or value != int(value):
        raise argparse.ArgumentTypeError(f"expected a positive whole number such as 1000 or 3e5, got {text!r}")
    return int(value)


def non_negative(text: str) -> int:
    """A whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return value


# --- arguments several commands take
def add_backend_arg(p: argparse.ArgumentParser, default: str | None, help: str | None = None) -> None:
    """``--backend``: which simulator plays the games (``default=None``: batched for the particle tasks)."""
    from sb3_magail.envs import BACKENDS

    text = help or (
        "simulator: 'pettingzoo' (the games themselves) or 'batched' (the vectorized particle simulator, same "
        "trajectories, much faster)"
    )
    if default is None:
        text += "; default: batched for the particle tasks, else pettingzoo"
    p.add_argument("--backend", choices=BACKENDS, default=default, help=text)


def add_game_args(
    p: argparse.ArgumentParser,
    required: bool = True,
    task_help: str = "task id (`sb3-magail tasks`)",
    env_help: str = "",
) -> None:
    """``--task TASK`` (a registered task) or ``--env module:factory`` (a game outside the registry), one of them."""
    group = p.add_mutually_exclusive_group(required=required)
    group.add_argument("--task", type=task_id, default=None, help=task_help)
    group.add_argument(
        "--env",
        type=env_factory,
        default=None,
        metavar="MODULE:FACTORY",
        help="a game outside the registry: a function returning a PettingZoo ParallelEnv, as "
        "'package.module:factory' or 'path/to/game.py:factory'" + env_help,
    )


def game_of(args: argparse.Namespace) -> str | Callable[..., Any]:
    """What ``--task`` / ``--env`` named: a task id or a game factory."""
    return args.env if getattr(args, "env", None) is not None else args.task


def game_name(game: str | Callable[..., Any]) -> str:
    """A task id, or the ``module:factory`` text of an ``--env`` factory (how messages and run folders name it)."""
    if isinstance(game, str):
        return game
    return getattr(game, "__cli_spec__", None) or getattr(game, "__name__", repr(game))


def default_backend(game: str | Callable[..., Any], backend: str | None) -> str:
    """``--backend``, else batched for a particle task and pettingzoo for any other game."""
    from sb3_magail.envs import get_task

    if backend is not None:
        return backend
    return "batched" if isinstance(game, str) and get_task(game).batched else "pettingzoo"


def add_threads_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--threads",
        type=non_negative,
        default=DEFAULT_THREADS,
        help="torch's intra-op threads; the networks are small, so more threads mostly wait on each other and "
        "slow down badly when another job shares the cores (0: torch's own choice, one per core)",
    )


def apply_threads(threads: int | None) -> None:
    """Set torch's intra-op threads for this process (the command line owns its process; the library never does)."""
    if threads:
        import torch

        torch.set_num_threads(threads)


# --- outputs
def refuse_existing(*paths: str | os.PathLike | None, overwrite: bool) -> None:
    """Fail before any work when an output exists and ``--overwrite`` was not given."""
    for path in paths:
        if path and os.path.exists(path) and not overwrite:
            raise OutputExistsError(f"{path} exists; pass --overwrite to replace it")


def write_text_safely(path: str | os.PathLike, text: str, overwrite: bool) -> None:
    """Write ``text`` to ``path`` through a temporary file; an existing file is replaced only when ``overwrite``."""
    refuse_existing(path, overwrite=overwrite)
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def write_json(path: str | os.PathLike, data: Any, overwrite: bool) -> None:
    write_text_safely(path, json.dumps(data, indent=2) + "\n", overwrite)


def check_out_suffix(path: str, suffixes: tuple[str, ...], what: str) -> None:
    if os.path.splitext(path)[1].lower() not in suffixes:
        raise UsageError(f"--out must end in {what}, got {path!r}")


# --- progress bars
def has_progress_bars() -> bool:
    """Whether SB3's progress bars can be drawn (they need tqdm and rich)."""
    return all(importlib.util.find_spec(m) is not None for m in ("tqdm", "rich"))


def progress_bar(total: int, description: str, enabled: bool = True):
    """A tqdm bar as SB3 draws them (tqdm.rich), or ``None`` without tqdm/rich or when disabled."""
    if not enabled or not has_progress_bars():
        return None
    from tqdm.rich import tqdm

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="rich is experimental")
        return tqdm(total=total, desc=description)


__all__ = [
    "DEFAULT_THREADS",
    "Command",
    "add_backend_arg",
    "add_game_args",
    "add_threads_arg",
    "apply_threads",
    "default_backend",
    "env_factory",
    "game_name",
    "game_of",
    "has_progress_bars",
    "non_negative",
    "one_line",
    "progress_bar",
    "refuse_existing",
    "steps",
    "task_id",
    "write_json",
    "write_text_safely",
]
