"""Summary statistics for reports."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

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


def clipped_ci(
    values: Sequence[float], low_limit: float, confidence: float = 0.95
) -> tuple[float, float, float, bool]:
    """``mean_ci`` with the interval's ends kept at or above ``low_limit``, the least the
    quantity can be (1 for actions per episode): ``(mean, low, high, clipped)``.

    A Student-t interval is symmetric, so over a few skewed counts its lower end can
    fall below anything possible; ``clipped`` says that it did, for the report to say.

    Examples
    --------
    >>> clipped_ci([10.0, 11.0, 400.0], 1.0)[1:]
    (1.0, 698.96..., True)
    >>> clipped_ci([10.0, 11.0, 12.0], 1.0)[3]
    False
    """
    mean, lo, hi = mean_ci(values, confidence)
    clipped = bool(lo < low_limit)
    return mean, max(lo, low_limit) if clipped else lo, max(hi, low_limit), clipped


VERDICTS = ("better", "worse", "no significant difference", "too few seeds")
"""What a paired comparison over seeds can say of the cooperative arm."""


def paired(
    coop: Sequence[float], solo: Sequence[float], *, lower_is_better: bool, confidence: float = 0.95
) -> dict[str, Any]:
    """The cooperative arm against its solo control, paired by seed.

    ``coop[i]`` and ``solo[i]`` are one seed's two arms (the same robots and seeds, with
    and without cooperation): the unit of replication is the seed, so the interval is
    the Student-t interval of the per-seed differences ``coop - solo``.  The verdict is
    ``better`` or ``worse`` when that interval excludes 0 (in the direction
    ``lower_is_better`` says is good), ``no significant difference`` when it holds 0,
    and ``too few seeds`` below two.  For positive quantities (actions per episode) the
    ratio ``coop / solo`` is given too: the geometric mean of the per-seed ratios with
    the t interval of their logarithms.

    Examples
    --------
    >>> r = paired([120.0, 130.0, 125.0], [450.0, 470.0, 460.0], lower_is_better=True)
    >>> r["verdict"], round(r["difference"], 1), round(r["ratio"], 3)
    ('better', -335.0, 0.272)
    >>> paired([1.0, 2.0], [2.0, 1.0], lower_is_better=True)["verdict"]
    'no significant difference'
    """
    if len(coop) != len(solo):
        raise ValueError(f"paired figures need one solo per coop, got {len(coop)} and {len(solo)}")
    diff = [c - s for c, s in zip(coop, solo, strict=True)]
    mean, lo, hi = mean_ci(diff, confidence)
    out: dict[str, Any] = {"n": len(diff), "difference": mean, "ci95": [lo, hi]}
    if len(diff) < 2:
        out["verdict"] = "too few seeds"
    elif lo <= 0.0 <= hi:
        out["verdict"] = "no significant difference"
    else:
        lower = hi < 0.0
        out["verdict"] = "better" if lower == lower_is_better else "worse"
    if diff and all(c > 0 and s > 0 for c, s in zip(coop, solo, strict=True)):
        logs = [math.log(c / s) for c, s in zip(coop, solo, strict=True)]
        m, a, b = mean_ci(logs, confidence)
        out["ratio"], out["ratio_ci95"] = math.exp(m), [math.exp(a), math.exp(b)]
    return out
