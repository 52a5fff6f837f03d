"""Batched particle environments: mpe2's four paper scenarios simulated for many games at once in numpy.

``make_vec_env(task, n_envs, backend="batched")`` returns a :class:`BatchedParticleVecEnv`: every game of the
VecEnv lives in a few float64 arrays (positions, velocities, utterances, goals) and one step is a fixed number
of array operations whatever the number of games, with no Python loop over games or agents (the only
per-slot Python work is building the ``infos`` list SB3 requires, and the episode statistics at episode ends).

Why our own simulator: mpe2 steps one game at a time in Python. VMAS vectorizes MPE in torch but is GPLv3,
depends on legacy ``gym``, and its dynamics are not mpe2's (``docs/background.md``, section 4); JaxMARL
(Apache-2.0) needs JAX. Nothing else reproduces mpe2, and demonstrations, experts and trained models must move
between backends unchanged, so the maths here is mpe2's, written vectorized (``core.py``: ``World.step``;
``scenarios.py``: ``simple_spread``, ``simple_speaker_listener``, ``simple_push``, ``simple_tag``), with mpe2's
operations in mpe2's order so that states agree to the last bit.

Random streams: each game has its own PCG64 stream, consumed exactly as mpe2's ``np_random`` would be
(``streams.py``), so a game seeded with ``s`` starts where ``mpe2_env.reset(seed=s)`` starts and its
autoresets continue like the PettingZoo game's. With the same seed and actions, the batched and the PettingZoo
backend produce the same observations, rewards and episode ends.

What it is checked against (``tests/test_batched.py``): mpe2 itself, game by game: states loaded from reset
mpe2 worlds (:meth:`BatchedParticleVecEnv.set_state_from_mpe`) stepped 50 steps with the same random actions,
through the time limit and the autoreset, comparing observations, rewards, terminations and truncations; the
PettingZoo backend under the same seed over several episodes; reset distributions against mpe2's.

Deviations: none known in the simulated configurations. Not simulated (``ValueError``, use
``backend="pettingzoo"``): continuous actions, rendering, ``benchmark_data``, curriculum mode and the
partial-observability options (``num_agent_neighbors``, ``num_landmark_neighbors``, ``radius``). mpe2 quirks
reproduced on purpose: the speaker of ``simple_speaker_listener`` has a random position that nothing uses (it
is drawn, so the stream stays aligned); every predator of ``simple_tag`` is rewarded for every predator's
catch; a good agent's colour in ``simple_push`` (part of its observation) encodes the goal.
"""

from __future__ import annotations

from typing import Any

from sb3_magail.envs.batched.core import ParticleState, WorldSpec
from sb3_magail.envs.batched.scenarios import (
    SCENARIOS,
    ParticleScenario,
    SimplePush,
    SimpleSpeakerListener,
    SimpleSpread,
    SimpleTag,
    make_scenario,
)
from sb3_magail.envs.batched.streams import GameStreams
from sb3_magail.envs.batched.vec_env import BatchedParticleVecEnv
from sb3_magail.envs.tasks import TaskSpec


def make_batched_vec_env(
    task: TaskSpec | str,
    n_envs: int = 1,
    env_kwargs: dict[str, Any] | None = None,
    roles: dict[str, str] | None = None,
) -> BatchedParticleVecEnv:
    """The batched backend of :func:`sb3_magail.envs.make_vec_env`.

    :param task: a registered particle task (``TaskSpec`` or id)
    :param n_envs: number of games
    :param env_kwargs: the game's constructor keywords (the task's protocol with overrides applied)
    :param roles: explicit agent roles
    """
    return BatchedParticleVecEnv(task, n_envs=n_envs, env_kwargs=env_kwargs, roles=roles)


__all__ = [
    "SCENARIOS",
    "BatchedParticleVecEnv",
    "GameStreams",
    "ParticleScenario",
    "ParticleState",
    "SimplePush",
    "SimpleSpeakerListener",
    "SimpleSpread",
    "SimpleTag",
    "WorldSpec",
    "make_batched_vec_env",
    "make_scenario",
]
