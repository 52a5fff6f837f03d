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
#: density of the lighter package used by ``multiwalker-hard`` and ``multiwalker-bumpy``
LIGHT_PACKAGE_DENSITY = 0.5
#: ``bumps`` of ``multiwalker-bumpy``: the ground on which MAGAIL's BC from 10 flat-ground demonstrations falls in
#: about 40% of the episodes, the paper's BC's 39.8% (``docs/multiwalker-calibration.md``,
#: ``benchmarks/multiwalker_calibration.py``), where on the obstacle course of ``multiwalker-hard`` it falls in ~87%
CALIBRATED_BUMPS = 2.0


def multiwalker_parallel_env(
    hardcore: bool = False,
    package_density: float = HEAVY_PACKAGE_DENSITY,
    bumps: float = 1.0,
    direct: bool = True,
    **kwargs: Any,
):
    """A PettingZoo parallel multiwalker game with configurable terrain and package density.

    :param hardcore: obstacles (stumps, stairs, pits) instead of flat ground
    :param package_density: density of the package the walkers carry (stock: 1.0)
    :param bumps: scale of the ground's random slope changes. PettingZoo's grass is a random walk of slopes, each
        terrain step adding ``uniform(-1, 1) / SCALE`` (``bumps=1``, the stock game: nearly flat); ``bumps=b``
        multiplies each of those draws by ``b`` (the same draws, so the same ground at 1 and steeper hills above),
        and leaves the obstacles of ``hardcore`` alone
    :param direct: with ``terminate_on_fall`` (the default), step the game directly instead of through
        PettingZoo's AEC game, order-enforcing and clipping wrappers and AEC-to-parallel conversion: the same
        observations, rewards and ends (``tests/test_multiwalker.py`` checks them step by step) at a fraction of
        the Python overhead (``docs/performance.md``). Without ``terminate_on_fall`` walkers leave one by one
        and the PettingZoo path is used
    :param kwargs: passed to PettingZoo's multiwalker ``raw_env`` (``n_walkers``, ``max_cycles``, ...)
    """
    require("pettingzoo.sisl", "sisl", "the multiwalker tasks")
    require("Box2D", "sisl", "the multiwalker tasks")  # pettingzoo.sisl imports without it; the game does not
    from pettingzoo.sisl.multiwalker import multiwalker as mw
    from pettingzoo.sisl.multiwalker.multiwalker_base import MultiWalkerEnv
    from pettingzoo.utils import wrappers
    from pettingzoo.utils.conversions import aec_to_parallel

    if package_density <= 0:
        raise ValueError(f"package_density must be positive, got {package_density}")
    if not np.isfinite(bumps) or bumps < 0:
        raise ValueError(f"bumps must be a finite number >= 0 (1: PettingZoo's own ground), got {bumps}")

    class _Variant(MultiWalkerEnv):
        def _generate_package(self) -> None:
            super()._generate_package()
            for fixture in self.package.fixtures:
                fixture.density = package_density
            self.package.ResetMassData()

        def _generate_terrain(self, hardcore: bool) -> None:
            if bumps == 1.0:
                super()._generate_terrain(hardcore)
                return
            rng = self.np_random
            self.np_random = scaled = _ScaledSlopes(rng, bumps)
            try:
                super()._generate_terrain(hardcore)
            finally:
                self.np_random = rng
            if scaled.draws == 0:
                raise RuntimeError(
                    "bumps != 1 scales the uniform(-1, 1) draws of PettingZoo's _generate_terrain (the ground's "
                    "slope changes), and this PettingZoo version made none: the knob would do nothing"
                )

    _Variant.hardcore = bool(hardcore)
    raw = mw.raw_env(**kwargs)
    raw.env.close()
    raw.env = _Variant(**kwargs)
    if direct and raw.env.terminate_on_fall:
        return _direct_env_class()(raw)
    env = wrappers.OrderEnforcingWrapper(wrappers.ClipOutOfBoundsWrapper(raw))
    return _FailureInfo(aec_to_parallel(env), raw.env)


class _ScaledSlopes:
    """The game's random generator during ``_generate_terrain``, with its ``uniform(-1, 1)`` draws multiplied by
    ``scale``. In PettingZoo 1.27/1.28 those are the terrain's only ``uniform(-1, 1)`` draws, the grass's slope
    changes (``velocity += uniform(-1, 1) / SCALE``); obstacles draw with ``integers`` and ``random``, which pass
    through, as does everything else. ``draws`` counts the scaled draws (none: the knob would do nothing)."""

    def __init__(self, rng: Any, scale: float):
        self._rng = rng
        self._scale = float(scale)
        self.draws = 0

    def uniform(self, low: float = 0.0, high: float = 1.0, size: Any = None) -> Any:
        value = self._rng.uniform(low, high, size)
        if (low, high) == (-1, 1):
            self.draws += 1
            return value * self._scale
        return value

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rng, name)


def _direct_env_class():
    from pettingzoo import ParallelEnv

    class DirectMultiwalker(ParallelEnv):
        """Multiwalker as a parallel game without the AEC round trip (``terminate_on_fall`` only: every walker's
        episode ends on the same step). ``env`` is the underlying ``MultiWalkerEnv``, as for ``raw_env``."""

        def __init__(self, raw: Any):
            self.env = raw.env
            self.metadata = raw.metadata
            self.render_mode = raw.render_mode
            self.possible_agents = list(raw.possible_agents)
            self.agents: list[str] = []
            self.observation_spaces = dict(raw.observation_spaces)
            self.action_spaces = dict(raw.action_spaces)
            self.state_space = raw.state_space

        def observation_space(self, agent):
            return self.observation_spaces[agent]

        def action_space(self, agent):
            return self.action_spaces[agent]

        def reset(self, seed=None, options=None):
            if seed is not None:
                self.env._seed(seed=seed)
            self.env.reset()
            self.agents = self.possible_agents[:]
            return {a: self.env.observe(i) for i, a in enumerate(self.agents)}, {a: {} for a in self.agents}

        def step(self, actions):
            game, agents = self.env, self.agents
            last = len(agents) - 1
            for i, agent in enumerate(agents):
                action = np.clip(np.asarray(actions[agent], dtype=np.float32), -1.0, 1.0)
                game.step(action, i, i == last)
            dones = game.last_dones
            rewards = {a: np.float64(game.last_rewards[i]) for i, a in enumerate(agents)}
            terms = {a: bool(dones[i]) for i, a in enumerate(agents)}
            truncated = game.frames >= game.max_cycles
            truncs = dict.fromkeys(agents, truncated)
            obs = {a: game.observe(i) for i, a in enumerate(agents)}
            ended = any(terms.values()) or truncated
            if ended:
                failed = any(terms.values()) and game_failed(game)
                infos = {a: {"failure": failed} for a in agents}
                self.agents = []
            else:
                infos = {a: {} for a in agents}
            return obs, rewards, terms, truncs, infos

        def render(self):
            return self.env.render()

        def state(self):
            return self.env.state()

        def close(self):
            self.env.close()

    return DirectMultiwalker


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
