"""The agent layout: the one place that knows which VecEnv slot is which agent of which game.

A multi-agent VecEnv built by :func:`sb3_magail.envs.make_vec_env` flattens ``n_games`` copies of an
``n_agents``-agent game into ``n_games * n_agents`` SB3 slots, **game-major**::

    slot = game * n_agents + agent_index

Heterogeneous games (speaker/listener, keep-away, predator-prey) have agents with different observation
and action spaces. The VecEnv exposes one *padded* space for all slots (observations zero-padded at the
end to the largest size; Discrete actions padded to the largest ``n``, Box actions to the largest size)
and this layout turns padded arrays back into each agent's true arrays and builds the *joint* views that
centralized critics and discriminators consume. Nothing else in the package re-derives the slot order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from gymnasium import spaces


def _check_space(agent: str, kind: str, space: spaces.Space) -> None:
    if kind == "observation":
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise TypeError(
                f"agent {agent!r} has observation space {space}; sb3-magail expects a flat Box(shape=(d,)) "
                "for every agent (flatten image or dict observations with a SuperSuit/PettingZoo wrapper first)"
            )
    elif not (isinstance(space, spaces.Discrete) or (isinstance(space, spaces.Box) and len(space.shape) == 1)):
        raise TypeError(
            f"agent {agent!r} has action space {space}; sb3-magail supports Discrete or flat Box action spaces"
        )
    if isinstance(space, spaces.Discrete) and space.start != 0:
        raise TypeError(f"agent {agent!r} has action space {space} with start={space.start}; expected start=0")


@dataclass(frozen=True, eq=False)
class AgentLayout:
    """Bookkeeping of a multi-agent VecEnv: agents, roles, true spaces, slot <-> (game, agent) maps.

    :param agent_ids: the game's agents, in slot order (``possible_agents`` of the PettingZoo game)
    :param roles: one role name per agent; agents of one role are interchangeable (same spaces)
    :param observation_spaces: each agent's own (unpadded) observation space, in agent order
    :param action_spaces: each agent's own (unpadded) action space, in agent order
    :param n_games: number of copies of the game stepped together
    :param share_groups: the default policy-sharing groups: tuples of agent indices that share one network.
        Defaults to one group per role.
    :param task_id: the registered task this layout belongs to, or ``None`` for a user-supplied game
    """

    agent_ids: tuple[str, ...]
    roles: tuple[str, ...]
    observation_spaces: tuple[spaces.Box, ...]
    action_spaces: tuple[spaces.Space, ...]
    n_games: int = 1
    share_groups: tuple[tuple[int, ...], ...] | None = None
    task_id: str | None = None
    # derived in __post_init__
    observation_space: spaces.Box = field(init=False)
    action_space: spaces.Space = field(init=False)
    obs_dims: tuple[int, ...] = field(init=False)
    action_dims: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.agent_ids)
        set_ = object.__setattr__
        set_(self, "agent_ids", tuple(self.agent_ids))
        set_(self, "roles", tuple(self.roles))
        set_(self, "observation_spaces", tuple(self.observation_spaces))
        set_(self, "action_spaces", tuple(self.action_spaces))
        if n == 0:
            raise ValueError("a multi-agent layout needs at least one agent")
        if len(set(self.agent_ids)) != n:
            raise ValueError(f"agent ids must be unique, got {self.agent_ids}")
        for name, seq in (("roles", self.roles), ("observation_spaces", self.observation_spaces)):
            if len(seq) != n:
                raise ValueError(f"{name} has {len(seq)} entries but there are {n} agents {self.agent_ids}")
        if len(self.action_spaces) != n:
            raise ValueError(f"action_spaces has {len(self.action_spaces)} entries but there are {n} agents")
        if int(self.n_games) < 1:
            raise ValueError(f"n_games must be >= 1, got {self.n_games}")
        set_(self, "n_games", int(self.n_games))
        for agent, obs_space, act_space in zip(self.agent_ids, self.observation_spaces, self.action_spaces):
            _check_space(agent, "observation", obs_space)
            _check_space(agent, "action", act_space)
        discrete = [isinstance(s, spaces.Discrete) for s in self.action_spaces]
        if any(discrete) and not all(discrete):
            raise TypeError("agents mix Discrete and Box action spaces; sb3-magail needs one kind per game")
        for role in set(self.roles):
            members = [i for i, r in enumerate(self.roles) if r == role]
            first = members[0]
            for i in members[1:]:
                if (
                    self.observation_spaces[i] != self.observation_spaces[first]
                    or self.action_spaces[i] != self.action_spaces[first]
                ):
                    raise ValueError(
                        f"agents {self.agent_ids[first]!r} and {self.agent_ids[i]!r} share role {role!r} "
                        "but have different spaces"
                    )
        groups = self.share_groups
        if groups is None:
            groups = self.groups_for("role")
        groups = tuple(tuple(int(i) for i in g) for g in groups)
        flat = sorted(i for g in groups for i in g)
        if flat != list(range(n)):
            raise ValueError(f"share_groups {groups} must partition the agent indices 0..{n - 1}")
        set_(self, "share_groups", groups)

        obs_dims = tuple(int(s.shape[0]) for s in self.observation_spaces)
        set_(self, "obs_dims", obs_dims)
        max_obs = max(obs_dims)
        low = np.full(max_obs, np.inf, dtype=np.float32)
        high = np.full(max_obs, -np.inf, dtype=np.float32)
        for s, d in zip(self.observation_spaces, obs_dims):
            low[:d] = np.minimum(low[:d], s.low)
            high[:d] = np.maximum(high[:d], s.high)
            if d < max_obs:  # padding is zero
                low[d:] = np.minimum(low[d:], 0.0)
                high[d:] = np.maximum(high[d:], 0.0)
        set_(self, "observation_space", spaces.Box(low=low, high=high, dtype=np.float32))
        if all(discrete):
            action_dims = tuple(int(s.n) for s in self.action_spaces)
            set_(self, "action_space", spaces.Discrete(max(action_dims)))
        else:
            action_dims = tuple(int(s.shape[0]) for s in self.action_spaces)
            max_act = max(action_dims)
            a_low = np.full(max_act, np.inf, dtype=np.float32)
            a_high = np.full(max_act, -np.inf, dtype=np.float32)
            for s, d in zip(self.action_spaces, action_dims):
                a_low[:d] = np.minimum(a_low[:d], s.low)
                a_high[:d] = np.maximum(a_high[:d], s.high)
            a_low[~np.isfinite(a_low)] = -1.0
            a_high[~np.isfinite(a_high)] = 1.0
            set_(self, "action_space", spaces.Box(low=a_low, high=a_high, dtype=np.float32))
        set_(self, "action_dims", action_dims)

    # ----------------------------------------------------------------------------------------------
    # sizes and names
    @property
    def n_agents(self) -> int:
        return len(self.agent_ids)

    @property
    def n_slots(self) -> int:
        return self.n_games * self.n_agents

    @property
    def discrete(self) -> bool:
        """Whether actions are Discrete (otherwise flat Box)."""
        return isinstance(self.action_space, spaces.Discrete)

    @property
    def is_heterogeneous(self) -> bool:
        return len(set(self.obs_dims)) > 1 or len(set(self.action_dims)) > 1

    def agent_index(self, agent: str | int) -> int:
        """Index of an agent given its id (or the index itself, checked)."""
        if isinstance(agent, (int, np.integer)):
            if not 0 <= int(agent) < self.n_agents:
                raise IndexError(f"agent index {agent} out of range for {self.n_agents} agents")
            return int(agent)
        try:
            return self.agent_ids.index(agent)
        except ValueError:
            raise KeyError(f"unknown agent {agent!r}; this game's agents are {list(self.agent_ids)}") from None

    def agents_matching(self, key: str | int) -> tuple[int, ...]:
        """Indices of the agents ``key`` names: an agent index, an agent id, or a role (all its agents)."""
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if 0 <= int(key) < self.n_agents:
                return (int(key),)
        elif isinstance(key, str):
            if key in self.agent_ids:
                return (self.agent_ids.index(key),)
            members = tuple(i for i, r in enumerate(self.roles) if r == key)
            if members:
                return members
        raise KeyError(
            f"{key!r} names no agent of this game: expected an agent index 0..{self.n_agents - 1}, an agent id "
            f"{list(self.agent_ids)} or a role {sorted(set(self.roles))}"
        )

    def groups_for(self, policy_sharing: str | Sequence[Sequence[int]]) -> tuple[tuple[int, ...], ...]:
        """Policy-sharing groups (tuples of agent indices) for a sharing mode.

        :param policy_sharing: ``"task"`` (the task's declared default), ``"role"`` (one network per role),
            ``"all"`` (one network for every agent; needs identical spaces) or ``"none"`` (one per agent),
            or explicit groups.
        """
        if isinstance(policy_sharing, str):
            if policy_sharing == "task":
                return self.share_groups  # type: ignore[return-value]
            if policy_sharing == "role":
                order: list[str] = []
                for r in self.roles:
                    if r not in order:
                        order.append(r)
                return tuple(tuple(i for i, r in enumerate(self.roles) if r == role) for role in order)
            if policy_sharing == "all":
                if not self._same_spaces(range(self.n_agents)):
                    raise ValueError(
                        "policy_sharing='all' needs every agent to have the same spaces; "
                        f"agents {list(self.agent_ids)} have observation sizes {list(self.obs_dims)} and action "
                        f"sizes {list(self.action_dims)}. Use 'role' or 'none'."
                    )
                return (tuple(range(self.n_agents)),)
            if policy_sharing == "none":
                return tuple((i,) for i in range(self.n_agents))
            raise ValueError(
                f"unknown policy_sharing {policy_sharing!r}; expected 'task', 'role', 'all', 'none' or a list of "
                "groups of agent indices"
            )
        groups = tuple(tuple(self.agent_index(i) for i in g) for g in policy_sharing)
        flat = sorted(i for g in groups for i in g)
        if flat != list(range(self.n_agents)):
            raise ValueError(f"policy-sharing groups {groups} must partition agents 0..{self.n_agents - 1}")
        for g in groups:
            if not self._same_spaces(g):
                raise ValueError(f"agents {[self.agent_ids[i] for i in g]} cannot share a network: spaces differ")
        return groups

    def _same_spaces(self, agents: Sequence[int]) -> bool:
        first = agents[0]
        return all(
            self.observation_spaces[i] == self.observation_spaces[first]
            and self.action_spaces[i] == self.action_spaces[first]
            for i in agents
        )

    def with_n_games(self, n_games: int) -> AgentLayout:
        """The same game with another number of copies."""
        return AgentLayout(
            self.agent_ids,
            self.roles,
            self.observation_spaces,
            self.action_spaces,
            n_games=n_games,
            share_groups=self.share_groups,
            task_id=self.task_id,
        )

    @property
    def game_name(self) -> str:
        """``task 'coop-nav' (agents [...])`` or ``a game with agents [...]``, for messages."""
        agents = f"agents {list(self.agent_ids)}"
        return f"task {self.task_id!r} ({agents})" if self.task_id is not None else f"a game with {agents}"

    def same_game(self, other: AgentLayout) -> bool:
        """Whether two layouts describe the same game (agents, roles and spaces; ``n_games`` may differ)."""
        return (
            self.agent_ids == other.agent_ids
            and self.observation_spaces == other.observation_spaces
            and self.action_spaces == other.action_spaces
        )

    # ----------------------------------------------------------------------------------------------
    # slot maps
    def slot(self, game: int, agent: str | int) -> int:
        """Flat VecEnv slot of ``agent`` in game copy ``game``."""
        return int(game) * self.n_agents + self.agent_index(agent)

    def game_of(self, slot: int | np.ndarray) -> int | np.ndarray:
        return np.asarray(slot) // self.n_agents if isinstance(slot, np.ndarray) else int(slot) // self.n_agents

    def agent_of(self, slot: int | np.ndarray) -> int | np.ndarray:
        return np.asarray(slot) % self.n_agents if isinstance(slot, np.ndarray) else int(slot) % self.n_agents

    def slots_of(self, agent: str | int) -> np.ndarray:
        """All slots (one per game) of one agent."""
        return np.arange(self.n_games) * self.n_agents + self.agent_index(agent)

    def to_joint(self, flat: np.ndarray) -> np.ndarray:
        """(n_slots, ...) -> (n_games, n_agents, ...)."""
        flat = np.asarray(flat)
        if flat.shape[0] != self.n_slots:
            raise ValueError(
                f"expected {self.n_slots} slots ({self.n_games} games x {self.n_agents}), got {flat.shape}"
            )
        return flat.reshape(self.n_games, self.n_agents, *flat.shape[1:])

    def to_flat(self, joint: np.ndarray) -> np.ndarray:
        """(n_games, n_agents, ...) -> (n_slots, ...)."""
        joint = np.asarray(joint)
        if joint.shape[:2] != (self.n_games, self.n_agents):
            raise ValueError(f"expected leading shape ({self.n_games}, {self.n_agents}), got {joint.shape}")
        return joint.reshape(self.n_slots, *joint.shape[2:])

    # ----------------------------------------------------------------------------------------------
    # padding
    def pad_observation(self, agent: str | int, obs: np.ndarray) -> np.ndarray:
        """One agent's true observation(s) (..., d_i) -> padded (..., d_max) float32."""
        i = self.agent_index(agent)
        obs = np.asarray(obs, dtype=np.float32)
        if obs.shape[-1] != self.obs_dims[i]:
            raise ValueError(
                f"agent {self.agent_ids[i]!r} observations have size {self.obs_dims[i]}, got shape {obs.shape}"
            )
        out = np.zeros((*obs.shape[:-1], self.observation_space.shape[0]), dtype=np.float32)
        out[..., : self.obs_dims[i]] = obs
        return out

    def unpad_observation(self, agent: str | int, obs: np.ndarray) -> np.ndarray:
        """Padded observation(s) (..., d_max) of one agent -> its true observation (..., d_i)."""
        i = self.agent_index(agent)
        return np.asarray(obs)[..., : self.obs_dims[i]]

    def agent_observations(self, flat_obs: np.ndarray) -> list[np.ndarray]:
        """Flat padded batch (n_slots, d_max) -> per-agent true observations, each (n_games, d_i)."""
        joint = self.to_joint(flat_obs)
        return [joint[:, i, : self.obs_dims[i]] for i in range(self.n_agents)]

    def joint_observation(self, flat_obs: np.ndarray) -> np.ndarray:
        """Flat padded batch (n_slots, d_max) -> concatenation of all agents' true observations (n_games, sum d_i)."""
        return np.concatenate(self.agent_observations(flat_obs), axis=-1)

    def unpad_action(self, agent: str | int, action: np.ndarray) -> np.ndarray:
        """Padded action(s) of one agent -> an action of its own space.

        Discrete: values outside ``[0, n_i)`` map to action 0 (SuperSuit's convention). Box: the first
        ``d_i`` components, clipped to the agent's bounds.
        """
        i = self.agent_index(agent)
        space = self.action_spaces[i]
        action = np.asarray(action)
        if isinstance(space, spaces.Discrete):
            a = action.astype(np.int64)
            return np.where((a >= 0) & (a < space.n), a, 0)
        return np.clip(action[..., : self.action_dims[i]], space.low, space.high).astype(space.dtype)

    def pad_action(self, agent: str | int, action: np.ndarray) -> np.ndarray:
        """One agent's own action(s) -> the padded action space."""
        i = self.agent_index(agent)
        action = np.asarray(action)
        if self.discrete:
            return action.astype(np.int64)
        out = np.zeros((*action.shape[:-1], self.action_space.shape[0]), dtype=np.float32)
        out[..., : self.action_dims[i]] = action
        return out

    def applied_action_table(self) -> np.ndarray:
        """For Discrete games: (n_agents, n_max) int64 table, ``table[i, a]`` = the action agent ``i``'s game
        applies for padded action ``a`` (``a`` itself when valid, else 0: :meth:`unpad_action`). Built once per
        layout (every rollout step reads it); callers must not modify it."""
        if not self.discrete:
            raise TypeError("applied_action_table is only defined for Discrete action spaces")
        table = self.__dict__.get("_applied_action_table")
        if table is None:
            padded = np.arange(self.action_space.n)
            table = np.stack([self.unpad_action(i, padded) for i in range(self.n_agents)])
            self.__dict__["_applied_action_table"] = table  # a cache, not a field (the dataclass is frozen)
        return table

    def applied_action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """For Box games: (n_agents, A_max) float32 ``low`` and ``high``, each agent's own bounds on its own
        components and 0 on the padding, so that ``clip(a, low, high)`` is the applied action (:meth:`unpad_action`)
        padded again with zeros."""
        if self.discrete:
            raise TypeError("applied_action_bounds is only defined for Box action spaces")
        a_max = self.action_space.shape[0]
        low = np.zeros((self.n_agents, a_max), dtype=np.float32)
        high = np.zeros((self.n_agents, a_max), dtype=np.float32)
        for i, (space, d) in enumerate(zip(self.action_spaces, self.action_dims)):
            low[i, :d], high[i, :d] = space.low, space.high
        return low, high

    def applied_actions(self, flat_actions: np.ndarray) -> np.ndarray:
        """Padded slot actions -> the padded form of what each agent's game applies (:meth:`unpad_action` padded
        again): a Discrete action outside an agent's range becomes 0, a Box action is clipped to the agent's own
        bounds and its padding components zeroed. The same shape as ``flat_actions`` (any whole number of games,
        slot-major); a fixed point: applying it twice changes nothing.

        Whatever scores or learns from actions (discriminators, rewards, critics) should see these: a sampled
        Gaussian action outside the bounds, or a padded action a game maps to 0, is not what happened.
        """
        actions = np.asarray(flat_actions)
        n = self.n_agents
        if actions.shape[0] % n:
            raise ValueError(f"expected whole games of {n} slots, got {actions.shape[0]} slots")
        if self.discrete:
            a = actions.reshape(-1, n).astype(np.int64)
            table = self.applied_action_table()
            valid = (a >= 0) & (a < table.shape[1])
            applied = table[np.arange(n)[None, :], np.where(valid, a, 0)]
            return np.where(valid, applied, 0).reshape(actions.shape)
        low, high = self.applied_action_bounds()
        joint = actions.reshape(-1, n, actions.shape[-1]).astype(np.float32)
        return np.clip(joint, low[None], high[None]).reshape(actions.shape)

    def valid_action_mask(self) -> np.ndarray:
        """For Discrete games: (n_agents, n_max) bool mask of each agent's real actions."""
        if not self.discrete:
            raise TypeError("valid_action_mask is only defined for Discrete action spaces")
        n_max = self.action_space.n
        return np.arange(n_max)[None, :] < np.asarray(self.action_dims)[:, None]

    def one_hot_actions(self, flat_actions: np.ndarray) -> list[np.ndarray]:
        """Flat padded actions (n_slots,) -> per-agent action features, each (n_games, k_i).

        Discrete actions become one-hot vectors of the agent's own size; Box actions are returned unpadded.
        """
        joint = self.to_joint(np.asarray(flat_actions))
        out = []
        for i in range(self.n_agents):
            a = self.unpad_action(i, joint[:, i])
            if self.discrete:
                a = np.eye(self.action_dims[i], dtype=np.float32)[a.reshape(-1)]
            out.append(a.astype(np.float32))
        return out

    # ----------------------------------------------------------------------------------------------
    # joint views (centralized critics and discriminators)
    @property
    def action_feature_size(self) -> int:
        """Per-slot size of an action feature: one-hot over the padded ``n`` (Discrete) or the padded Box."""
        return int(self.action_space.n) if self.discrete else int(self.action_space.shape[0])

    def feature_index(self, obs_agents: Sequence[int], action_agents: Sequence[int]) -> np.ndarray:
        """Columns of a joint feature vector, as indices into one game's row
        ``[padded obs of agent 0, ..., agent n-1 | action features of agent 0, ..., agent n-1]``
        (length ``n_agents * (d_max + action_feature_size)``).

        The vector is the true observations of ``obs_agents`` followed by the true-size action features
        (one-hot of the agent's own ``n``, or its own Box components) of ``action_agents``, in the given order.
        A centralized critic of agent ``i`` uses ``([i, *others], others)``; a centralized discriminator
        ``(all, all)``; a decentralized one ``([i], [i])``.
        """
        d_pad, k_pad = self.observation_space.shape[0], self.action_feature_size
        act_offset = self.n_agents * d_pad
        index: list[int] = []
        for j in obs_agents:
            index += range(j * d_pad, j * d_pad + self.obs_dims[j])
        for j in action_agents:
            index += range(act_offset + j * k_pad, act_offset + j * k_pad + self.action_dims[j])
        return np.asarray(index, dtype=np.int64)

    def describe(self) -> str:
        """Human-readable table of the layout."""
        lines = [f"{self.n_games} game(s) x {self.n_agents} agents = {self.n_slots} slots"]
        for i, agent in enumerate(self.agent_ids):
            group = next(g for g, members in enumerate(self.share_groups) if i in members)  # type: ignore[union-attr]
            lines.append(
                f"  [{i}] {agent:<14} role={self.roles[i]:<10} obs={self.observation_spaces[i].shape} "
                f"act={self.action_spaces[i]} group={group}"
            )
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"AgentLayout(task_id={self.task_id!r}, agent_ids={self.agent_ids}, roles={self.roles}, "
            f"n_games={self.n_games})"
        )
