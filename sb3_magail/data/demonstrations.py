"""Demonstration types: one multi-agent episode, and a dataset of episodes with its metadata.

An episode stores every agent's *own* (unpadded) arrays, keyed by agent id in the game's layout order:
observations ``(T + 1, d_i)`` float32 including the final one, actions ``(T,)`` int64 (Discrete) or
``(T, k_i)`` float32 (Box), true rewards ``(T,)`` float32. Episodes validate themselves on construction
(shapes, ids, dtypes, finiteness); a :class:`Demonstrations` dataset also checks every episode against the
spaces in its metadata (observation sizes, action ranges). Error messages name the episode, agent and field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, overload

import numpy as np
from gymnasium import spaces

from sb3_magail.envs import AgentLayout


class DemonstrationError(ValueError):
    """Demonstrations that are malformed or do not fit the environment they are used with."""


# ------------------------------------------------------------------------------------------------------
# spaces as simple JSON
def _json_float(x: float) -> float | str:
    return float(x) if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def _from_json_float(x: float | str) -> float:
    return float(x)  # float("inf") / float("-inf") parse the strings written by _json_float


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """A Discrete or flat Box space as a JSON-able dict: ``type``, ``shape``, ``dtype`` and ``n`` or ``low/high``.

    Infinite bounds are written as the strings ``"inf"``/``"-inf"`` so the JSON stays standard.
    """
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "shape": [], "dtype": "int64", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "shape": [int(s) for s in space.shape],
            "dtype": str(space.dtype),
            "low": [_json_float(x) for x in np.asarray(space.low, dtype=np.float64).reshape(-1)],
            "high": [_json_float(x) for x in np.asarray(space.high, dtype=np.float64).reshape(-1)],
        }
    raise TypeError(f"cannot serialize space {space}; demonstrations support Discrete and Box spaces")


def space_from_json(data: Mapping[str, Any]) -> spaces.Space:
    """Inverse of :func:`space_to_json`; a malformed record raises :class:`DemonstrationError` naming it."""
    if not isinstance(data, Mapping):
        raise DemonstrationError(f"a space record must be a JSON object, got {data!r}")
    kind = data.get("type")
    try:
        if kind == "Discrete":
            return spaces.Discrete(int(data["n"]), start=int(data.get("start", 0)))
        if kind == "Box":
            shape = tuple(int(s) for s in data["shape"])
            dtype = np.dtype(data["dtype"])
            low = np.array([_from_json_float(x) for x in data["low"]], dtype=dtype).reshape(shape)
            high = np.array([_from_json_float(x) for x in data["high"]], dtype=dtype).reshape(shape)
            return spaces.Box(low=low, high=high, shape=shape, dtype=dtype)
    except KeyError as exc:
        raise DemonstrationError(f"malformed {kind} space record {dict(data)!r}: it lacks the key {exc}") from None
    except (TypeError, ValueError) as exc:
        raise DemonstrationError(f"malformed {kind} space record {dict(data)!r}: {exc}") from None
    raise DemonstrationError(f"unknown space type {kind!r} in demonstration metadata (expected 'Discrete' or 'Box')")


# ------------------------------------------------------------------------------------------------------
def _freeze(mapping: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True, eq=False)
class MultiAgentEpisode:
    """One complete multi-agent episode of ``T`` joint steps.

    :param agent_ids: the game's agents, in layout order; every per-agent mapping has exactly these keys
    :param observations: per agent, ``(T + 1, d_i)`` float32 observations; row ``t`` is the observation
        before step ``t`` and the last row the final observation
    :param actions: per agent, the action actually applied at each step: ``(T,)`` int64 for Discrete
        spaces or ``(T, k_i)`` float32 for Box spaces; ``None`` for an observation-only episode
        (:func:`~sb3_magail.data.transforms.without_actions`)
    :param rewards: per agent, ``(T,)`` float32 true rewards
    :param terminal: ``True`` when the episode ended by termination for every agent, ``False`` when a time
        limit (truncation) ended it; learners bootstrap the final observation only when ``False``
    :param info: a few JSON-able facts about the episode (collection records the game copy and the episode's
        rank in that copy's stream)
    """

    agent_ids: tuple[str, ...]
    observations: Mapping[str, np.ndarray]
    actions: Mapping[str, np.ndarray] | None
    rewards: Mapping[str, np.ndarray]
    terminal: bool
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "agent_ids", tuple(self.agent_ids))
        if not self.agent_ids:
            raise DemonstrationError("an episode needs at least one agent")
        if len(set(self.agent_ids)) != len(self.agent_ids):
            raise DemonstrationError(f"agent_ids must be unique, got {list(self.agent_ids)}")
        if not isinstance(self.terminal, (bool, np.bool_)):
            raise DemonstrationError(f"terminal must be a bool, got {type(self.terminal).__name__}")
        set_(self, "terminal", bool(self.terminal))
        observation_only = self.actions is None
        for name in ("observations", "rewards") if observation_only else ("observations", "actions", "rewards"):
            mapping = getattr(self, name)
            if not isinstance(mapping, Mapping):
                raise DemonstrationError(f"{name} must be a mapping from agent id to array, got {type(mapping)}")
            keys = list(mapping)
            if set(keys) != set(self.agent_ids):
                unknown = [k for k in keys if k not in self.agent_ids]
                missing = [a for a in self.agent_ids if a not in keys]
                raise DemonstrationError(
                    f"{name} has unknown agents {unknown} and is missing agents {missing}; "
                    f"the episode's agents are {list(self.agent_ids)}"
                )
        length = None
        obs_out, act_out, rew_out = {}, {}, {}
        for agent in self.agent_ids:
            # private read-only copies: the episode is immutable and never freezes the caller's arrays
            obs = np.array(self.observations[agent])
            act = np.zeros((obs.shape[0] - 1,), np.int64) if observation_only else np.array(self.actions[agent])
            rew = np.array(self.rewards[agent])
            where = f"agent {agent!r}"
            if obs.dtype != np.float32 or obs.ndim != 2:
                raise DemonstrationError(
                    f"observations of {where} must be a float32 array (T + 1, d), got {obs.dtype} {obs.shape}"
                )
            if obs.shape[0] < 2:
                raise DemonstrationError(
                    f"observations of {where} have {obs.shape[0]} rows; an episode has at least one step, so at "
                    "least two observations (the first and the final one)"
                )
            if length is None:
                length = obs.shape[0] - 1
            if obs.shape[0] != length + 1:
                raise DemonstrationError(
                    f"observations of {where} have {obs.shape[0]} rows but the episode has {length} steps "
                    f"({length + 1} observations, as agent {self.agent_ids[0]!r})"
                )
            if act.shape[:1] != (length,):
                raise DemonstrationError(f"actions of {where} have shape {act.shape}; expected {length} steps")
            if act.ndim == 1:
                if act.dtype != np.int64:
                    raise DemonstrationError(f"discrete actions of {where} must be int64, got {act.dtype}")
                if (act < 0).any():
                    raise DemonstrationError(f"actions of {where} contain negative discrete actions")
            elif act.ndim == 2:
                if act.dtype != np.float32:
                    raise DemonstrationError(f"continuous actions of {where} must be float32, got {act.dtype}")
                if not np.isfinite(act).all():
                    raise DemonstrationError(f"actions of {where} contain NaN or infinite values")
            else:
                raise DemonstrationError(f"actions of {where} must be (T,) or (T, k), got shape {act.shape}")
            if rew.shape != (length,) or rew.dtype != np.float32:
                raise DemonstrationError(
                    f"rewards of {where} must be float32 of shape ({length},), got {rew.dtype} {rew.shape}"
                )
            if not np.isfinite(obs).all():
                raise DemonstrationError(f"observations of {where} contain NaN or infinite values")
            if not np.isfinite(rew).all():
                raise DemonstrationError(f"rewards of {where} contain NaN or infinite values")
            for arr in (obs, act, rew):
                arr.flags.writeable = False
            obs_out[agent], act_out[agent], rew_out[agent] = obs, act, rew
        set_(self, "observations", _freeze(obs_out))
        set_(self, "actions", None if observation_only else _freeze(act_out))
        set_(self, "rewards", _freeze(rew_out))
        try:
            json.dumps(dict(self.info))
        except (TypeError, ValueError) as exc:
            raise DemonstrationError(f"info must be a JSON-able mapping: {exc}") from None
        set_(self, "info", _freeze(self.info))

    @property
    def length(self) -> int:
        """Number of joint steps ``T``."""
        return int(next(iter(self.rewards.values())).shape[0])

    @property
    def has_actions(self) -> bool:
        """``False`` for an observation-only episode (``actions is None``)."""
        return self.actions is not None

    @property
    def returns(self) -> dict[str, float]:
        """Each agent's episode return."""
        return {a: float(np.sum(self.rewards[a], dtype=np.float64)) for a in self.agent_ids}

    @property
    def team_return(self) -> float:
        """Mean over agents of per-agent returns (the paper's team score of this episode)."""
        return float(np.mean(list(self.returns.values())))

    def equals(self, other: MultiAgentEpisode) -> bool:
        """Exact equality of every array, flag and info."""
        return (
            self.agent_ids == other.agent_ids
            and self.terminal == other.terminal
            and dict(self.info) == dict(other.info)
            and self.has_actions == other.has_actions
            and all(
                np.array_equal(getattr(self, f)[a], getattr(other, f)[a])
                and getattr(self, f)[a].dtype == getattr(other, f)[a].dtype
                for f in ("observations", "actions", "rewards")
                if self.has_actions or f != "actions"
                for a in self.agent_ids
            )
        )


@dataclass(frozen=True)
class DemonstrationMetadata:
    """Where demonstrations come from and which environment they fit.

    :param task_id: the registered task (``None`` for a user-supplied game)
    :param env_kwargs: the game's constructor keywords (the task's protocol plus overrides)
    :param backend: the simulator they were collected on (not checked when loading: backends are interchangeable)
    :param agent_ids: the agents, in layout order
    :param roles: each agent's role, in layout order
    :param observation_spaces: each agent's own observation space, as :func:`space_to_json` dicts
    :param action_spaces: each agent's own action space, as :func:`space_to_json` dicts
    :param expert: name of the policy that produced them
    :param seed: the collection seed
    :param n_envs: game copies used for collection (with ``seed``, what makes collection reproducible)
    :param version: sb3-magail version that wrote them
    :param n_episodes: episode count
    """

    task_id: str | None
    env_kwargs: Mapping[str, Any]
    backend: str
    agent_ids: tuple[str, ...]
    roles: tuple[str, ...]
    observation_spaces: tuple[Mapping[str, Any], ...]
    action_spaces: tuple[Mapping[str, Any], ...]
    expert: str
    seed: int | None
    n_envs: int
    version: str
    n_episodes: int

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "agent_ids", tuple(self.agent_ids))
        set_(self, "roles", tuple(self.roles))
        set_(self, "observation_spaces", tuple(dict(s) for s in self.observation_spaces))
        set_(self, "action_spaces", tuple(dict(s) for s in self.action_spaces))
        set_(self, "env_kwargs", dict(self.env_kwargs))
        n = len(self.agent_ids)
        for name in ("roles", "observation_spaces", "action_spaces"):
            if len(getattr(self, name)) != n:
                raise DemonstrationError(
                    f"metadata field {name} has {len(getattr(self, name))} entries for the {n} agents "
                    f"{list(self.agent_ids)}"
                )

    @classmethod
    def from_layout(
        cls,
        layout: AgentLayout,
        *,
        env_kwargs: Mapping[str, Any],
        backend: str,
        expert: str,
        seed: int | None,
        n_envs: int,
        n_episodes: int,
    ) -> DemonstrationMetadata:
        from sb3_magail.version import __version__

        return cls(
            task_id=layout.task_id,
            env_kwargs=dict(env_kwargs),
            backend=backend,
            agent_ids=layout.agent_ids,
            roles=layout.roles,
            observation_spaces=tuple(space_to_json(s) for s in layout.observation_spaces),
            action_spaces=tuple(space_to_json(s) for s in layout.action_spaces),
            expert=expert,
            seed=seed,
            n_envs=n_envs,
            version=__version__,
            n_episodes=n_episodes,
        )

    def layout(self) -> AgentLayout:
        """The agent layout (one game) these demonstrations were collected on."""
        return AgentLayout(
            self.agent_ids,
            self.roles,
            tuple(space_from_json(s) for s in self.observation_spaces),
            tuple(space_from_json(s) for s in self.action_spaces),
            task_id=self.task_id,
        )

    def to_json(self) -> str:
        data = {f: getattr(self, f) for f in self.__dataclass_fields__}
        data["agent_ids"] = list(self.agent_ids)
        data["roles"] = list(self.roles)
        data["observation_spaces"] = list(self.observation_spaces)
        data["action_spaces"] = list(self.action_spaces)
        return json.dumps(data, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> DemonstrationMetadata:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DemonstrationError(f"the demonstration metadata is not valid JSON: {exc}") from None
        if not isinstance(data, dict):
            raise DemonstrationError("the demonstration metadata must be a JSON object")
        missing = sorted(set(cls.__dataclass_fields__) - set(data))
        if missing:
            raise DemonstrationError(f"the demonstration metadata lacks the fields {missing}")
        for name in ("agent_ids", "roles", "observation_spaces", "action_spaces"):
            if not isinstance(data[name], list):
                raise DemonstrationError(f"the demonstration metadata's {name!r} must be a list, got {data[name]!r}")
        try:
            return cls(**{f: data[f] for f in cls.__dataclass_fields__})
        except DemonstrationError:
            raise
        except (TypeError, ValueError, AttributeError) as exc:  # e.g. a space record that is not an object
            raise DemonstrationError(f"malformed demonstration metadata: {exc}") from None


class Demonstrations(Sequence[MultiAgentEpisode]):
    """A dataset of multi-agent episodes with its metadata. ``len()`` is the episode count.

    Indexing with an integer gives an episode; with a slice, a new dataset (metadata's ``n_episodes``
    updated), so ``demos[:100]`` is the first 100 episodes.

    :param episodes: the episodes, each checked against the metadata's agents and spaces
    :param metadata: where they come from (its ``n_episodes`` is set to ``len(episodes)``)
    """

    def __init__(self, episodes: Sequence[MultiAgentEpisode], metadata: DemonstrationMetadata):
        episodes = tuple(episodes)
        obs_spaces = [space_from_json(s) for s in metadata.observation_spaces]
        act_spaces = [space_from_json(s) for s in metadata.action_spaces]
        for k, episode in enumerate(episodes):
            if not isinstance(episode, MultiAgentEpisode):
                raise DemonstrationError(f"episode {k} is a {type(episode).__name__}, not a MultiAgentEpisode")
            _check_episode(k, episode, metadata.agent_ids, obs_spaces, act_spaces)
            if episode.has_actions != episodes[0].has_actions:
                raise DemonstrationError(
                    f"episode {k} {'has' if episode.has_actions else 'lacks'} actions and episode 0 does not: a set "
                    "is observation-only throughout or has actions throughout"
                )
        self._episodes = episodes
        self.metadata = replace(metadata, n_episodes=len(episodes))

    def __len__(self) -> int:
        return len(self._episodes)

    @overload
    def __getitem__(self, index: int) -> MultiAgentEpisode: ...

    @overload
    def __getitem__(self, index: slice) -> Demonstrations: ...

    def __getitem__(self, index):
        if isinstance(index, slice):
            out = Demonstrations.__new__(Demonstrations)
            out._episodes = self._episodes[index]
            out.metadata = replace(self.metadata, n_episodes=len(out._episodes))
            return out
        return self._episodes[index]

    def __iter__(self) -> Iterator[MultiAgentEpisode]:
        return iter(self._episodes)

    @property
    def agent_ids(self) -> tuple[str, ...]:
        return self.metadata.agent_ids

    @property
    def has_actions(self) -> bool:
        """``False`` for an observation-only set (:meth:`without_actions`)."""
        return not self._episodes or self._episodes[0].has_actions

    @property
    def subsample(self) -> int:
        """The time-subsampling factor ``K`` of these episodes (1: every transition; ``load_demonstrations(...,
        subsample=K)``, :func:`~sb3_magail.data.transforms.subsample_demonstrations`)."""
        return int(self._episodes[0].info.get("subsample", 1)) if self._episodes else 1

    def without_actions(self) -> Demonstrations:
        """The same set without actions, for learning from observation (:mod:`sb3_magail.data.transforms`)."""
        episodes = [MultiAgentEpisode(e.agent_ids, e.observations, None, e.rewards, e.terminal, e.info) for e in self]
        return Demonstrations(episodes, self.metadata)

    @property
    def n_transitions(self) -> int:
        """Total joint steps over all episodes."""
        return int(sum(e.length for e in self._episodes))

    def episode_returns(self) -> np.ndarray:
        """(n_episodes, n_agents) per-agent episode returns."""
        return np.array([[e.returns[a] for a in self.agent_ids] for e in self._episodes], dtype=np.float64)

    def team_returns(self) -> np.ndarray:
        """(n_episodes,) team score of each episode (mean over agents)."""
        return self.episode_returns().mean(axis=1)

    def layout(self) -> AgentLayout:
        """The agent layout (one game) these demonstrations fit."""
        return self.metadata.layout()

    def equals(self, other: Demonstrations) -> bool:
        """Exact equality of metadata and every episode."""
        return (
            self.metadata == other.metadata
            and len(self) == len(other)
            and all(a.equals(b) for a, b in zip(self, other))
        )

    def __repr__(self) -> str:
        m = self.metadata
        return (
            f"Demonstrations(task_id={m.task_id!r}, n_episodes={len(self)}, n_transitions={self.n_transitions}, "
            f"agents={list(m.agent_ids)}, expert={m.expert!r}{'' if self.has_actions else ', observation-only'}"
            f"{'' if self.subsample == 1 else f', subsample={self.subsample}'})"
        )


def _check_episode(
    k: int,
    episode: MultiAgentEpisode,
    agent_ids: tuple[str, ...],
    obs_spaces: Sequence[spaces.Space],
    act_spaces: Sequence[spaces.Space],
) -> None:
    if episode.agent_ids != tuple(agent_ids):
        unknown = [a for a in episode.agent_ids if a not in agent_ids]
        missing = [a for a in agent_ids if a not in episode.agent_ids]
        raise DemonstrationError(
            f"episode {k} has agents {list(episode.agent_ids)} but the dataset's agents are {list(agent_ids)} "
            f"(unknown {unknown}, missing {missing})"
        )
    for agent, obs_space, act_space in zip(agent_ids, obs_spaces, act_spaces):
        obs = episode.observations[agent]
        if obs.shape[1:] != obs_space.shape:
            raise DemonstrationError(
                f"episode {k}, agent {agent!r}: observations have size {obs.shape[1:]}, the space is {obs_space}"
            )
        if not episode.has_actions:
            continue
        act = episode.actions[agent]
        if isinstance(act_space, spaces.Discrete):
            if act.ndim != 1 or act.dtype != np.int64:
                raise DemonstrationError(
                    f"episode {k}, agent {agent!r}: actions must be int64 of shape (T,) for {act_space}, got "
                    f"{act.dtype} {act.shape}"
                )
            bad = (act < act_space.start) | (act >= act_space.start + act_space.n)
            if bad.any():
                raise DemonstrationError(
                    f"episode {k}, agent {agent!r}: action {int(act[bad][0])} at step {int(np.flatnonzero(bad)[0])} "
                    f"is outside {act_space}"
                )
        else:
            if act.shape[1:] != act_space.shape:
                raise DemonstrationError(
                    f"episode {k}, agent {agent!r}: actions have size {act.shape[1:]}, the space is {act_space}"
                )
            tol = 1e-6
            if (act < act_space.low - tol).any() or (act > act_space.high + tol).any():
                raise DemonstrationError(f"episode {k}, agent {agent!r}: actions are outside {act_space}")


def episode_context(k: int, exc: Exception) -> DemonstrationError:
    """Prefix an episode-construction error with the episode index."""
    return DemonstrationError(f"episode {k}: {exc}")


__all__ = [
    "DemonstrationError",
    "DemonstrationMetadata",
    "Demonstrations",
    "MultiAgentEpisode",
    "episode_context",
    "space_from_json",
    "space_to_json",
]
