"""Torch side of the joint views: one game's row of all slots' padded observations and action features.

:meth:`sb3_magail.envs.AgentLayout.feature_index` says which columns of that row make up a critic's or a
discriminator's input; :func:`joint_rows` builds the rows from the flat slot batch.
"""

from __future__ import annotations

import torch as th
from torch import nn

from sb3_magail.envs.layout import AgentLayout


def action_features(actions: th.Tensor, layout: AgentLayout, n_games: int) -> th.Tensor:
    """Padded slot actions (n_games * n_agents,) or (n_games * n_agents, A) -> (n_games, n_agents * K).

    Discrete actions become one-hot vectors over the padded ``n`` (the true-size part is selected later by
    ``feature_index``); Box actions are used as they are.
    """
    if layout.discrete:
        one_hot = nn.functional.one_hot(actions.long().reshape(n_games, layout.n_agents), layout.action_feature_size)
        return one_hot.to(th.float32).reshape(n_games, -1)
    return actions.to(th.float32).reshape(n_games, -1)


def applied_actions(actions: th.Tensor, layout: AgentLayout) -> th.Tensor:
    """Torch form of :meth:`AgentLayout.applied_actions`: padded slot actions -> the padded form of what the
    game applies (Discrete out-of-range -> 0; Box clipped to each agent's own bounds, padding zeroed)."""
    n = layout.n_agents
    if actions.shape[0] % n:
        raise ValueError(f"expected whole games of {n} slots, got {actions.shape[0]} slots")
    if layout.discrete:
        table = th.as_tensor(layout.applied_action_table(), device=actions.device)
        a = actions.long().reshape(-1, n)
        valid = (a >= 0) & (a < table.shape[1])
        applied = table[th.arange(n, device=a.device)[None, :], th.where(valid, a, th.zeros_like(a))]
        return th.where(valid, applied, th.zeros_like(applied)).reshape(actions.shape).to(actions.dtype)
    low, high = (th.as_tensor(b, device=actions.device) for b in layout.applied_action_bounds())
    joint = actions.to(th.float32).reshape(-1, n, actions.shape[-1])
    return th.clamp(joint, low[None], high[None]).reshape(actions.shape)


def joint_rows(obs: th.Tensor, actions: th.Tensor, layout: AgentLayout) -> th.Tensor:
    """Flat slot batch -> one row per game: ``[padded obs of all agents | action features of all agents]``.

    :param obs: (n_games * n_agents, d_max) padded observations, game-major
    :param actions: the same slots' padded actions
    :return: (n_games, n_agents * (d_max + K))
    """
    n_games = obs.shape[0] // layout.n_agents
    if n_games * layout.n_agents != obs.shape[0]:
        raise ValueError(f"a joint batch needs whole games of {layout.n_agents} slots, got {obs.shape[0]} slots")
    return th.cat([obs.reshape(n_games, -1), action_features(actions, layout, n_games)], dim=1)
