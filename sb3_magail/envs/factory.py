"""Name a game outside the registry as a string: ``"module:factory"`` or ``"path/to/file.py:factory"``.

What the command line's ``--env`` takes and turns into what :func:`~sb3_magail.envs.make_vec_env`,
:func:`~sb3_magail.evaluation.evaluate`, :func:`~sb3_magail.evaluation.cross_play` and
:func:`~sb3_magail.render.render_episodes` accept: a callable that returns a PettingZoo ``ParallelEnv``.

>>> from mpe2 import simple_adversary_v3
>>> from sb3_magail.envs.factory import resolve_factory
>>> resolve_factory("mpe2.simple_adversary_v3:parallel_env") is simple_adversary_v3.parallel_env
True

The module is imported as Python imports it (``sys.path``; a module of the current directory is found too,
as ``python -m`` would find it). A ``.py`` file is loaded from its path. The factory is looked up with
attribute access, so ``"package.module:Class.build"`` works; it is not called here: calling it (and checking
that it returns a ``ParallelEnv``) is :func:`~sb3_magail.envs.make_vec_env`'s job.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

#: what a factory string looks like, for error messages
FORMAT = "'module:factory' (e.g. 'mpe2.simple_adversary_v3:parallel_env') or 'path/to/game.py:factory'"


def split_factory_spec(spec: str) -> tuple[str, str]:
    """``"module:attr"`` -> ``("module", "attr")``; anything else raises ``ValueError`` naming the format."""
    if not isinstance(spec, str):
        raise TypeError(f"a game factory is named by a string {FORMAT}, got {type(spec).__name__}")
    module, sep, attr = spec.strip().rpartition(":")
    if not sep or not module or not attr:
        raise ValueError(f"cannot read {spec!r} as a game factory: expected {FORMAT}")
    if not all(part.isidentifier() for part in attr.split(".")):
        raise ValueError(f"{attr!r} in {spec!r} is not a Python name; expected {FORMAT}")
    return module, attr


def _import_file(path: str) -> ModuleType:
    """Import ``path/to/game.py`` as the module ``game``, its folder put on ``sys.path``: the factory is then
    picklable by name, so worker processes (``make_vec_env(..., num_cpus=N)``) import it the same way."""
    file = Path(path).expanduser().resolve()
    if not file.is_file():
        raise FileNotFoundError(f"no Python file {path!r} (resolved to {file}); expected {FORMAT}")
    if file.suffix != ".py" or not file.stem.isidentifier():
        raise ValueError(f"{path!r} is not a Python file with an importable name (like game.py); expected {FORMAT}")
    folder = str(file.parent)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    module = importlib.import_module(file.stem)
    loaded = Path(getattr(module, "__file__", "") or "").resolve()
    if loaded != file:
        raise ImportError(
            f"{path!r} is shadowed: the name {file.stem!r} imports {loaded or 'a built-in module'} instead; "
            "rename the file"
        )
    return module


def _import_module(name: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        missing = exc.name or name
        if not (name == missing or name.startswith(missing + ".")):
            raise  # the module exists but one of its own imports is missing: show that error as it is
        cwd = os.getcwd()
        if cwd not in sys.path:
            sys.path.append(cwd)  # a module next to the user, as `python -m` finds it
            try:
                return importlib.import_module(name)
            except ModuleNotFoundError as retry:
                if retry.name != missing:
                    raise
        raise ModuleNotFoundError(
            f"no module named {missing!r} (looked for {name!r} on sys.path and in the current directory {cwd}); "
            f"install it, add its folder to PYTHONPATH, or name the file: {FORMAT}",
            name=missing,
        ) from exc


def resolve_factory(spec: str) -> Callable[..., Any]:
    """The callable a ``"module:factory"`` string names (module docstring).

    :param spec: ``"module:factory"``, ``"module:Class.method"`` or ``"path/to/file.py:factory"``
    :return: the factory, uncalled
    :raises ValueError: ``spec`` does not have the form ``module:factory``
    :raises ModuleNotFoundError: the module cannot be found (the message says where it was looked for)
    :raises FileNotFoundError: a ``.py`` path that does not exist
    :raises AttributeError: the module has no such attribute (the message lists the callables it has)
    :raises TypeError: the attribute is not callable
    """
    module_name, attr = split_factory_spec(spec)
    is_file = module_name.endswith(".py") or os.sep in module_name or "/" in module_name
    module = _import_file(module_name) if is_file else _import_module(module_name)
    obj: Any = module
    for depth, part in enumerate(attr.split(".")):
        if not hasattr(obj, part):
            owner = ".".join([module_name, *attr.split(".")[:depth]])
            public = sorted(n for n in dir(obj) if not n.startswith("_") and callable(getattr(obj, n, None)))
            shown = ", ".join(public[:20]) + (", ..." if len(public) > 20 else "")
            raise AttributeError(
                f"{owner!r} has no attribute {part!r} (from {spec!r}); its public callables are: {shown or 'none'}"
            )
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(
            f"{spec!r} names a {type(obj).__name__}, not a callable; the factory must be a function or class that "
            "returns a PettingZoo ParallelEnv when called"
        )
    return obj


__all__ = ["FORMAT", "resolve_factory", "split_factory_spec"]
