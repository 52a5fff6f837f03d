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
