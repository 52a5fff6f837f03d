"""Collect expert demonstrations from a multi-agent VecEnv."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from sb3_magail.data.demonstrations import (
    DemonstrationMetadata,
    Demonstrations,
    MultiAgentEpisode,
    episode_context,
)
from sb3_magail.envs import get_agent_layout, make_vec_env
from sb3_magail.experts import expert_name as _expert_name
from sb3_magail.policy_adapters import PolicyLike, as_policy_fn


def collect_demonstrations(
    expert: PolicyLike,
    task: str | Callable[..., Any] | VecEnv,
    n_episodes: int,
    seed: int,
    n_envs: int = 10,
    backend: str = "pettingzoo",
    deterministic: bool = False,
    expert_name: str | None = None,
    **env_kwargs: Any,
) -> Demonstrations:
    """Run ``expert`` and record ``n_episodes`` complete episodes, deterministically given ``seed``.

    Records, for every agent, the pre-step observation, the action actually applied (the padded action mapped
    back to the agent's own space by the layout), the true reward, and at each episode's end the final
    observation (``info["terminal_observation"]``, since the VecEnv resets the game automatically). Game
    ``g`` is seeded with ``seed + g`` (``make_vec_env``'s convention) and contributes
    ``(n_episodes + g) // n_games`` episodes; episodes are ordered by the step they ended at, then by game,
    so for fixed-length games (the particle tasks) the first ``n`` episodes of a collection are the same
    whatever ``n_episodes`` was asked for, provided ``n_envs`` divides both.

    :param expert: anything :func:`~sb3_magail.evaluation.evaluate` accepts (an expert from
        :func:`~sb3_magail.experts.make_expert`, an SB3/MACK model, a callable over slots, ``"random"``)
    :param task: a task id, a PettingZoo parallel-game factory (as :func:`~sb3_magail.envs.make_vec_env`), or
        a multi-agent VecEnv (then ``n_envs``, ``backend`` and ``env_kwargs`` are read from it)
    :param n_episodes: number of complete episodes to record
    :param seed: seeds the games (and a random policy)
    :param n_envs: game copies stepped together (capped at ``n_episodes``)
    :param backend: ``"pettingzoo"`` or ``"batched"``
    :param deterministic: passed to a model's ``predict``
    :param expert_name: recorded in the metadata (default: the expert's ``name`` or class name)
    :param env_kwargs: game keywords overriding the task's protocol
    """
    if not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
    own_env = not isinstance(task, VecEnv)
    if own_env:
        venv = make_vec_env(task, n_envs=min(n_envs, n_episodes), seed=seed, backend=backend, **env_kwargs)
    else:
        if env_kwargs:
            raise TypeError("env_kwargs cannot be given with an already built VecEnv")
        venv = task
        venv.seed(seed)
    try:
        layout = get_agent_layout(venv)
        recorded_kwargs = dict(getattr(venv, "env_kwargs", env_kwargs))
        recorded_backend = str(getattr(venv, "backend", backend))
        act = as_policy_fn(expert, layout, deterministic=deterministic, seed=seed)
        episodes = _run(venv, layout, act, n_episodes)
    finally:
        if own_env:
            venv.close()
    metadata = DemonstrationMetadata.from_layout(
        layout,
        env_kwargs=recorded_kwargs,
        backend=recorded_backend,
        expert=expert_name or _expert_name(expert),
        seed=seed,
        n_envs=layout.n_games,
        n_episodes=len(episodes),
    )
    return Demonstrations(episodes, metadata)


def _run(venv: VecEnv, layout, act: Callable[[np.ndarray], np.ndarray], n_episodes: int) -> list[MultiAgentEpisode]:
    n_games, n_agents = layout.n_games, layout.n_agents
    agent_ids = layout.agent_ids
    targets = np.array([(n_episodes + g) // n_games for g in range(n_games)])
    counts = np.zeros(n_games, dtype=int)
    # per agent, one (n_games, ...) array per step since the start of the collection
    obs_hist: list[list[np.ndarray]] = [[] for _ in range(n_agents)]
    act_hist: list[list[np.ndarray]] = [[] for _ in range(n_agents)]
    rew_hist: list[list[np.ndarray]] = [[] for _ in range(n_agents)]
    start = np.zeros(n_games, dtype=int)  # step at which each game's current episode began
    offset = 0  # the histories hold the steps from `offset` on
    finished: list[tuple[int, int, MultiAgentEpisode]] = []  # (end step, game, episode)

    obs = venv.reset()
    step = 0
    while (counts < targets).any():
        actions = np.asarray(act(obs))
        per_agent_obs = layout.agent_observations(obs)
        joint_actions = layout.to_joint(actions)
        for i in range(n_agents):
            obs_hist[i].append(np.array(per_agent_obs[i], dtype=np.float32))
            applied = layout.unpad_action(i, joint_actions[:, i])
            act_hist[i].append(applied.astype(np.int64 if layout.discrete else np.float32))
        obs, rewards, dones, infos = venv.step(actions)
        joint_rewards = layout.to_joint(np.asarray(rewards, dtype=np.float32))
        for i in range(n_agents):
            rew_hist[i].append(joint_rewards[:, i].copy())
        step += 1
        for g in np.flatnonzero(layout.to_joint(np.asarray(dones)).all(axis=1)):
            if counts[g] < targets[g]:
                slots = [layout.slot(g, i) for i in range(n_agents)]
                final = [layout.unpad_observation(i, infos[s]["terminal_observation"]) for i, s in enumerate(slots)]
                truncated = [bool(infos[s].get("TimeLimit.truncated", False)) for s in slots]
                t0, t1 = start[g] - offset, step - offset
                try:
                    episode = MultiAgentEpisode(
                        agent_ids=agent_ids,
                        observations={
                            a: np.concatenate(
                                [np.stack([o[g] for o in obs_hist[i][t0:t1]]), final[i][None].astype(np.float32)]
                            )
                            for i, a in enumerate(agent_ids)
                        },
                        actions={a: np.stack([x[g] for x in act_hist[i][t0:t1]]) for i, a in enumerate(agent_ids)},
                        rewards={a: np.array([r[g] for r in rew_hist[i][t0:t1]]) for i, a in enumerate(agent_ids)},
                        terminal=not any(truncated),
                        info={"game": int(g), "game_episode": int(counts[g])},
                    )
                except ValueError as exc:
                    raise episode_context(len(finished), exc) from exc
                finished.append((step, int(g), episode))
                counts[g] += 1
            start[g] = step
        # forget the steps no running episode needs any more
        drop = int(start.min()) - offset
        if drop > 0:
            for hist in (*obs_hist, *act_hist, *rew_hist):
                del hist[:drop]
            offset += drop
    finished.sort(key=lambda item: (item[0], item[1]))
    return [e for _, _, e in finished]


__all__ = ["collect_demonstrations"]
