"""PettingZoo parallel games: checking that a factory built one, and reading its :class:`AgentLayout`."""

from __future__ import annotations

import re
from typing import Any

from sb3_magail.envs.layout import AgentLayout
from sb3_magail.envs.tasks import TASKS, TaskSpec


def check_parallel_env(env: Any, source: str) -> None:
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


def default_role(agent: str) -> str:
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
            sigs = signatures.setdefault(default_role(a), [])
            if (o, s) not in sigs:
                sigs.append((o, s))
        names = []
        for a, o, s in zip(agents, obs_spaces, act_spaces):
            prefix = default_role(a)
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


__all__ = ["check_parallel_env", "default_role", "layout_of_game"]
