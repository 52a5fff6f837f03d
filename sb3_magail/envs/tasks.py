"""Registry of the paper's tasks.

Every entry fixes the paper's protocol on top of the library defaults: discrete actions and 50-step
episodes for the particle tasks (mpe2's default is 25 steps, section 4 of ``docs/background.md``), mpe2's
scenario parameters otherwise (navigation keeps ``local_ratio=0.5``). Any keyword given to
:func:`sb3_magail.envs.make_vec_env` overrides the entry's defaults and is recorded in the layout, so
demonstrations and models remember the exact configuration.

Each entry also declares the agents' roles, which agents share a policy by default, and, for two-sided
games, the sides used by the zero-sum discriminator.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from sb3_magail.common.optional import require
from sb3_magail.envs.multiwalker import (
    CALIBRATED_BUMPS,
    HEAVY_PACKAGE_DENSITY,
    LIGHT_PACKAGE_DENSITY,
    multiwalker_parallel_env,
)
from sb3_magail.errors import UnknownNameError


@dataclass(frozen=True)
class TaskSpec:
    """A registered multi-agent task.

    :param task_id: short id, e.g. ``"coop-nav"``
    :param title: the paper's name of the task
    :param env_module: module providing ``parallel_env(**kwargs)`` (``None`` when ``factory`` is given)
    :param default_kwargs: the paper's protocol, passed to the game's constructor
    :param roles: role of each agent, by agent id (agents absent here get their id as role)
    :param share_roles: groups of roles whose agents share one network by default; roles not listed get a
        network of their own
    :param sides: for two-sided games, the roles making up each side (zero-sum discriminator)
    :param extra: the ``sb3-magail`` extra that installs the game
    :param aliases: other ids that resolve to this task (the PettingZoo game's name). There are no
        Gymnasium-style ids (``namespace/Name-v0``): a task is a multi-agent game, not a ``gymnasium.Env``, so
        ``gymnasium.make`` cannot build it; :func:`sb3_magail.envs.make_vec_env` does
    :param factory: a callable building the parallel game, used instead of ``env_module``
    :param batched: whether ``backend="batched"`` simulates this task
    :param game: tasks declaring the same game are variants of one game (same agents and spaces, other terrain
        or physics): demonstrations recorded on one are accepted on another (the paper's multiwalker protocol:
        expert on flat ground, imitation on bumpy ground)
    """

    task_id: str
    title: str
    env_module: str | None
    default_kwargs: Mapping[str, Any]
    roles: Mapping[str, str]
    share_roles: tuple[tuple[str, ...], ...] = ()
    sides: tuple[tuple[str, ...], ...] | None = None
    extra: str | None = None
    aliases: tuple[str, ...] = ()
    factory: Callable[..., Any] | None = field(default=None, compare=False)
    batched: bool = False
    game: str | None = None

    def __post_init__(self) -> None:
        # plain dict copies (picklable, so a game factory built from a spec can go to a subprocess)
        object.__setattr__(self, "default_kwargs", dict(self.default_kwargs))
        object.__setattr__(self, "roles", dict(self.roles))

    def env_kwargs(self, **overrides: Any) -> dict[str, Any]:
        """The entry's default constructor keywords updated with ``overrides``."""
        kwargs = dict(self.default_kwargs)
        kwargs.update(overrides)
        return kwargs

    def make_parallel_env(self, **overrides: Any):
        """Build one PettingZoo parallel game with the task's protocol (plus ``overrides``)."""
        kwargs = self.env_kwargs(**overrides)
        if self.factory is not None:
            return self.factory(**kwargs)
        module = require(self.env_module, self.extra or "core", f"task {self.task_id!r}")  # type: ignore[arg-type]
        return module.parallel_env(**kwargs)

    def role_of(self, agent: str) -> str:
        return self.roles.get(agent, agent)


def _multiwalker(hardcore: bool, density: float, bumps: float = 1.0) -> Callable[..., Any]:
    def factory(**kwargs: Any):
        # the variant's ground and package, unless the caller's game keywords say otherwise
        kwargs = {"hardcore": hardcore, "package_density": density, "bumps": bumps, **kwargs}
        env = multiwalker_parallel_env(**kwargs)
        if not kwargs.get("terminate_on_fall", True):
            # fallen walkers leave the game; keep them as zero-observation, zero-reward slots
            env = require("supersuit", "core", "multiwalker without terminate_on_fall").black_death_v3(env)
        return env

    return factory


_PARTICLE = {"max_cycles": 50, "continuous_actions": False}

_REGISTRY: dict[str, TaskSpec] = {}


def register_task(spec: TaskSpec, overwrite: bool = False) -> TaskSpec:
    """Add a task to the registry (its id and aliases must be new unless ``overwrite``)."""
    names = (spec.task_id, *spec.aliases)
    if not overwrite:
        for name in names:
            if _lookup(name) is not None:
                raise ValueError(f"task id or alias {name!r} is already registered")
    _REGISTRY[spec.task_id] = spec
    return spec


def _lookup(name: str) -> TaskSpec | None:
    if name in _REGISTRY:
        return _REGISTRY[name]
    for spec in _REGISTRY.values():
        if name in spec.aliases:
            return spec
    return None


def get_task(task_id: str) -> TaskSpec:
    """The registered task for an id or alias; an unknown id raises ``KeyError`` listing the known ones."""
    if not isinstance(task_id, str):
        raise TypeError(f"a task id is a string, got {type(task_id).__name__}")
    spec = _lookup(task_id)
    if spec is None:
        # tolerate a version-less or module-qualified PettingZoo name: "mpe2.simple_spread_v4" -> "simple_spread_v4"
        short = re.sub(r"^(mpe2|pettingzoo\.\w+)[./]", "", task_id)
        spec = _lookup(short)
    if spec is None:
        known = ", ".join(sorted(_REGISTRY))
        raise UnknownNameError(
            f"unknown task {task_id!r}; registered tasks are: {known} (or pass a PettingZoo factory)"
        )
    return spec


register_task(
    TaskSpec(
        "coop-nav",
        "Cooperative navigation",
        "mpe2.simple_spread_v4",
        {**_PARTICLE, "N": 3, "local_ratio": 0.5},
        roles={f"agent_{i}": "agent" for i in range(3)},
        share_roles=(("agent",),),
        aliases=("simple_spread_v4", "mpe2/simple_spread_v4"),
        batched=True,
    )
)
register_task(
    TaskSpec(
        "coop-comm",
        "Cooperative communication",
        "mpe2.simple_speaker_listener_v4",
        dict(_PARTICLE),
        roles={"speaker_0": "speaker", "listener_0": "listener"},
        aliases=("simple_speaker_listener_v4", "mpe2/simple_speaker_listener_v4"),
        batched=True,
    )
)
register_task(
    TaskSpec(
        "keep-away",
        "Keep-away",
        "mpe2.simple_push_v3",
        dict(_PARTICLE),
        roles={"adversary_0": "adversary", "agent_0": "agent"},
        sides=(("adversary",), ("agent",)),
        aliases=("simple_push_v3", "mpe2/simple_push_v3"),
        batched=True,
    )
)
register_task(
    TaskSpec(
        "predator-prey",
        "Predator-prey",
        "mpe2.simple_tag_v4",
        {**_PARTICLE, "num_good": 1, "num_adversaries": 3, "num_obstacles": 2},
        roles={"adversary_0": "predator", "adversary_1": "predator", "adversary_2": "predator", "agent_0": "prey"},
        share_roles=(("predator",),),
        sides=(("predator",), ("prey",)),
        aliases=("simple_tag_v4", "mpe2/simple_tag_v4"),
        batched=True,
    )
)


def _multiwalker_task(
    task_id: str, description: str, hardcore: bool, density: float, bumps: float = 1.0, aliases: tuple[str, ...] = ()
) -> TaskSpec:
    """A multiwalker variant: three walkers sharing one policy, episodes ending on a fall (the experiment's game)."""
    return TaskSpec(
        task_id,
        description,
        None,
        {"n_walkers": 3, "max_cycles": 500, "terminate_on_fall": True},
        roles={f"walker_{i}": "walker" for i in range(3)},
        share_roles=(("walker",),),
        extra="sisl",
        factory=_multiwalker(hardcore=hardcore, density=density, bumps=bumps),
        game="multiwalker",
        aliases=aliases,
    )


# the stock PettingZoo game (PettingZoo 1.27/1.28): flat ground, package density 1.0
register_task(
    _multiwalker_task(
        "multiwalker-easy",
        "Multiwalker, flat ground, heavy package (expert setting)",
        hardcore=False,
        density=HEAVY_PACKAGE_DENSITY,
        aliases=("multiwalker_v10",),
    )
)
register_task(
    _multiwalker_task(
        "multiwalker-hard",
        "Multiwalker, obstacle course (stumps, stairs, pits), lighter package (imitation setting)",
        hardcore=True,
        density=LIGHT_PACKAGE_DENSITY,
    )
)
# no obstacles; the flat ground's random slope changes CALIBRATED_BUMPS times PettingZoo's
register_task(
    _multiwalker_task(
        "multiwalker-bumpy",
        "Multiwalker, bumpy ground (calibrated), lighter package (imitation setting)",
        hardcore=False,
        density=LIGHT_PACKAGE_DENSITY,
        bumps=CALIBRATED_BUMPS,
    )
)

#: the registered tasks, by id (read-only view)
TASKS: Mapping[str, TaskSpec] = MappingProxyType(_REGISTRY)
PARTICLE_TASKS: tuple[str, ...] = ("coop-nav", "coop-comm", "keep-away", "predator-prey")
