"""Multiwalker variants for the paper's cooperative-control experiment (section 5.2).

The paper trains the expert on flat ground with a heavy package and imitates on bumpy ground with a lighter
package. PettingZoo's multiwalker (``pettingzoo.sisl.multiwalker_v10`` in PettingZoo 1.27/1.28; ``multiwalker_v9``
now raises ``DeprecatedEnv``) exposes bumpy terrain only as the class attribute ``hardcore`` and fixes the package
density at 1.0 inside ``_generate_package``; the small subclass below makes both settable without touching
anything else of the game.

Failures: on the step an episode ends, every agent's info holds ``"failure"``: ``True`` when a walker fell or the
package fell (touched the ground or slid behind the start), ``False`` when the package reached the end of the
terrain or the episode was truncated at ``max_cycles``. :func:`sb3_magail.evaluation.evaluate` turns it
into ``EvaluationResult.failure_rate``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_magail.common.optional import require

#: stock package density of PettingZoo's multiwalker (the "heavy" package of the easy variant)
HEAVY_PACKAGE_DENSITY = 1.0
#: density of the lighter package used by ``multiwalker-hard``
LIGHT_PACKAGE_DENSITY = 0.5


def multiwalker_parallel_env(hardcore: bool = False, package_density: float = HEAVY_PACKAGE_DENSITY, **kwargs: Any):
    """A PettingZoo parallel multiwalker game with configurable terrain and package density.

    :param hardcore: bumpy terrain (stumps, stairs, pits) instead of flat ground
    :param package_density: density of the package the walkers carry (stock: 1.0)
    :param kwargs: passed to PettingZoo's multiwalker ``raw_env`` (``n_walkers``, ``max_cycles``, ...)
    """
    require("pettingzoo.sisl", "sisl", "the multiwalker tasks")
    from pettingzoo.sisl.multiwalker import multiwalker as mw
    from pettingzoo.sisl.multiwalker.multiwalker_base import MultiWalkerEnv
    from pettingzoo.utils import wrappers
    from pettingzoo.utils.conversions import aec_to_parallel

    if package_density <= 0:
        raise ValueError(f"package_density must be positive, got {package_density}")

    class _Variant(MultiWalkerEnv):
        def _generate_package(self) -> None:
            super()._generate_package()
            for fixture in self.package.fixtures:
                fixture.density = package_density
            self.package.ResetMassData()

    _Variant.hardcore = bool(hardcore)
    raw = mw.raw_env(**kwargs)
    raw.env.close()
    raw.env = _Variant(**kwargs)
    env = wrappers.OrderEnforcingWrapper(wrappers.ClipOutOfBoundsWrapper(raw))
    return _FailureInfo(aec_to_parallel(env), raw.env)


def game_failed(game: Any) -> bool:
    """Whether a multiwalker game (``MultiWalkerEnv``) ended by a fall: a walker, or the package (ground contact
    or behind the start line)."""
    return bool(np.any(game.fallen_walkers) or game.game_over or game.package.position.x < 0)


def _failure_info_wrapper():
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    class FailureInfo(BaseParallelWrapper):
        """Adds ``info[agent]["failure"]`` on the step the game terminates (see the module docstring)."""

        def __init__(self, env: Any, game: Any):
            super().__init__(env)
            self._game = game

        def step(self, actions):
            obs, rewards, terms, truncs, infos = self.env.step(actions)
            if any(terms.values()) or any(truncs.values()):
                failed = any(terms.values()) and game_failed(self._game)
                infos = {agent: {**infos.get(agent, {}), "failure": failed} for agent in set(infos) | set(terms)}
            return obs, rewards, terms, truncs, infos

    return FailureInfo


def _FailureInfo(env: Any, game: Any):
    return _failure_info_wrapper()(env, game)
