"""The ``sb3-magail`` command line: a small dispatcher; each command group is a module of this package.

- :mod:`~sb3_magail.cli.train`: ``train``, ``train-expert``, ``demo``
- :mod:`~sb3_magail.cli.data`: ``collect``, ``collect-bundled``
- :mod:`~sb3_magail.cli.play`: ``evaluate``, ``render``, ``plot``
- :mod:`~sb3_magail.cli.tables`: ``tasks``, ``random-scores``, ``experts-table``
- :mod:`~sb3_magail.cli.reproduce`: ``reproduce``

A user error (:class:`sb3_magail.errors.UserError`: an unknown task, a missing or wrong file, a bad number) ends
the command with one line on stderr and exit status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys

from sb3_magail.cli import data, play, reproduce, tables, train
from sb3_magail.cli.common import Command, add_threads_arg, apply_threads, one_line
from sb3_magail.data.bundled import BUNDLED_EPISODES, BUNDLED_N_ENVS, BUNDLED_SEEDS
from sb3_magail.errors import UsageError, UserError
from sb3_magail.models import load_model
from sb3_magail.version import __version__

#: every sub-command by name, in the order ``--help`` lists them
COMMANDS: dict[str, Command] = {
    command.name: command for group in (tables, data, train, play, reproduce) for command in group.COMMANDS
}


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the examples' line breaks and appends ``(default: X)`` to every option that has a default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "%(default)" not in text
            and action.option_strings
            and action.default is not None
            and action.default is not False
            and action.default != argparse.SUPPRESS
        ):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block) and exit with status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sb3-magail",
        description="Multi-agent GAIL (MAGAIL) and MACK for Stable-Baselines3.",
        epilog="Run `sb3-magail COMMAND --help` for a command's options and an example.",
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"sb3-magail {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS.values():
        p = sub.add_parser(
            command.name,
            help=command.summary,
            description=command.summary,
            epilog=f"example:\n  {command.example}\n",
            formatter_class=_HelpFormatter,
        )
        command.add_arguments(p)
        add_threads_arg(p)
        p.set_defaults(_run=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    apply_threads(args.threads)
    try:
        return int(args._run(args) or 0)
    except UserError as exc:
        print(f"sb3-magail {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sb3-magail {args.command}: interrupted", file=sys.stderr)
        return 130


__all__ = [
    "BUNDLED_EPISODES",
    "BUNDLED_N_ENVS",
    "BUNDLED_SEEDS",
    "COMMANDS",
    "UsageError",
    "build_parser",
    "load_model",
    "main",
]
