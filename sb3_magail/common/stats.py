"""Small statistics for benchmark tables: is a per-seed difference beyond noise?

A benchmark compares two methods run on the same seeds (or one method against a fixed target). The unit of
evidence is the per-seed difference ``d_s = a_s - b_s``; its mean comes with a Student-t confidence interval
(``mean +- t_{n-1} * std / sqrt(n)``, sample standard deviation). A table writes "met" or "above" only when
the interval excludes the shortfall::

    diff = paired_difference(magail_per_seed, bc_per_seed)      # MAGAIL - BC on each seed
    verdict(diff)                                               # "above" only if the whole interval is > 0
    verdict(paired_difference(scores, 0.98), passed="met")      # a target: every plausible mean is >= 0.98
    verdict(paired_difference(final, bc_start), margin=0.02, passed="met")  # "within 0.02 of BC or above"

With one seed there is no interval (infinite half-width) and the verdict is never "met"/"above". Neither is there
one when every seed gives the same difference (zero spread, e.g. a failure rate over the same episodes moving by
the same count): the sample then says nothing about the seed-to-seed variance, and a zero-width t-interval would
call any nonzero difference shown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _stats


@dataclass(frozen=True)
class Interval:
    """Mean of per-seed differences with its two-sided confidence interval.

    :param mean: mean difference
    :param low: lower end of the interval (``-inf`` with fewer than 2 seeds or no spread)
    :param high: upper end (``inf`` with fewer than 2 seeds or no spread)
    :param n: number of seeds (pairs)
    :param std: sample standard deviation of the differences (``ddof=1``; NaN with one seed)
    :param confidence: the interval's confidence level
    """

    mean: float
    low: float
    high: float
    n: int
    std: float
    confidence: float

    @property
    def half_width(self) -> float:
        return (self.high - self.low) / 2.0

    def __str__(self) -> str:
        level = f"{100 * self.confidence:g}%"
        if not math.isfinite(self.half_width):
            if self.n >= 2:
                return f"{self.mean:+.3f} (no {level} interval: the same value on all {self.n} seeds)"
            return f"{self.mean:+.3f} ({level} interval needs >= 2 seeds; n={self.n})"
        return f"{self.mean:+.3f} [{self.low:+.3f}, {self.high:+.3f}] ({level}, n={self.n})"


def mean_interval(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> Interval:
    """Student-t confidence interval of the mean of ``values`` (one value per seed)."""
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        raise ValueError("mean_interval needs at least one value")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"mean_interval got non-finite values: {x.tolist()}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    n = int(x.size)
    mean = float(x.mean())
    if n < 2:
        return Interval(mean, -math.inf, math.inf, n, math.nan, confidence)
    std = float(x.std(ddof=1))
    if std <= 1e-12 * max(1.0, float(np.abs(x).max())):
        # no spread beyond rounding: no estimate of the variance, so no interval (module docstring)
        return Interval(mean, -math.inf, math.inf, n, 0.0, confidence)
    half = float(_stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * std / math.sqrt(n)
    return Interval(mean, mean - half, mean + half, n, std, confidence)


def paired_difference(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray | float, confidence: float = 0.95
) -> Interval:
    """Interval of the mean per-seed difference ``a_s - b_s`` (``b`` may be one number: a fixed target).

    :param a: per-seed values of the first method
    :param b: per-seed values of the second method on the same seeds, in the same order, or a target
    :param confidence: the interval's confidence level
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    b_arr = np.asarray(b, dtype=np.float64)
    if b_arr.ndim == 0:
        b_arr = np.full_like(a, float(b_arr))
    b_arr = b_arr.reshape(-1)
    if a.shape != b_arr.shape:
        raise ValueError(f"paired values need one pair per seed: got {a.size} and {b_arr.size} values")
    return mean_interval(a - b_arr, confidence)


def verdict(interval: Interval, margin: float = 0.0, passed: str = "above", failed: str = "below") -> str:
    """``passed`` only when the whole interval lies above ``-margin`` (it excludes a shortfall of ``margin`` or
    more); ``failed`` when the whole interval lies below ``-margin``; otherwise ``"not shown"``.

    :param interval: a :func:`paired_difference` (or :func:`mean_interval`) result
    :param margin: the tolerated shortfall (0: the difference must be shown positive)
    :param passed: word for a shown pass ("above", "met")
    :param failed: word for a shown failure ("below", "not met")
    """
    if margin < 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    if interval.low > -margin:
        return passed
    if interval.high < -margin:
        return failed
    return "not shown"


__all__ = ["Interval", "mean_interval", "paired_difference", "verdict"]
