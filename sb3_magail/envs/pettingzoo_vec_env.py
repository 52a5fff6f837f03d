"""PettingZoo parallel games as one parameter-shared SB3 VecEnv.

Why our own adapter and not SuperSuit's vector layer: ``pettingzoo_env_to_vec_env_v1`` +
``concat_vec_envs_v1(..., base_class="stable_baselines3")`` has the right slot order (game-major,
agent-minor) but, with SB3 2.x, ``seed()`` and ``get_attr`` raise, and time-limit ends are reported as
terminations without ``TimeLimit.truncated`` so SB3 never bootstraps at MPE's time limit
(``docs/background.md``, section 5). It also needs identical spaces, i.e. SuperSuit's padding wrappers,
after which the true per-agent spaces are lost. What is left once those are fixed is a loop over games,
which is what :class:`_GameBatch` is. SuperSuit is still used where it is right: ``black_death_v3`` keeps
agents that leave a game (multiwalker without ``terminate_on_fall``) as zero slots.

Semantics (checked in ``tests/test_envs.py``):

- slot ``game * n_agents + agent``; observations/actions padded as described by :class:`AgentLayout`;
- a game ends when all its agents are terminated or truncated; then every slot of that game is ``done``,
  gets ``terminal_observation``, and ``TimeLimit.truncated`` is ``True`` exactly for agents that were
  truncated and not terminated; the game is reset automatically (without a new seed, so the game's own
  random stream continues and a seeded run is reproducible);
- per-agent episode statistics: on a game's last step each slot's ``info["episode"]`` holds
  ``{"r": that agent's return, "l": length, "t": seconds, "agent": agent id}``, so SB3's
  ``rollout/ep_rew_mean`` is the team score (mean over agents of per-agent returns);
- ``seed(s)`` seeds game ``g`` with ``s + g`` at the next ``reset()``;
- ``num_cpus > 1`` splits the games over that many worker processes; results are identical to in-process.
  The workers are started with ``forkserver`` (``spawn`` where there is none), which imports the main script
  again in every worker: as with SB3's ``SubprocVecEnv``, a script that builds such a VecEnv must do it under
  ``if __name__ == "__main__":`` (:data:`MAIN_GUARD_HINT`).
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnv, VecEnvIndices

from sb3_magail.envs.layout import AgentLayout

#: what goes wrong when a script without a main guard starts worker processes, and the fix
MAIN_GUARD_HINT = (
    "num_cpus > 1 starts worker processes (forkserver or spawn), and each worker imports your main script "
    "again: a script that calls make_vec_env(..., num_cpus=k) at top level re-runs it in every worker. Put the "
    'code that builds the VecEnv under `if __name__ == "__main__":` (as for SB3\'s SubprocVecEnv), or use '
    "num_cpus=0 to step the games in this process"
)


class AgentSetError(RuntimeError):
    """A game's set of live agents differs from its ``possible_agents``."""


def _agent_set_message(expected: Sequence[str], got: Sequence[str]) -> str:
    missing = [a for a in expected if a not in got]
    extra = [a for a in got if a not in expected]
    return (
        f"the game's live agents changed mid-episode (missing {missing}, unexpected {extra}); a parameter-shared "
        "VecEnv needs a fixed agent set. Wrap the game with supersuit.black_death_v3 so that agents that leave "
        "stay as zero-observation, zero-reward slots."
    )


class _GameBatch:
    """Several copies of one PettingZoo parallel game, stepped in turn, producing padded slot arrays."""

    def __init__(self, env_fns: Sequence[Callable[[], Any]], layout: AgentLayout):
        self.layout = layout.with_n_games(len(env_fns))
        self.games = [fn() for fn in env_fns]
        for game in self.games:
            if list(game.possible_agents) != list(layout.agent_ids):
                raise AgentSetError(
                    f"game copies disagree on their agents: {list(game.possible_agents)} vs {list(layout.agent_ids)}"
                )
        n_games, n_agents = self.layout.n_games, self.layout.n_agents
        self._obs_dims = layout.obs_dims
        self._obs = np.zeros((n_games, n_agents, layout.observation_space.shape[0]), dtype=np.float32)
        self._returns = np.zeros((n_games, n_agents), dtype=np.float64)
        self._lengths = np.zeros(n_games, dtype=np.int64)
        self._starts = np.full(n_games, time.time())
        if layout.discrete:
            # padded discrete action -> agent's own action (out-of-range -> 0), the layout's one mapping
            self._action_table = layout.applied_action_table()

    def _write_obs(self, game: int, obs: dict[str, np.ndarray]) -> None:
        if len(obs) != len(self.layout.agent_ids):
            raise AgentSetError(_agent_set_message(self.layout.agent_ids, list(obs)))
        row = self._obs[game]
        for i, (agent, d) in enumerate(zip(self.layout.agent_ids, self._obs_dims)):
            try:
                row[i, :d] = obs[agent]
            except KeyError:
                raise AgentSetError(_agent_set_message(self.layout.agent_ids, list(obs))) from None

    def reset(self, seeds: Sequence[int | None], options: dict | None) -> tuple[np.ndarray, list[dict]]:
        infos: list[dict] = []
        for g, game in enumerate(self.games):
            obs, info = game.reset(seed=seeds[g], options=options)
            self._write_obs(g, obs)
            infos.extend(dict(info.get(agent, {})) for agent in self.layout.agent_ids)
        self._returns[:] = 0.0
        self._lengths[:] = 0
        self._starts[:] = time.time()
        return self._obs.reshape(self.layout.n_slots, -1).copy(), infos

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
        layout = self.layout
        agent_ids = layout.agent_ids
        n_agents = layout.n_agents
        joint_actions = np.asarray(actions).reshape(layout.n_games, n_agents, *np.shape(actions)[1:])
        rewards = np.zeros((layout.n_games, n_agents), dtype=np.float32)
        dones = np.zeros((layout.n_games, n_agents), dtype=bool)
        infos: list[dict] = []
        for g, game in enumerate(self.games):
            acts = joint_actions[g]
            if layout.discrete:
                act = {agent: int(self._action_table[i][acts[i]]) for i, agent in enumerate(agent_ids)}
            else:
                act = {agent: layout.unpad_action(i, acts[i]) for i, agent in enumerate(agent_ids)}
            obs, rew, term, trunc, info = game.step(act)
            for i, agent in enumerate(agent_ids):
                rewards[g, i] = rew.get(agent, 0.0)
            self._returns[g] += rewards[g]
            self._lengths[g] += 1
            ended = all(term.get(a, True) or trunc.get(a, True) for a in agent_ids)
            if not ended and len(game.agents) != n_agents:
                raise AgentSetError(_agent_set_message(agent_ids, list(game.agents)))
            game_infos = [dict(info.get(agent, {})) for agent in agent_ids]
            if ended:
                self._write_obs(g, obs)
                terminal = self._obs[g].copy()
                elapsed = round(float(time.time() - self._starts[g]), 6)
                for i, agent in enumerate(agent_ids):
                    terminated = bool(term.get(agent, False))
                    game_infos[i]["terminal_observation"] = terminal[i]
                    game_infos[i]["TimeLimit.truncated"] = bool(trunc.get(agent, False)) and not terminated
                    game_infos[i]["episode"] = {
                        "r": float(self._returns[g, i]),
                        "l": int(self._lengths[g]),
                        "t": elapsed,
                        "agent": agent,
                    }
                dones[g] = True
                obs, reset_info = game.reset()
                for i, agent in enumerate(agent_ids):
                    game_infos[i].update(reset_info.get(agent, {}))
                self._returns[g] = 0.0
                self._lengths[g] = 0
                self._starts[g] = time.time()
            self._write_obs(g, obs)
            infos.extend(game_infos)
        return self._obs.reshape(layout.n_slots, -1).copy(), rewards.reshape(-1), dones.reshape(-1), infos

    # attribute access on games (``game`` is a local game index)
    def _target(self, game: int, name: str) -> Any:
        env = self.games[game]
        if hasattr(env, name):
            return env
        unwrapped = getattr(env, "unwrapped", env)
        if hasattr(unwrapped, name):
            return unwrapped
        raise AttributeError(f"the game {type(unwrapped).__name__} has no attribute {name!r}")

    def get_attr(self, name: str, games: Sequence[int]) -> list[Any]:
        return [getattr(self._target(g, name), name) for g in games]

    def set_attr(self, name: str, value: Any, games: Sequence[int]) -> None:
        for g in games:
            env = self.games[g]
            target = env if hasattr(env, name) or not hasattr(getattr(env, "unwrapped", env), name) else env.unwrapped
            setattr(target, name, value)

    def env_method(self, name: str, args: tuple, kwargs: dict, games: Sequence[int]) -> list[Any]:
        return [getattr(self._target(g, name), name)(*args, **kwargs) for g in games]

    def render(self) -> list[Any]:
        return [game.render() for game in self.games]

    def close(self) -> None:
        for game in self.games:
            game.close()


def _worker(remote, parent_remote, fns_wrapper: CloudpickleWrapper, layout: AgentLayout) -> None:
    parent_remote.close()
    batch = None
    try:
        batch = _GameBatch(fns_wrapper.var, layout)
        remote.send(("ok", None))
        while True:
            cmd, data = remote.recv()
            if cmd == "step":
                remote.send(("ok", batch.step(data)))
            elif cmd == "reset":
                remote.send(("ok", batch.reset(*data)))
            elif cmd == "get_attr":
                remote.send(("ok", batch.get_attr(*data)))
            elif cmd == "set_attr":
                remote.send(("ok", batch.set_attr(*data)))
            elif cmd == "env_method":
                remote.send(("ok", batch.env_method(*data)))
            elif cmd == "render":
                remote.send(("ok", batch.render()))
            elif cmd == "close":
                batch.close()
                remote.send(("ok", None))
                break
            else:
                remote.send(("error", NotImplementedError(f"unknown command {cmd!r}")))
    except KeyboardInterrupt:
        pass
    except Exception as exc:  # forward the error to the parent, which re-raises it
        try:
            remote.send(("error", exc))
        except Exception:
            remote.send(("error", RuntimeError(repr(exc))))
    finally:
        remote.close()


class MultiAgentVecEnv(VecEnv):
    """Copies of a PettingZoo parallel game as a parameter-shared SB3 VecEnv (see the module docstring).

    :param env_fns: one callable per game copy, each returning a fresh PettingZoo ``ParallelEnv``
    :param layout: the game's agent layout (``n_games`` is set from ``len(env_fns)``)
    :param num_cpus: 0 or 1 steps all games in this process; ``k > 1`` splits them over ``k`` subprocesses
    :param env_kwargs: the constructor keywords the games were built with (recorded for datasets and models)
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], Any]],
        layout: AgentLayout,
        num_cpus: int = 0,
        env_kwargs: dict[str, Any] | None = None,
    ):
        if len(env_fns) < 1:
            raise ValueError("a MultiAgentVecEnv needs at least one game")
        self.agent_layout = layout.with_n_games(len(env_fns))
        self.env_kwargs = dict(env_kwargs or {})
        self.backend = "pettingzoo"
        n_workers = min(int(num_cpus), len(env_fns)) if num_cpus and num_cpus > 1 else 0
        self._chunks: list[range] = []
        self._local: _GameBatch | None = None
        self.remotes: list = []
        self.processes: list = []
        if n_workers == 0:
            self._local = _GameBatch(env_fns, self.agent_layout)
            self._chunks = [range(len(env_fns))]
        else:
            bounds = np.linspace(0, len(env_fns), n_workers + 1).astype(int)
            self._chunks = [range(bounds[k], bounds[k + 1]) for k in range(n_workers)]
            if getattr(mp.current_process(), "_inheriting", False):
                # this process is a worker importing the main script again (no main guard)
                raise RuntimeError(
                    f"make_vec_env was called while a worker process imported the main script. {MAIN_GUARD_HINT}"
                )
            methods = mp.get_all_start_methods()
            ctx = mp.get_context("forkserver" if "forkserver" in methods else "spawn")
            for chunk in self._chunks:
                remote, work_remote = ctx.Pipe()
                fns = CloudpickleWrapper([env_fns[g] for g in chunk])
                proc = ctx.Process(target=_worker, args=(work_remote, remote, fns, self.agent_layout), daemon=True)
                proc.start()
                work_remote.close()
                self.remotes.append(remote)
                self.processes.append(proc)
            try:
                for remote in self.remotes:
                    self._receive(remote)
            except EOFError:
                for proc in self.processes:
                    proc.join(timeout=5)
                raise RuntimeError(
                    f"a worker process exited before building its games (its error is printed above). {MAIN_GUARD_HINT}"
                ) from None
        self._game_seeds: list[int | None] = [None] * len(env_fns)
        self._actions: np.ndarray | None = None
        self.closed = False
        layout = self.agent_layout
        super().__init__(layout.n_slots, layout.observation_space, layout.action_space)
        self.metadata = dict(self._first_game_attr("metadata") or {})
        self.render_mode = self._first_game_attr("render_mode")

    # ---------------------------------------------------------------------------------------------
    @staticmethod
    def _receive(remote) -> Any:
        status, payload = remote.recv()
        if status == "error":
            raise payload
        return payload

    def _first_game_attr(self, name: str) -> Any:
        try:
            return self._call_games("get_attr", (name, [0]), chunk_index=0)[0]
        except AttributeError:
            return None

    def _call_games(self, cmd: str, data: tuple, chunk_index: int) -> Any:
        if self._local is not None:
            return getattr(self._local, cmd)(*data)
        remote = self.remotes[chunk_index]
        remote.send((cmd, data))
        return self._receive(remote)

    def _per_chunk(self, cmd: str, per_chunk_data: list[tuple]) -> list[Any]:
        if self._local is not None:
            return [getattr(self._local, cmd)(*per_chunk_data[0])]
        for remote, data in zip(self.remotes, per_chunk_data):
            remote.send((cmd, data))
        return [self._receive(remote) for remote in self.remotes]

    # ---------------------------------------------------------------------------------------------
    # VecEnv API
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed game ``g`` with ``seed + g`` at the next ``reset()`` (SB3 2.x semantics)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**31 - 1))
        self._game_seeds = [int(seed) + g for g in range(self.agent_layout.n_games)]
        seeds = []
        for g in range(self.agent_layout.n_games):
            seeds.extend([int(seed) + g] * self.agent_layout.n_agents)
        return seeds

    def reset(self) -> np.ndarray:
        options = self._options[0] if self._options else None
        data = [([self._game_seeds[g] for g in chunk], options) for chunk in self._chunks]
        results = self._per_chunk("reset", data)
        obs = np.concatenate([r[0] for r in results])
        self.reset_infos = [info for r in results for info in r[1]]
        self._game_seeds = [None] * self.agent_layout.n_games
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[0] != self.num_envs:
            raise ValueError(
                f"expected actions for {self.num_envs} slots ({self.agent_layout.n_games} games x "
                f"{self.agent_layout.n_agents} agents), got shape {actions.shape}"
            )
        self._actions = actions
        if self._local is None:
            n = self.agent_layout.n_agents
            for remote, chunk in zip(self.remotes, self._chunks):
                remote.send(("step", actions[chunk.start * n : chunk.stop * n]))

    def step_wait(self):
        if self._local is not None:
            obs, rewards, dones, infos = self._local.step(self._actions)
            return obs, rewards, dones, infos
        results = [self._receive(remote) for remote in self.remotes]
        obs = np.concatenate([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        return obs, rewards, dones, infos

    def close(self) -> None:
        if self.closed:
            return
        if self._local is not None:
            self._local.close()
        else:
            for remote in self.remotes:
                try:
                    remote.send(("close", None))
                    self._receive(remote)
                except (EOFError, BrokenPipeError):
                    pass
            for proc in self.processes:
                proc.join(timeout=5)
        self.closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [img for imgs in self._per_chunk("render", [()] * len(self._chunks)) for img in imgs]

    def _games_by_chunk(self, indices: VecEnvIndices) -> list[tuple[int, list[int], list[int]]]:
        """Slot indices -> [(chunk, local game per slot, positions in the request)]."""
        slots = self._get_indices(indices)
        n = self.agent_layout.n_agents
        out: dict[int, tuple[list[int], list[int]]] = {}
        for pos, slot in enumerate(slots):
            game = int(slot) // n
            k = next(k for k, c in enumerate(self._chunks) if game in c)
            local, positions = out.setdefault(k, ([], []))
            local.append(game - self._chunks[k].start)
            positions.append(pos)
        return [(k, local, positions) for k, (local, positions) in out.items()]

    def _gather(self, cmd: str, make_data: Callable[[list[int]], tuple], indices: VecEnvIndices) -> list[Any]:
        slots = list(self._get_indices(indices))
        results: list[Any] = [None] * len(slots)
        for k, local, positions in self._games_by_chunk(indices):
            values = self._call_games(cmd, make_data(local), chunk_index=k)
            for pos, value in zip(positions, values):
                results[pos] = value
        return results

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the game behind each requested slot (slots of one game see the same game)."""
        return self._gather("get_attr", lambda local: (attr_name, local), indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for k, local, _ in self._games_by_chunk(indices):
            self._call_games("set_attr", (attr_name, value, sorted(set(local))), chunk_index=k)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """Call a method of the game behind each requested slot (once per requested slot)."""
        return self._gather("env_method", lambda local: (method_name, method_args, method_kwargs, local), indices)

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
