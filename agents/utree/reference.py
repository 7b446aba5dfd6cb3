"""Brute-force versions of the splitting criteria, written the slow obvious way.

Each loops over the candidate splits and recomputes every statistic from the
samples on each side, straight from the thesis's equations (4.4 to 4.6, 4.17
to 4.19, 4.47, and the two-sample KS statistic).  They are the references the
tests hold the vectorised criteria of ``agents.utree.criteria`` to, and the
anchor of the criteria benchmark; nothing else should call them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from agents.utree.criteria import CriterionParams

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
Slow = Callable[[IntArray, FloatArray, BoolArray, CriterionParams, FloatArray], float]


def candidate_splits(x: FloatArray, min_side: int) -> Iterator[tuple[int, int, float, BoolArray]]:
    """(row, feature, threshold, left mask) of every candidate split."""
    m, d = x.shape
    for j in range(d):
        distinct = sorted(set(x[:, j].tolist()))
        for lo, hi in itertools.pairwise(distinct):
            threshold = lo + (hi - lo) / 2
            if threshold >= hi:  # adjacent floats
                threshold = lo
            left = x[:, j] <= threshold
            n1 = int(left.sum())
            if n1 >= min_side and m - n1 >= min_side:
                yield n1 - 1, j, threshold, left


def softmax_slow(mu: list[float], tau: float) -> list[float]:
    e = [math.exp(v / tau) for v in mu]
    return [v / sum(e) for v in e]


def per_action_slow(
    actions: IntArray, values: FloatArray, left: BoolArray, n_actions: int, fallback: FloatArray
) -> tuple[
    list[float],
    list[float],
    list[float],
    list[float],
    list[float],
    list[bool],
    list[bool],
    list[bool],
]:
    mu: list[float] = []
    mu1: list[float] = []
    mu2: list[float] = []
    rho1: list[float] = []
    rho2: list[float] = []
    present: list[bool] = []
    has1: list[bool] = []
    has2: list[bool] = []
    for a in range(n_actions):
        mine = actions == a
        m_a = int(mine.sum())
        present.append(m_a > 0)
        mu.append(float(values[mine].mean()) if m_a else float(fallback[a]))
        for side, out_mu, out_rho, out_has in ((left, mu1, rho1, has1), (~left, mu2, rho2, has2)):
            sel = mine & side
            out_has.append(bool(sel.any()))
            out_mu.append(float(values[sel].mean()) if sel.any() else mu[a])
            out_rho.append(int(sel.sum()) / m_a if m_a else 0.0)
    return mu, mu1, mu2, rho1, rho2, present, has1, has2


def sands_slow(
    actions: IntArray,
    values: FloatArray,
    left: BoolArray,
    params: CriterionParams,
    fallback: FloatArray,
) -> float:
    mu, mu1, mu2, rho1, rho2, present, _, _ = per_action_slow(
        actions, values, left, params.n_actions, fallback
    )
    pi, pi1, pi2 = (softmax_slow(v, params.tau) for v in (mu, mu1, mu2))
    return max(
        (pi1[a] - pi[a]) * mu1[a] * rho1[a] + (pi2[a] - pi[a]) * mu2[a] * rho2[a]
        for a in range(params.n_actions)
        if present[a]
    )


def smgr_slow(
    actions: IntArray,
    values: FloatArray,
    left: BoolArray,
    params: CriterionParams,
    fallback: FloatArray,
) -> float:
    mu, mu1, mu2, rho1, rho2, _, has1, has2 = per_action_slow(
        actions, values, left, params.n_actions, fallback
    )
    pi, pi1, pi2 = (softmax_slow(v, params.tau) for v in (mu, mu1, mu2))
    best = -math.inf
    for a in range(params.n_actions):
        if has1[a] and has2[a]:
            gain = -pi[a] * math.log(pi[a])
            gain += rho1[a] * pi1[a] * math.log(pi1[a]) + rho2[a] * pi2[a] * math.log(pi2[a])
            info = -(rho1[a] * math.log(rho1[a]) + rho2[a] * math.log(rho2[a]))
            best = max(best, gain / info)
    return best


def var_slow(
    actions: IntArray,
    values: FloatArray,
    left: BoolArray,
    params: CriterionParams,
    fallback: FloatArray,
) -> float:
    best = 0.0
    for a in range(params.n_actions):
        mine = actions == a
        one, two = values[mine & left], values[mine & ~left]
        if len(one) and len(two):
            rho1, rho2 = len(one) / mine.sum(), len(two) / mine.sum()
            best = max(best, float(rho1 * rho2 * (one.mean() - two.mean()) ** 2))
    return best


def ks_slow(
    actions: IntArray,
    values: FloatArray,
    left: BoolArray,
    params: CriterionParams,
    fallback: FloatArray,
) -> float:
    one, two = values[left], values[~left]
    d = max(float(abs((one <= v).mean() - (two <= v).mean())) for v in values)
    return math.sqrt(len(one) * len(two) / len(values)) * d


def entropy_slow(labels: IntArray, n_bins: int) -> float:
    n = len(labels)
    h = 0.0
    for b in range(n_bins):
        c = int((labels == b).sum())
        if c:
            h -= c / n * math.log2(c / n)
    return h


def igr_slow(
    actions: IntArray,
    values: FloatArray,
    left: BoolArray,
    params: CriterionParams,
    fallback: FloatArray,
) -> float:
    lo, hi = values.min(), values.max()
    if hi > lo:
        bins = np.array(
            [min(int((v - lo) / (hi - lo) * params.bins), params.bins - 1) for v in values]
        )
    else:
        bins = np.zeros(len(values), dtype=int)
    m, n1 = len(values), int(left.sum())
    gain = entropy_slow(bins, params.bins)
    gain -= n1 / m * entropy_slow(bins[left], params.bins)
    gain -= (m - n1) / m * entropy_slow(bins[~left], params.bins)
    split = -(n1 / m) * math.log2(n1 / m) - ((m - n1) / m) * math.log2((m - n1) / m)
    return gain / split


def igr_distinct_slow(
    actions: IntArray,
    values: FloatArray,
    left: BoolArray,
    params: CriterionParams,
    fallback: FloatArray,
) -> float:
    """Eq. 4.4 to 4.6 taken literally: one class per distinct sample value."""
    classes = np.unique(values, return_inverse=True)[1]
    k = int(classes.max()) + 1
    m, n1 = len(values), int(left.sum())
    gain = entropy_slow(classes, k)
    gain -= n1 / m * entropy_slow(classes[left], k)
    gain -= (m - n1) / m * entropy_slow(classes[~left], k)
    split = -(n1 / m) * math.log2(n1 / m) - ((m - n1) / m) * math.log2((m - n1) / m)
    return gain / split


SLOW: dict[str, Slow] = {
    "sands": sands_slow,
    "smgr": smgr_slow,
    "var": var_slow,
    "ks": ks_slow,
    "igr": igr_slow,
    "igr-distinct": igr_distinct_slow,
}
"""Brute-force criterion by name (``igr-distinct``: IGR on distinct values)."""
