"""Stand-in for ``sb3_magail.common.stats`` (the paired per-seed interval and its verdict) until that module lands
on main; the same functions, to be deleted then."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as _stats


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float
    high: float
    n: int


def mean_interval(values, confidence: float = 0.95) -> Interval:
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size < 2:
        return Interval(float(x.mean()), -math.inf, math.inf, int(x.size))
    half = float(_stats.t.ppf(0.5 + confidence / 2, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return Interval(float(x.mean()), float(x.mean()) - half, float(x.mean()) + half, int(x.size))


def paired_difference(a, b, confidence: float = 0.95) -> Interval:
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    return mean_interval(a - np.broadcast_to(np.asarray(b, dtype=np.float64), a.shape), confidence)


def verdict(interval: Interval, margin: float = 0.0, passed: str = "above", failed: str = "below") -> str:
    if interval.low > -margin:
        return passed
    if interval.high < -margin:
        return failed
    return "not shown"
