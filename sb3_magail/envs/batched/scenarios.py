"""The four particle scenarios of the paper, vectorized over games: resets, observations, rewards, ends.

Each class mirrors one mpe2 scenario file (``mpe2/<name>/<name>.py``: ``make_world``, ``reset_world``,
``observation``, ``reward``, ``global_reward``, ``is_terminal``) with mpe2's arithmetic in mpe2's order, in
float64; observations are cast to float32 at the end as ``SimpleEnv.observe`` does. Only the
full-observability configurations are simulated (mpe2's defaults); the partial-observability, curriculum,
benchmark and continuous-action options are rejected by :func:`make_scenario` with a ValueError.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

import numpy as np

from sb3_magail.envs.batched.base import ParticleScenario, _count_over, _dist, _min_over, _others
from sb3_magail.envs.batched.core import ParticleState, WorldSpec


# ==================================================================================================
class SimpleSpread(ParticleScenario):
    """Cooperative navigation, ``mpe2.simple_spread_v4``: N agents (size 0.15, silent), N landmarks.

    Observation ``[self_vel, self_pos, landmark_rel x N, other_rel x (N-1), other_comm x (N-1)]`` (comm is
    dim_c=2 zeros: the agents are silent). Reward ``global * (1 - local_ratio) + local * local_ratio`` with
    ``global = -sum_l min_a |a - l|`` and ``local = -#collisions`` (``|a - b| < 0.3``).

    :param N: number of agents and landmarks
    :param local_ratio: weight of the local (collision) reward
    :param terminate_on_success: end when every landmark has an agent within 0.1
    :param max_cycles: episode length
    """

    env_module = "mpe2.simple_spread_v4"
    CAPTURE_RADIUS = 0.1

    def __init__(self, N: int = 3, local_ratio: float = 0.5, terminate_on_success: bool = False, max_cycles: int = 25):
        super().__init__(max_cycles)
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise ValueError(f"N must be a positive integer, got {N!r}")
        if not 0.0 <= float(local_ratio) <= 1.0:
            raise ValueError(f"local_ratio is a proportion and must be in [0, 1], got {local_ratio!r}")
        n = int(N)
        self.local_ratio = float(local_ratio)
        self.terminate_on_success = bool(terminate_on_success)
        self.agent_ids = tuple(f"agent_{i}" for i in range(n))
        self.world = WorldSpec(
            n_agents=n,
            size=[0.15] * n + [0.05] * n,
            movable=[True] * n + [False] * n,
            collide=[True] * n + [False] * n,
            silent=[True] * n,
            accel=[5.0] * n,
            max_speed=[np.inf] * (2 * n),
            dim_c=2,
        )
        self.obs_dims = (4 + 2 * n + 2 * (n - 1) + 2 * (n - 1),) * n
        self.action_dims = self._action_dims()
        self._others_a = _others(n)
        self._landmarks_a = np.tile(np.arange(n, 2 * n), (n, 1))

    def _min_landmark_dist(self, state: ParticleState) -> np.ndarray:
        n = self.n_agents
        pos_ge2 = state.pos
        dist_gal = _dist(pos_ge2[:, :n, None] - pos_ge2[:, None, n:])  # a.p_pos - lm.p_pos
        return _min_over(dist_gal, axis=1)  # min(dists) over agents, (G, L)

    def global_reward(self, state: ParticleState) -> np.ndarray:
        # rew = 0; for lm: rew -= min(dists)
        min_gl = self._min_landmark_dist(state)
        rew_g = np.zeros(min_gl.shape[0])
        for lm in range(min_gl.shape[1]):
            rew_g = rew_g - min_gl[:, lm]
        return rew_g

    def agent_rewards(self, state: ParticleState) -> np.ndarray:
        # rew -= 1.0 * (is_collision(a, agent) and a != agent), is_collision: |a - b| < size_a + size_b
        n = self.n_agents
        pos_ga2 = state.pos[:, :n]
        size = self.world.size[:n]
        hit_gaa = _dist(pos_ga2[:, :, None] - pos_ga2[:, None, :]) < (size[:, None] + size[None, :])
        hit_gaa &= ~np.eye(n, dtype=bool)
        return -_count_over(hit_gaa, axis=2)

    def is_terminal(self, state: ParticleState) -> np.ndarray | None:
        if not self.terminate_on_success:
            return None
        return (self._min_landmark_dist(state) < self.CAPTURE_RADIUS).all(axis=1)

    def observe(self, state: ParticleState) -> np.ndarray:
        n, dc = self.n_agents, self.world.dim_c
        g = state.pos.shape[0]
        rows = np.arange(n)
        obs = np.empty((g, n, self.obs_size), dtype=np.float32)
        obs[:, :, 0:2] = state.vel[:, :n]
        obs[:, :, 2:4] = state.pos[:, :n]
        k = 4 + 2 * n
        obs[:, :, 4:k] = self._rel(state.pos, self._landmarks_a, rows)
        obs[:, :, k : k + 2 * (n - 1)] = self._rel(state.pos, self._others_a, rows)
        obs[:, :, k + 2 * (n - 1) :] = state.comm[:, self._others_a].reshape(g, n, dc * (n - 1))
        return obs


# ==================================================================================================
class SimpleSpeakerListener(ParticleScenario):
    """Cooperative communication, ``mpe2.simple_speaker_listener_v4``: an immovable speaker and a silent listener.

    Reset: goal landmark ``integers(3)``, then positions ``uniform(-1, 1)``. Speaker observation: the goal's
    colour (3); listener: ``[self_vel, landmark_rel x 3, speaker_comm (3)]`` (11). Both agents are rewarded
    ``-|listener - goal|^2``. The speaker's Discrete(3) action is its one-hot utterance (dim_c=3).

    :param max_cycles: episode length
    """

    env_module = "mpe2.simple_speaker_listener_v4"
    n_goals = 3
    #: landmark colours (``reset_world``); the speaker observes the goal's
    LANDMARK_COLORS = np.array([[0.65, 0.15, 0.15], [0.15, 0.65, 0.15], [0.15, 0.15, 0.65]])

    def __init__(self, max_cycles: int = 25):
        super().__init__(max_cycles)
        self.agent_ids = ("speaker_0", "listener_0")
        self.world = WorldSpec(
            n_agents=2,
            size=[0.075, 0.075, 0.04, 0.04, 0.04],
            movable=[False, True, False, False, False],
            collide=[False] * 5,
            silent=[False, True],
            accel=[5.0, 5.0],
            max_speed=[np.inf] * 5,
            dim_c=3,
        )
        self.obs_dims = (3, 11)
        self.action_dims = self._action_dims()

    def _goal_pos(self, state: ParticleState) -> np.ndarray:
        return state.pos[np.arange(state.pos.shape[0]), 2 + state.goal]

    def agent_rewards(self, state: ParticleState) -> np.ndarray:
        # dist2 = sum(square(goal_a.p_pos - goal_b.p_pos)) (listener - goal landmark); reward -dist2 for both
        delta_g2 = state.pos[:, 1] - self._goal_pos(state)
        rew_g = -(np.square(delta_g2[:, 0]) + np.square(delta_g2[:, 1]))
        return np.repeat(rew_g[:, None], 2, axis=1)

    def observe(self, state: ParticleState) -> np.ndarray:
        g = state.pos.shape[0]
        obs = np.zeros((g, 2, 11), dtype=np.float32)
        obs[:, 0, 0:3] = self.LANDMARK_COLORS[state.goal]  # speaker: goal_b.color
        obs[:, 1, 0:2] = state.vel[:, 1]  # listener: [p_vel, landmark_rel x 3, speaker c]
        obs[:, 1, 2:8] = (state.pos[:, 2:5] - state.pos[:, 1:2]).reshape(g, 6)
        obs[:, 1, 8:11] = state.comm[:, 0]
        return obs

    def goal_from_mpe(self, world: Any) -> int:
        return next(i for i, lm in enumerate(world.landmarks) if lm is world.agents[0].goal_b)

    def goal_to_mpe(self, world: Any, goal: int) -> None:
        speaker, listener = world.agents
        for agent in world.agents:
            agent.goal_a = None
            agent.goal_b = None
        speaker.goal_a = listener
        speaker.goal_b = world.landmarks[goal]
        listener.color = speaker.goal_b.color + np.array([0.45, 0.45, 0.45])


# ==================================================================================================
class SimplePush(ParticleScenario):
    """Keep-away, ``mpe2.simple_push_v3``: adversary_0 and agent_0 (size 0.05, colliding), 2 landmarks.

    Reset: goal ``integers(2)`` then positions ``uniform(-1, 1)``. Agent observation ``[self_vel, goal_rel,
    own colour (3, encodes the goal), landmark_rel x 2, landmark colours x 2, adversary_rel]`` (19); adversary
    ``[self_vel, landmark_rel x 2, agent_rel]`` (8). Rewards: agent ``-|agent - goal|``; adversary
    ``min_good |good - goal| - |goal - adversary|``.

    :param max_cycles: episode length
    """

    env_module = "mpe2.simple_push_v3"
    n_goals = 2

    def __init__(self, max_cycles: int = 25):
        super().__init__(max_cycles)
        self.agent_ids = ("adversary_0", "agent_0")
        self.world = WorldSpec(
            n_agents=2,
            size=[0.05] * 4,
            movable=[True, True, False, False],
            collide=[True, True, False, False],
            silent=[True, True],
            accel=[5.0, 5.0],
            max_speed=[np.inf] * 4,
            dim_c=2,
        )
        self.obs_dims = (8, 19)
        self.action_dims = self._action_dims()
        # reset_world: landmark.color = [0.1] * 3 with color[i + 1] += 0.8; agent colour 0.25 + 0.5 at goal + 1
        lm_colors = np.full((2, 3), 0.1)
        agent_colors = np.full((2, 3), 0.25)
        for i in range(2):
            lm_colors[i, i + 1] += 0.8
            agent_colors[i, i + 1] += 0.5
        self.landmark_colors = lm_colors
        self.agent_colors = agent_colors  # by goal index

    def _goal_pos(self, state: ParticleState) -> np.ndarray:
        return state.pos[np.arange(state.pos.shape[0]), 2 + state.goal]

    def agent_rewards(self, state: ParticleState) -> np.ndarray:
        goal_g2 = self._goal_pos(state)
        agent_dist_g = _dist(state.pos[:, 1] - goal_g2)  # a.p_pos - a.goal_a.p_pos
        adversary_g = agent_dist_g - _dist(goal_g2 - state.pos[:, 0])  # pos_rew - neg_rew
        return np.stack([adversary_g, -agent_dist_g], axis=1)

    def observe(self, state: ParticleState) -> np.ndarray:
        g = state.pos.shape[0]
        pos = state.pos
        obs = np.zeros((g, 2, 19), dtype=np.float32)
        # adversary: [p_vel, landmark_rel x 2, other_rel]
        obs[:, 0, 0:2] = state.vel[:, 0]
        obs[:, 0, 2:6] = (pos[:, 2:4] - pos[:, 0:1]).reshape(g, 4)
        obs[:, 0, 6:8] = pos[:, 1] - pos[:, 0]
        # agent: [p_vel, goal_rel, color, landmark_rel x 2, landmark colors x 2, other_rel]
        obs[:, 1, 0:2] = state.vel[:, 1]
        obs[:, 1, 2:4] = self._goal_pos(state) - pos[:, 1]
        obs[:, 1, 4:7] = self.agent_colors[state.goal]
        obs[:, 1, 7:11] = (pos[:, 2:4] - pos[:, 1:2]).reshape(g, 4)
        obs[:, 1, 11:17] = self.landmark_colors.reshape(6)
        obs[:, 1, 17:19] = pos[:, 0] - pos[:, 1]
        return obs

    def goal_from_mpe(self, world: Any) -> int:
        return next(i for i, lm in enumerate(world.landmarks) if lm is world.agents[0].goal_a)

    def goal_to_mpe(self, world: Any, goal: int) -> None:
        for i, lm in enumerate(world.landmarks):
            lm.color = self.landmark_colors[i].copy()
            lm.index = i
        for agent in world.agents:
            agent.goal_a = world.landmarks[goal]
            agent.color = np.array([0.75, 0.25, 0.25]) if agent.adversary else self.agent_colors[goal].copy()


# ==================================================================================================
class SimpleTag(ParticleScenario):
    """Predator-prey, ``mpe2.simple_tag_v4``: adversaries (size 0.075, accel 3, max speed 1), good agents
    (size 0.05, accel 4, max speed 1.3), obstacles (size 0.2, colliding, immovable).

    Reset: agents ``uniform(-1, 1)``, obstacles ``uniform(-0.9, 0.9)``. Observation ``[self_vel, self_pos,
    obstacle_rel x L, other_rel x (A-1), other good agents' vel]``. Rewards (mpe2 defaults, no shaping): every
    adversary gets +10 per (good, adversary) collision in the game; a good agent -10 per adversary touching it
    and ``-sum_p bound(|x_p|)`` with ``bound(x) = 0`` below 0.9, ``10 (x - 0.9)`` below 1,
    ``min(exp(2 x - 2), 10)`` beyond.

    :param num_good: number of good agents (prey)
    :param num_adversaries: number of adversaries (predators)
    :param num_obstacles: number of obstacles
    :param terminate_on_success: end when every good agent touches an adversary
    :param max_cycles: episode length
    """

    env_module = "mpe2.simple_tag_v4"
    landmark_range = (-0.9, 0.9)

    def __init__(
        self,
        num_good: int = 1,
        num_adversaries: int = 3,
        num_obstacles: int = 2,
        terminate_on_success: bool = False,
        max_cycles: int = 25,
    ):
        super().__init__(max_cycles)
        for name, value, low in (("num_good", num_good, 1), ("num_adversaries", num_adversaries, 1)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if isinstance(num_obstacles, bool) or not isinstance(num_obstacles, (int, np.integer)) or num_obstacles < 0:
            raise ValueError(f"num_obstacles must be an integer >= 0, got {num_obstacles!r}")
        n_adv, n_good, n_obs = int(num_adversaries), int(num_good), int(num_obstacles)
        a = n_adv + n_good
        self.n_adversaries, self.n_good = n_adv, n_good
        self.terminate_on_success = bool(terminate_on_success)
        self.agent_ids = tuple(f"adversary_{i}" for i in range(n_adv)) + tuple(f"agent_{i}" for i in range(n_good))
        self.world = WorldSpec(
            n_agents=a,
            size=[0.075] * n_adv + [0.05] * n_good + [0.2] * n_obs,
            movable=[True] * a + [False] * n_obs,
            collide=[True] * (a + n_obs),
            silent=[True] * a,
            accel=[3.0] * n_adv + [4.0] * n_good,
            max_speed=[1.0] * n_adv + [1.3] * n_good + [np.inf] * n_obs,
            dim_c=2,
        )
        base = 4 + 2 * n_obs + 2 * (a - 1)
        self.obs_dims = (base + 2 * n_good,) * n_adv + (base + 2 * (n_good - 1),) * n_good
        self.action_dims = self._action_dims()
        self._adv = np.arange(n_adv)
        self._good = np.arange(n_adv, a)
        self._obstacles = np.arange(a, a + n_obs)
        # (rows, others, obstacles, good agents whose velocity is observed) per role
        self._groups = []
        for rows in (self._adv, self._good):
            others = _others(a, rows)
            goods = np.array([[j for j in self._good if j != i] for i in rows], dtype=np.int64)
            goods = goods.reshape(len(rows), -1)
            self._groups.append((rows, others, np.tile(self._obstacles, (len(rows), 1)), goods))
        self._hit_dist = self.world.size[self._good][:, None] + self.world.size[self._adv][None, :]

    def _collisions(self, state: ParticleState) -> np.ndarray:
        """is_collision(good, adversary) for every pair: (G, n_good, n_adv) bool."""
        pos = state.pos
        return _dist(pos[:, self._good, None] - pos[:, None, self._adv]) < self._hit_dist

    def agent_rewards(self, state: ParticleState) -> np.ndarray:
        hit_gpa = self._collisions(state)
        n_games = hit_gpa.shape[0]
        rew_ga = np.empty((n_games, self.n_agents))
        # adversary_reward: rew += 10 for every (good, adversary) collision, the same for every adversary
        hits_gp = _count_over(hit_gpa, axis=2)
        rew_ga[:, self._adv] = (10.0 * _count_over(hits_gp, axis=1))[:, None]
        # agent_reward: rew -= 10 per adversary touching the agent, then rew -= bound(|x_p|) for p = 0, 1
        rew_gp = -10.0 * hits_gp
        x_gp2 = np.abs(state.pos[:, self._good])
        exp_gp2 = np.exp(np.minimum(2 * x_gp2 - 2, 50.0))  # min(exp(2x - 2), 10); the clamp avoids overflow only
        bound_gp2 = np.where(x_gp2 < 0.9, 0.0, np.where(x_gp2 < 1.0, (x_gp2 - 0.9) * 10, np.minimum(exp_gp2, 10)))
        rew_gp = rew_gp - bound_gp2[..., 0]
        rew_gp = rew_gp - bound_gp2[..., 1]
        rew_ga[:, self._good] = rew_gp
        return rew_ga

    def is_terminal(self, state: ParticleState) -> np.ndarray | None:
        if not self.terminate_on_success:
            return None
        return self._collisions(state).any(axis=2).all(axis=1)

    def observe(self, state: ParticleState) -> np.ndarray:
        g = state.pos.shape[0]
        pos, vel = state.pos, state.vel
        obs = np.zeros((g, self.n_agents, self.obs_size), dtype=np.float32)
        for rows, others, obstacles, goods in self._groups:
            r = len(rows)
            k = 4 + 2 * obstacles.shape[1]
            m = k + 2 * others.shape[1]
            obs[:, rows, 0:2] = vel[:, rows]
            obs[:, rows, 2:4] = pos[:, rows]
            obs[:, rows, 4:k] = self._rel(pos, obstacles, rows)
            obs[:, rows, k:m] = self._rel(pos, others, rows)
            obs[:, rows, m : m + 2 * goods.shape[1]] = vel[:, goods].reshape(g, r, 2 * goods.shape[1])
        return obs


#: mpe2 module -> scenario class
SCENARIOS: dict[str, type[ParticleScenario]] = {
    cls.env_module: cls for cls in (SimpleSpread, SimpleSpeakerListener, SimplePush, SimpleTag)
}

# keywords every mpe2 particle env takes, and the only values the batched simulator implements
_FIXED_DEFAULTS: dict[str, Any] = {"continuous_actions": False, "render_mode": None, "benchmark_data": False}
_PARTIAL_OBS = {"num_agent_neighbors": None, "num_landmark_neighbors": None, "radius": None}
_UNSUPPORTED: dict[str, dict[str, Any]] = {
    "mpe2.simple_spread_v4": {**_FIXED_DEFAULTS, **_PARTIAL_OBS, "curriculum": False},
    "mpe2.simple_speaker_listener_v4": dict(_FIXED_DEFAULTS),
    "mpe2.simple_push_v3": {**_FIXED_DEFAULTS, **_PARTIAL_OBS},
    "mpe2.simple_tag_v4": {**_FIXED_DEFAULTS, **_PARTIAL_OBS, "curriculum": False},
}
# keywords that only change rendering, or nothing under full observability
_IGNORED = {"dynamic_rescaling": (True, False), "knn_mode": ("compact", "masked")}
_IGNORED_BY_MODULE = {
    "mpe2.simple_spread_v4": ("dynamic_rescaling", "knn_mode"),
    "mpe2.simple_speaker_listener_v4": ("dynamic_rescaling",),
    "mpe2.simple_push_v3": ("dynamic_rescaling", "knn_mode"),
    "mpe2.simple_tag_v4": ("dynamic_rescaling", "knn_mode"),
}


def make_scenario(env_module: str, env_kwargs: Mapping[str, Any]) -> ParticleScenario:
    """The vectorized scenario for an mpe2 module and its constructor keywords.

    Keywords the simulator implements go to the scenario (``max_cycles``, navigation's ``N``, ``local_ratio``,
    ``terminate_on_success``, predator-prey's ``num_good``, ``num_adversaries``, ``num_obstacles``,
    ``terminate_on_success``); rendering-only ones (``dynamic_rescaling``, ``knn_mode`` without partial
    observability) are accepted and ignored; any other value raises ``ValueError``.

    :param env_module: e.g. ``"mpe2.simple_spread_v4"``
    :param env_kwargs: the game's constructor keywords
    """
    if env_module not in SCENARIOS:
        raise ValueError(f"the batched simulator has no scenario for {env_module!r}; it has {sorted(SCENARIOS)}")
    cls = SCENARIOS[env_module]
    kwargs = dict(env_kwargs)
    for name, supported in _UNSUPPORTED[env_module].items():
        if name in kwargs:
            value = kwargs.pop(name)
            if value != supported or type(value) is not type(supported):
                raise ValueError(
                    f"backend='batched' does not implement {name}={value!r} for {env_module} (only {supported!r}); "
                    "use backend='pettingzoo'"
                )
    for name in _IGNORED_BY_MODULE[env_module]:
        if name in kwargs:
            value = kwargs.pop(name)
            if value not in _IGNORED[name]:
                raise ValueError(f"{name}={value!r} is not a valid value for {env_module}")
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self"}
    unknown = sorted(set(kwargs) - accepted)
    if unknown:
        raise ValueError(
            f"{env_module} (batched backend) takes no keyword(s) {unknown}; it accepts {sorted(accepted)} "
            f"plus {sorted(_UNSUPPORTED[env_module])} at their defaults"
        )
    return cls(**kwargs)
