"""Weighted strategy sharing (thesis sec. 5.2.1): blend Q-values by expertness.

Each of n learners brings action values of the same shape (a flat Q-table,
or the leaf values of matching leaves) and a history of rewards.  An
*expertness measure* turns each history into one number; a *weighting*
turns the expertness of all learners into an ``(n, n)`` matrix ``W`` whose
row i says how much learner i takes from each learner j; ``share`` applies
it: ``Q_i' = sum_j W_ij Q_j``.  ``robust`` combines coordinate-wise by median
or trimmed mean instead, as federated-learning systems do to withstand one
hostile participant.

Expertness measures (Ahmadabadi and Asadpour's WSS): ``normal`` is the sum of
the rewards, ``absolute`` the sum of their magnitudes, ``positive`` the sum of
the positive ones, ``negative`` the magnitude of the sum of the negative ones.
Trees keep the four sums per leaf (``agents.utree.tree.HISTORY``), so every
measure exists per leaf as well.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

HISTORY_COLUMNS = ("normal", "absolute", "positive", "negative")
"""Order of the reward sums a tree keeps per node."""


def reward_sums(rewards: ArrayLike) -> FloatArray:
    """The four expertness sums of a reward history, in ``HISTORY_COLUMNS`` order.

    Examples
    --------
    >>> reward_sums([1.0, -0.5, 2.0, -0.25]).tolist()
    [2.25, 3.75, 3.0, 0.75]
    """
    r = np.asarray(rewards, dtype=np.float64)
    return np.array([r.sum(), np.abs(r).sum(), r[r > 0].sum(), -r[r < 0].sum()])


EXPERTNESS: dict[str, int] = {name: i for i, name in enumerate(HISTORY_COLUMNS)}
"""Expertness measure name to its column in ``reward_sums``."""


def expertness(measure: str, sums: ArrayLike) -> FloatArray:
    """The ``measure`` of each learner from its ``reward_sums`` (shape ``(n, 4)``).

    ``ValueError`` names the valid measures.
    """
    if measure not in EXPERTNESS:
        raise ValueError(f"unknown expertness {measure!r}; valid: {', '.join(EXPERTNESS)}")
    table = np.atleast_2d(np.asarray(sums, dtype=np.float64))
    values: FloatArray = table[:, EXPERTNESS[measure]].copy()
    return values


def weights_average(e: ArrayLike) -> FloatArray:
    """Simple strategy sharing: every learner takes the plain average.

    Examples
    --------
    >>> weights_average([5.0, 1.0]).tolist()
    [[0.5, 0.5], [0.5, 0.5]]
    """
    n = len(np.asarray(e))
    return np.full((n, n), 1.0 / n)


def weights_all(e: ArrayLike) -> FloatArray:
    """Learning from all: ``W_ij = e_j / sum_k e_k`` for every i.

    Expertness must be non-negative; a measure that can be negative (``normal``)
    is shifted so that the least expert learner has zero.  When all are equal
    (or all zero) the weights are equal.

    Examples
    --------
    >>> weights_all([1.0, 3.0]).tolist()
    [[0.25, 0.75], [0.25, 0.75]]
    >>> weights_all([-2.0, 0.0, 2.0]).tolist()[0]
    [0.0, 0.3333333333333333, 0.6666666666666666]
    """
    values = np.asarray(e, dtype=np.float64)
    if values.min() < 0:
        values = values - values.min()
    total = values.sum()
    n = len(values)
    row = values / total if total > 0 else np.full(n, 1.0 / n)
    return np.tile(row, (n, 1))


def weights_experts(e: ArrayLike, alpha: float | ArrayLike = 0.5) -> FloatArray:
    """Learning from experts: learner i takes ``alpha_i`` from those more expert than it.

    ``W_ii = 1 - alpha_i``; for ``e_j > e_i``,
    ``W_ij = alpha_i (e_j - e_i) / sum_{k: e_k > e_i} (e_k - e_i)``; otherwise 0.
    A learner no other learner surpasses keeps its own values (``W_ii = 1``).

    Examples
    --------
    >>> weights_experts([1.0, 2.0, 4.0], alpha=0.4).round(4).tolist()
    [[0.6, 0.1, 0.3], [0.0, 0.6, 0.4], [0.0, 0.0, 1.0]]
    """
    values = np.asarray(e, dtype=np.float64)
    n = len(values)
    a = np.broadcast_to(np.asarray(alpha, dtype=np.float64), (n,))
    if np.any((a < 0) | (a > 1)):
        raise ValueError(f"alpha must lie in [0, 1], got {np.asarray(alpha).tolist()}")
    w = np.zeros((n, n))
    for i in range(n):
        gain = np.where(values > values[i], values - values[i], 0.0)
        total = gain.sum()
        if total > 0:
            w[i] = a[i] * gain / total
            w[i, i] = 1.0 - a[i]
        else:
            w[i, i] = 1.0
    return w


WEIGHTINGS: dict[str, Callable[..., FloatArray]] = {
    "average": weights_average,
    "all": weights_all,
    "experts": weights_experts,
}


def weighting(name: str) -> Callable[..., FloatArray]:
    """The registered weighting ``name``; ``ValueError`` naming the valid ones."""
    if name not in WEIGHTINGS:
        raise ValueError(f"unknown weighting {name!r}; valid: {', '.join(WEIGHTINGS)}")
    return WEIGHTINGS[name]


def _first_rows_average(e: FloatArray) -> FloatArray:
    return np.full(e.shape, 1.0 / e.shape[1])


def _first_rows_all(e: FloatArray) -> FloatArray:
    low = e.min(axis=1, keepdims=True)
    values = np.where(low < 0, e - low, e)
    total = values.sum(axis=1, keepdims=True)
    out: FloatArray = np.where(
        total > 0, values / np.where(total > 0, total, 1.0), 1.0 / e.shape[1]
    )
    return out


def _first_rows_experts(e: FloatArray) -> FloatArray:
    a = 0.5  # weights_experts' default alpha, which merge uses
    gain = np.where(e > e[:, :1], e - e[:, :1], 0.0)
    total = gain.sum(axis=1, keepdims=True)
    out = np.where(total > 0, a * gain / np.where(total > 0, total, 1.0), 0.0)
    out[:, 0] = np.where(total[:, 0] > 0, 1.0 - a, 1.0)
    return out


FIRST_ROWS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "average": _first_rows_average,
    "all": _first_rows_all,
    "experts": _first_rows_experts,
}
"""Vectorised ``weighting(name)(e)[0]`` (default alpha) for many learner groups at once."""


def first_rows(name: str, e: ArrayLike) -> FloatArray:
    """Row 0 of the weighting ``name`` for each row of ``e`` ``(groups, n)`` at once.

    ``first_rows(name, e)[k]`` is ``weighting(name)(e[k])[0]`` (default alpha), the
    same floats: a merge weighs each of its leaves' two sources so.
    ``ValueError`` names the valid weightings.

    Examples
    --------
    >>> first_rows("all", [[1.0, 3.0], [0.0, 0.0]]).tolist()
    [[0.25, 0.75], [0.5, 0.5]]
    """
    weighting(name)
    return FIRST_ROWS[name](np.atleast_2d(np.asarray(e, dtype=np.float64)))


def share(q: Sequence[ArrayLike] | FloatArray, weights: ArrayLike) -> FloatArray:
    """``Q_i' = sum_j W_ij Q_j`` for stacked values ``q`` of shape ``(n, ...)``.

    Examples
    --------
    >>> share([[1.0, 0.0], [3.0, 2.0]], weights_all([1.0, 3.0])).tolist()
    [[2.5, 1.5], [2.5, 1.5]]
    """
    stacked = np.asarray(q, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (len(stacked), len(stacked)):
        raise ValueError(f"weights of shape {w.shape} do not fit {len(stacked)} learners")
    out: FloatArray = np.tensordot(w, stacked, axes=(1, 0))
    return out


ROBUST = ("median", "trimmed")
"""The robust combinations of ``robust``: coordinate-wise median, trimmed mean."""
TRIM = 0.25
"""The fraction a ``"trimmed"`` combination of the service cuts from each end: one of
four to seven learners (``floor(0.25 n)``), so that four resist one hostile learner."""


def fewest_robust(method: str, trim: float = TRIM) -> int:
    """The fewest learners whose ``robust`` combination bounds one liar: every combined
    value then lies within the honest learners' values, whatever the liar sends.

    A median of two values is their mean (the liar's 1e6 becomes 5e5), of three or more
    with one extreme it is an honest value or between two; a trimmed mean cuts
    ``floor(trim * n)`` values at each end, so it needs that to be at least one (with the
    service's ``TRIM`` of 0.25: four learners; of three it trims nothing).

    Examples
    --------
    >>> fewest_robust("median"), fewest_robust("trimmed"), fewest_robust("trimmed", 0.2)
    (3, 4, 5)
    """
    if method == "median":
        return 3
    if method == "trimmed":
        if not 0 < trim < 0.5:
            raise ValueError(f"a trimmed mean that bounds a liar trims in (0, 0.5), got {trim}")
        n = 3
        while int(np.floor(trim * n)) < 1:
            n += 1
        return n
    raise ValueError(f"unknown robust method {method!r}; valid: {', '.join(ROBUST)}")


def robust(
    q: Sequence[ArrayLike] | FloatArray, method: str = "median", trim: float = 0.2
) -> FloatArray:
    """Coordinate-wise median or trimmed mean over learners (axis 0).

    ``trim`` is the fraction cut from each end for ``"trimmed"``.

    Examples
    --------
    >>> robust([[1.0], [2.0], [100.0]]).tolist()
    [2.0]
    >>> robust([[1.0], [2.0], [3.0], [100.0]], "trimmed", trim=0.25).tolist()
    [2.5]
    """
    stacked = np.asarray(q, dtype=np.float64)
    if method == "median":
        med: FloatArray = np.median(stacked, axis=0)
        return med
    if method == "trimmed":
        if not 0 <= trim < 0.5:
            raise ValueError(f"trim must lie in [0, 0.5), got {trim}")
        n = len(stacked)
        cut = int(np.floor(trim * n))
        ordered = np.sort(stacked, axis=0)
        kept: FloatArray = ordered[cut : n - cut].mean(axis=0)
        return kept
    raise ValueError(f"unknown robust method {method!r}; valid: {', '.join(ROBUST)}")
