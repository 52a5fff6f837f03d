"""The two sides of a two-sided game: keep-away, predator-prey, or a game of your own.

One reading for everyone who needs them (the zero-sum discriminator, cross-play, the grid's competitive family
and its tables). The order is always the task registry's (:attr:`~sb3_magail.envs.tasks.TaskSpec.sides`): side 1
is the **adversary** (keep-away's adversary, predator-prey's predators), side 2 the **agent** (keep-away's agent,
predator-prey's prey), the paper's "agent" of its cross-play Table 2.

>>> from sb3_magail.envs.sides import declared_sides
>>> declared_sides("predator-prey")
(('predator',), ('prey',))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

from sb3_magail.envs.layout import AgentLayout
from sb3_magail.envs.tasks import get_task

#: the positions of the two sides in every ``sides`` pair
ADVERSARY, AGENT = 0, 1


class Sides(NamedTuple):
    """A game's two sides, as named (roles, agent ids or agent indices) and as agent indices (sorted)."""

    adversary: tuple[Any, ...]
    agent: tuple[Any, ...]
    adversary_members: tuple[int, ...]
    agent_members: tuple[int, ...]

    @property
    def members(self) -> list[list[int]]:
        """``[side 1 indices, side 2 indices]``."""
        return [list(self.adversary_members), list(self.agent_members)]


def declared_sides(task_id: str | None) -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """``(adversary roles, agent roles)`` the registered task declares; ``None`` for a one-sided task, or for
    ``task_id=None`` (a game that is not a registered task)."""
    if task_id is None:
        return None
    sides = get_task(task_id).sides
    if sides is None:
        return None
    adversary, agent = sides
    return tuple(adversary), tuple(agent)


def _side_keys(side: Any) -> tuple[Any, ...]:
    """One side's members: a single role, agent id or index, or a sequence of them."""
    return (side,) if isinstance(side, str) or not isinstance(side, Sequence) else tuple(side)


def _naming(layout: AgentLayout) -> str:
    return (
        f"roles {sorted(set(layout.roles))}, agent ids {list(layout.agent_ids)} or an agent index "
        f"0..{layout.n_agents - 1}"
    )


def game_sides(layout: AgentLayout, sides: Any = None, *, needed_by: str, how_to_pass: str) -> Sides:
    """The two sides of the game ``layout`` describes.

    :param layout: the game's agents
    :param sides: ``(adversary side, agent side)``, each a role, an agent id, an agent index or a sequence of them;
        ``None``: the sides the task registry declares for ``layout.task_id``
    :param needed_by: who asks, for the messages (``"cross-play"``, ``"the zero-sum discriminator"``)
    :param how_to_pass: how that caller takes sides, for the message when none are known
    :raises ValueError: no sides given nor declared, a name that is no agent of the game, or two sides that do not
        split the agents in two non-empty parts
    """
    if sides is None:
        sides = declared_sides(layout.task_id)
        if sides is None:
            reason = (
                f"the task declares none ({layout.task_id!r} has no sides)"
                if layout.task_id is not None
                else "this game is not a registered task, so nothing declares its sides"
            )
            raise ValueError(
                f"{needed_by} needs the game's two sides, and {reason}: pass {how_to_pass}, each side named by "
                f"{_naming(layout)} (this game: agents {list(layout.agent_ids)}, roles "
                f"{list(dict.fromkeys(layout.roles))})"
            )
    if isinstance(sides, str) or len(sides) != 2:
        raise ValueError(f"sides must be (adversary side, agent side), got {sides!r}")
    named = tuple(_side_keys(side) for side in sides)
    members = []
    for side in named:
        found: set[int] = set()
        for key in side:
            try:
                found.update(layout.agents_matching(key))
            except KeyError:
                raise ValueError(
                    f"sides name {key!r}, which is neither roles nor agent ids of this game (nor an agent index): "
                    f"{_naming(layout)}"
                ) from None
        members.append(tuple(sorted(found)))
    adversary, agent = members
    if not adversary or not agent or set(adversary) & set(agent) or len(adversary) + len(agent) != layout.n_agents:
        raise ValueError(
            f"sides {sides!r} must split the agents {list(layout.agent_ids)} in two non-empty sides (they name "
            f"agents {list(adversary)} and {list(agent)}); name each side's members by {_naming(layout)}"
        )
    return Sides(named[ADVERSARY], named[AGENT], adversary, agent)


def task_sides(layout: AgentLayout) -> list[list[int]] | None:
    """Agent indices of the two sides a registered task declares (``None`` when it declares none)."""
    if declared_sides(layout.task_id) is None:
        return None
    return game_sides(layout, needed_by="task_sides", how_to_pass="sides").members


__all__ = ["ADVERSARY", "AGENT", "Sides", "declared_sides", "game_sides", "task_sides"]
