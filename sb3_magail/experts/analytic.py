"""Analytic (hand-written, learning-free) experts for the two cooperative particle tasks.

Both experts read only the agents' own observations, so they run unchanged on every backend whose
observations match mpe2's (the PettingZoo games and the batched simulator). They are vectorized over the
VecEnv's games: one call maps the padded observation batch ``(n_games * n_agents, d_max)`` to the padded
action batch, with NumPy over games (the only Python loops are over agents and over the controller's
short list of candidate action sequences).

The motion model is mpe2's (``mpe2/_mpe_utils/core.py``, ``World.integrate_state``)::

    p' = p + v * dt                                  # position moves with the *old* velocity
    v' = (1 - damping) * v + (u / mass) * dt         # then damping and the new force act
    u  = accel * e(action),  e in {0, -x, +x, -y, +y} for actions [no_action, left, right, down, up]

with ``dt = 0.1``, ``damping = 0.25``, ``mass = 1``, ``accel = 5`` (mpe2's default sensitivity) and no
speed limit. A discrete action therefore changes one velocity component by ``+-0.5`` and moves the agent
only from the step *after* next: the reward after step ``t`` depends on ``p_{t+1} = p_t + v_t dt``, which
no action at ``t`` can change. The controller (:func:`plan_moves`) is a receding-horizon search over all
``5**H`` discrete action sequences with that model, minimizing the summed per-step cost of the positions
the actions can influence plus a terminal "coast" cost (where the agent would come to rest without further
actions, ``p + v dt / damping``), which is what makes it brake before the target instead of overshooting.
"""

from __future__ import annotations

import itertools
from functools import cached_property

import numpy as np

from sb3_magail.envs import AgentLayout

# mpe2 physics (mpe2/_mpe_utils/core.py World.__init__, Entity.__init__; simple_env.SimpleEnv._set_action)
DT = 0.1
DAMPING = 0.25
MASS = 1.0
ACCEL = 5.0
#: unit force direction of each discrete movement action [no_action, left, right, down, up]
MOVE_DIRECTIONS = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
#: simple_spread: agents of size 0.15 collide when their centres are closer than 0.15 + 0.15
SPREAD_COLLISION_DISTANCE = 0.3


class _ActionSequences:
    """All ``5**horizon`` discrete action sequences and the velocity increments they produce."""

    def __init__(self, horizon: int):
        if horizon < 1:
            raise ValueError(f"the planning horizon must be >= 1, got {horizon}")
        self.horizon = horizon
        seqs = np.array(list(itertools.product(range(len(MOVE_DIRECTIONS)), repeat=horizon)), dtype=np.int64)
        self.first_action = seqs[:, 0]  # (S,)
        # dv_k = (u_k / mass) * dt for every sequence and step: (S, H, 2)
        self.delta_v = MOVE_DIRECTIONS[seqs] * (ACCEL / MASS * DT)


_SEQUENCES: dict[int, _ActionSequences] = {}


def _sequences(horizon: int) -> _ActionSequences:
    if horizon not in _SEQUENCES:
        _SEQUENCES[horizon] = _ActionSequences(horizon)
    return _SEQUENCES[horizon]


def plan_moves(
    position: np.ndarray,
    velocity: np.ndarray,
    target: np.ndarray,
    horizon: int = 3,
    terminal_weight: float = 2.0,
    cost: str = "distance",
    obstacles: np.ndarray | None = None,
    obstacle_radius: float = 0.0,
    obstacle_weight: float = 0.0,
) -> np.ndarray:
    """Best first discrete movement action for a batch of point masses under mpe2's dynamics.

    For every candidate sequence ``a_0..a_{H-1}`` the model rolls out ``p_2..p_{H+1}`` (``p_1`` does not
    depend on the actions) and scores

    .. math::

        J = \\sum_{k=2}^{H+1} c(p_k - g) + w_T\\, c\\!\\left(p_{H+1} + \\tfrac{dt}{\\text{damping}} v_{H+1} - g\\right)
            + w_o \\sum_{k=2}^{H+1} \\sum_j \\max(0, r_o - \\lVert p_k - o_j \\rVert) / r_o

    with ``c`` the distance or squared distance (the task's per-step cost), ``v_{H+1} = (1 - damping) v_H``
    (no action after the horizon), and obstacles ``o_j`` assumed static. Ties go to the lowest action index
    (``no_action`` first), so the plan is deterministic.

    :param position: (B, 2) current positions (any common frame: relative coordinates work)
    :param velocity: (B, 2) current velocities
    :param target: (B, 2) goal positions in the same frame
    :param horizon: length ``H`` of the searched action sequences (``5**H`` candidates)
    :param terminal_weight: ``w_T``, weight of the coast-to-rest cost
    :param cost: ``"distance"`` or ``"squared"``
    :param obstacles: (B, M, 2) positions to keep away from, or ``None``
    :param obstacle_radius: ``r_o``, the clearance wanted from each obstacle
    :param obstacle_weight: ``w_o``, weight of the (linear) clearance violation
    :return: (B,) int64 actions in ``[0, 5)``
    """
    seq = _sequences(horizon)
    p = np.asarray(position, dtype=np.float64)[:, None, :]  # (B, 1, 2)
    v = np.asarray(velocity, dtype=np.float64)[:, None, :]
    g = np.asarray(target, dtype=np.float64)[:, None, :]
    if cost == "distance":

        def c(delta: np.ndarray) -> np.ndarray:
            return np.sqrt(np.sum(delta * delta, axis=-1))
    elif cost == "squared":

        def c(delta: np.ndarray) -> np.ndarray:
            return np.sum(delta * delta, axis=-1)
    else:
        raise ValueError(f"cost must be 'distance' or 'squared', got {cost!r}")
    use_obstacles = obstacles is not None and obstacle_weight > 0 and np.shape(obstacles)[1] > 0
    if use_obstacles:
        obs = np.asarray(obstacles, dtype=np.float64)[:, None, :, :]  # (B, 1, M, 2)

    p = p + v * DT  # p_1: fixed whatever the actions
    total = np.zeros((p.shape[0], len(seq.first_action)))
    for k in range(horizon):
        v = (1.0 - DAMPING) * v + seq.delta_v[None, :, k, :]  # v_{k+1}
        p = p + v * DT  # p_{k+2}
        total += c(p - g)
        if use_obstacles:
            gap = np.sqrt(np.sum((p[:, :, None, :] - obs) ** 2, axis=-1))  # (B, S, M)
            total += obstacle_weight * np.maximum(0.0, obstacle_radius - gap).sum(axis=-1) / obstacle_radius
    rest = p + (1.0 - DAMPING) * v * (DT / DAMPING)  # coast to rest: sum_j (1-d)^j v dt = v dt / d
    total += terminal_weight * c(rest - g)
    return seq.first_action[np.argmin(total, axis=1)]


def assign_targets(agents: np.ndarray, landmarks: np.ndarray, cost: str = "distance") -> np.ndarray:
    """Minimum-cost one-to-one assignment of agents to landmarks, per game, with a deterministic tie-break.

    For up to 6 agents every permutation is scored at once (vectorized over games, exact, the same optimum as
    ``scipy.optimize.linear_sum_assignment``); costs are rounded to 1e-6 and the first permutation in
    lexicographic order wins a tie, so viewers whose float32 reconstructions of the same picture differ in
    the last bits still agree. Larger games fall back to ``linear_sum_assignment`` game by game.

    :param agents: (G, N, 2) agent positions, in a canonical order shared by every viewer
    :param landmarks: (G, N, 2) landmark positions, in the game's order
    :param cost: ``"distance"`` or ``"squared"`` (squared Euclidean distance)
    :return: (G, N) int64: landmark index assigned to each agent
    """
    delta = agents[:, :, None, :] - landmarks[:, None, :, :]
    dist2 = np.sum(delta * delta, axis=-1)  # (G, N_agents, N_landmarks)
    if cost == "distance":
        matrix = np.sqrt(dist2)
    elif cost == "squared":
        matrix = dist2
    else:
        raise ValueError(f"cost must be 'distance' or 'squared', got {cost!r}")
    n_games, n, m = matrix.shape
    if n != m:
        raise ValueError(f"assignment needs as many agents as landmarks, got {n} agents and {m} landmarks")
    if n <= 6:
        perms = _permutations(n)  # (P, N)
        scores = matrix[:, np.arange(n)[None, :], perms].sum(axis=-1)  # (G, P)
        return perms[np.argmin(np.round(scores, 6), axis=1)]
    from scipy.optimize import linear_sum_assignment

    out = np.empty((n_games, n), dtype=np.int64)
    for g in range(n_games):  # only for games with more than 6 agents
        rows, cols = linear_sum_assignment(np.round(matrix[g], 6))
        out[g, rows] = cols
    return out


_PERMUTATIONS: dict[int, np.ndarray] = {}


def _permutations(n: int) -> np.ndarray:
    if n not in _PERMUTATIONS:
        _PERMUTATIONS[n] = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
    return _PERMUTATIONS[n]


def separate_targets(targets: np.ndarray, distance: float, iterations: int = 20) -> np.ndarray:
    """Move targets apart until every pair is at least ``distance`` apart (approximately).

    Each round pushes both members of every too-close pair apart by half the shortfall along the line
    joining them (all pairs at once, so the result does not depend on the agents' order). For two landmarks
    closer than ``distance`` this is the optimum of ``min ||t1 - l1|| + ||t2 - l2||`` subject to
    ``||t1 - t2|| >= distance``: the agents share the detour instead of colliding at every step.

    :param targets: (G, N, 2) one target per agent
    :param distance: wanted minimum separation
    :param iterations: relaxation rounds
    :return: (G, N, 2) adjusted targets
    """
    t = np.array(targets, dtype=np.float64)
    n = t.shape[1]
    off_diagonal = ~np.eye(n, dtype=bool)[None]
    for _ in range(iterations):
        delta = t[:, :, None, :] - t[:, None, :, :]  # (G, N, N, 2): t_i - t_j
        gap = np.sqrt(np.sum(delta * delta, axis=-1))
        short = np.where(off_diagonal, np.maximum(0.0, distance - gap), 0.0)
        if not short.any():
            break
        # coincident targets: push along a fixed axis, with opposite signs for i and j
        sign = np.sign(np.arange(n)[:, None] - np.arange(n)[None, :])[None, :, :, None]
        fallback = np.concatenate([sign, np.zeros_like(sign)], axis=-1) * np.ones_like(delta)
        direction = np.where(gap[..., None] > 1e-9, delta / np.maximum(gap, 1e-9)[..., None], fallback)
        t = t + 0.5 * np.sum(short[..., None] * direction, axis=2)
    return t


class AnalyticExpert:
    """Base class: a stateless policy over a multi-agent VecEnv's padded slots.

    Usable wherever :func:`sb3_magail.evaluation.evaluate` takes a policy: it is callable
    (``obs_batch -> action_batch``) and has SB3's ``predict(obs, state, episode_start, deterministic)``
    returning ``(actions, None)``. The number of games is read from the batch size.

    :param layout: the task's agent layout (any ``n_games``)
    """

    #: short name, recorded in demonstration metadata
    name = "analytic"
    #: the task this expert plays
    task_id = ""

    def __init__(self, layout: AgentLayout):
        self.layout = layout.with_n_games(1)
        self._layouts: dict[int, AgentLayout] = {}
        self._check_layout(self.layout)

    def _check_layout(self, layout: AgentLayout) -> None:
        raise NotImplementedError

    def _layout_for(self, n_slots: int) -> AgentLayout:
        n_agents = self.layout.n_agents
        if n_slots % n_agents:
            raise ValueError(
                f"{type(self).__name__} got {n_slots} observations, not a multiple of the game's {n_agents} agents "
                f"{list(self.layout.agent_ids)}; pass the VecEnv's whole observation batch"
            )
        n_games = n_slots // n_agents
        if n_games not in self._layouts:
            self._layouts[n_games] = self.layout.with_n_games(n_games)
        return self._layouts[n_games]

    def act(self, agent_obs: list[np.ndarray]) -> list[np.ndarray]:
        """Per-agent true observations (each (G, d_i)) -> per-agent actions (each (G,))."""
        raise NotImplementedError

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim != 2:
            raise ValueError(f"expected a (n_slots, obs_dim) observation batch, got shape {obs.shape}")
        layout = self._layout_for(obs.shape[0])
        actions = self.act(layout.agent_observations(obs))
        joint = np.stack([layout.pad_action(i, a) for i, a in enumerate(actions)], axis=1)
        return layout.to_flat(joint)

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """SB3-style ``predict``: the expert is deterministic and stateless, so the extra arguments are ignored."""
        return self(observation), None

    def __repr__(self) -> str:
        return f"{type(self).__name__}(task_id={self.task_id!r}, agents={list(self.layout.agent_ids)})"


class CoopNavExpert(AnalyticExpert):
    """Cooperative navigation (mpe2 ``simple_spread``): every agent solves the same assignment and steers.

    Each agent rebuilds the whole picture from its own observation
    ``[self_vel(2), self_pos(2), landmark_rel_pos(N x 2), other_agent_rel_pos((N-1) x 2), comm((N-1) x 2)]``
    (landmarks in world order; the others in world order without the observer), sorts all agents by absolute
    position (x, then y: an order every agent sees the same way although each lists the others differently),
    solves the agent-to-landmark assignment (:func:`assign_targets`), spreads targets of landmarks closer than
    the collision distance (:func:`separate_targets`) and steers to its own target with :func:`plan_moves`.

    Why: mpe2's reward for agent ``i`` is ``(1 - r) * G + r * L_i`` with ``r = local_ratio = 0.5``, the global
    ``G = -sum_landmarks min_agents distance`` and the local ``L_i = -(number of agents colliding with i)``.
    Covering the landmarks one-to-one maximizes ``G``; a collision costs the pair ``2 r`` per step, more than
    the detour ``(1 - r) * (0.3 - gap)`` of spreading two targets, so close landmarks get spread targets. While
    travelling, the other agents' current positions are soft obstacles (``avoid_weight``), since their
    velocities are not observed.

    The defaults' tuning (squared distances in the assignment, spread targets, soft avoidance):
    ``docs/experts.md``, "How the coop-nav expert was tuned".

    :param layout: the coop-nav layout
    :param horizon: controller horizon (``5**horizon`` candidate sequences)
    :param terminal_weight: controller coast-to-rest weight
    :param assignment_cost: ``"distance"`` or ``"squared"`` distances in the assignment
    :param separation: minimum separation wanted between targets (collision distance plus a margin)
    :param avoid_weight: weight of the clearance violation from other agents (0 disables avoidance)
    :param avoid_radius: clearance wanted from other agents while moving
    """

    name = "analytic-coop-nav"
    task_id = "coop-nav"

    def __init__(
        self,
        layout: AgentLayout,
        horizon: int = 3,
        terminal_weight: float = 2.0,
        assignment_cost: str = "squared",
        separation: float = SPREAD_COLLISION_DISTANCE + 0.02,
        avoid_weight: float = 0.5,
        avoid_radius: float = SPREAD_COLLISION_DISTANCE + 0.05,
    ):
        self.horizon = horizon
        self.terminal_weight = terminal_weight
        self.assignment_cost = assignment_cost
        self.separation = separation
        self.avoid_weight = avoid_weight
        self.avoid_radius = avoid_radius
        super().__init__(layout)

    def _check_layout(self, layout: AgentLayout) -> None:
        n = layout.n_agents
        expected = 6 * n  # 2 + 2 + 2N + 2(N-1) + 2(N-1)
        if set(layout.obs_dims) != {expected} or set(layout.action_dims) != {5}:
            raise ValueError(
                f"CoopNavExpert needs mpe2 simple_spread with full observability: {n} agents with observations of "
                f"size {expected} and Discrete(5) actions, got observation sizes {list(layout.obs_dims)} and action "
                f"sizes {list(layout.action_dims)} (partial-observability options are not supported)"
            )

    @cached_property
    def _n(self) -> int:
        return self.layout.n_agents

    def targets(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each viewer's absolute position and target.

        :param obs: (G, N, 6N) true observations, agents in layout order
        :return: ``(self_pos, target)``, each (G, N, 2)
        """
        n = self._n
        g = obs.shape[0]
        obs = obs.astype(np.float64)
        self_pos = obs[..., 2:4]  # (G, V, 2), V = viewer
        landmarks = self_pos[:, :, None, :] + obs[..., 4 : 4 + 2 * n].reshape(g, n, n, 2)  # (G, V, N, 2)
        others = self_pos[:, :, None, :] + obs[..., 4 + 2 * n : 4 + 2 * n + 2 * (n - 1)].reshape(g, n, n - 1, 2)
        agents = np.concatenate([self_pos[:, :, None, :], others], axis=2)  # (G, V, N, 2): viewer first
        # canonical order of agents: by x, then y (np.lexsort sorts by the last key first)
        order = np.lexsort((agents[..., 1], agents[..., 0]), axis=-1)  # (G, V, N) viewer-list indices
        canon = np.take_along_axis(agents, order[..., None], axis=2)
        flat_canon = canon.reshape(g * n, n, 2)
        flat_landmarks = landmarks.reshape(g * n, n, 2)
        assignment = assign_targets(flat_canon, flat_landmarks, cost=self.assignment_cost)  # (G*V, N)
        targets = np.take_along_axis(flat_landmarks, assignment[..., None], axis=1)  # canonical order
        if self.separation > 0:
            targets = separate_targets(targets, self.separation)
        targets = targets.reshape(g, n, n, 2)
        me = np.argmax(order == 0, axis=-1)  # the viewer's rank in the canonical order
        own = np.take_along_axis(targets, me[..., None, None], axis=2)[:, :, 0, :]  # (G, V, 2)
        return self_pos, own

    def act(self, agent_obs: list[np.ndarray]) -> list[np.ndarray]:
        n = self._n
        obs = np.stack(agent_obs, axis=1)  # (G, N, 6N)
        g = obs.shape[0]
        self_pos, target = self.targets(obs)
        vel = obs[..., 0:2].astype(np.float64)
        obstacles = None
        if self.avoid_weight > 0:
            obstacles = self_pos[:, :, None, :] + obs[..., 4 + 2 * n : 4 + 2 * n + 2 * (n - 1)].reshape(g, n, n - 1, 2)
            obstacles = obstacles.reshape(g * n, n - 1, 2)
        actions = plan_moves(
            self_pos.reshape(g * n, 2),
            vel.reshape(g * n, 2),
            target.reshape(g * n, 2),
            horizon=self.horizon,
            terminal_weight=self.terminal_weight,
            cost="distance",
            obstacles=obstacles,
            obstacle_radius=self.avoid_radius,
            obstacle_weight=self.avoid_weight,
        ).reshape(g, n)
        return [actions[:, i] for i in range(n)]


class CoopCommExpert(AnalyticExpert):
    """Cooperative communication (mpe2 ``simple_speaker_listener``): the speaker names the goal, the listener goes.

    - Speaker: its observation is the goal landmark's colour; mpe2 colours landmark ``k`` with a colour whose
      largest channel is ``k`` (red, green, blue for landmarks 0, 1, 2), so ``argmax`` is the goal's index and
      the speaker says it (``say_k`` sets its communication state to the one-hot of ``k``).
    - Listener: its observation is ``[self_vel(2), landmark_rel_pos(3 x 2), speaker_comm(3)]``; it decodes the
      message by ``argmax`` and steers to that landmark with :func:`plan_moves` on the task's squared-distance
      cost (mpe2's reward is ``-||p_listener - p_goal||^2`` for both agents). The message arrives one step late
      (the speaker's first utterance is visible from the second step on); before that the listener heads for the
      landmarks' centroid, the minimizer of the expected squared distance to a uniformly drawn goal.

    :param layout: the coop-comm layout
    :param horizon: controller horizon
    :param terminal_weight: controller coast-to-rest weight
    """

    name = "analytic-coop-comm"
    task_id = "coop-comm"

    def __init__(self, layout: AgentLayout, horizon: int = 3, terminal_weight: float = 2.0):
        self.horizon = horizon
        self.terminal_weight = terminal_weight
        super().__init__(layout)

    def _check_layout(self, layout: AgentLayout) -> None:
        roles = dict(zip(layout.roles, range(layout.n_agents)))
        if (
            set(roles) != {"speaker", "listener"}
            or layout.obs_dims[roles["speaker"]] != 3
            or layout.obs_dims[roles["listener"]] != 11
            or layout.action_dims[roles["speaker"]] != 3
            or layout.action_dims[roles["listener"]] != 5
        ):
            raise ValueError(
                "CoopCommExpert needs mpe2 simple_speaker_listener: a speaker (obs 3, Discrete(3)) and a listener "
                f"(obs 11, Discrete(5)); got roles {list(layout.roles)}, observation sizes {list(layout.obs_dims)}, "
                f"action sizes {list(layout.action_dims)}"
            )
        self._speaker = roles["speaker"]
        self._listener = roles["listener"]

    def act(self, agent_obs: list[np.ndarray]) -> list[np.ndarray]:
        speaker_obs = agent_obs[self._speaker].astype(np.float64)
        listener_obs = agent_obs[self._listener].astype(np.float64)
        g = speaker_obs.shape[0]
        say = np.argmax(speaker_obs, axis=1)  # goal colour -> goal landmark index

        vel = listener_obs[:, 0:2]
        landmarks = listener_obs[:, 2:8].reshape(g, 3, 2)  # relative to the listener
        comm = listener_obs[:, 8:11]
        heard = np.argmax(comm, axis=1)
        silent = comm.max(axis=1) <= 0.5  # no message yet (first step of an episode)
        target = np.where(silent[:, None], landmarks.mean(axis=1), landmarks[np.arange(g), heard])
        move = plan_moves(
            np.zeros((g, 2)), vel, target, horizon=self.horizon, terminal_weight=self.terminal_weight, cost="squared"
        )
        actions: list[np.ndarray] = [None, None]  # type: ignore[list-item]
        actions[self._speaker] = say
        actions[self._listener] = move
        return actions
