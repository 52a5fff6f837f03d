"""The records of a results directory, collected for the report's tables, and the statistics they use."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np

from sb3_magail.experiments.grid import METHODS, is_competitive, is_control
from sb3_magail.experiments.store import ResultsDir

FIGURE = "figure2.png"
REPORT = "report.md"
METHOD_ORDER = ("bc", "magail-bc", "gail", "centralized", "decentralized", "zero-sum")
#: the baselines of the paired table: imitation's BC, and MAGAIL's own start (its actors right after BC)
PAIRED_BASELINES = ("bc", "magail-bc")


def method_rank(method: str) -> tuple[int, str]:
    return (METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER), method)


# ---------------------------------------------------------------------------------------------------------
# statistics
def paired(a: Sequence[float], b: Sequence[float]) -> dict[str, float]:
    """Paired difference ``a - b`` over seeds with its 95% interval and the verdict "above", "below" or "not
    shown" (:func:`sb3_magail.common.stats.verdict`)."""
    from sb3_magail.common.stats import paired_difference, verdict

    interval = paired_difference(a, b)
    return {
        "mean": interval.mean,
        "low": interval.low,
        "high": interval.high,
        "n": interval.n,
        "verdict": verdict(interval),
    }


def met_verdict(values: Sequence[float], target: float) -> tuple[str, float, float]:
    """("met" | "not met" | "not shown", low, high): "met" only when the 95% interval of the mean of ``values``
    lies above ``target`` (it excludes the shortfall)."""
    from sb3_magail.common.stats import mean_interval, paired_difference, verdict

    interval = mean_interval(values)
    word = verdict(paired_difference(values, target), passed="met", failed="not met")
    return word, interval.low, interval.high


# ---------------------------------------------------------------------------------------------------------
# collecting the records
class Results:
    """The records of a results directory, indexed for the report."""

    def __init__(self, store: ResultsDir):
        self.store = store
        self.refs: dict[tuple[str, str, int], dict[str, Any]] = {}
        self.train: dict[tuple[str, str, int, str], dict[int, dict[str, Any]]] = defaultdict(dict)
        self.plays: dict[tuple[str, str, int, str], dict[int, dict[str, Any]]] = defaultdict(dict)
        self.failed: list[dict[str, Any]] = []
        self.records: list[dict[str, Any]] = []
        for record in store.records():
            self.records.append(record)
            if record.get("status") != "done":
                self.failed.append(record)
                continue
            c = record["config"]
            if c["kind"] == "reference":
                self.refs[(c["task"], c["expert"], c["seed"])] = record["result"]
            elif c["kind"] == "train":
                self.train[(c["task"], c["expert"], c["demos"], c["method"])][c["seed"]] = record
            elif c["kind"] == "crossplay":
                self.plays[(c["task"], c["expert"], c["demos"], c["method"])][c["seed"]] = record

    def normalized(self, task: str, expert: str, seed: int, score: float) -> float | None:
        from sb3_magail.evaluation import normalized_score

        ref = self.refs.get((task, expert, seed))
        if ref is None:
            return None
        return normalized_score(score, ref["random"]["team_mean"], ref["expert"]["team_mean"])

    def per_seed(self, key: tuple[str, str, int, str]) -> dict[int, tuple[float, float | None]]:
        """seed -> (team score, normalized score) of a (task, expert, demos, method)."""
        task, expert = key[0], key[1]
        out = {}
        for seed, record in sorted(self.train.get(key, {}).items()):
            score = record["result"]["score"]["team_mean"]
            out[seed] = (score, self.normalized(task, expert, seed, score))
        return out

    def keys(self, competitive: bool, control: bool = False) -> list[tuple[str, str, int, str]]:
        """Training keys of the particle tasks of one kind (competitive or cooperative), or of the multiwalker
        experiment with ``control``."""

        def order(k):
            return (k[0], k[1], k[2], method_rank(k[3]))

        if control:
            return sorted((k for k in self.train if is_control(k[0])), key=order)
        return sorted(
            (k for k in self.train if not is_control(k[0]) and is_competitive(k[0]) == competitive), key=order
        )

    def values(self, key: tuple[str, str, int, str], field: str) -> dict[int, float]:
        """seed -> a score field (``team_mean``, ``failure_rate``) of a (task, expert, demos, method)."""
        return {s: r["result"]["score"][field] for s, r in sorted(self.train.get(key, {}).items())}


def method_label(method: str) -> str:
    return METHODS[method].label if method in METHODS else method


def fmt_pm(values: Sequence[float], digits: int = 3) -> str:
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{np.mean(values):.{digits}f} +- {np.std(values, ddof=1):.{digits}f}"


def fmt_num(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def fmt_interval(stat: dict[str, float], digits: int = 3) -> str:
    if not np.isfinite(stat["low"]):
        return f"{stat['mean']:+.{digits}f}"
    return f"{stat['mean']:+.{digits}f} [{stat['low']:+.{digits}f}, {stat['high']:+.{digits}f}]"
