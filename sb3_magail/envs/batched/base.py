"""What every vectorized particle scenario shares (:class:`ParticleScenario`) and the array helpers they use.

The scenarios themselves are in :mod:`sb3_magail.envs.batched.scenarios`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from sb3_magail.envs.batched.core import N_MOVES, ParticleState, WorldSpec
from sb3_magail.envs.batched.streams import GameStreams


def _dist(delta_n2: np.ndarray) -> np.ndarray:
    """``np.sqrt(np.sum(np.square(delta)))`` over the last axis of size 2 (mpe2's distance)."""
    return np.sqrt(np.square(delta_n2[..., 0]) + np.square(delta_n2[..., 1]))


def _min_over(x_gkn: np.ndarray, axis: int) -> np.ndarray:
    """Minimum over a short axis as a chain of ``np.minimum`` (numpy's reduction over a tiny axis is slow)."""
    x = np.moveaxis(x_gkn, axis, 0)
    out = x[0]
    for k in range(1, x.shape[0]):
        out = np.minimum(out, x[k])
    return out


def _count_over(x_gkn: np.ndarray, axis: int) -> np.ndarray:
    """Number of ``True`` over a short axis, float64 (exact small integers)."""
    x = np.moveaxis(x_gkn, axis, 0)
    out = np.zeros(x.shape[1:])
    for k in range(x.shape[0]):
        out = out + x[k]
    return out


def _others(n: int, among: np.ndarray | None = None) -> np.ndarray:
    """For each ``i`` of ``among`` (default ``0..n-1``): the other indices of ``0..n-1`` in order, (len, n - 1)."""
    among = np.arange(n) if among is None else among
    return np.array([[j for j in range(n) if j != i] for i in among], dtype=np.int64).reshape(len(among), n - 1)


class ParticleScenario:
    """Base class: one mpe2 scenario, vectorized over games.

    Subclasses set the agents, the :class:`WorldSpec` and the reset ranges, and implement
    :meth:`observe`, :meth:`agent_rewards` (and :meth:`global_reward` / :meth:`is_terminal` where mpe2 has them).

    :param max_cycles: episode length (``SimpleEnv.max_cycles``)
    """

    #: the mpe2 module this scenario reproduces
    env_module: ClassVar[str]
    #: number of goal landmarks drawn first at reset (``np_random.integers(n)``), 0 for none
    n_goals: int = 0
    #: ``np_random.uniform`` range of agent / landmark initial positions
    agent_range: tuple[float, float] = (-1.0, 1.0)
    landmark_range: tuple[float, float] = (-1.0, 1.0)
    #: ``SimpleEnv.local_ratio`` (only navigation sets it)
    local_ratio: float | None = None

    agent_ids: tuple[str, ...]
    obs_dims: tuple[int, ...]
    action_dims: tuple[int, ...]
    world: WorldSpec

    def __init__(self, max_cycles: int = 25):
        if isinstance(max_cycles, bool) or not isinstance(max_cycles, (int, np.integer)) or max_cycles < 1:
            raise ValueError(f"max_cycles must be a positive integer, got {max_cycles!r}")
        self.max_cycles = int(max_cycles)

    # ----------------------------------------------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return self.world.n_agents

    @property
    def n_landmarks(self) -> int:
        return self.world.n_entities - self.world.n_agents

    @property
    def obs_size(self) -> int:
        """The padded observation size (the largest agent's)."""
        return max(self.obs_dims)

    def _action_dims(self) -> tuple[int, ...]:
        """``SimpleEnv.__init__`` discrete action sizes: 5 moves if movable (else 1), times dim_c if not silent."""
        w = self.world
        dims = []
        for i in range(w.n_agents):
            n = N_MOVES if w.movable[i] else 1
            if not w.silent[i]:
                n *= w.dim_c
            dims.append(n)
        return tuple(dims)

    def new_state(self, n_games: int) -> ParticleState:
        return ParticleState.zeros(n_games, self.world.n_entities, self.n_agents, self.world.dim_c)

    # ----------------------------------------------------------------------------------------------
    def split_actions(self, action_ga: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Discrete actions -> (move, utterance), ``SimpleEnv._execute_world_step``: ``move = a % 5`` and
        ``say = a // 5`` for a movable agent, ``say = a`` for an immovable one."""
        movable = self.world.movable[: self.n_agents]
        move_ga = np.where(movable, action_ga % N_MOVES, 0)
        say_ga = np.where(movable, action_ga // N_MOVES, action_ga)
        return move_ga, say_ga

    def reset(self, state: ParticleState, games: np.ndarray, streams: GameStreams) -> None:
        """``reset_world`` for ``games``, drawing from their streams in mpe2's order (goal, agents, landmarks)."""
        games = np.asarray(games, dtype=np.int64)
        if games.size == 0:
            return
        a, n_lm = self.n_agents, self.n_landmarks
        if self.n_goals:
            state.goal[games] = streams.integers(games, self.n_goals)
        n = games.size
        unit_nk = streams.random(games, 2 * (a + n_lm))
        state.pos[games, :a] = streams.uniform(unit_nk[:, : 2 * a], *self.agent_range).reshape(n, a, 2)
        state.pos[games, a:] = streams.uniform(unit_nk[:, 2 * a :], *self.landmark_range).reshape(n, n_lm, 2)
        state.vel[games] = 0.0
        state.comm[games] = 0.0
        state.steps[games] = 0

    def rewards(self, state: ParticleState) -> np.ndarray:
        """Each agent's reward after a step, ``SimpleEnv._execute_world_step``, (n_games, n_agents) float64."""
        agent_ga = self.agent_rewards(state)
        if self.local_ratio is None:
            return agent_ga
        # reward = global_reward * (1 - local_ratio) + agent_reward * local_ratio
        return self.global_reward(state)[:, None] * (1 - self.local_ratio) + agent_ga * self.local_ratio

    def agent_rewards(self, state: ParticleState) -> np.ndarray:
        raise NotImplementedError

    def global_reward(self, state: ParticleState) -> np.ndarray:
        return np.zeros(state.pos.shape[0])

    def is_terminal(self, state: ParticleState) -> np.ndarray | None:
        """Early success per game (``scenario.is_terminal``), or ``None`` when the scenario never ends early."""
        return None

    def observe(self, state: ParticleState) -> np.ndarray:
        """Every agent's observation, zero-padded: (n_games, n_agents, obs_size) float32."""
        raise NotImplementedError

    # ----------------------------------------------------------------------------------------------
    # mpe2 worlds <-> goals (the rest of the state is positions, velocities and utterances)
    def goal_from_mpe(self, world: Any) -> int:
        return 0

    def goal_to_mpe(self, world: Any, goal: int) -> None:
        return None

    # helpers for observe()
    @staticmethod
    def _rel(pos_ge2: np.ndarray, entities_rk: np.ndarray, rows_r: np.ndarray) -> np.ndarray:
        """``entity.p_pos - agent.p_pos`` for each row agent and its entities, flattened: (G, R, 2 K)."""
        rel_grk2 = pos_ge2[:, entities_rk] - pos_ge2[:, rows_r, None]
        return rel_grk2.reshape(pos_ge2.shape[0], len(rows_r), 2 * entities_rk.shape[1])


__all__ = ["ParticleScenario"]
