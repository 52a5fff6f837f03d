"""Training MACK on a task's true reward from its ``zoo_configs/mack.yml`` entry (``sb3-magail train-expert``).

The config path (find, load, split the env keys, build the VecEnv) is :mod:`sb3_magail.common.config`; its names
are importable from here too, as they were before it had a module of its own.
"""

from __future__ import annotations

import csv
import os
import time
from collections.abc import Callable
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from sb3_magail.common.config import (
    ALGOS,
    CONFIGS_ENV,
    ENV_KEYS,
    find_config,
    load_hyperparams,
    package_configs,
    split_env_keys,
)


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

    hp = dict(hyperparams) if isinstance(hyperparams, dict) else load_hyperparams("mack", task, hyperparams)
    env, keywords = split_env_keys(hp)
    budget = int(n_timesteps if n_timesteps is not None else env.n_timesteps or 1_000_000)
    venv = env.make_vec_env(task, seed=seed)
    if wrap_env is not None:
        venv = wrap_env(venv)
    model = MACK(env.policy, venv, seed=seed, verbose=verbose, **keywords)
    curve = CurveRecorder(curve_every or max(budget // 50, 1), path=curve_path)
    model.learn(budget, callback=curve)
    return model, curve


__all__ = [
    "ALGOS",
    "CONFIGS_ENV",
    "ENV_KEYS",
    "CurveRecorder",
    "find_config",
    "load_hyperparams",
    "package_configs",
    "train_mack",
]
