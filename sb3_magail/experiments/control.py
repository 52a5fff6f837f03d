"""The multiwalker experiment's protocol (the paper's section 5.2), one more task of the grid: demonstrations from
another task's bundled set, deterministic evaluation by failure rate, its own demonstration counts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sb3_magail.envs import get_task
from sb3_magail.errors import InputNotFoundError, UsageError
from sb3_magail.experiments.configs import (
    MAGAIL_BC,
    baseline_defaults,
    magail_bc_hyperparams,
    method_hyperparams,
    zoo_entry,
)

#: the multiwalker experiment's protocol (once also ``benchmarks/multiwalker.py run``'s). The demonstrations are the
#: first ``n`` episodes of the bundled set its zoo_configs/magail.yml entry names (``demonstrations:``,
#: ``multiwalker-easy``), recorded by that task's expert, which the references also evaluate on both grounds.
#: Evaluation is deterministic (the actors' mean actions) and scored by failure rate and team return.
MULTIWALKER = {
    "expert": "ppo",  # the expert protocol: the bundled parameter-shared PPO expert of multiwalker-easy
    "demos": (10,),  # the paper's number of demonstrations
    "eval_episodes": 100,
    "recovery_episodes": 20,
    "eval_backend": "pettingzoo",  # the multiwalker games have no batched simulator
}


def demo_set(task: str) -> str:
    """The bundled demonstration set a multiwalker cell imitates: its zoo_configs/magail.yml entry's
    ``demonstrations`` (a task id whose bundled set is read)."""
    name = zoo_entry("magail", task).get("demonstrations")
    if not isinstance(name, str):
        raise UsageError(
            f"zoo_configs/magail.yml's {task!r} entry needs `demonstrations: <task id>` naming the bundled set the "
            f"multiwalker experiment imitates (multiwalker-easy), got {name!r}"
        )
    return get_task(name).task_id


def bundled_episodes(demo_task: str) -> int:
    """Episodes in a task's bundled demonstration set (read from the file, which loads with allow_pickle=False)."""
    import numpy as np

    from sb3_magail.data.io import bundled_path

    path = bundled_path(demo_task)
    if not path.exists():
        raise InputNotFoundError(f"no bundled demonstrations for {demo_task!r} at {path}")
    with np.load(path, allow_pickle=False) as npz:
        return int(npz["lengths"].shape[0])


def control_configs(
    task: str, methods: Sequence[str], registry: Mapping[str, Any], centralized: Any
) -> tuple[dict, dict]:
    """(evaluation config, {method: train config}) of the multiwalker experiment's cells (:data:`MULTIWALKER`).

    ``bc`` is MAGAIL's own behaviour cloning (``MAGAIL(...).pretrain_bc()``, the centralized cell's model before
    ``learn()``: the same actors, so the paired MAGAIL - BC difference isolates the adversarial stage); ``gail`` gets
    the MAGAIL entry's budget in game steps (``n_timesteps / n_agents`` steps per agent's view) after its class's
    default BC.

    :param registry: the grid's methods by name (:class:`~sb3_magail.experiments.grid.Method`)
    :param centralized: the method whose zoo entry MAGAIL's behaviour cloning alone takes
    """
    source = demo_set(task)
    eval_config = {
        "eval_episodes": MULTIWALKER["eval_episodes"],
        "eval_backend": MULTIWALKER["eval_backend"],
        "eval_deterministic": True,
        "quick": False,
        "demo_set": source,
        "expert_task": source,  # the expert plays (and is evaluated) on its own ground too
    }
    configs = {}
    for name in methods:
        method = registry[name]
        if method.competitive_only or method.cooperative_only:  # magail-bc: here `bc` is MAGAIL's own BC already
            continue
        extra: dict[str, Any] = {}
        if method.kind == "magail":
            hp = method_hyperparams(method, task, quick=False)
            hp.pop("demonstrations", None)  # given to the cell as the first n episodes of `demo_set`
        elif method.kind == "bc":
            hp = magail_bc_hyperparams(task, quick=False, centralized=centralized)  # BC alone: no adversarial stage
            extra["trainer"] = MAGAIL_BC
        elif method.kind == "gail":
            n_timesteps = int(float(zoo_entry("magail", task)["n_timesteps"]))
            own = zoo_entry("gail", task)
            hp = {**baseline_defaults("gail"), "total_timesteps": n_timesteps // len(get_task(task).roles), **own}
        else:
            hp = method_hyperparams(method, task, quick=False)
        configs[name] = {
            **eval_config,
            **extra,
            "hyperparams": hp,
            "recovery_episodes": MULTIWALKER["recovery_episodes"] if method.is_magail else 0,
            "save_model": False,
        }
    return eval_config, configs


__all__ = ["MULTIWALKER", "bundled_episodes", "control_configs", "demo_set"]
