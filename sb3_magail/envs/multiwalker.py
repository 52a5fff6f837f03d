"""Multiwalker variants for the paper's cooperative-control experiment (section 5.1.2).

The paper trains the expert on flat ground with a heavy package and imitates on bumpy ground with a lighter
package. PettingZoo's ``multiwalker_v9`` exposes bumpy terrain only as the class attribute ``hardcore`` and
fixes the package density at 1.0 inside ``_generate_package``; the small subclass below makes both
settable without touching anything else of the game.
"""

from __future__ import annotations

from typing import Any

from sb3_magail.common.optional import require

#: stock package density of PettingZoo's multiwalker (the "heavy" package of the easy variant)
HEAVY_PACKAGE_DENSITY = 1.0
#: density of the lighter package used by ``multiwalker-hard``
LIGHT_PACKAGE_DENSITY = 0.5


def multiwalker_parallel_env(hardcore: bool = False, package_density: float = HEAVY_PACKAGE_DENSITY, **kwargs: Any):
    """A PettingZoo parallel multiwalker game with configurable terrain and package density.

    :param hardcore: bumpy terrain (stumps, stairs, pits) instead of flat ground
    :param package_density: density of the package the walkers carry (stock: 1.0)
    :param kwargs: passed to ``pettingzoo.sisl.multiwalker_v9`` (``n_walkers``, ``max_cycles``, ...)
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
    return aec_to_parallel(env)
