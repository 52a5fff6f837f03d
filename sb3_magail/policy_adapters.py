"""Policy adapters: anything :func:`sb3_magail.evaluation.evaluate` and
:func:`sb3_magail.data.collect.collect_demonstrations` accept, as one function ``obs_batch -> action_batch`` over a
multi-agent VecEnv's slots.

A policy is an SB3 model (``.predict``), a callable over the slot batch, ``"random"`` (:class:`RandomPolicy`,
uniform over each agent's own action space), or a mapping ``{agent id or role: policy}`` that gives each policy
its agents' slots (cross-play; :func:`policy_owners` says which key plays which agent).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sb3_magail.envs.layout import AgentLayout

PolicyLike = Any  # an SB3 model (has .predict), a callable obs_batch -> action_batch, or "random"


class RandomPolicy:
    """Uniform actions over each agent's *own* action space, written into the padded VecEnv space.

    :param layout: the VecEnv's agent layout
    :param seed: seed of the policy's own random stream
    """

    def __init__(self, layout: AgentLayout, seed: int | None = None):
        self.layout = layout
        self.rng = np.random.default_rng(seed)
        self._agent_of_slot = np.tile(np.arange(layout.n_agents), layout.n_games)
        if layout.discrete:
            self._n = np.asarray(layout.action_dims)[self._agent_of_slot]
        else:
            space = layout.action_space
            self._low = np.zeros((layout.n_slots, space.shape[0]), dtype=np.float32)
            self._high = np.zeros_like(self._low)
            for i, s in enumerate(layout.action_spaces):
                d = layout.action_dims[i]
                self._low[self._agent_of_slot == i, :d] = s.low
                self._high[self._agent_of_slot == i, :d] = s.high

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        n_slots = np.shape(obs)[0]
        if n_slots != self.layout.n_slots:
            raise ValueError(f"RandomPolicy was built for {self.layout.n_slots} slots, got {n_slots} observations")
        if self.layout.discrete:
            return np.floor(self.rng.random(n_slots) * self._n).astype(np.int64)
        return self.rng.uniform(self._low, self._high).astype(np.float32)


def as_policy_fn(policy: PolicyLike, layout: AgentLayout, deterministic: bool = False, seed: int | None = None):
    """Turn anything ``evaluate`` accepts into ``fn(obs_batch) -> action_batch`` over the VecEnv's slots.

    A mapping ``{agent id or role: policy}`` combines policies: each acts for its agents' slots (cross-play).
    """
    if isinstance(policy, str):
        if policy != "random":
            raise ValueError(f"unknown policy name {policy!r}; the only named policy is 'random'")
        return RandomPolicy(layout, seed=seed)
    if isinstance(policy, Mapping):
        return _combined_policy(policy, layout, deterministic, seed)
    if hasattr(policy, "predict"):

        def predict(obs: np.ndarray) -> np.ndarray:
            actions, _ = policy.predict(obs, deterministic=deterministic)
            return actions

        return predict
    if callable(policy):
        return policy
    raise TypeError(
        f"cannot evaluate {type(policy).__name__}: pass an SB3 model, a callable obs_batch -> actions, 'random', "
        "or a mapping from agent id / role to one of those"
    )


def agents_and_roles(layout: AgentLayout) -> str:
    return (
        f"agent ids {list(layout.agent_ids)}, roles {list(dict.fromkeys(layout.roles))} ("
        + ", ".join(f"{a}: {r}" for a, r in zip(layout.agent_ids, layout.roles))
        + ")"
    )


def policy_owners(layout: AgentLayout, keys: Any) -> tuple[str, ...]:
    """Which key of a cross-play mapping plays each agent, in agent order: a key is an agent id or a role.

    Predator-prey's agents are ``adversary_0..2`` and ``agent_0`` (PettingZoo's ids) and its roles are
    ``predator`` and ``prey`` (the registry's); ``{"predator": a, "prey": b}`` and
    ``{"adversary_0": a, "adversary_1": a, "adversary_2": a, "agent_0": b}`` are the same mapping.

    :param layout: the game's agent layout
    :param keys: the mapping's keys
    :raises KeyError: a key is neither an agent id nor a role (the message lists both, with each agent's role)
    :raises ValueError: an agent is claimed by two keys, or by none
    """
    owner: list[str | None] = [None] * layout.n_agents
    for key in keys:
        members = [i for i, (a, r) in enumerate(zip(layout.agent_ids, layout.roles)) if key in (a, r)]
        if not members:
            raise KeyError(
                f"{key!r} is neither an agent id nor a role of "
                f"{f'task {layout.task_id!r}' if layout.task_id is not None else 'this game'}: a policy is given by "
                f"agent id or by role; it has {agents_and_roles(layout)}"
            )
        for i in members:
            if owner[i] is not None and owner[i] != key:
                raise ValueError(f"agent {layout.agent_ids[i]!r} is claimed by both {owner[i]!r} and {key!r}")
            owner[i] = key
    missing = [layout.agent_ids[i] for i, o in enumerate(owner) if o is None]
    if missing:
        raise ValueError(
            f"no policy given for agents {missing}; give every agent one, by agent id or by role: "
            f"{agents_and_roles(layout)}"
        )
    return tuple(owner)  # type: ignore[arg-type]


def _combined_policy(policies: Mapping[str, PolicyLike], layout: AgentLayout, deterministic: bool, seed: int | None):
    owner = policy_owners(layout, policies)
    fns = {key: as_policy_fn(p, layout, deterministic, seed) for key, p in policies.items()}
    slot_owner = np.array([owner[i] for i in range(layout.n_agents)] * layout.n_games, dtype=object)

    def act(obs: np.ndarray) -> np.ndarray:
        out = None
        for key, fn in fns.items():
            actions = np.asarray(fn(obs))
            if out is None:
                out = actions.copy()
            mask = slot_owner == key
            out[mask] = actions[mask]
        return out

    return act


def check_same_game(policy: PolicyLike, layout: AgentLayout) -> None:
    """A model (or each model of a cross-play mapping) must have been trained on the game it is evaluated on."""
    models = policy.values() if isinstance(policy, Mapping) else [policy]
    for model in models:
        trained = getattr(model, "agent_layout", None)
        if isinstance(trained, AgentLayout) and not trained.same_game(layout):
            raise ValueError(
                f"the model was trained on {trained.game_name} and cannot play {layout.game_name}: agents or "
                "spaces differ. Evaluate it on its own task, or pass a model trained on this one"
            )


__all__ = ["PolicyLike", "RandomPolicy", "agents_and_roles", "as_policy_fn", "check_same_game", "policy_owners"]
