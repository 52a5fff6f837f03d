"""Training from the rl-zoo-style hyperparameter files in ``zoo_configs/`` (one source of truth).

``zoo_configs/<algo>.yml`` maps a task id to its hyperparameters: ``backend``, ``n_envs`` (games),
``n_timesteps`` (joint environment steps), ``policy`` and the algorithm's own keywords.
"""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3.common.callbacks import BaseCallback

from sb3_magail.envs import get_task, make_vec_env

#: the repository's zoo_configs folder (the package is used from a checkout or an editable install)
ZOO_CONFIGS = Path(__file__).resolve().parent.parent / "zoo_configs"
_ENV_KEYS = ("backend", "n_envs", "n_timesteps", "policy", "env_kwargs")


def load_hyperparams(algo: str, task: str, path: str | os.PathLike | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` on ``task`` from ``zoo_configs/<algo>.yml`` (or ``path``)."""
    task_id = get_task(task).task_id
    file = Path(path) if path is not None else ZOO_CONFIGS / f"{algo}.yml"
    if not file.exists():
        raise FileNotFoundError(f"no hyperparameter file {file}")
    with open(file) as f:
        table = yaml.safe_load(f) or {}
    if task_id not in table:
        raise KeyError(f"{file} has no entry for task {task_id!r}; it has {sorted(table)}")
    return dict(table[task_id])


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
    hyperparams: dict[str, Any] | None = None,
    verbose: int = 0,
    curve_every: int | None = None,
    curve_path: str | os.PathLike | None = None,
):
    """Train MACK on a task's true reward with its zoo hyperparameters.

    :param task: task id
    :param seed: random seed (environment and networks)
    :param n_timesteps: override the budget (joint environment steps)
    :param hyperparams: override the hyperparameters (default: ``zoo_configs/mack.yml``)
    :param verbose: MACK verbosity
    :param curve_every: record a learning curve every this many steps (default: budget / 50)
    :param curve_path: CSV the curve is written to as it grows
    :return: ``(model, curve)``
    """
    from sb3_magail.mack import MACK

    hp = dict(hyperparams if hyperparams is not None else load_hyperparams("mack", task))
    env_hp = {k: hp.pop(k) for k in _ENV_KEYS if k in hp}
    budget = int(n_timesteps if n_timesteps is not None else env_hp.get("n_timesteps", 1_000_000))
    venv = make_vec_env(
        task,
        n_envs=int(env_hp.get("n_envs", 8)),
        seed=seed,
        backend=env_hp.get("backend", "pettingzoo"),
        **env_hp.get("env_kwargs", {}),
    )
    model = MACK(env_hp.get("policy", "MlpPolicy"), venv, seed=seed, verbose=verbose, **hp)
    curve = CurveRecorder(curve_every or max(budget // 50, 1), path=curve_path)
    model.learn(budget, callback=curve)
    return model, curve
