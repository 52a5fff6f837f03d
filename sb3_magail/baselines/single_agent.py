"""A single-agent Gymnasium view of a multi-agent game: one agent learns, the others follow fixed policies.

The paper's GAIL baseline trains each agent with single-agent GAIL while the other agents play their BC
policies. :class:`SingleAgentView` is that environment: a real ``gymnasium.Env`` (it passes
``gymnasium.utils.env_checker.check_env``) over one PettingZoo parallel game, whose observation and action
spaces are the learning agent's own, whose reward is that agent's true reward (GAIL replaces it; the true
one stays available to SB3's ``Monitor``), and whose episode ends when the game's does.

The fixed agents sample from their policies' action distributions with the view's own ``np_random``, so an
episode is a deterministic function of the seed passed to ``reset`` and the learner's actions.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy

from sb3_magail.envs import AgentLayout, get_task, layout_of_game


def _sample(policy: BasePolicy, obs: np.ndarray, rng: np.random.Generator, deterministic: bool) -> np.ndarray:
    """Actions of an SB3 policy for a batch of observations, sampled with ``rng`` (Discrete or Box)."""
    with th.no_grad():
        dist = policy.get_distribution(th.as_tensor(obs, device=policy.device)).distribution
    if isinstance(dist, th.distributions.Categorical):
        probs = dist.probs.cpu().numpy().astype(np.float64)
        if deterministic:
            return probs.argmax(axis=1)
        u = rng.random((probs.shape[0], 1))
        return np.minimum((probs.cumsum(axis=1) < u).sum(axis=1), probs.shape[1] - 1)
    mean, std = dist.mean.cpu().numpy(), dist.stddev.cpu().numpy()
    return mean if deterministic else mean + std * rng.standard_normal(mean.shape)


class SingleAgentView(gym.Env):
    """One agent's view of a multi-agent PettingZoo game with the other agents' policies fixed.

    :param game_fn: a registered task id or a callable returning a PettingZoo ``ParallelEnv``
    :param agent: the learning agent (id or index)
    :param others: the fixed policies: a mapping from each other agent's id to an SB3 policy acting on that
        agent's own observation, or a multi-agent model with ``agent_policy(agent)`` (e.g. a trained
        :class:`~sb3_magail.baselines.BC`)
    :param env_kwargs: game keywords (for a task id, on top of the task's protocol)
    :param deterministic_others: the fixed agents take their most likely actions instead of sampling
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        game_fn: str | Callable[..., Any],
        agent: str | int,
        others: Any,
        env_kwargs: Mapping[str, Any] | None = None,
        deterministic_others: bool = False,
    ):
        super().__init__()
        kwargs = dict(env_kwargs or {})
        if isinstance(game_fn, str):
            task = get_task(game_fn)
            self.game = task.make_parallel_env(**kwargs)
        elif callable(game_fn):
            task = None
            self.game = game_fn(**kwargs)
        else:
            raise TypeError(f"game_fn must be a task id or a callable building a PettingZoo game, got {game_fn!r}")
        self.layout: AgentLayout = layout_of_game(self.game, task=task)
        self.agent_index = self.layout.agent_index(agent)
        self.agent = self.layout.agent_ids[self.agent_index]
        self.observation_space: spaces.Box = self.layout.observation_spaces[self.agent_index]
        self.action_space: spaces.Space = self.layout.action_spaces[self.agent_index]
        others_ids = [a for a in self.layout.agent_ids if a != self.agent]
        if hasattr(others, "agent_policy"):
            policies = {a: others.agent_policy(a) for a in others_ids}
        elif isinstance(others, Mapping):
            missing = [a for a in others_ids if a not in others]
            if missing:
                raise ValueError(f"no fixed policy given for agents {missing} (the learning agent is {self.agent!r})")
            policies = {a: others[a] for a in others_ids}
        else:
            raise TypeError(
                "others must map every other agent's id to an SB3 policy, or be a model with agent_policy(agent), "
                f"got {type(others).__name__}"
            )
        # agents that share one policy object act in one forward pass
        self._fixed: list[tuple[BasePolicy, list[str]]] = []
        for a, policy in policies.items():
            for entry in self._fixed:
                if entry[0] is policy:
                    entry[1].append(a)
                    break
            else:
                self._fixed.append((policy, [a]))
        self.deterministic_others = deterministic_others
        self._obs: dict[str, np.ndarray] | None = None

    def _own(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.asarray(obs[self.agent], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # the game is reseeded from the view's generator at every reset: episodes depend on `seed` only
        obs, infos = self.game.reset(seed=int(self.np_random.integers(2**31 - 1)), options=options)
        self._obs = obs
        return self._own(obs), dict(infos.get(self.agent, {}))

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        actions = {self.agent: self._game_action(self.agent_index, action)}
        for policy, agents in self._fixed:
            batch = np.stack([np.asarray(self._obs[a], dtype=np.float32) for a in agents])
            acts = _sample(policy, batch, self.np_random, self.deterministic_others)
            for a, act in zip(agents, acts):
                actions[a] = self._game_action(self.layout.agent_index(a), act)
        obs, rewards, terminations, truncations, infos = self.game.step(actions)
        self._obs = obs
        terminated = bool(terminations.get(self.agent, False))
        truncated = bool(truncations.get(self.agent, False)) and not terminated
        if not obs or self.agent not in obs:  # the game removed every agent (or this one)
            terminated = terminated or not truncated
        own = self._own(obs) if self.agent in obs else np.zeros(self.observation_space.shape, dtype=np.float32)
        return own, float(rewards.get(self.agent, 0.0)), terminated, truncated, dict(infos.get(self.agent, {}))

    def _game_action(self, index: int, action: Any):
        space = self.layout.action_spaces[index]
        if isinstance(space, spaces.Discrete):
            return int(np.asarray(action).reshape(()))
        return np.clip(np.asarray(action, dtype=space.dtype).reshape(space.shape), space.low, space.high)

    def close(self) -> None:
        self.game.close()


__all__ = ["SingleAgentView"]
