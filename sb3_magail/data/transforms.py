"""New demonstration sets made from old ones: time subsampling and observation-only sets.

Both return a :class:`~sb3_magail.data.Demonstrations` of the same episodes (same count, order, ``terminal`` flags
and episode ``info``, plus a record of what was done), so everything that takes a dataset takes the result.

**Subsampling** (:func:`subsample_demonstrations`, ``demos.subsample(K)``, ``load_demonstrations(...,
subsample=K)``) keeps the transitions at steps ``0, K, 2K, ...`` of each episode, as Ho & Ermon (2016) subsample
GAIL's demonstrations (every 20th transition). What the result is:

- the episode count and every episode's boundaries stay: an episode of ``T`` steps becomes one of
  ``ceil(T / K)`` steps, its ``terminal`` flag and ``info`` kept; ``info["subsample"]`` records the factor (factors
  multiply when a set is subsampled again, the kept steps being the multiples of the product) and
  ``info["subsampled_from"]`` the original length;
- observations: row ``j`` is the observation before original step ``j * K``, and the last row the episode's final
  observation; actions and rewards are those of the kept steps. So the (observation, action) pairs are exact
  expert samples, and BC and the state or state-action discriminators see a sparser sample of the expert's
  occupancy, with fewer transitions. The *next* observation of a kept step is ``K`` steps later (the last one up to
  ``K`` steps later), not the one-step successor: nothing that models one-step dynamics should read it;
- the rewards of a subsampled episode sum over the kept steps only, so its returns are not the expert's score.

**Observation-only sets** (:func:`without_actions`, ``demos.without_actions()``) keep observations, rewards, flags
and infos and drop the actions: every episode's ``actions`` is ``None`` and ``demos.has_actions`` is ``False``.
They save and load like any set (the file has no action arrays and its format record says ``"actions": false``).
What needs actions refuses them with a :class:`~sb3_magail.data.DemonstrationError` or
:class:`~sb3_magail.errors.UsageError` that says so: behaviour cloning (MAGAIL's ``bc_pretrain_steps`` and
``bc_coef``, the BC and GAIL baselines), the ``imitation`` conversions, a state-action or zero-sum discriminator.
MAGAIL trains on them with a state-only discriminator, ``disc_kwargs={"use_actions": False}``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_magail.data.demonstrations import DemonstrationError, Demonstrations, MultiAgentEpisode


def check_subsample(subsample: Any) -> int:
    """``subsample`` as an int; a ``TypeError`` or ``ValueError`` saying what is expected unless it is a positive
    integer (1 keeps every transition)."""
    if isinstance(subsample, (bool, np.bool_)) or not isinstance(subsample, (int, np.integer)):
        raise TypeError(
            f"subsample must be a positive integer K (keep every K-th transition; 1 keeps all), got {subsample!r}"
        )
    if subsample < 1:
        raise ValueError(
            f"subsample must be a positive integer K (keep every K-th transition; 1 keeps all), got {subsample}"
        )
    return int(subsample)


def _subsample_episode(episode: MultiAgentEpisode, k: int) -> MultiAgentEpisode:
    steps = np.arange(0, episode.length, k)
    rows = np.append(steps, episode.length)  # the kept steps' observations, then the final one
    info = dict(episode.info)
    info["subsampled_from"] = int(info.get("subsampled_from", episode.length))
    info["subsample"] = int(info.get("subsample", 1)) * k
    actions = None if episode.actions is None else {a: x[steps] for a, x in episode.actions.items()}
    return MultiAgentEpisode(
        agent_ids=episode.agent_ids,
        observations={a: x[rows] for a, x in episode.observations.items()},
        actions=actions,
        rewards={a: x[steps] for a, x in episode.rewards.items()},
        terminal=episode.terminal,
        info=info,
    )


def subsample_demonstrations(demos: Demonstrations, subsample: int) -> Demonstrations:
    """Every ``subsample``-th transition of each episode (steps ``0, K, 2K, ...``), episode boundaries kept.

    :param demos: the dataset
    :param subsample: ``K >= 1``; 1 returns ``demos`` itself
    :raises TypeError, ValueError: ``K`` is not a positive integer
    """
    k = check_subsample(subsample)
    if k == 1:
        return demos
    return Demonstrations([_subsample_episode(e, k) for e in demos], demos.metadata)


def without_actions(demos: Demonstrations) -> Demonstrations:
    """The same episodes without their actions (``episode.actions is None``): observation-only demonstrations
    (:meth:`Demonstrations.without_actions <sb3_magail.data.Demonstrations.without_actions>`)."""
    return demos.without_actions()


def require_actions(demos: Demonstrations, needed_by: str) -> None:
    """Raise a :class:`DemonstrationError` when ``demos`` has no actions, naming who needed them."""
    if not demos.has_actions:
        raise DemonstrationError(
            f"{needed_by} needs the demonstrated actions, but this demonstration set has no actions (it is "
            "observation-only, e.g. made by demos.without_actions()); use a set with actions, or an algorithm that "
            'learns from observations: MAGAIL with a state-only discriminator, disc_kwargs={"use_actions": False}, '
            "and bc_pretrain_steps=0, bc_coef=0"
        )


__all__ = ["check_subsample", "require_actions", "subsample_demonstrations", "without_actions"]
