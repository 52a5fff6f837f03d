"""Vectorized particle-world physics: mpe2's ``World.step`` for many games at once.

Every operation below is mpe2's (``mpe2/_mpe_utils/core.py`` and ``simple_env.py``), in the same order and in
float64, so a batched world stepped from an mpe2 world's state lands on the same bits (up to the last ulp of
``exp``/``log`` where numpy's vector and scalar paths might differ):

1. ``SimpleEnv._set_action``: discrete move ``a`` -> ``u = e(a) * sensitivity`` with ``e = [0, -x, +x, -y, +y]``
   and sensitivity ``agent.accel`` or 5.0; a non-silent agent's utterance ``c = one_hot(say)``;
2. ``World.apply_action_force``: ``p_force = u + noise`` (``u_noise`` is None in every scenario: noise 0.0);
3. ``World.apply_environment_force``: for colliding pairs, ``penetration = logaddexp(0, -(d - d_min) / k) * k``,
   ``force = contact_force * delta / d * penetration``; mpe2 adds the pair forces to each entity in
   increasing order of the other entity's index, which is the order of the sum here;
4. ``World.integrate_state``: ``pos += vel * dt``; ``vel = vel * (1 - damping)``; ``vel += force / mass * dt``;
   speeds above ``max_speed`` rescaled to it;
5. ``World.update_agent_state``: ``c = 0`` for silent agents, else the utterance.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

#: discrete move -> unit force, ``SimpleEnv._set_action``: [no_action, left, right, down, up]
MOVES = np.array([[0.0, 0.0], [-1.0, 0.0], [+1.0, 0.0], [0.0, -1.0], [0.0, +1.0]])
#: number of discrete moves of a movable agent (``world.dim_p * 2 + 1``)
N_MOVES = 5


@dataclass
class ParticleState:
    """The state of ``n_games`` particle worlds (entities are the agents, then the landmarks, as in mpe2).

    :param pos: positions, (n_games, n_entities, 2) float64
    :param vel: velocities, (n_games, n_entities, 2) float64
    :param comm: agents' communication state ``c``, (n_games, n_agents, dim_c) float64
    :param goal: the scenario's goal landmark index per game (speaker-listener, keep-away), else 0; (n_games,)
    :param steps: world steps taken in the current episode, (n_games,) int64
    """

    pos: np.ndarray
    vel: np.ndarray
    comm: np.ndarray
    goal: np.ndarray
    steps: np.ndarray

    @classmethod
    def zeros(cls, n_games: int, n_entities: int, n_agents: int, dim_c: int) -> ParticleState:
        return cls(
            pos=np.zeros((n_games, n_entities, 2)),
            vel=np.zeros((n_games, n_entities, 2)),
            comm=np.zeros((n_games, n_agents, dim_c)),
            goal=np.zeros(n_games, dtype=np.int64),
            steps=np.zeros(n_games, dtype=np.int64),
        )

    def game(self, g: int) -> ParticleState:
        """A copy of game ``g``'s state as a one-game batch."""
        return ParticleState(**{f.name: getattr(self, f.name)[g : g + 1].copy() for f in fields(self)})

    def take(self, games: np.ndarray) -> ParticleState:
        """A copy of some games' states, as a batch in the order of ``games``."""
        return ParticleState(**{f.name: getattr(self, f.name)[games] for f in fields(self)})

    def assign(self, g: int, one: ParticleState) -> None:
        """Overwrite game ``g`` with a one-game state."""
        for f in fields(self):
            getattr(self, f.name)[g] = getattr(one, f.name)[0]

    def equals(self, other: ParticleState) -> bool:
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))


def _as_index(mask: np.ndarray) -> slice | np.ndarray:
    """Indices of a mask, as a slice when they are contiguous (basic indexing avoids copies)."""
    idx = np.flatnonzero(mask)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[-1] + 1)):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


@dataclass
class WorldSpec:
    """Static properties of a particle world (mpe2 ``World``, ``Agent`` and ``Landmark`` attributes).

    :param n_agents: number of agents (entities ``0 .. n_agents - 1``)
    :param size: radius of every entity, (n_entities,)
    :param movable: whether each entity moves
    :param collide: whether each entity takes part in contacts
    :param silent: whether each agent is silent, (n_agents,)
    :param accel: each agent's action sensitivity (``agent.accel``, or mpe2's default 5.0), (n_agents,)
    :param max_speed: each entity's speed limit (``inf`` for None), (n_entities,)
    :param mass: each entity's mass (mpe2: ``initial_mass`` 1.0), (n_entities,)
    :param dim_c: communication channel size
    :param dt: time step; ``damping``, ``contact_force``, ``contact_margin``: mpe2 ``World`` defaults
    """

    n_agents: int
    size: np.ndarray
    movable: np.ndarray
    collide: np.ndarray
    silent: np.ndarray
    accel: np.ndarray
    max_speed: np.ndarray
    dim_c: int
    mass: np.ndarray | None = None
    dt: float = 0.1
    damping: float = 0.25
    contact_force: float = 1e2
    contact_margin: float = 1e-3
    # derived
    n_entities: int = field(init=False)
    move_force: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.size = np.asarray(self.size, dtype=np.float64)
        self.n_entities = int(self.size.shape[0])
        self.movable = np.asarray(self.movable, dtype=bool)
        self.collide = np.asarray(self.collide, dtype=bool)
        self.silent = np.asarray(self.silent, dtype=bool)
        self.accel = np.asarray(self.accel, dtype=np.float64)
        self.max_speed = np.asarray(self.max_speed, dtype=np.float64)
        self.mass = np.ones(self.n_entities) if self.mass is None else np.asarray(self.mass, dtype=np.float64)
        a = self.n_agents
        # u = e(move) * sensitivity (SimpleEnv._set_action: u[k] = +-1.0, then u *= sensitivity)
        self.move_force = MOVES[None, :, :] * self.accel[:, None, None]  # (n_agents, N_MOVES, 2)
        self._talkers = np.flatnonzero(~self.silent)
        # contacts: rows are movable colliding entities, columns every other colliding entity in index order
        colliders = np.flatnonzero(self.collide)
        rows = colliders[self.movable[colliders]]
        self._contact_rows = rows
        if rows.size and colliders.size > 1:
            self._contact_cols = np.stack([colliders[colliders != r] for r in rows])  # (n_rows, n_cols)
            self._dist_min = self.size[rows][:, None] + self.size[self._contact_cols]  # size_a + size_b
        else:
            self._contact_cols = np.zeros((rows.size, 0), dtype=np.int64)
            self._dist_min = np.zeros((rows.size, 0))
        if self.movable[a:].any():
            raise NotImplementedError("movable landmarks are not simulated (no mpe2 scenario of ours has them)")
        self._moving = _as_index(self.movable)
        moving_idx = np.flatnonzero(self.movable)
        self._mass_m1 = self.mass[moving_idx][:, None]
        self._max_speed_m = self.max_speed[moving_idx]
        self._speed_limited = bool(np.isfinite(self._max_speed_m).any())

    # ----------------------------------------------------------------------------------------------
    def step(self, state: ParticleState, move_ga: np.ndarray, say_ga: np.ndarray) -> None:
        """Advance every game one world step in place (mpe2 ``World.step`` after ``_set_action``).

        :param state: the games' state
        :param move_ga: each agent's discrete move in ``0..4`` (ignored for immovable agents), (n_games, n_agents)
        :param say_ga: each non-silent agent's utterance in ``0..dim_c-1``, (n_games, n_agents)
        """
        n_games = state.pos.shape[0]
        a = self.n_agents
        pos_ge2, vel_ge2 = state.pos, state.vel

        # 1-2. action force u (+ 0.0 noise); only movable agents have one
        force_ga2 = self.move_force[np.arange(a)[None, :], move_ga]  # (G, A, 2)

        # 3. contact forces, summed for each entity over the other entities in index order (mpe2 pair loop)
        rows, cols = self._contact_rows, self._contact_cols
        if cols.shape[1]:
            delta_grc2 = pos_ge2[:, rows, None, :] - pos_ge2[:, cols, :]  # entity_a.p_pos - entity_b.p_pos
            dist_grc = np.sqrt(np.square(delta_grc2[..., 0]) + np.square(delta_grc2[..., 1]))
            k = self.contact_margin
            penetration_grc = np.logaddexp(0, -(dist_grc - self._dist_min) / k) * k
            contact_grc2 = self.contact_force * delta_grc2 / dist_grc[..., None] * penetration_grc[..., None]
            row_force_gr2 = force_ga2[:, rows]
            for j in range(cols.shape[1]):
                row_force_gr2 = contact_grc2[:, :, j] + row_force_gr2
            force_ga2[:, rows] = row_force_gr2

        # 4. integrate movable entities (the movable agents; landmarks never move)
        moving = self._moving
        force_gm2 = force_ga2[:, moving]
        pos_ge2[:, moving] += vel_ge2[:, moving] * self.dt
        vel_gm2 = vel_ge2[:, moving] * (1 - self.damping)
        vel_gm2 += (force_gm2 / self._mass_m1) * self.dt
        if self._speed_limited:
            speed_gm = np.sqrt(np.square(vel_gm2[..., 0]) + np.square(vel_gm2[..., 1]))
            too_fast_gm = speed_gm > self._max_speed_m  # never true for max_speed = inf (None in mpe2)
            if too_fast_gm.any():
                safe_speed_gm = np.where(too_fast_gm, speed_gm, 1.0)
                clipped_gm2 = vel_gm2 / safe_speed_gm[..., None] * self._max_speed_m[..., None]
                vel_gm2 = np.where(too_fast_gm[..., None], clipped_gm2, vel_gm2)
        vel_ge2[:, moving] = vel_gm2

        # 5. communication state: one-hot utterance for talkers, zeros for silent agents
        if self._talkers.size:
            comm_gac = np.zeros((n_games, a, self.dim_c))
            t = self._talkers
            comm_gac[np.arange(n_games)[:, None], t[None, :], say_ga[:, t]] = 1.0
            state.comm[:] = comm_gac
        else:
            state.comm[:] = 0.0
