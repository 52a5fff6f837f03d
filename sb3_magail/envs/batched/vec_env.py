"""The batched particle simulator as a native multi-agent SB3 VecEnv (``backend="batched"``)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from sb3_magail.envs.batched.core import ParticleState
from sb3_magail.envs.batched.drawing import draw_particle_frame
from sb3_magail.envs.batched.scenarios import ParticleScenario, make_scenario
from sb3_magail.envs.batched.streams import GameStreams
from sb3_magail.envs.games import layout_of_game
from sb3_magail.envs.layout import AgentLayout
from sb3_magail.envs.tasks import TaskSpec, get_task


class _SpacesProbe:
    """The part of a PettingZoo game that :func:`sb3_magail.envs.layout_of_game` reads, without building mpe2."""

    def __init__(self, scenario: ParticleScenario):
        self.possible_agents = list(scenario.agent_ids)
        inf = np.float32(np.inf)
        # SimpleEnv.__init__: Box(-inf, inf, (obs_dim,), float32) and Discrete(space_dim)
        self._obs = {
            a: spaces.Box(low=-inf, high=+inf, shape=(d,), dtype=np.float32)
            for a, d in zip(scenario.agent_ids, scenario.obs_dims)
        }
        self._act = {a: spaces.Discrete(n) for a, n in zip(scenario.agent_ids, scenario.action_dims)}

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act[agent]


def _unwrapped_mpe(env: Any) -> Any:
    """The mpe2 ``SimpleEnv`` behind a parallel env, AEC env or the raw env itself."""
    raw = getattr(env, "unwrapped", env)
    if not hasattr(raw, "world") or not hasattr(raw, "scenario"):
        raise TypeError(f"{type(env).__name__} is not an mpe2 environment (no world/scenario behind it)")
    return raw


class BatchedParticleVecEnv(VecEnv):
    """``n_envs`` mpe2 particle games simulated together as arrays; one SB3 slot per (game, agent), game-major.

    Same contract as the PettingZoo backend (:class:`sb3_magail.envs.MultiAgentVecEnv`): slot ``game *
    n_agents + agent``, zero-padded float32 observations, padded discrete actions outside an agent's range
    mapped to action 0, float32 rewards, every slot of a game ``done`` when it ends, ``terminal_observation``,
    ``TimeLimit.truncated`` (True at ``max_cycles``), autoreset, per-agent ``info["episode"]``, ``seed(s)``
    seeding game ``g`` with ``s + g`` at the next reset. With the same seed and actions it produces the same
    trajectories as the PettingZoo backend (see :mod:`sb3_magail.envs.batched`).

    :param task: a particle task (``TaskSpec`` or task id) whose ``env_module`` has a batched scenario
    :param n_envs: number of games
    :param env_kwargs: the game's constructor keywords (the task's protocol with overrides applied); ``None``
        takes the task's defaults
    :param roles: explicit agent roles (as for :func:`sb3_magail.envs.make_vec_env`)
    """

    #: no rendering (SB3's VecEnv constructor reads it through ``get_attr``)
    render_mode = None

    def __init__(
        self,
        task: TaskSpec | str,
        n_envs: int = 1,
        env_kwargs: dict[str, Any] | None = None,
        roles: dict[str, str] | None = None,
    ):
        task = get_task(task) if isinstance(task, str) else task
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs is the number of games and must be an integer >= 1, got {n_envs!r}")
        if task.env_module is None:
            raise ValueError(f"task {task.task_id!r} is not an mpe2 particle task; the batched backend cannot run it")
        self.task = task
        self.env_kwargs = dict(task.default_kwargs if env_kwargs is None else env_kwargs)
        self.scenario = make_scenario(task.env_module, self.env_kwargs)
        self.backend = "batched"
        self.agent_layout: AgentLayout = layout_of_game(
            _SpacesProbe(self.scenario), task=task, n_games=int(n_envs), roles=roles
        )
        layout = self.agent_layout
        self.n_games, self.n_agents = layout.n_games, layout.n_agents
        self.possible_agents = list(layout.agent_ids)

        self.state: ParticleState = self.scenario.new_state(self.n_games)
        self.streams = GameStreams(self.n_games)
        self._pending_seeds: list[int | None] = [None] * self.n_games
        self._actions: np.ndarray | None = None
        self._returns_ga = np.zeros((self.n_games, self.n_agents), dtype=np.float64)
        self._lengths_g = np.zeros(self.n_games, dtype=np.int64)
        self._starts_g = np.full(self.n_games, time.time())
        # padded discrete action -> agent's own action (out of range -> 0), (n_agents, n_max): the layout's mapping
        self._action_table = layout.applied_action_table()
        self._agent_index = np.arange(self.n_agents)[None, :]
        self.closed = False
        super().__init__(layout.n_slots, layout.observation_space, layout.action_space)
        # reset the games once so that the state is valid before the first reset() (as mpe2's constructor does)
        self.scenario.reset(self.state, np.arange(self.n_games), self.streams)

    # ---------------------------------------------------------------------------------------------
    @property
    def max_cycles(self) -> int:
        """Episode length (truncation step), as mpe2's ``SimpleEnv.max_cycles``."""
        return self.scenario.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"max_cycles must be a positive integer, got {value!r}")
        self.scenario.max_cycles = int(value)

    @property
    def local_ratio(self) -> float | None:
        return self.scenario.local_ratio

    # ---------------------------------------------------------------------------------------------
    # VecEnv API
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed game ``g`` with ``seed + g`` at the next ``reset()`` (SB3 2.x semantics); per-slot seed list."""
        if seed is None:
            seed = int(np.random.randint(0, 2**31 - 1))  # noqa: NPY002 (SB3 set_random_seed seeds np.random)
        self._pending_seeds = [int(seed) + g for g in range(self.n_games)]
        return [int(seed) + g for g in range(self.n_games) for _ in range(self.n_agents)]

    def reset(self) -> np.ndarray:
        """Reset every game (seeded games restart their stream, the others continue it)."""
        self.streams.seed(self._pending_seeds)
        self._pending_seeds = [None] * self.n_games
        self.scenario.reset(self.state, np.arange(self.n_games), self.streams)
        self._returns_ga[:] = 0.0
        self._lengths_g[:] = 0
        self._starts_g[:] = time.time()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self.scenario.observe(self.state).reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[0] != self.num_envs:
            raise ValueError(
                f"expected actions for {self.num_envs} slots ({self.n_games} games x {self.n_agents} agents), "
                f"got shape {actions.shape}"
            )
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        padded_ga = self._actions.reshape(self.n_games, self.n_agents).astype(np.int64)
        self._actions = None
        out_of_range = (padded_ga < 0) | (padded_ga >= self._action_table.shape[1])
        action_ga = self._action_table[self._agent_index, np.where(out_of_range, 0, padded_ga)]
        scenario, state = self.scenario, self.state

        # SimpleEnv._execute_world_step: actions, world.step(), rewards; then steps += 1 and the episode end
        move_ga, say_ga = scenario.split_actions(action_ga)
        scenario.world.step(state, move_ga, say_ga)
        rewards_ga = scenario.rewards(state).astype(np.float32)
        state.steps += 1
        terminated_g = scenario.is_terminal(state)
        if terminated_g is None:
            terminated_g = np.zeros(self.n_games, dtype=bool)
        # success is checked first, so an episode that succeeds on its last cycle terminates (mpe2 v4)
        truncated_g = ~terminated_g & (state.steps >= scenario.max_cycles)
        ended_g = terminated_g | truncated_g
        obs_gad = scenario.observe(state)
        self._returns_ga += rewards_ga
        self._lengths_g += 1
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if ended_g.any():
            ended = np.flatnonzero(ended_g)
            now = time.time()
            n = self.n_agents
            for g in ended.tolist():
                elapsed = round(float(now - self._starts_g[g]), 6)
                truncated = bool(truncated_g[g])
                returns = self._returns_ga[g].tolist()
                length = int(self._lengths_g[g])
                for i, agent in enumerate(self.possible_agents):
                    infos[g * n + i] = {
                        "terminal_observation": obs_gad[g, i],
                        "TimeLimit.truncated": truncated,
                        "episode": {"r": returns[i], "l": length, "t": elapsed, "agent": agent},
                    }
            scenario.reset(state, ended, self.streams)
            self._returns_ga[ended] = 0.0
            self._lengths_g[ended] = 0
            self._starts_g[ended] = now
            obs_gad = obs_gad.copy()
            obs_gad[ended] = scenario.observe(state.take(ended))
        dones = np.repeat(ended_g, self.n_agents)
        return obs_gad.reshape(self.num_envs, -1), rewards_ga.reshape(-1), dones, infos

    def close(self) -> None:
        self.closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Every game drawn from its state in mpe2's style (:func:`.drawing.draw_particle_frame`)."""
        return [draw_particle_frame(self.scenario, self.state, g) for g in range(self.n_games)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of the simulator (shared by every game), once per requested slot."""
        value = getattr(self, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the simulator; it applies to every game, so ``indices`` must cover all slots."""
        slots = list(self._get_indices(indices))
        if sorted(set(slots)) != list(range(self.num_envs)):
            raise ValueError(
                f"the batched backend shares {attr_name!r} between all games; set it for every slot (indices=None)"
            )
        setattr(self, attr_name, value)

    #: methods of one game that :meth:`env_method` calls with the slot's game index as first argument
    GAME_METHODS = ("get_state", "set_state", "set_state_from_mpe", "to_mpe", "state_vector", "observe_game")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """Call a per-game method (:attr:`GAME_METHODS`) for the game behind each requested slot, e.g.
        ``venv.env_method("get_state", indices=[0])``; any other method of the simulator is called once per slot."""
        method = getattr(self, method_name)
        slots = self._get_indices(indices)
        if method_name in self.GAME_METHODS:
            return [method(int(s) // self.n_agents, *method_args, **method_kwargs) for s in slots]
        return [method(*method_args, **method_kwargs) for _ in slots]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    # ---------------------------------------------------------------------------------------------
    # state access (debugging, equivalence tests)
    def _check_game(self, game: int) -> int:
        if not 0 <= int(game) < self.n_games:
            raise IndexError(f"game {game} out of range for {self.n_games} games")
        return int(game)

    def get_state(self, game: int) -> ParticleState:
        """A copy of one game's state (a one-game :class:`ParticleState`)."""
        return self.state.game(self._check_game(game))

    def set_state(self, game: int, state: ParticleState) -> None:
        """Overwrite one game's state with a one-game :class:`ParticleState`."""
        self.state.assign(self._check_game(game), state)
        self._lengths_g[game] = int(state.steps[0])

    def observe_game(self, game: int) -> np.ndarray:
        """One game's current padded observations, (n_agents, obs_size) float32."""
        return self.scenario.observe(self.get_state(game))[0]

    def current_observations(self) -> np.ndarray:
        """Every slot's current padded observation, (n_slots, obs_size) float32."""
        return self.scenario.observe(self.state).reshape(self.num_envs, -1)

    def state_vector(self, game: int) -> np.ndarray:
        """mpe2's ``state()``: the agents' unpadded observations concatenated, float32."""
        obs_ad = self.observe_game(game)
        return np.concatenate([obs_ad[i, :d] for i, d in enumerate(self.agent_layout.obs_dims)])

    def set_state_from_mpe(self, game: int, env: Any) -> None:
        """Load one game's state from an mpe2 env of the same scenario (positions, velocities, utterances,
        goal and step count); its episode statistics restart. ``env`` may be a parallel, AEC or raw mpe2 env."""
        game = self._check_game(game)
        raw = _unwrapped_mpe(env)
        world = raw.world
        self._check_mpe_world(world)
        one = self.scenario.new_state(1)
        one.pos[0] = [e.state.p_pos for e in world.entities]
        one.vel[0] = [e.state.p_vel for e in world.entities]
        one.comm[0] = [a.state.c for a in world.agents]
        one.goal[0] = self.scenario.goal_from_mpe(world)
        one.steps[0] = raw.steps
        self.state.assign(game, one)
        self._returns_ga[game] = 0.0
        self._lengths_g[game] = int(raw.steps)
        self._starts_g[game] = time.time()

    def to_mpe(self, game: int, env: Any) -> None:
        """Write one game's state into an mpe2 env of the same scenario (which must be in a live episode, e.g.
        just reset): the inverse of :meth:`set_state_from_mpe`."""
        game = self._check_game(game)
        raw = _unwrapped_mpe(env)
        world = raw.world
        self._check_mpe_world(world)
        one = self.get_state(game)
        for e, entity in enumerate(world.entities):
            entity.state.p_pos = one.pos[0, e].copy()
            entity.state.p_vel = one.vel[0, e].copy()
        for i, agent in enumerate(world.agents):
            agent.state.c = one.comm[0, i].copy()
        self.scenario.goal_to_mpe(world, int(one.goal[0]))
        raw.steps = int(one.steps[0])

    def _check_mpe_world(self, world: Any) -> None:
        names = [a.name for a in world.agents]
        w = self.scenario.world
        if names != self.possible_agents or len(world.entities) != w.n_entities:
            raise ValueError(
                f"the mpe2 world has agents {names} and {len(world.entities)} entities; this simulator has "
                f"{self.possible_agents} and {w.n_entities} (build both from the same task and keywords)"
            )
        sizes = np.array([e.size for e in world.entities])
        if not np.array_equal(sizes, w.size):
            raise ValueError(f"the mpe2 world's entity sizes {sizes} differ from the simulator's {w.size}")
