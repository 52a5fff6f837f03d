"""sb3_magail.common.stats: paired per-seed differences, t-intervals and the verdicts tables print."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from sb3_magail.common.stats import Interval, mean_interval, paired_difference, verdict


@pytest.mark.parametrize("confidence", [0.9, 0.95, 0.99])
@pytest.mark.parametrize("n", [2, 3, 5, 10])
def test_paired_interval_matches_scipy_paired_t_test(n, confidence):
    rng = np.random.default_rng(n)
    a, b = rng.normal(0.9, 0.05, n), rng.normal(0.85, 0.05, n)
    got = paired_difference(a, b, confidence)
    want = stats.ttest_rel(a, b).confidence_interval(confidence)
    assert got.low == pytest.approx(want.low, rel=1e-10) and got.high == pytest.approx(want.high, rel=1e-10)
    assert got.mean == pytest.approx(np.mean(a - b)) and got.n == n
    assert got.std == pytest.approx(np.std(a - b, ddof=1))
    target = paired_difference(a, 0.87, confidence)  # against a fixed target: a one-sample t-interval
    want = stats.ttest_1samp(a, 0.87).confidence_interval(confidence)  # of the mean of a, so shift by the target
    assert target.low == pytest.approx(want.low - 0.87, abs=1e-12)
    assert target.high == pytest.approx(want.high - 0.87, abs=1e-12)


def test_verdict_needs_the_whole_interval():
    shown = paired_difference([0.95, 0.96, 0.97], [0.90, 0.90, 0.91])  # +0.057, tight
    assert shown.low > 0 and verdict(shown) == "above"
    noisy = paired_difference([0.99, 0.80, 0.99], [0.90, 0.90, 0.90])  # mean +0.027 but one seed far below
    assert noisy.mean > 0 and noisy.low < 0 and verdict(noisy) == "not shown"
    worse = paired_difference([0.80, 0.81, 0.82], [0.90, 0.90, 0.90])
    assert verdict(worse) == "below" and verdict(worse, passed="met", failed="not met") == "not met"
    # "within 0.02 of the start or above": a shortfall of 0.01 on every seed passes, 0.03 does not
    assert verdict(paired_difference([0.986, 0.987, 0.985], [0.997] * 3), margin=0.02, passed="met") == "met"
    assert verdict(paired_difference([0.967, 0.966, 0.968], [0.997] * 3), margin=0.02, passed="met") == "below"
    exact = paired_difference([0.9, 0.9], [0.9, 0.9])  # zero difference, zero spread: not shown above 0
    assert (exact.low, exact.high) == (-math.inf, math.inf) and verdict(exact) == "not shown"
    # the same nonzero difference on every seed (a zero-width t-interval) is not evidence either
    same = paired_difference([0.80, 0.75], [0.85, 0.80])
    assert same.std == 0.0 and verdict(same) == "not shown" and "the same value on all 2 seeds" in str(same)
    assert verdict(paired_difference([0.80, 0.75, 0.70], [0.85, 0.81, 0.75])) == "below"  # some spread: shown


def test_one_seed_has_no_interval_and_never_passes():
    one = mean_interval([0.5])
    assert one.low == -math.inf and one.high == math.inf and math.isnan(one.std)
    assert verdict(one) == "not shown" and "needs >= 2 seeds" in str(one)
    assert str(paired_difference([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])).startswith("+2.000 [")


def test_bad_inputs():
    with pytest.raises(ValueError, match="one pair per seed: got 3 and 2"):
        paired_difference([1, 2, 3], [1, 2])
    with pytest.raises(ValueError, match="at least one value"):
        mean_interval([])
    with pytest.raises(ValueError, match="non-finite"):
        mean_interval([1.0, float("nan")])
    with pytest.raises(ValueError, match="confidence must be in"):
        mean_interval([1.0, 2.0], confidence=95)
    with pytest.raises(ValueError, match="margin must be >= 0"):
        verdict(Interval(0.0, -1.0, 1.0, 2, 1.0, 0.95), margin=-0.1)
