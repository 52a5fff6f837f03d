"""The one config path: find a ``zoo_configs/<algo>.yml``, load a task's entry, split its env keys, build the VecEnv.

``zoo_configs/<algo>.yml`` maps a task id to its hyperparameters in rl-zoo3's format
(:mod:`sb3_magail.common.hyperparams`): the env keys :data:`ENV_KEYS` (``backend``, ``n_envs`` games,
``n_timesteps`` joint environment steps, ``policy``, ``env_kwargs``) and the algorithm's own keywords.

Where the files live: the package ships them as data, ``sb3_magail/zoo_configs/<algo>.yml``, read through
:mod:`importlib.resources` so an installed wheel finds them. In a checkout, the top-level ``zoo_configs/`` is the
folder people read and edit and the source of truth; ``make zoo-configs`` copies it into the package and
``tests/test_packaging.py`` fails while the two differ (``zoo_configs/README.md``). A user's own file is passed
as ``path`` (``--hyperparams`` on the command line), or for every reader at once with the environment variable
``SB3_MAGAIL_ZOO_CONFIGS``; :func:`find_config` is the one place that decides which file is read.

>>> from sb3_magail.common.config import load_task_config
>>> config = load_task_config("magail", "coop-comm")
>>> config.env.backend, config.env.n_envs
('batched', 20)
>>> venv = config.env.make_vec_env("coop-comm", seed=0)  # 20 batched games, the entry's own
"""

from __future__ import annotations

import functools
import inspect
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from sb3_magail.common.hyperparams import parse_hyperparams
from sb3_magail.envs import get_task, make_vec_env
from sb3_magail.errors import ConfigError, InputNotFoundError, UnknownNameError

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

#: environment variable naming a YAML file, or a folder of ``<algo>.yml`` files, read instead of the package's
CONFIGS_ENV = "SB3_MAGAIL_ZOO_CONFIGS"
#: the algorithms that have a hyperparameter file in the package
ALGOS = ("mack", "magail")
#: the keys of an entry that configure the games rather than the algorithm
ENV_KEYS = ("backend", "n_envs", "n_timesteps", "policy", "env_kwargs")
#: games stepped together when an entry does not say (MACK's and ``make_vec_env``'s usual 8)
DEFAULT_N_ENVS = 8
#: the simulator when an entry does not say (``make_vec_env``'s default)
DEFAULT_BACKEND = "pettingzoo"
#: the policy when an entry does not say
DEFAULT_POLICY = "MlpPolicy"


def package_configs() -> Traversable:
    """The package's copy of the zoo configs (``sb3_magail/zoo_configs``, package data)."""
    return resources.files("sb3_magail") / "zoo_configs"


def checkout_configs() -> Path | None:
    """The top-level ``zoo_configs/`` when the package is imported from a checkout, else ``None``."""
    package = resources.files("sb3_magail")
    if not isinstance(package, Path):  # e.g. a zip import: never a checkout
        return None
    folder = package.parent / "zoo_configs"
    return folder if (package.parent / "setup.cfg").is_file() and folder.is_dir() else None


def find_config(algo: str, path: str | os.PathLike | None = None) -> Traversable:
    """The hyperparameter file of ``algo`` that is read (the one function that decides where configs live).

    In order: ``path``; else the file or folder named by ``$SB3_MAGAIL_ZOO_CONFIGS``; else the package's
    ``zoo_configs/<algo>.yml``. A folder (``path`` or the variable) must hold ``<algo>.yml``.

    :param algo: ``"mack"`` or ``"magail"``
    :param path: a user's YAML file, or a folder holding ``<algo>.yml``
    :return: the file (a :class:`pathlib.Path` or an :mod:`importlib.resources` traversable)
    :raises FileNotFoundError: the file named does not exist
    :raises RuntimeError: in a checkout, the top-level ``zoo_configs/<algo>.yml`` was edited and the package
        copy not synced (``make zoo-configs``)
    """
    name = f"{algo}.yml"
    source = "path"
    if path is None and os.environ.get(CONFIGS_ENV):
        path, source = os.environ[CONFIGS_ENV], f"${CONFIGS_ENV}"
    if path is not None:
        file = Path(path).expanduser()
        if file.is_dir():
            file = file / name
        if not file.is_file():
            raise InputNotFoundError(
                f"no hyperparameter file {file} ({source}); expected a YAML file or a folder holding {name}"
            )
        return file
    if algo not in ALGOS:
        raise InputNotFoundError(f"the package has no hyperparameter file for algo {algo!r}; it has {list(ALGOS)}")
    packaged = package_configs() / name
    checkout = checkout_configs()
    if checkout is not None:
        edited = checkout / name
        if not edited.is_file() or not packaged.is_file() or edited.read_bytes() != packaged.read_bytes():
            raise RuntimeError(
                f"{edited} and the package copy {packaged} differ (or one is missing): the top-level zoo_configs/ "
                "is the source of truth; run `make zoo-configs` to copy it into the package (zoo_configs/README.md)"
            )
    if not packaged.is_file():
        raise FileNotFoundError(f"the installed package lacks {packaged}; reinstall sb3-magail")
    return packaged


def read_config_file(file: Traversable | Path) -> dict[str, Any]:
    """A hyperparameter file as ``{entry name: raw mapping}`` (``yaml.safe_load``, checked to be a mapping)."""
    try:
        table = yaml.safe_load(file.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{file} is not valid YAML ({' '.join(str(exc).split())})") from None
    if not isinstance(table, dict):
        raise ConfigError(f"{file} must map task ids to hyperparameters, got a {type(table).__name__}")
    return table


def load_hyperparams(algo: str, task: str, path: str | os.PathLike | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` on ``task``, from the file :func:`find_config` picks.

    :param algo: ``"mack"`` or ``"magail"``
    :param task: a registered task id or alias; with ``path``, also any other entry name of that file (a game
        outside the registry is looked up by the name the caller gives it, e.g. its ``module:factory``)
    :param path: a user's YAML file (or a folder holding ``<algo>.yml``) instead of the package's
    :return: a fresh dict of that entry, its values read as rl-zoo3 writes them (``lin_0.1`` schedules,
        ``policy_kwargs`` strings; :func:`sb3_magail.common.hyperparams.parse_hyperparams`)
    :raises KeyError: the file has no entry for the task
    """
    file = find_config(algo, path)
    table = read_config_file(file)
    try:
        name = get_task(task).task_id
    except KeyError:
        if path is None and not os.environ.get(CONFIGS_ENV):
            raise
        name = task  # a user's file may hold entries for games outside the registry
    if name not in table:
        raise UnknownNameError(f"{file} has no entry for task {name!r}; it has {sorted(table)}")
    return parse_hyperparams(table[name])


@dataclass(frozen=True)
class EnvConfig:
    """The env keys of one entry, with the one set of defaults (:data:`DEFAULT_N_ENVS`, :data:`DEFAULT_BACKEND`).

    :param backend: ``"pettingzoo"`` or ``"batched"``
    :param n_envs: games stepped together
    :param n_timesteps: the training budget in joint environment steps (``None``: the entry gives none)
    :param policy: the policy alias
    :param env_kwargs: keywords for the game's constructor
    """

    backend: str = DEFAULT_BACKEND
    n_envs: int = DEFAULT_N_ENVS
    n_timesteps: int | None = None
    policy: str = DEFAULT_POLICY
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def override(self, **values: Any) -> EnvConfig:
        """A copy with the values that are not ``None`` replaced (a command line's ``--n-envs``, ``--backend``)."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})

    def make_vec_env(self, task: str | Callable[..., Any], seed: int | None = None, **kwargs: Any):
        """``task``'s VecEnv as this entry configures it (``kwargs`` go to :func:`~sb3_magail.envs.make_vec_env`)."""
        return make_vec_env(task, n_envs=self.n_envs, seed=seed, backend=self.backend, **{**self.env_kwargs, **kwargs})


def split_env_keys(hyperparams: Mapping[str, Any]) -> tuple[EnvConfig, dict[str, Any]]:
    """An entry's env keys and its algorithm keywords (the one place they are told apart).

    :param hyperparams: an entry as :func:`load_hyperparams` returns it (or a dict written in Python)
    :return: ``(EnvConfig, keywords)``; ``keywords`` is a fresh dict without :data:`ENV_KEYS`
    """
    keywords = dict(hyperparams)
    env = {k: keywords.pop(k) for k in ENV_KEYS if k in keywords}
    if env.get("env_kwargs") is None:
        env.pop("env_kwargs", None)
    elif not isinstance(env["env_kwargs"], Mapping):
        raise ConfigError(f"env_kwargs must be a mapping of the game's keywords, got {env['env_kwargs']!r}")
    for key in ("n_envs", "n_timesteps"):
        if key in env and env[key] is not None:
            env[key] = int(env[key])
    return EnvConfig(**{k: v for k, v in env.items() if v is not None}), keywords


def check_keywords(keywords: Iterable[str], target: Callable[..., Any], where: str, name: str | None = None) -> None:
    """Refuse keywords that ``target`` (a class or function) does not take, naming them and the ones it does.

    :param where: what the keywords came from, for the message (``"coop-comm in zoo_configs/magail.yml"``)
    :param name: what takes them, for the message (default: ``target``'s name)
    :raises ConfigError: listing the unknown keywords and the accepted ones
    """
    signature = inspect.signature(target)
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in signature.parameters.values()):
        return
    accepted = [n for n, p in signature.parameters.items() if n != "self" and not n.startswith("_")]
    unknown = sorted(set(keywords) - set(signature.parameters))
    if unknown:
        name = name or getattr(target, "__name__", str(target))
        raise ConfigError(
            f"{where} has keys that are not {name} keywords: {unknown}; {name} takes {sorted(accepted)} "
            f"and the env keys {list(ENV_KEYS)}"
        )


@dataclass(frozen=True)
class TaskConfig:
    """One task's entry of ``<algo>.yml``, split: :attr:`env` (the games) and :attr:`keywords` (the algorithm)."""

    algo: str
    task: str
    env: EnvConfig
    keywords: dict[str, Any]
    source: str


def load_task_config(
    algo: str, task: str, path: str | os.PathLike | None = None, cls: Callable[..., Any] | None = None
) -> TaskConfig:
    """Find, load and split ``task``'s entry of ``<algo>.yml``; with ``cls``, also check its keywords.

    This is what ``MACK(policy, "<task>")`` and ``MAGAIL(policy, "<task>")`` read, and ``sb3-magail train``.

    :param algo: ``"mack"`` or ``"magail"``
    :param task: a registered task id (or an entry name of a user's ``path``)
    :param path: a user's YAML file (or folder) instead of the package's (:func:`find_config`)
    :param cls: the class the keywords are for; unknown keywords raise :class:`~sb3_magail.errors.ConfigError`
    """
    hyperparams = load_hyperparams(algo, task, path)
    env, keywords = split_env_keys(hyperparams)
    source = str(find_config(algo, path))
    if cls is not None:
        check_keywords(keywords, cls, f"entry {task!r} of {source}")
    return TaskConfig(algo=algo, task=task, env=env, keywords=keywords, source=source)


def task_config(algo: str):
    """Decorator of an algorithm's ``__init__(self, policy, env, ..., seed=None, verbose=0, ...)``: when ``env`` is a
    task id, the task's entry of ``<algo>.yml`` (:func:`load_task_config`) fills in the keywords the caller did
    not pass (a passed keyword always wins) and ``env`` becomes the entry's VecEnv (its ``n_envs`` games on its
    ``backend``, seeded with ``seed``). A VecEnv keeps the class defaults.

    After ``__init__`` the instance has ``task_keywords`` (what the entry filled in; ``{}`` for a VecEnv) and
    ``_task_budget`` (the entry's ``n_timesteps``, for a ``learn()`` without ``total_timesteps``; else ``None``).
    """

    def decorate(init):
        signature = inspect.signature(init)

        @functools.wraps(init)
        def wrapper(self, *args, **kwargs):
            bound = signature.bind(self, *args, **kwargs)
            env = bound.arguments.get("env")
            taken: dict[str, Any] = {}
            budget = None
            if isinstance(env, str):
                task = get_task(env).task_id
                config = load_task_config(algo, task)
                owner = init.__qualname__.split(".")[0]
                check_keywords(config.keywords, init, f"entry {task!r} of {config.source}", name=owner)
                taken = {k: v for k, v in config.keywords.items() if k not in bound.arguments}
                bound.arguments.update(taken)
                if "policy" not in bound.arguments:
                    bound.arguments["policy"] = config.env.policy
                bound.arguments["env"] = config.env.make_vec_env(task, seed=bound.arguments.get("seed"))
                budget = config.env.n_timesteps
            init(*bound.args, **bound.kwargs)
            self.task_keywords = taken
            self._task_budget = budget
            if isinstance(env, str) and getattr(self, "verbose", 0) >= 1:
                print(f"{type(self).__name__}: task {env!r} uses its {algo}.yml entry: {taken}, budget {budget}")

        return wrapper

    return decorate


__all__ = [
    "ALGOS",
    "CONFIGS_ENV",
    "DEFAULT_BACKEND",
    "DEFAULT_N_ENVS",
    "DEFAULT_POLICY",
    "ENV_KEYS",
    "EnvConfig",
    "TaskConfig",
    "check_keywords",
    "checkout_configs",
    "find_config",
    "load_hyperparams",
    "load_task_config",
    "package_configs",
    "read_config_file",
    "split_env_keys",
    "task_config",
]
