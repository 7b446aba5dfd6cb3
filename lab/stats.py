"""Summary statistics for reports."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def mean_ci(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean and Student-t confidence interval ``(mean, low, high)``.

    One value gives a zero-width interval; no values give NaNs.

    Examples
    --------
    >>> mean_ci([1.0, 2.0, 3.0])
    (2.0, -0.4841377..., 4.4841377...)
    """
    data = np.asarray(values, dtype=float)
    if data.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(data.mean())
    if data.size == 1:
        return mean, mean, mean
    from scipy import stats  # here: importing scipy.stats takes 0.7 s and 50 MiB

    half = float(stats.t.ppf(0.5 + confidence / 2, data.size - 1) * stats.sem(data))
    return mean, mean - half, mean + half
