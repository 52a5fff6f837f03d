"""The project's own exceptions for a mistake in what a user asked for.

The command line prints a :class:`UserError` as one line and exits with status 2; any other exception is a bug and
keeps its traceback. Each subclass also derives from the built-in exception a Python caller would expect
(``KeyError`` for an unknown name, ``FileNotFoundError`` for a missing file, ...), so ``except KeyError`` around a
library call keeps working.

Raise them where a user's input is checked and found wrong, with a message that says what was wrong and what was
expected instead.
"""

from __future__ import annotations


class UserError(Exception):
    """A mistake in the user's input (an argument, a file, a configuration entry), not a bug."""

    def __str__(self) -> str:
        # KeyError quotes its argument ("'unknown task ...'"); a user error reads as its message
        return str(self.args[0]) if len(self.args) == 1 else super().__str__()


class UsageError(UserError, ValueError):
    """Arguments that cannot go together, or a value outside what is accepted."""


class UnknownNameError(UserError, KeyError):
    """A name that is not registered: a task id, an expert kind, a configuration entry."""


class InputNotFoundError(UserError, FileNotFoundError):
    """A file or folder the user named does not exist (or is not the kind of file expected)."""


class OutputExistsError(UserError, FileExistsError):
    """An output file exists and the user did not ask to replace it."""


class ConfigError(UserError, ValueError):
    """A hyperparameter file or entry that cannot be read (a bad value, an unknown keyword)."""


__all__ = [
    "ConfigError",
    "InputNotFoundError",
    "OutputExistsError",
    "UnknownNameError",
    "UsageError",
    "UserError",
]
