"""One random stream per game, drawn for many games at once and bit-for-bit equal to mpe2's resets.

mpe2 resets a game with ``np_random = gymnasium.utils.seeding.np_random(seed)``, i.e. a numpy ``Generator``
on ``PCG64(SeedSequence(seed))``, and its scenarios draw ``np_random.integers(n)`` (a goal) and
``np_random.uniform(low, high, 2)`` (positions) from it. Calling those methods game by game would put a Python
loop over games on the step path (every autoreset), so :class:`GameStreams` instead keeps a buffer of each
game's raw 64-bit PCG64 outputs (``PCG64.random_raw``, refilled game by game only every few dozen episodes)
and turns them into doubles and bounded integers with numpy's own algorithms, vectorized over games:

- ``Generator.random`` / ``uniform``: ``next_double = (raw >> 11) * 2**-53``; ``uniform(low, high) =
  low + (high - low) * next_double`` (numpy ``random/src/distributions/distributions.c``, ``random_uniform``);
- ``Generator.integers(n)`` for ``n <= 2**32``: Lemire's bounded method on ``next_uint32`` (numpy
  ``buffered_bounded_lemire_uint32``), where PCG64's ``next_uint32`` returns the low half of a fresh raw output
  and keeps the high half for the next 32-bit draw (``pcg64_next32``).

So a game seeded with ``s`` here draws exactly what ``mpe2_env.reset(seed=s)`` draws, and later autoresets
continue the same stream as the PettingZoo game's unseeded ``reset()``. ``tests/test_batched.py`` checks
this against numpy's ``Generator`` and against mpe2 itself.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_MASK32 = np.uint64(0xFFFFFFFF)
_TWO_POW_M53 = 1.0 / 9007199254740992.0  # 2**-53, numpy's next_double scale


class GameStreams:
    """Per-game PCG64 streams consumed exactly like numpy ``Generator.integers`` / ``Generator.uniform``.

    :param n_games: number of games (one stream each)
    :param buffer_size: raw 64-bit outputs buffered per game (a refill is one ``random_raw`` call per game)
    """

    def __init__(self, n_games: int, buffer_size: int = 256):
        self.n_games = int(n_games)
        self.buffer_size = int(buffer_size)
        root = np.random.SeedSequence()
        self._seed_sequences: list[np.random.SeedSequence | int] = list(root.spawn(self.n_games))
        self._bitgens: list[np.random.PCG64 | None] = [None] * self.n_games
        self._raw_gb = np.zeros((self.n_games, self.buffer_size), dtype=np.uint64)
        self._ptr_g = np.full(self.n_games, self.buffer_size, dtype=np.int64)  # next unread raw word
        self._has_uint32_g = np.zeros(self.n_games, dtype=bool)  # PCG64's buffered high half (pcg64_next32)
        self._uint32_g = np.zeros(self.n_games, dtype=np.uint64)

    def seed(self, seeds: Sequence[int | None]) -> None:
        """Restart game ``g``'s stream from ``seeds[g]`` (``None``: keep the stream going)."""
        if len(seeds) != self.n_games:
            raise ValueError(f"expected {self.n_games} seeds, got {len(seeds)}")
        for g, s in enumerate(seeds):
            if s is None:
                continue
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
                raise ValueError(f"seeds must be non-negative integers (as for gymnasium), got {s!r} for game {g}")
            self._seed_sequences[g] = int(s)
            self._bitgens[g] = None
            self._ptr_g[g] = self.buffer_size
            self._has_uint32_g[g] = False

    # ----------------------------------------------------------------------------------------------
    def _refill(self, game: int) -> None:
        bitgen = self._bitgens[game]
        if bitgen is None:
            # == gymnasium.utils.seeding.np_random(seed): Generator(PCG64(SeedSequence(seed)))
            bitgen = self._bitgens[game] = np.random.PCG64(self._seed_sequences[game])
        ptr = int(self._ptr_g[game])
        left = self.buffer_size - ptr
        row = self._raw_gb[game]
        row[:left] = row[ptr:]
        row[left:] = bitgen.random_raw(self.buffer_size - left)
        self._ptr_g[game] = 0

    def _ensure(self, games_n: np.ndarray, n_words: int) -> None:
        if n_words > self.buffer_size:
            raise ValueError(f"a draw of {n_words} words exceeds the stream buffer ({self.buffer_size})")
        short = games_n[self._ptr_g[games_n] + n_words > self.buffer_size]
        for g in short.tolist():  # once every buffer_size / n_words episodes per game
            self._refill(g)

    def _raw(self, games_n: np.ndarray, n_words: int) -> np.ndarray:
        """The next ``n_words`` raw outputs of each game, (n, n_words) uint64."""
        self._ensure(games_n, n_words)
        ptr_n = self._ptr_g[games_n]
        words_nk = self._raw_gb[games_n[:, None], ptr_n[:, None] + np.arange(n_words)]
        self._ptr_g[games_n] = ptr_n + n_words
        return words_nk

    def _uint32(self, games_n: np.ndarray) -> np.ndarray:
        """PCG64 ``next_uint32`` for each game: the buffered high half if any, else the low half of a new word."""
        out_n = np.empty(games_n.shape[0], dtype=np.uint64)
        has_n = self._has_uint32_g[games_n]
        out_n[has_n] = self._uint32_g[games_n[has_n]]
        fresh = games_n[~has_n]
        if fresh.size:
            word_n = self._raw(fresh, 1)[:, 0]
            out_n[~has_n] = word_n & _MASK32
            self._uint32_g[fresh] = word_n >> np.uint64(32)
        self._has_uint32_g[games_n] = ~has_n
        return out_n

    # ----------------------------------------------------------------------------------------------
    def integers(self, games: np.ndarray, high: int) -> np.ndarray:
        """``Generator.integers(high)`` (int64, ``0 <= x < high``) once for each game in ``games``."""
        games_n = np.asarray(games, dtype=np.int64)
        if not 1 <= high <= 2**32:
            raise ValueError(f"integers(high) is implemented for 1 <= high <= 2**32, got {high}")
        if high == 1:
            return np.zeros(games_n.shape[0], dtype=np.int64)
        if high == 2**32:
            return self._uint32(games_n).astype(np.int64)
        # Lemire's method, numpy buffered_bounded_lemire_uint32 with rng = high - 1, rng_excl = high
        rng_excl = np.uint64(high)
        threshold = np.uint64((0xFFFFFFFF - (high - 1)) % high)
        m_n = self._uint32(games_n) * rng_excl
        redo = (m_n & _MASK32) < threshold
        while redo.any():  # probability < high / 2**32 per draw
            m_n[redo] = self._uint32(games_n[redo]) * rng_excl
            redo = (m_n & _MASK32) < threshold
        return (m_n >> np.uint64(32)).astype(np.int64)

    def random(self, games: np.ndarray, n: int) -> np.ndarray:
        """``Generator.random(n)`` for each game in ``games``: (len(games), n) float64 in [0, 1)."""
        games_n = np.asarray(games, dtype=np.int64)
        words_nk = self._raw(games_n, n)
        return (words_nk >> np.uint64(11)).astype(np.float64) * _TWO_POW_M53

    @staticmethod
    def uniform(unit: np.ndarray, low: float, high: float) -> np.ndarray:
        """``Generator.uniform(low, high)`` from ``random()`` draws: ``low + (high - low) * u``."""
        return low + (float(high) - float(low)) * unit
