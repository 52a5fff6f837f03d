"""Tiny PettingZoo parallel games with known answers, for tests, examples and sanity checks.

- :class:`CoordinationGame`: every step the agents see a random context ``c``; all are rewarded 1 when
  *every* agent plays action ``c`` (optionally heterogeneous: one agent sees the context, the other only
  a noisy hint, so the second must rely on coordination). Optimum: return ``episode_length`` per agent.
- :class:`LeavingAgentGame`: an agent leaves the game mid-episode (to test the agent-set checks).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


class CoordinationGame(ParallelEnv):
    """Contextual coordination game: reward 1 for everyone when all agents play the context's action.

    :param n_agents: number of agents
    :param n_actions: number of actions (and contexts)
    :param episode_length: steps per episode
    :param terminate: end episodes by termination (``True``) instead of truncation at ``episode_length``
    :param continuous: one-dimensional Box actions in [-1, 1] instead of Discrete; the shared reward is then
        ``1 - mean_i |a_i - target(c)|`` with targets evenly spaced in [-1, 1] (optimum 1 per step)
    :param heterogeneous: give agent 0 a larger observation (context plus a constant feature)
    """

    metadata = {"name": "coordination_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        n_agents: int = 2,
        n_actions: int = 3,
        episode_length: int = 10,
        terminate: bool = False,
        continuous: bool = False,
        heterogeneous: bool = False,
    ):
        self.possible_agents = [f"player_{i}" for i in range(n_agents)]
        self.agents: list[str] = []
        self.n_actions = n_actions
        self.episode_length = episode_length
        self.terminate = terminate
        self.continuous = continuous
        self.heterogeneous = heterogeneous
        self.render_mode = None
        self._rng = np.random.default_rng()
        self._obs_dim = {
            a: n_actions + (2 if heterogeneous and i == 0 else 0) for i, a in enumerate(self.possible_agents)
        }
        self._t = 0
        self._context = 0

    def observation_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (self._obs_dim[agent],), np.float32)

    def action_space(self, agent: str) -> spaces.Space:
        if self.continuous:
            return spaces.Box(-1.0, 1.0, (1,), np.float32)
        return spaces.Discrete(self.n_actions)

    def _target(self) -> float:
        return -1.0 + 2.0 * self._context / max(self.n_actions - 1, 1)

    def _observe(self) -> dict[str, np.ndarray]:
        out = {}
        for agent in self.agents:
            obs = np.zeros(self._obs_dim[agent], dtype=np.float32)
            obs[self._context] = 1.0
            if self._obs_dim[agent] > self.n_actions:
                obs[self.n_actions :] = 0.5
            out[agent] = obs
        return out

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self._t = 0
        self._context = int(self._rng.integers(self.n_actions))
        return self._observe(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if self.continuous:
            err = np.mean([abs(float(np.asarray(actions[a]).reshape(-1)[0]) - self._target()) for a in self.agents])
            reward = 1.0 - float(err)
        else:
            reward = float(all(int(actions[a]) == self._context for a in self.agents))
        self._t += 1
        done = self._t >= self.episode_length
        rewards = {a: reward for a in self.agents}
        terms = {a: done and self.terminate for a in self.agents}
        truncs = {a: done and not self.terminate for a in self.agents}
        infos = {a: {} for a in self.agents}
        self._context = int(self._rng.integers(self.n_actions))
        obs = self._observe()
        if done:
            self.agents = []
        return obs, rewards, terms, truncs, infos


class LeavingAgentGame(CoordinationGame):
    """A coordination game whose last agent leaves after ``leave_at`` steps without the episode ending."""

    metadata = {"name": "leaving_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, leave_at: int = 2, **kwargs: Any):
        super().__init__(**kwargs)
        self.leave_at = leave_at

    def step(self, actions: dict[str, Any]):
        obs, rewards, terms, truncs, infos = super().step(actions)
        if self._t == self.leave_at and self.agents:
            gone = self.agents[-1]
            terms[gone] = True
            self.agents = self.agents[:-1]
            obs = {a: o for a, o in obs.items() if a != gone}
        return obs, rewards, terms, truncs, infos
