"""Multi-agent environments as parameter-shared SB3 VecEnvs.

>>> from sb3_magail.envs import make_vec_env
>>> venv = make_vec_env("coop-comm", n_envs=4, seed=0)
>>> venv.agent_layout.agent_ids
('speaker_0', 'listener_0')
>>> venv.num_envs  # 4 games x 2 agents, game-major
8
"""

from __future__ import annotations

import functools
import numbers
import re
from collections.abc import Callable
from typing import Any

from sb3_magail.envs.layout import AgentLayout
from sb3_magail.envs.pettingzoo_vec_env import AgentSetError, MultiAgentVecEnv
from sb3_magail.envs.tasks import PARTICLE_TASKS, TASKS, TaskSpec, get_task, register_task

BACKENDS = ("pettingzoo", "batched")


def _check_parallel_env(env: Any, source: str) -> None:
    from pettingzoo import AECEnv, ParallelEnv

    if isinstance(env, AECEnv):
        raise TypeError(
            f"{source} returned an AEC game ({type(env).__name__}); sb3-magail needs a PettingZoo ParallelEnv. "
            "Use the game's parallel_env(...) constructor or pettingzoo.utils.conversions.aec_to_parallel."
        )
    if not isinstance(env, ParallelEnv):
        raise TypeError(
            f"{source} returned {type(env).__name__}, not a PettingZoo ParallelEnv; pass a registered task id "
            f"({', '.join(TASKS)}) or a callable that builds a pettingzoo.ParallelEnv"
        )


def _default_role(agent: str) -> str:
    """``adversary_2`` -> ``adversary``; ids without a numeric suffix are their own role."""
    return re.sub(r"_\d+$", "", agent)


def layout_of_game(
    env: Any, task: TaskSpec | None = None, n_games: int = 1, roles: dict[str, str] | None = None
) -> AgentLayout:
    """The agent layout of a PettingZoo parallel game.

    Roles come from ``roles``, else the task's declaration, else the agent id without its numeric suffix
    (``adversary_2`` -> ``adversary``; if agents of one prefix have different spaces, each space signature
    gets its own role ``prefix[k]``).

    :param env: a PettingZoo ``ParallelEnv``
    :param task: the registered task it was built from, if any
    :param n_games: number of copies
    :param roles: explicit roles, by agent id
    """
    agents = tuple(env.possible_agents)
    obs_spaces = tuple(env.observation_space(a) for a in agents)
    act_spaces = tuple(env.action_space(a) for a in agents)
    if roles is not None:
        unknown = set(roles) - set(agents)
        if unknown:
            raise KeyError(f"roles given for unknown agents {sorted(unknown)}; the game's agents are {list(agents)}")
        agent_roles = tuple(roles.get(a, a) for a in agents)
    elif task is not None:
        agent_roles = tuple(task.role_of(a) for a in agents)
    else:
        # agents with the same id prefix and the same spaces share a role; a prefix whose agents have
        # several space signatures gets one role per signature: "player[0]", "player[1]", ...
        signatures: dict[str, list[tuple]] = {}
        for a, o, s in zip(agents, obs_spaces, act_spaces):
            sigs = signatures.setdefault(_default_role(a), [])
            if (o, s) not in sigs:
                sigs.append((o, s))
        names = []
        for a, o, s in zip(agents, obs_spaces, act_spaces):
            prefix = _default_role(a)
            sigs = signatures[prefix]
            names.append(prefix if len(sigs) == 1 else f"{prefix}[{sigs.index((o, s))}]")
        agent_roles = tuple(names)
    share_groups = None
    if task is not None:
        groups: list[tuple[int, ...]] = []
        grouped_roles = {r for group in task.share_roles for r in group}
        for role_group in task.share_roles:
            members = tuple(i for i, r in enumerate(agent_roles) if r in role_group)
            if members:
                groups.append(members)
        groups.extend((i,) for i, r in enumerate(agent_roles) if r not in grouped_roles)
        share_groups = tuple(sorted(groups))
    return AgentLayout(
        agents,
        agent_roles,
        obs_spaces,
        act_spaces,
        n_games=n_games,
        share_groups=share_groups,
        task_id=task.task_id if task is not None else None,
    )


def _count(value: Any, name: str, meaning: str, minimum: int) -> int:
    """``value`` as a Python int: any integral number (``int``, ``np.int64``, ...) but not a bool or a float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} is {meaning} and must be an integer >= {minimum}, got {value!r}")
    return int(value)


def make_vec_env(
    task_or_env_fn: str | Callable[..., Any],
    n_envs: int = 1,
    seed: int | None = None,
    backend: str = "pettingzoo",
    num_cpus: int = 0,
    roles: dict[str, str] | None = None,
    **env_kwargs: Any,
):
    """Build a multi-agent VecEnv: ``n_envs`` copies of a game, one SB3 slot per (game, agent), game-major.

    :param task_or_env_fn: a registered task id (see :data:`TASKS`; PettingZoo names such as
        ``"simple_spread_v4"`` resolve too) or a callable returning a PettingZoo ``ParallelEnv``
    :param n_envs: number of game copies (the VecEnv has ``n_envs * n_agents`` slots)
    :param seed: seeds game ``g`` with ``seed + g`` at the first reset
    :param backend: ``"pettingzoo"`` (the games themselves) or ``"batched"`` (vectorized particle simulator)
    :param num_cpus: ``> 1`` runs the games in that many subprocesses (PettingZoo backend). The subprocesses
        import the main script again: a script must build such a VecEnv under ``if __name__ == "__main__":``,
        as with SB3's ``SubprocVecEnv``
    :param roles: explicit agent roles for a user-supplied game (default: agent id without numeric suffix)
    :param env_kwargs: keywords for the game's constructor, overriding the task's protocol
    :return: a VecEnv with an ``agent_layout`` attribute (:class:`AgentLayout`)
    """
    n_envs = _count(n_envs, "n_envs", "the number of game copies", minimum=1)
    num_cpus = _count(num_cpus, "num_cpus", "the number of worker processes", minimum=0)
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; expected one of {BACKENDS}")
    task: TaskSpec | None = None
    if isinstance(task_or_env_fn, str):
        task = get_task(task_or_env_fn)
        kwargs = task.env_kwargs(**env_kwargs)
        env_fn = functools.partial(task.make_parallel_env, **env_kwargs)
        source = f"task {task.task_id!r}"
    elif callable(task_or_env_fn):
        kwargs = dict(env_kwargs)
        env_fn = functools.partial(task_or_env_fn, **env_kwargs) if env_kwargs else task_or_env_fn
        source = f"the factory {getattr(task_or_env_fn, '__name__', task_or_env_fn)!r}"
    else:
        raise TypeError(
            f"make_vec_env takes a task id or a callable returning a PettingZoo ParallelEnv, got "
            f"{type(task_or_env_fn).__name__}"
        )

    if backend == "batched":
        if task is None or not task.batched:
            batched = [t for t, s in TASKS.items() if s.batched]
            raise ValueError(f"backend='batched' simulates only the particle tasks {batched}, not {source}")
        from sb3_magail.envs.batched import make_batched_vec_env

        venv = make_batched_vec_env(task, n_envs=n_envs, env_kwargs=kwargs, roles=roles)
    else:
        probe = env_fn()
        _check_parallel_env(probe, source)
        layout = layout_of_game(probe, task=task, n_games=n_envs, roles=roles)
        probe.close()
        venv = MultiAgentVecEnv([env_fn] * n_envs, layout, num_cpus=num_cpus, env_kwargs=kwargs)
    if seed is not None:
        venv.seed(seed)
    return venv


def get_agent_layout(venv: Any) -> AgentLayout:
    """The :class:`AgentLayout` of a multi-agent VecEnv, looking through SB3 VecEnv wrappers.

    Raises ``TypeError`` for a VecEnv that is not a sb3-magail multi-agent VecEnv.
    """
    env = venv
    while env is not None:
        layout = getattr(env, "__dict__", {}).get("agent_layout")
        if isinstance(layout, AgentLayout):
            return layout
        env = getattr(env, "venv", None)
    raise TypeError(
        f"{type(venv).__name__} is not a multi-agent VecEnv (it has no agent_layout); build one with "
        "sb3_magail.envs.make_vec_env(task_or_env_fn, n_envs=...)"
    )


__all__ = [
    "BACKENDS",
    "PARTICLE_TASKS",
    "TASKS",
    "AgentLayout",
    "AgentSetError",
    "MultiAgentVecEnv",
    "TaskSpec",
    "get_agent_layout",
    "get_task",
    "layout_of_game",
    "make_vec_env",
    "register_task",
]
