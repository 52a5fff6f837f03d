"""The bundled demonstration sets (``sb3_magail/data/bundled/<task>.npz``): how they were collected, and what a
model falls back to when it is given none (:func:`resolve_demonstrations`, shared by MAGAIL and the baselines).

``sb3-magail collect-bundled`` regenerates the sets with these values; benchmarks that collect sets of their own
take the same protocol from here.
"""

from __future__ import annotations

import logging
import os
from typing import Any

from sb3_magail.data.demonstrations import Demonstrations
from sb3_magail.data.io import check_compatible, load_demonstrations
from sb3_magail.data.transforms import subsample_demonstrations
from sb3_magail.envs.layout import AgentLayout
from sb3_magail.errors import UsageError

#: collection seed of each bundled demonstration set
BUNDLED_SEEDS = {"coop-nav": 4000, "coop-comm": 4001, "keep-away": 4002, "predator-prey": 4003}
#: episodes (of 50 steps) in each bundled set of a particle task
BUNDLED_EPISODES = 400
#: game copies stepped together while collecting
BUNDLED_N_ENVS = 10
#: the bundled episodes a model given no demonstrations imitates (the first ones of its task's set)
DEFAULT_DEMO_EPISODES = 200

_log = logging.getLogger(__name__)


def resolve_demonstrations(
    demonstrations: Any, layout: AgentLayout, owner: str, verbose: int = 0, subsample: int = 1
) -> tuple[Demonstrations, str | None]:
    """What a model's ``demonstrations=`` names, loaded and checked against the model's game.

    :param demonstrations: a :class:`~sb3_magail.data.Demonstrations`, a path to a saved set, a bundled task name,
        or ``None`` for the first :data:`DEFAULT_DEMO_EPISODES` episodes of the game's own bundled set
    :param layout: the model's agent layout (the set must fit it: :func:`~sb3_magail.data.check_compatible`)
    :param owner: the model's class name, for messages
    :param verbose: ``>= 1`` prints the fallback to the bundled set
    :param subsample: keep every ``K``-th transition of each episode of whichever set it is (1: all of them;
        :func:`~sb3_magail.data.transforms.subsample_demonstrations`); a set that is already subsampled is
        subsampled again (factors multiply)
    :return: ``(demonstrations, bundled task)``: the task id when the bundled set was taken for ``None``
    :raises ValueError: ``None`` for a game outside the registry (there is no bundled set to fall back on)
    :raises TypeError: anything else than the kinds above
    """
    fallback = None
    if demonstrations is None:
        if layout.task_id is None:
            raise UsageError(
                f"{owner} needs demonstrations: pass demonstrations=<Demonstrations, path or bundled task name> "
                "(this game is not a registered task, so there is no bundled set to fall back on)"
            )
        fallback = layout.task_id
        demonstrations = load_demonstrations(fallback, n_episodes=DEFAULT_DEMO_EPISODES)
        message = (
            f"{owner}: no demonstrations given; using the bundled {DEFAULT_DEMO_EPISODES} episodes of {fallback!r}"
        )
        _log.info(message)
        if verbose >= 1:
            print(message)
    elif isinstance(demonstrations, (str, os.PathLike)):
        demonstrations = load_demonstrations(demonstrations)
    if not isinstance(demonstrations, Demonstrations):
        raise TypeError(
            "demonstrations must be a Demonstrations dataset, a path or a bundled task name, not "
            f"{type(demonstrations).__name__}"
        )
    check_compatible(demonstrations, layout)
    return subsample_demonstrations(demonstrations, subsample), fallback


__all__ = [
    "BUNDLED_EPISODES",
    "BUNDLED_N_ENVS",
    "BUNDLED_SEEDS",
    "DEFAULT_DEMO_EPISODES",
    "resolve_demonstrations",
]
