"""Training from the rl-zoo-style hyperparameter files ``zoo_configs/<algo>.yml``.

``zoo_configs/<algo>.yml`` maps a task id to its hyperparameters: ``backend``, ``n_envs`` (games),
``n_timesteps`` (joint environment steps), ``policy`` and the algorithm's own keywords.

Where the files live: the package ships them as data, ``sb3_magail/zoo_configs/<algo>.yml``, read through
:mod:`importlib.resources` so an installed wheel finds them. In a checkout, the top-level ``zoo_configs/`` is the
folder people read and edit and the source of truth; ``make zoo-configs`` copies it into the package and
``tests/test_packaging.py`` fails while the two differ (``zoo_configs/README.md``). A user's own file is passed
as ``path`` (or ``--hyperparams`` on the command line), or for every reader at once with the environment
variable ``SB3_MAGAIL_ZOO_CONFIGS``; :func:`find_config` is the one place that decides which file is read.
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from stable_baselines3.common.callbacks import BaseCallback

from sb3_magail.common.hyperparams import parse_hyperparams
from sb3_magail.envs import get_task, make_vec_env

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

#: environment variable naming a YAML file, or a folder of ``<algo>.yml`` files, read instead of the package's
CONFIGS_ENV = "SB3_MAGAIL_ZOO_CONFIGS"
#: the algorithms that have a hyperparameter file in the package
ALGOS = ("mack", "magail")
_ENV_KEYS = ("backend", "n_envs", "n_timesteps", "policy", "env_kwargs")


def package_configs() -> Traversable:
    """The package's copy of the zoo configs (``sb3_magail/zoo_configs``, package data)."""
    return resources.files("sb3_magail") / "zoo_configs"


def _checkout_configs() -> Path | None:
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
            raise FileNotFoundError(
                f"no hyperparameter file {file} ({source}); expected a YAML file or a folder holding {name}"
            )
        return file
    if algo not in ALGOS:
        raise FileNotFoundError(f"the package has no hyperparameter file for algo {algo!r}; it has {list(ALGOS)}")
    packaged = package_configs() / name
    checkout = _checkout_configs()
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


def load_hyperparams(algo: str, task: str, path: str | os.PathLike | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` on ``task``, from the file :func:`find_config` picks.

    :param algo: ``"mack"`` or ``"magail"``
    :param task: a registered task id or alias
    :param path: a user's YAML file (or a folder holding ``<algo>.yml``) instead of the package's
    :return: a fresh dict of that task's entry, its values read as rl-zoo3 writes them (``lin_0.1`` schedules,
        ``policy_kwargs`` strings; :func:`sb3_magail.common.hyperparams.parse_hyperparams`)
    :raises KeyError: the file has no entry for the task
    """
    task_id = get_task(task).task_id
    file = find_config(algo, path)
    table = yaml.safe_load(file.read_text()) or {}
    if not isinstance(table, dict):
        raise ValueError(f"{file} must map task ids to hyperparameters, got a {type(table).__name__}")
    if task_id not in table:
        raise KeyError(f"{file} has no entry for task {task_id!r}; it has {sorted(table)}")
    return parse_hyperparams(table[task_id])


class CurveRecorder(BaseCallback):
    """Records per-agent mean episode returns every ``every`` joint steps (a learning curve).

    :param every: recording period in joint environment steps
    :param path: CSV file rewritten at every record (``None``: only in memory)
    """

    def __init__(self, every: int, path: str | os.PathLike | None = None):
        super().__init__()
        self.every = every
        self.path = path
        self.rows: list[dict[str, float]] = []
        self._next = every
        self._start = time.time()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            row: dict[str, float] = {"timesteps": self.num_timesteps, "seconds": round(time.time() - self._start, 1)}
            for agent, returns in self.model._agent_ep_info.items():
                if returns:
                    row[agent] = round(float(sum(returns) / len(returns)), 3)
            self.rows.append(row)
            if self.path is not None:  # keep the curve on disk while a long run goes on
                self.write_csv(self.path)
        return True

    def write_csv(self, path: str | os.PathLike) -> None:
        keys: list[str] = []
        for row in self.rows:
            keys += [k for k in row if k not in keys]
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=keys)
            writer.writeheader()
            writer.writerows(self.rows)


def train_mack(
    task: str,
    seed: int = 0,
    n_timesteps: int | None = None,
    hyperparams: dict[str, Any] | str | os.PathLike | None = None,
    verbose: int = 0,
    curve_every: int | None = None,
    curve_path: str | os.PathLike | None = None,
    wrap_env: Callable[[Any], Any] | None = None,
):
    """Train MACK on a task's true reward with its zoo hyperparameters.

    :param task: task id
    :param seed: random seed (environment and networks)
    :param n_timesteps: override the budget (joint environment steps)
    :param hyperparams: the hyperparameters, or a YAML file (or folder) to read them from (default: the
        task's entry in ``zoo_configs/mack.yml``, see :func:`find_config`)
    :param verbose: MACK verbosity
    :param curve_every: record a learning curve every this many steps (default: budget / 50)
    :param curve_path: CSV the curve is written to as it grows
    :param wrap_env: applied to the task's VecEnv before MACK sees it (an SB3 ``VecEnvWrapper``, e.g. one that
        changes the reward for a study); ``None``: the true reward
    :return: ``(model, curve)``
    """
    from sb3_magail.mack import MACK

    if isinstance(hyperparams, dict):
        hp = dict(hyperparams)
    else:
        hp = load_hyperparams("mack", task, hyperparams)
    env_hp = {k: hp.pop(k) for k in _ENV_KEYS if k in hp}
    budget = int(n_timesteps if n_timesteps is not None else env_hp.get("n_timesteps", 1_000_000))
    venv = make_vec_env(
        task,
        n_envs=int(env_hp.get("n_envs", 8)),
        seed=seed,
        backend=env_hp.get("backend", "pettingzoo"),
        **env_hp.get("env_kwargs", {}),
    )
    if wrap_env is not None:
        venv = wrap_env(venv)
    model = MACK(env_hp.get("policy", "MlpPolicy"), venv, seed=seed, verbose=verbose, **hp)
    curve = CurveRecorder(curve_every or max(budget // 50, 1), path=curve_path)
    model.learn(budget, callback=curve)
    return model, curve
