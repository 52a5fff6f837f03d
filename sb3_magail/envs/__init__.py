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
from collections.abc import Callable
from typing import Any

from sb3_magail.envs.games import check_parallel_env, layout_of_game
from sb3_magail.envs.layout import AgentLayout
from sb3_magail.envs.pettingzoo_vec_env import AgentSetError, MultiAgentVecEnv
from sb3_magail.envs.tasks import PARTICLE_TASKS, TASKS, TaskSpec, get_task, register_task

BACKENDS = ("pettingzoo", "batched")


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
        check_parallel_env(probe, source)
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
