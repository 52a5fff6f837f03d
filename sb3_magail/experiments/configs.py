"""Hyperparameter resolution of the grid: what each method is trained with, from ``zoo_configs/`` (through
:mod:`sb3_magail.common.config`, the one config path), and how ``--quick`` scales it down (:data:`QUICK`,
:data:`QUICK_ENTRY`). Every cell records the result in its configuration.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Protocol

from sb3_magail.common.config import ALGOS, CONFIGS_ENV, find_config, load_hyperparams, read_config_file
from sb3_magail.errors import UsageError

#: the trainer of MAGAIL's behaviour cloning alone (:attr:`Method.trainer`, a cell configuration's ``trainer``)
MAGAIL_BC = "magail-bc"


class MethodLike(Protocol):
    """What the resolution reads of a method (:class:`~sb3_magail.experiments.grid.Method`)."""

    kind: str
    discriminator: str | None


#: the --quick grid: tasks, demonstration counts, seeds, and how budgets are scaled down
QUICK = {
    "tasks": ("coop-comm", "keep-away"),
    "demos": (100, 200),
    "seeds": (0, 1),
    "experts": ("analytic",),
    "eval_episodes": 50,
    "recovery_episodes": 10,
    # MAGAIL's budgets are the QUICK_ENTRY of zoo_configs/magail.yml; these are the budget keywords of BC and GAIL,
    # whose full-grid budgets are their classes' documented defaults (they have no zoo_configs file)
    "baseline_overrides": {
        "bc": {"n_batches": 1_000},
        "gail": {"total_timesteps": 5_000, "bc_kwargs": {"n_batches": 1_000}},
    },
}

#: the entry of zoo_configs/magail.yml that holds the --quick grid's MAGAIL budgets (not a task: no task reads it)
QUICK_ENTRY = "reproduce-quick"


def zoo_entry(algo: str, task: str) -> dict[str, Any]:
    """``zoo_configs/<algo>.yml``'s entry for ``task``, or ``{}`` when there is no such file or entry (the class
    defaults are then used, and the empty entry is what the cell records)."""

    named = os.environ.get(CONFIGS_ENV)
    if algo not in ALGOS and named and not Path(named).expanduser().is_dir():
        # a single file named by $SB3_MAGAIL_ZOO_CONFIGS replaces the package's mack.yml / magail.yml; the
        # baselines have no package file, so only a folder's own bc.yml / gail.yml is theirs
        return {}
    try:
        return load_hyperparams(algo, task)
    except (FileNotFoundError, KeyError):
        return {}


#: the budget keywords the --quick entry may cap (each replaces a task's value where it is smaller)
QUICK_KEYS = ("n_timesteps", "bc_pretrain_steps", "vf_warmup_updates")


def _whole_numbers(file: Path, where: str, entry: dict) -> dict[str, int]:
    budgets = {}
    for key, value in entry.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 1 or value != int(value):
            raise UsageError(f"{file}: {where}.{key} must be a positive whole number, got {value!r}")
        budgets[key] = int(value)
    return budgets


def quick_magail_budgets(task: str | None = None) -> dict[str, int]:
    """The ``--quick`` grid's MAGAIL budgets: the :data:`QUICK_ENTRY` entry of ``zoo_configs/magail.yml`` (or of the
    file ``$SB3_MAGAIL_ZOO_CONFIGS`` names): ``n_timesteps`` and optionally ``bc_pretrain_steps`` and
    ``vf_warmup_updates``, whole numbers, with optional per-task sub-entries (``coop-comm: {n_timesteps: ...}``) whose
    keys replace the entry's for that ``task``."""

    file = find_config("magail")
    entry = read_config_file(file).get(QUICK_ENTRY)
    expected = (
        "n_timesteps and optionally bc_pretrain_steps and vf_warmup_updates (whole numbers), and per-task entries of "
        "the same keys"
    )
    if not isinstance(entry, dict) or "n_timesteps" not in entry:
        raise UsageError(
            f"{file} needs a {QUICK_ENTRY!r} entry with the --quick grid's MAGAIL budgets: {expected}, got {entry!r}"
        )
    tasks = {k: v for k, v in entry.items() if isinstance(v, dict)}
    unknown = set(entry) - set(tasks) - set(QUICK_KEYS)
    for name, sub in tasks.items():
        unknown |= {f"{name}.{k}" for k in set(sub) - set(QUICK_KEYS)}
    if unknown:
        raise UsageError(f"{file}: {QUICK_ENTRY} has unknown keys {sorted(unknown)}; expected {expected}")
    from sb3_magail.envs import TASKS

    if set(tasks) - set(TASKS):
        raise UsageError(
            f"{file}: {QUICK_ENTRY} has sub-entries for unknown tasks {sorted(set(tasks) - set(TASKS))}; "
            f"expected task ids among {sorted(TASKS)}"
        )
    budgets = _whole_numbers(file, QUICK_ENTRY, {k: v for k, v in entry.items() if k not in tasks})
    if task in tasks:
        budgets.update(_whole_numbers(file, f"{QUICK_ENTRY}.{task}", tasks[task]))
    return budgets


def method_hyperparams(method: MethodLike, task: str, quick: bool) -> dict[str, Any]:
    """The keywords a method (a :class:`~sb3_magail.experiments.grid.Method`) is trained with on a task: its zoo
    entry, scaled down for ``--quick``."""
    if method.kind == "magail":
        hp = zoo_entry("magail", task)
        if not hp:
            raise UsageError(f"zoo_configs/magail.yml has no entry for {task!r}: MAGAIL's budget would be a guess")
        hp["discriminator"] = method.discriminator
        if quick:  # the quick entry's budgets, where they are smaller than the task's (or the class default)
            defaults = _magail_defaults()
            for key, cap in quick_magail_budgets(task).items():
                hp[key] = min(int(float(hp[key] if key in hp else defaults[key])), cap)
        hp["n_timesteps"] = int(float(hp["n_timesteps"]))
        return hp
    hp = {**baseline_defaults(method.kind), **zoo_entry(method.kind, task)}
    if quick:
        hp.update(QUICK["baseline_overrides"].get(method.kind, {}))
    return hp


def _magail_defaults() -> dict[str, Any]:
    import inspect

    from sb3_magail import MAGAIL

    return {k: p.default for k, p in inspect.signature(MAGAIL.__init__).parameters.items() if k in QUICK_KEYS}


def magail_bc_hyperparams(task: str, quick: bool, centralized: MethodLike) -> dict[str, Any]:
    """The keywords of MAGAIL's behaviour cloning alone (the ``magail-bc`` trainer): the ``centralized`` method's
    (:func:`method_hyperparams`) without its adversarial budget ``n_timesteps``, and without ``demonstrations`` (the
    cell gives the first ``n`` episodes itself)."""
    hp = method_hyperparams(centralized, task, quick)
    hp.pop("demonstrations", None)
    hp.pop("n_timesteps")
    return hp


def baseline_defaults(kind: str) -> dict[str, Any]:
    """The documented default budget of a baseline class (recorded, so that a changed default is a changed config)."""
    if kind == "bc":
        from sb3_magail.baselines import DEFAULT_BC_BATCHES

        return {"n_batches": DEFAULT_BC_BATCHES}
    if kind == "gail":
        from sb3_magail.baselines import DEFAULT_BC_BATCHES, DEFAULT_GAIL_TIMESTEPS

        return {"total_timesteps": DEFAULT_GAIL_TIMESTEPS, "bc_kwargs": {"n_batches": DEFAULT_BC_BATCHES}}
    return {}


__all__ = [
    "MAGAIL_BC",
    "QUICK",
    "QUICK_ENTRY",
    "QUICK_KEYS",
    "baseline_defaults",
    "magail_bc_hyperparams",
    "method_hyperparams",
    "quick_magail_budgets",
    "zoo_entry",
]
