"""Confidence intervals."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from lab.stats import mean_ci


def test_mean_ci_matches_the_t_interval() -> None:
    data = np.random.default_rng(0).normal(3.0, 2.0, size=50)
    mean, lo, hi = mean_ci(data.tolist())
    expected = stats.t.interval(0.95, 49, loc=data.mean(), scale=stats.sem(data))
    assert math.isclose(mean, data.mean())
    assert math.isclose(lo, expected[0]) and math.isclose(hi, expected[1])


def test_degenerate_inputs() -> None:
    assert mean_ci([4.0]) == (4.0, 4.0, 4.0)
    assert all(math.isnan(v) for v in mean_ci([]))
