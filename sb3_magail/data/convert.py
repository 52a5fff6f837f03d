"""Conversions of demonstrations: per-agent ``imitation`` types (for the baselines) and flat arrays.

``imitation`` is optional (the ``baselines`` extra plus ``pip install --no-deps imitation==1.0.1``) and is
imported only by the functions that return its types. The flat arrays are what the MAGAIL discriminators and
BC pretraining consume: row ``n`` of every agent's arrays is the same joint step, episode-major, time-minor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_magail.common.optional import require
from sb3_magail.data.demonstrations import DemonstrationError, Demonstrations
from sb3_magail.data.transforms import require_actions
from sb3_magail.envs import AgentLayout


def _imitation_types():
    return require("imitation.data.types", "baselines", "converting demonstrations to imitation types")


def _agent_id(demos: Demonstrations, agent: str | int) -> str:
    if isinstance(agent, (int, np.integer)):
        if not 0 <= int(agent) < len(demos.agent_ids):
            raise IndexError(f"agent index {agent} out of range for agents {list(demos.agent_ids)}")
        return demos.agent_ids[int(agent)]
    if agent not in demos.agent_ids:
        raise KeyError(f"unknown agent {agent!r}; the demonstrations' agents are {list(demos.agent_ids)}")
    return agent


def to_imitation_trajectories(demos: Demonstrations, agent: str | int) -> list[Any]:
    """One agent's view of every episode as ``imitation.data.types.TrajectoryWithRew``.

    :param demos: the dataset
    :param agent: agent id or index
    :return: one trajectory per episode: ``obs`` (T + 1, d_i), ``acts`` (T,) or (T, k_i), ``infos=None``,
        ``terminal`` (the episode's flag) and ``rews`` (T,) float32
    """
    require_actions(demos, "converting demonstrations to imitation trajectories")
    types = _imitation_types()
    a = _agent_id(demos, agent)
    return [
        types.TrajectoryWithRew(
            obs=np.array(e.observations[a]),
            acts=np.array(e.actions[a]),
            infos=None,
            terminal=e.terminal,
            rews=np.array(e.rewards[a]),
        )
        for e in demos
    ]


def to_imitation_transitions(demos: Demonstrations, agent: str | int, with_rewards: bool = False) -> Any:
    """One agent's transitions as ``imitation.data.types.Transitions`` (``TransitionsWithRew`` if asked).

    imitation's ``dones`` marks the last transition of an episode that *terminated* (a truncated episode's
    last transition has ``done=False``), as its ``flatten_trajectories`` does.

    :param demos: the dataset
    :param agent: agent id or index
    :param with_rewards: return ``TransitionsWithRew`` including the true rewards
    """
    require_actions(demos, "converting demonstrations to imitation transitions")
    rollout = require("imitation.data.rollout", "baselines", "converting demonstrations to imitation types")
    trajectories = to_imitation_trajectories(demos, agent)
    if with_rewards:
        return rollout.flatten_trajectories_with_rew(trajectories)
    return rollout.flatten_trajectories(trajectories)


@dataclass(frozen=True, eq=False)
class FlatDemonstrations:
    """Every transition of a dataset as flat per-agent arrays; row ``n`` is the same joint step for all agents.

    :param agent_ids: the agents, in layout order
    :param layout: the agents' layout (one game), for padding and one-hot actions
    :param observations: per agent, (N, d_i) float32 observations before each step
    :param actions: per agent, (N,) int64 or (N, k_i) float32 applied actions; ``None`` for an observation-only
        set (then the action views raise a :class:`~sb3_magail.data.DemonstrationError`)
    :param next_observations: per agent, (N, d_i) float32 observations after each step (the final
        observation for an episode's last step)
    :param rewards: per agent, (N,) float32 true rewards
    :param dones: (N,) bool, the episode ended at this step (termination or time limit)
    :param terminals: (N,) bool, the episode ended by termination at this step (no bootstrapping)
    :param episode_index: (N,) int64, the episode each row belongs to
    """

    agent_ids: tuple[str, ...]
    layout: AgentLayout
    observations: dict[str, np.ndarray]
    actions: dict[str, np.ndarray] | None
    next_observations: dict[str, np.ndarray]
    rewards: dict[str, np.ndarray]
    dones: np.ndarray
    terminals: np.ndarray
    episode_index: np.ndarray

    def __len__(self) -> int:
        return int(self.dones.shape[0])

    def joint_observations(self) -> np.ndarray:
        """(N, sum d_i) concatenation of all agents' observations (the centralized discriminator's state)."""
        return np.concatenate([self.observations[a] for a in self.agent_ids], axis=1)

    def joint_next_observations(self) -> np.ndarray:
        """(N, sum d_i) concatenation of all agents' next observations."""
        return np.concatenate([self.next_observations[a] for a in self.agent_ids], axis=1)

    def padded_observations(self) -> np.ndarray:
        """(N, n_agents, d_max) observations zero-padded as in the VecEnv (:meth:`AgentLayout.pad_observation`)."""
        return np.stack([self.layout.pad_observation(i, self.observations[a]) for i, a in enumerate(self.agent_ids)], 1)

    @property
    def has_actions(self) -> bool:
        return self.actions is not None

    def _require_actions(self) -> dict[str, np.ndarray]:
        if self.actions is None:
            raise DemonstrationError(
                "these flattened demonstrations are observation-only (no actions): only observations can be read"
            )
        return self.actions

    def joint_actions(self) -> np.ndarray:
        """(N, n_agents) int64 Discrete actions, or (N, n_agents, k_max) padded Box actions."""
        self._require_actions()
        return np.stack([self.layout.pad_action(i, self.actions[a]) for i, a in enumerate(self.agent_ids)], axis=1)

    def one_hot_actions(self) -> dict[str, np.ndarray]:
        """Per agent, (N, n_i) float32 one-hot Discrete actions (Box actions as they are)."""
        out, actions = {}, self._require_actions()
        for i, a in enumerate(self.agent_ids):
            act = actions[a]
            out[a] = np.eye(self.layout.action_dims[i], dtype=np.float32)[act] if self.layout.discrete else act
        return out

    def joint_one_hot_actions(self) -> np.ndarray:
        """(N, sum n_i) concatenation of every agent's one-hot action (the centralized discriminator's action)."""
        one_hot = self.one_hot_actions()
        return np.concatenate([one_hot[a] for a in self.agent_ids], axis=1)


def to_flat_arrays(demos: Demonstrations) -> FlatDemonstrations:
    """Flatten every transition of every agent (episode-major, time-minor).

    :param demos: the dataset (an observation-only one gives ``actions=None``)
    """
    if len(demos) == 0:
        raise ValueError("cannot flatten an empty demonstration set")
    ids = demos.agent_ids
    obs = {a: np.concatenate([e.observations[a][:-1] for e in demos]) for a in ids}
    next_obs = {a: np.concatenate([e.observations[a][1:] for e in demos]) for a in ids}
    acts = {a: np.concatenate([e.actions[a] for e in demos]) for a in ids} if demos.has_actions else None
    rews = {a: np.concatenate([e.rewards[a] for e in demos]) for a in ids}
    lengths = np.array([e.length for e in demos])
    ends = np.cumsum(lengths) - 1
    dones = np.zeros(int(lengths.sum()), dtype=bool)
    dones[ends] = True
    terminals = np.zeros_like(dones)
    terminals[ends] = np.array([e.terminal for e in demos])
    episode_index = np.repeat(np.arange(len(demos), dtype=np.int64), lengths)
    return FlatDemonstrations(ids, demos.layout(), obs, acts, next_obs, rews, dones, terminals, episode_index)


__all__ = ["FlatDemonstrations", "to_flat_arrays", "to_imitation_trajectories", "to_imitation_transitions"]
