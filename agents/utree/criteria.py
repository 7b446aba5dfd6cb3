"""Splitting criteria of U-Tree (thesis sec. 4.4.1 and 4.5), one pure function each.

A criterion scores every candidate split of a leaf: every feature ``j`` and
every threshold between two consecutive distinct values of that feature among
the leaf's samples, with at least ``min_side`` samples on each side.  Inputs
are the leaf's arrays:

* ``x``: ``(m, d)`` feature values of the samples' current states;
* ``actions``: ``(m,)`` the samples' actions;
* ``values``: ``(m,)`` the sample values ``V(T) = r + gamma max_b Q(leaf(s'), b)``
  (thesis eq. 4.3);
* ``fallback``: ``(A,)`` the leaf's action values, standing in for the mean
  value of an action without samples.

Each criterion returns ``Candidates``: one entry per candidate split, with its
feature, threshold (an observation goes left when ``x[j] <= threshold``),
number of samples on the left, and score (larger: more worth splitting).
``table`` lays them out as ``(m - 1, d)`` arrays.

Many leaves at once: pass ``segments`` ``(m,)``, the leaf (0..S-1) of each
sample, and ``fallback`` of shape ``(S, A)``; every statistic is then computed
within each segment, and ``Candidates.segment`` says whose candidate it is.
The learner scores all the leaves of a processing phase in one call, so the
per-call cost of numpy is paid once per phase, not once per leaf.

Cost: one sort per feature and counts per group of equal feature values
(``np.bincount``), then prefix sums over the groups: O(m log m) per feature
for SANDS, SMGR, VAR and IGR, against the thesis's O(m^2) (eq. 4.7, 4.16).  KS
needs both sides' value distributions at every candidate: a cumulative
histogram over the u distinct sample values per group, O(m log m + g u) for g
distinct feature values, which is O(m log m) for the small integer features
of the football task and O(m^2) for continuous features.  Up to
``KS_DENSE_CELLS`` it is one matrix; beyond, one row streamed over the groups
(O(u) memory, a few numpy calls per group).

Registered names: ``ks``, ``igr`` (biased sample store), ``uks``, ``uigr``
(the same statistics on the unbiased per-action store), ``sands``, ``smgr``,
``var`` (per action, maximised over the actions, unbiased store).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class CriterionParams:
    """Parameters shared by the criteria."""

    n_actions: int
    """Size of the action set."""
    tau: float = 0.1
    """Softmax temperature of SANDS and SMGR (in units of the sample values)."""
    min_side: int = 10
    """Fewest samples (all actions together) a side of a split may hold."""
    bins: int = 10
    """IGR with ``igr_values="bins"``: sample values are binned into this many
    equal-width bins spanning the leaf's smallest to largest value (one bin when
    they are all equal)."""
    igr_values: str = "bins"
    """IGR's discretisation of the sample values, one of ``IGR_VALUES``:
    ``"bins"``, ``bins`` equal-width bins per leaf (the chapter-4 reproduction's
    numbers); ``"distinct"``, every distinct value its own class, eq. 4.4 taken
    literally (with ``resolution``, values rounded to multiples of it first).
    Literal eq. 4.4 is degenerate on real-valued samples: when all values
    differ, every split scores 1."""
    resolution: float = 0.0
    """KS and IGR: the smallest difference of sample values that counts (0: every
    difference, as the thesis).  KS ranks the values rounded to multiples of it;
    IGR's bins are never narrower than it.  Both statistics are otherwise blind to
    the size of a difference, so values that differ by rounding noise (1e-6) look
    as distinct as values a goal apart (docs/results/README.md, *Splits on noise*)."""


class Candidates(NamedTuple):
    """Every candidate split with its score, one entry each."""

    segment: IntArray
    """Leaf (segment) of the candidate; all 0 for a single leaf."""
    feature: IntArray
    threshold: FloatArray
    n_left: IntArray
    """Samples on the left (``x[feature] <= threshold``)."""
    score: FloatArray


class Scores(NamedTuple):
    """One leaf's candidates as ``(m - 1, d)`` arrays (see ``table``)."""

    thresholds: FloatArray
    scores: FloatArray


def table(candidates: Candidates, m: int, d: int) -> Scores:
    """Lay one leaf's candidates out by ``(n_left - 1, feature)``.

    Row ``k - 1`` holds the split with the ``k`` smallest values of a feature
    on the left; non-candidates have score ``-inf`` and threshold NaN.
    """
    thresholds = np.full((max(m - 1, 0), d), np.nan)
    scores = np.full((max(m - 1, 0), d), -np.inf)
    thresholds[candidates.n_left - 1, candidates.feature] = candidates.threshold
    scores[candidates.n_left - 1, candidates.feature] = candidates.score
    return Scores(thresholds, scores)


# ---------------------------------------------------------------- grouping


class _Groups(NamedTuple):
    """Samples grouped by (segment, feature, distinct feature value).

    Groups are numbered feature by feature; within a feature, segment by
    segment in ascending feature value.  A *block* is the run of groups of
    one (feature, segment).  A *boundary* is a candidate split after a group
    that is not the last of its block.
    """

    m: int
    d: int
    key: IntArray  # (d, m) group of each sample, per feature
    n_groups: int
    start: IntArray  # (n_groups,) first group of the same block
    bound: IntArray  # (c,) group after which each candidate split falls
    segment: IntArray  # (c,)
    feature: IntArray  # (c,)
    n_left: IntArray  # (c,)
    threshold: FloatArray  # (c,)
    order: IntArray  # (d, m) samples of each feature row in sorted (segment, value) order


def _sort_rows(xt: FloatArray, seg: IntArray | None) -> IntArray:
    """Per row of ``xt`` (d, m): the order by (segment, value)."""
    lo = xt.min(axis=1, keepdims=True)
    shifted = xt - lo
    span = float(shifted.max()) + 1.0
    n_seg = 1 if seg is None else int(seg.max()) + 1
    small = shifted.astype(np.int16)
    if span * n_seg < 32_000 and np.array_equal(small, shifted):
        # Small integers (the usual case): one radix sort of segment * span + value.
        composite = small if seg is None else small + (seg * int(span)).astype(np.int16)
        return np.argsort(composite, axis=1, kind="stable")
    order = np.argsort(xt, axis=1)  # a group does not depend on the order within it
    if seg is None:
        return order
    by_segment = np.argsort(seg[order], axis=1, kind="stable")
    out: IntArray = np.take_along_axis(order, by_segment, axis=1)
    return out


def _group(x: FloatArray, seg: IntArray | None, seg_size: IntArray, min_side: int) -> _Groups:
    m, d = x.shape
    if m < 2:
        none = np.zeros(0, dtype=np.int64)
        return _Groups(
            m,
            d,
            np.zeros((d, m), dtype=np.int64),
            m * d,
            np.zeros(m * d, dtype=np.int64),
            none,
            none,
            none,
            none,
            np.zeros(0),
            np.zeros((d, m), dtype=np.int64),
        )
    xt = np.ascontiguousarray(x.T)
    order = _sort_rows(xt, seg)
    flat_order = (order + (np.arange(d) * m)[:, None]).ravel()  # into xt.ravel()
    flat = xt.ravel()[flat_order]  # sorted values, feature-major
    new_block = np.zeros(d * m, dtype=bool)
    new_block[::m] = True
    if seg is not None:
        ss = np.tile(seg, d)[flat_order]
        new_block[1:] |= ss[1:] != ss[:-1]
    new_group = new_block.copy()
    new_group[1:] |= flat[1:] > flat[:-1]
    group_sorted = np.cumsum(new_group) - 1  # global ids, feature-major
    n_groups = int(group_sorted[-1]) + 1
    key = np.empty(d * m, dtype=np.int64)
    key[flat_order] = group_sorted
    first_pos = np.flatnonzero(new_group)  # flat sorted position of each group's first sample
    last_pos = np.append(first_pos[1:], d * m) - 1
    block_first = new_block[first_pos]  # the group opens a block
    start = np.flatnonzero(block_first)[np.cumsum(block_first) - 1]
    closes_block = np.append(block_first[1:], True)  # the next group opens a new block
    cum = last_pos + 1  # samples up to each group's end, counted from position 0
    prefix = cum - first_pos[start]  # samples up to the group, in its block
    group_seg = np.zeros(n_groups, dtype=np.int64) if seg is None else ss[first_pos]
    size = seg_size[group_seg]
    ok = ~closes_block & (prefix >= min_side) & (size - prefix >= min_side)
    bound = np.flatnonzero(ok)
    lo, hi = flat[last_pos[bound]], flat[last_pos[bound] + 1]
    mid = lo + 0.5 * (hi - lo)
    threshold = np.where(mid < hi, mid, lo)  # adjacent floats: mid may round up to hi
    feature = first_pos[bound] // m
    return _Groups(
        m,
        d,
        key.reshape(d, m),
        n_groups,
        start,
        bound,
        group_seg[bound],
        feature,
        prefix[bound],
        threshold,
        order,
    )


SCAN_CELLS = 1 << 22
"""Most cells of the padded array one chunk of ``_block_cumsum`` fills at once."""


def _block_cumsum(
    g: _Groups, per_group: NDArray[np.generic]
) -> tuple[FloatArray, IntArray, IntArray]:
    """Cumulative sums of ``per_group`` rows within each block, each block on its own.

    Returns ``(sums, block, offset)``: ``sums[block[k], offset[k]]`` is the sum over
    group k and the groups before it in its block.  Every block is summed in its
    own row of a padded array, so its sums are the same bits whatever else is
    scored in the same call (a cumulative sum over the whole batch would round
    each block differently in different company, and break exact ties between
    features, x and ball_x, say, by that noise).
    """
    n = len(per_group)
    offset = np.arange(n) - g.start
    block = np.cumsum(offset == 0) - 1
    n_blocks = int(block[-1]) + 1 if n else 0
    length = int(offset.max()) + 1 if n else 0
    width = per_group.shape[1:]
    sums = np.zeros((n_blocks, length, *width))
    sums[block, offset] = per_group
    cells = max(1, length * int(np.prod(width)))
    chunk = max(1, SCAN_CELLS // cells)
    for lo in range(0, n_blocks, chunk):
        np.cumsum(sums[lo : lo + chunk], axis=1, out=sums[lo : lo + chunk])
    return sums, block, offset


def _prefix(g: _Groups, per_group: NDArray[np.generic]) -> NDArray[np.generic]:
    """Sums of ``per_group`` rows over the groups of each boundary's block up to it.

    Keeps the input's dtype: integer counts stay exact; float sums are taken block
    by block (``_block_cumsum``), so they do not depend on the other leaves scored
    in the same call.
    """
    if per_group.dtype.kind == "f":
        sums, block, offset = _block_cumsum(g, per_group)
        return sums[block[g.bound], offset[g.bound]]
    cum = np.cumsum(per_group, axis=0, dtype=per_group.dtype)
    out = cum[g.bound]
    first = g.start[g.bound]
    later = first > 0  # subtract the groups of earlier blocks
    out[later] -= cum[first[later] - 1]
    return out


def _per_group(
    g: _Groups, labels: IntArray, width: int, weights: FloatArray | None = None
) -> NDArray[np.generic]:
    """``(n_groups, width)`` counts (int32) or weight sums (float64) per label and group."""
    index = (g.key * width + labels[None, :]).ravel()
    if weights is None:
        counts = np.bincount(index, minlength=g.n_groups * width).astype(np.int32)
        return counts.reshape(g.n_groups, width)
    w = np.broadcast_to(weights, (g.d, g.m)).ravel()
    return np.bincount(index, weights=w, minlength=g.n_groups * width).reshape(g.n_groups, width)


def _per_segment(
    seg: IntArray, n_seg: int, labels: IntArray, width: int, weights: FloatArray | None = None
) -> FloatArray:
    flat = np.bincount(seg * width + labels, weights=weights, minlength=n_seg * width)
    out: FloatArray = flat.reshape(n_seg, width).astype(np.float64)
    return out


def _candidates(g: _Groups, score: FloatArray) -> Candidates:
    return Candidates(g.segment, g.feature, g.threshold, g.n_left, score)


# ---------------------------------------------------------------- per-action criteria


def _softmax(mu: FloatArray, tau: float) -> FloatArray:
    z = mu / tau
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    out: FloatArray = e / e.sum(axis=-1, keepdims=True)
    return out


class _ActionStats(NamedTuple):
    """Per-action statistics of both sides (thesis eq. 4.18), ``(c, A)`` at c boundaries."""

    rho1: FloatArray
    rho2: FloatArray
    mu1: FloatArray
    mu2: FloatArray
    mu: FloatArray  # parent means of each boundary's leaf
    has1: BoolArray  # action a has samples on side 1
    has2: BoolArray
    present: BoolArray  # action a has samples in the leaf


class _Leaves(NamedTuple):
    seg: IntArray | None
    n_seg: int
    size: IntArray  # (S,) samples per segment
    fallback: FloatArray  # (S, A)


def _leaves(m: int, segments: IntArray | None, fallback: FloatArray) -> _Leaves:
    if segments is None:
        return _Leaves(None, 1, np.array([m]), np.atleast_2d(fallback))
    fb = np.atleast_2d(fallback)
    return _Leaves(segments, len(fb), np.bincount(segments, minlength=len(fb)), fb)


def _action_stats(
    g: _Groups, leaves: _Leaves, actions: IntArray, values: FloatArray, n_actions: int
) -> _ActionStats:
    seg = np.zeros(g.m, dtype=np.int64) if leaves.seg is None else leaves.seg
    tot_n = _per_segment(seg, leaves.n_seg, actions, n_actions)[g.segment]
    tot_sum = _per_segment(seg, leaves.n_seg, actions, n_actions, values)[g.segment]
    left_n = _prefix(g, _per_group(g, actions, n_actions)).astype(np.float64)
    left_sum = _prefix(g, _per_group(g, actions, n_actions, values)).astype(np.float64)
    right_n = tot_n - left_n
    right_sum = tot_sum - left_sum
    present = tot_n > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        mu = np.where(present, tot_sum / np.where(present, tot_n, 1.0), leaves.fallback[g.segment])
        has1, has2 = left_n > 0, right_n > 0
        mu1 = np.where(has1, left_sum / np.where(has1, left_n, 1.0), mu)
        mu2 = np.where(has2, right_sum / np.where(has2, right_n, 1.0), mu)
        safe_tot = np.where(present, tot_n, 1.0)
    return _ActionStats(left_n / safe_tot, right_n / safe_tot, mu1, mu2, mu, has1, has2, present)


def _per_action(
    x: FloatArray,
    actions: IntArray,
    values: FloatArray,
    params: CriterionParams,
    fallback: FloatArray,
    segments: IntArray | None,
) -> tuple[_Groups, _ActionStats]:
    leaves = _leaves(len(x), segments, fallback)
    g = _group(x, leaves.seg, leaves.size, params.min_side)
    return g, _action_stats(g, leaves, actions, values, params.n_actions)


def _policies(
    x: FloatArray,
    actions: IntArray,
    values: FloatArray,
    params: CriterionParams,
    fallback: FloatArray,
    segments: IntArray | None,
) -> tuple[_Groups, _ActionStats, tuple[FloatArray, FloatArray, FloatArray]]:
    """Per-action statistics and the softmax policies of the leaf and both sides."""
    g, st = _per_action(x, actions, values, params, fallback, segments)
    tau = params.tau
    return g, st, (_softmax(st.mu, tau), _softmax(st.mu1, tau), _softmax(st.mu2, tau))


def sands(
    x: FloatArray,
    actions: IntArray,
    values: FloatArray,
    params: CriterionParams,
    fallback: FloatArray,
    segments: IntArray | None = None,
) -> Candidates:
    """SANDS: max_a sum_i (pi_i^a - pi^a) mu_i^a rho_i^a (thesis eq. 4.17, 4.18).

    An action without samples in the leaf takes ``fallback`` as its mean; one
    without samples on a side takes the leaf's mean on that side.  Only
    actions with samples in the leaf enter the maximum.
    """
    g, st, (pi, pi1, pi2) = _policies(x, actions, values, params, fallback, segments)
    per_action = (pi1 - pi) * st.mu1 * st.rho1 + (pi2 - pi) * st.mu2 * st.rho2
    per_action = np.where(st.present, per_action, -np.inf)
    return _candidates(g, per_action.max(axis=-1, initial=-np.inf))


def smgr(
    x: FloatArray,
    actions: IntArray,
    values: FloatArray,
    params: CriterionParams,
    fallback: FloatArray,
    segments: IntArray | None = None,
) -> Candidates:
    """SMGR: the softmax gain ratio (thesis eq. 4.19).

    max_a [-pi^a log pi^a + sum_i rho_i^a pi_i^a log pi_i^a] / [-sum_i rho_i^a log rho_i^a],
    eq. 4.19 with the estimates of eq. 4.18 (natural logarithms).  An
    action enters the maximum only if both sides hold some of its samples
    (otherwise its split information, the denominator, is zero).
    """
    g, st, (pi, pi1, pi2) = _policies(x, actions, values, params, fallback, segments)
    both = st.has1 & st.has2
    with np.errstate(invalid="ignore", divide="ignore"):
        gain = -pi * np.log(pi) + st.rho1 * pi1 * np.log(pi1) + st.rho2 * pi2 * np.log(pi2)
        split_info = -(st.rho1 * np.log(st.rho1) + st.rho2 * np.log(st.rho2))
        ratio = np.where(both, gain / np.where(both, split_info, 1.0), -np.inf)
    return _candidates(g, ratio.max(axis=-1, initial=-np.inf))


def var(
    x: FloatArray,
    actions: IntArray,
    values: FloatArray,
    params: CriterionParams,
    fallback: FloatArray,
    segments: IntArray | None = None,
) -> Candidates:
    """VAR: max_a rho_1^a rho_2^a (mu_1^a - mu_2^a)^2 (thesis eq. 4.47).

    The reduction of the variance of each action's sample values; an action
    with samples on one side only contributes zero.
    """
    g, st = _per_action(x, actions, values, params, fallback, segments)
    reduction = st.rho1 * st.rho2 * (st.mu1 - st.mu2) ** 2
    return _candidates(g, reduction.max(axis=-1, initial=-np.inf))


# ---------------------------------------------------------------- value-distribution criteria


def _dense_ranks(values: FloatArray, seg: IntArray | None) -> tuple[IntArray, int]:
    """Rank of each value among the distinct values of its segment, and the most ranks."""
    s = np.zeros(len(values), dtype=np.int64) if seg is None else seg
    order = np.lexsort((values, s))
    vs, ss = values[order], s[order]
    new_seg = np.ones(len(values), dtype=bool)
    new_seg[1:] = ss[1:] != ss[:-1]
    new_value = new_seg.copy()
    new_value[1:] |= vs[1:] != vs[:-1]
    dense = np.cumsum(new_value) - 1
    seg_base = dense[np.flatnonzero(new_seg)][np.cumsum(new_seg) - 1]
    ranks = np.empty(len(values), dtype=np.int64)
    ranks[order] = dense - seg_base
    return ranks, int(ranks.max()) + 1 if len(values) else 0


def ks(
    x: FloatArray,
    actions: IntArray,
    values: FloatArray,
    params: CriterionParams,
    fallback: FloatArray,
    segments: IntArray | None = None,
) -> Candidates:
    """Two-sample Kolmogorov-Smirnov test of the two sides' sample values.

    The score is ``sqrt(n1 n2 / (n1 + n2)) D`` where ``D`` is the KS statistic
    (the largest distance between the two empirical distribution functions,
    as ``scipy.stats.ks_2samp``): its asymptotic distribution is Kolmogorov's,
    so thresholds read as significance levels (1.36: 5%, 1.63: 1%, 1.95: 0.1%).
    Actions are ignored.  With ``params.resolution`` the values are first
    rounded to multiples of it.
    """
    leaves = _leaves(len(x), segments, fallback)
    g = _group(x, leaves.seg, leaves.size, params.min_side)
    if params.resolution > 0:
        values = np.round(values / params.resolution)
    ranks, u = _dense_ranks(values, leaves.seg)
    seg = np.zeros(g.m, dtype=np.int64) if leaves.seg is None else leaves.seg
    per_seg = np.bincount(seg * u + ranks, minlength=leaves.n_seg * u).astype(np.int32)
    total_cdf = np.cumsum(per_seg.reshape(leaves.n_seg, u), axis=1, dtype=np.int32)  # T(v)
    if len(g.bound) * u > KS_DENSE_CELLS:
        walk = _ks_walk_streaming(g, ranks, u, total_cdf, seg, leaves.size)
    else:
        left_cdf = np.cumsum(_prefix(g, _per_group(g, ranks, u)), axis=1, dtype=np.int32)  # C_k
        k32 = g.n_left.astype(np.int32)[:, None]
        m32 = leaves.size[g.segment].astype(np.int32)[:, None]
        # |m C - k T| <= m^2 fits int32 for leaves under 46,000 samples.
        walk = np.abs(m32 * left_cdf - k32 * total_cdf[g.segment]).max(axis=1, initial=0)
    kf, mf = g.n_left.astype(np.float64), leaves.size[g.segment].astype(np.float64)
    stat = walk / (kf * (mf - kf))  # divide once per candidate
    return _candidates(g, np.sqrt(kf * (mf - kf) / mf) * stat)


KS_DENSE_CELLS = 1 << 22
"""KS lays out ``candidates x distinct values`` as one matrix up to this many
cells (about 16 MB per int32 temporary), and streams over the groups beyond."""


def _ks_walk_streaming(
    g: _Groups,
    ranks: IntArray,
    u: int,
    total_cdf: NDArray[np.int32],
    seg: IntArray,
    seg_size: IntArray,
) -> NDArray[np.int64]:
    """``max_v |m C_k(v) - k T(v)|`` at every boundary, one group at a time.

    Keeps one length-``u`` row ``f = m C - k T`` per (feature, segment) block and
    updates it as each group of equal feature values moves to the left side:
    ``f[r:] += m`` per sample of rank ``r``, ``f -= T`` per sample.  O(u) memory
    and O(g u) work for g groups, against the dense matrix's O(c u) memory; the
    same exact integers, so the same scores.
    """
    walk = np.zeros(len(g.bound), dtype=np.int64)
    if len(g.bound) == 0:
        return walk
    candidate = np.full(g.n_groups, -1, dtype=np.int64)
    candidate[g.bound] = np.arange(len(g.bound))
    f = np.zeros(u, dtype=np.int64)
    total = np.zeros(u, dtype=np.int64)
    for j in range(g.d):
        key = g.key[j]
        order = np.argsort(key, kind="stable")
        lo, hi = int(key[order[0]]), int(key[order[-1]]) + 1
        counts = np.bincount(key - lo, minlength=hi - lo)
        starts = np.concatenate([[0], np.cumsum(counts)])
        sorted_ranks = ranks[order]
        seg_of_group = seg[order[starts[:-1]]]  # of this feature's groups
        size = 0
        for q in range(lo, hi):
            i = q - lo
            if g.start[q] == q:  # a new (feature, segment) block: nothing on the left yet
                f[:] = 0
                total[:] = total_cdf[seg_of_group[i]]
                size = int(seg_size[seg_of_group[i]])
            a, b = int(starts[i]), int(starts[i + 1])
            if b - a == 1:
                f[int(sorted_ranks[a]) :] += size
                f -= total
            else:
                hist = np.bincount(sorted_ranks[a:b], minlength=u)
                f += size * np.cumsum(hist) - (b - a) * total
            c = candidate[q]
            if c >= 0:
                walk[c] = max(int(f.max()), -int(f.min()))
    return walk


def _entropy_bits(counts: FloatArray, total: FloatArray) -> FloatArray:
    with np.errstate(invalid="ignore", divide="ignore"):
        p = counts / total[..., None]
        terms = np.where(counts > 0, -p * np.log2(np.where(counts > 0, p, 1.0)), 0.0)
    result: FloatArray = terms.sum(axis=-1)
    return result


def value_bins(
    values: FloatArray, bins: int, segments: IntArray | None = None, resolution: float = 0.0
) -> IntArray:
    """Equal-width bin of each value over its segment's ``[min, max]`` (IGR's discretisation).

    A bin is at least ``resolution`` wide: values that all lie within less than
    it of their segment's smallest share bin 0.

    Examples
    --------
    >>> value_bins(np.array([0.0, 0.05, 0.5, 1.0]), 10).tolist()
    [0, 0, 5, 9]
    >>> value_bins(np.array([0.0, 0.05, 0.5, 1.0]), 10, resolution=0.4).tolist()
    [0, 0, 1, 2]
    """
    if segments is None:
        low, high = np.array([values.min()]), np.array([values.max()])
        seg = np.zeros(len(values), dtype=np.int64)
    else:
        seg = segments
        n = int(seg.max()) + 1
        low = np.full(n, np.inf)
        high = np.full(n, -np.inf)
        np.minimum.at(low, seg, values)
        np.maximum.at(high, seg, values)
    span = np.maximum((high - low)[seg], bins * resolution)
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = np.where(span > 0, (values - low[seg]) / np.where(span > 0, span, 1.0) * bins, 0.0)
    return np.minimum(scaled.astype(np.int64), bins - 1)


IGR_VALUES = ("bins", "distinct")
"""IGR's discretisations of the sample values (``CriterionParams.igr_values``)."""


def _xlog2x(c: NDArray[np.floating]) -> FloatArray:
    out: FloatArray = np.where(c > 0, c * np.log2(np.where(c > 0, c, 1.0)), 0.0)
    return out


def _igr_distinct(g: _Groups, leaves: _Leaves, values: FloatArray, resolution: float) -> FloatArray:
    """Gain ratios with every distinct value its own class (eq. 4.4 taken literally).

    ``n H(side) = n log2 n - sum_v c_v log2 c_v``.  The sum over the classes of a
    prefix of the sorted samples is accumulated sample by sample: the k-th
    sample of class v in its block adds ``f(k+1) - f(k)`` with ``f(c) = c log2 c``
    (a suffix likewise, with k counted from the block's end), so every boundary
    costs one subtraction of prefix sums, not a pass over the classes.
    """
    m, d = g.m, g.d
    if len(g.bound) == 0:
        return np.zeros(0)
    seg = np.zeros(m, dtype=np.int64) if leaves.seg is None else leaves.seg
    v = np.round(values / resolution) if resolution > 0 else values
    labels, u = _dense_ranks(v, leaves.seg)
    klass = seg * u + labels  # (segment, class): unique over the batch
    total = np.bincount(klass, minlength=leaves.n_seg * u)
    sorted_class = klass[g.order]  # (d, m)
    by_class = np.argsort(sorted_class, axis=1, kind="stable")
    ranked = np.take_along_axis(sorted_class, by_class, axis=1)
    new_run = np.ones((d, m), dtype=bool)
    new_run[:, 1:] = ranked[:, 1:] != ranked[:, :-1]
    pos = np.broadcast_to(np.arange(m), (d, m))
    run_start = np.maximum.accumulate(np.where(new_run, pos, 0), axis=1)
    before = np.empty((d, m), dtype=np.int64)  # same-class samples earlier in the row
    np.put_along_axis(before, by_class, pos - run_start, axis=1)
    after = total[sorted_class] - before - 1
    grow_left = _xlog2x(before + 1.0) - _xlog2x(before.astype(np.float64))
    grow_right = _xlog2x(after + 1.0) - _xlog2x(after.astype(np.float64))
    # Per-group sums (samples back in their original order, so a group's sum is
    # the same whatever else is scored), then per-block scans.
    unsorted = np.empty((2, d, m))
    np.put_along_axis(unsorted[0], g.order, grow_left, axis=1)
    np.put_along_axis(unsorted[1], g.order, grow_right, axis=1)
    key = g.key.ravel()
    per_group = np.column_stack(
        [np.bincount(key, weights=unsorted[k].ravel(), minlength=g.n_groups) for k in (0, 1)]
    )
    sums, block, offset = _block_cumsum(g, per_group)
    at = sums[block[g.bound], offset[g.bound]]
    s_left = at[:, 0]
    s_right = sums[block[g.bound], -1, 1] - at[:, 1]  # padding adds zeros: -1 is the total
    size = leaves.size[g.segment]
    n = size.astype(np.float64)
    n1 = g.n_left.astype(np.float64)
    n2 = n - n1
    s_total = np.bincount(
        np.repeat(np.arange(leaves.n_seg), u), weights=_xlog2x(total.astype(np.float64))
    )[g.segment]
    h = np.log2(n) - s_total / n
    side = (_xlog2x(n1) - s_left + _xlog2x(n2) - s_right) / n
    split_info = -(n1 / n) * np.log2(n1 / n) - (n2 / n) * np.log2(n2 / n)
    ratio: FloatArray = (h - side) / split_info
    return ratio


def igr(
    x: FloatArray,
    actions: IntArray,
    values: FloatArray,
    params: CriterionParams,
    fallback: FloatArray,
    segments: IntArray | None = None,
) -> Candidates:
    """Information gain ratio of the discretised sample values (thesis eq. 4.4 to 4.6).

    ``params.igr_values`` says how values become classes: ``"bins"``,
    ``value_bins`` into ``params.bins`` equal-width bins per leaf; ``"distinct"``,
    one class per distinct value, as eq. 4.4 is written.  Entropies in bits.
    Actions are ignored.
    """
    if params.igr_values not in IGR_VALUES:
        raise ValueError(
            f"unknown igr_values {params.igr_values!r}; valid: {', '.join(IGR_VALUES)}"
        )
    leaves = _leaves(len(x), segments, fallback)
    g = _group(x, leaves.seg, leaves.size, params.min_side)
    if params.igr_values == "distinct":
        return _candidates(g, _igr_distinct(g, leaves, values, params.resolution))
    seg = np.zeros(g.m, dtype=np.int64) if leaves.seg is None else leaves.seg
    bins = value_bins(values, params.bins, leaves.seg, params.resolution)
    total = _per_segment(seg, leaves.n_seg, bins, params.bins)
    left = _prefix(g, _per_group(g, bins, params.bins)).astype(np.float64)
    right = total[g.segment] - left
    m = leaves.size[g.segment].astype(np.float64)
    n1 = g.n_left.astype(np.float64)
    n2 = m - n1
    h = _entropy_bits(total, leaves.size.astype(np.float64))[g.segment]
    gain = h - (n1 / m) * _entropy_bits(left, n1) - (n2 / m) * _entropy_bits(right, n2)
    split_info = -(n1 / m) * np.log2(n1 / m) - (n2 / m) * np.log2(n2 / m)
    return _candidates(g, gain / split_info)


# ---------------------------------------------------------------- registry

Criterion = Callable[..., Candidates]


@dataclass(frozen=True)
class CriterionSpec:
    """A registered criterion: its function, its sample store, its default threshold."""

    name: str
    score: Criterion
    unbiased: bool
    """True: the per-action sample store (thesis sec. 4.4.3); False: one list."""
    default_threshold: float
    """Confidence threshold used when none is given (see ``CRITERIA``)."""


# Default thresholds come from the chapter-4 sweep (docs/results/chapter4/before-issue9/sweep.csv:
# 50,000 football episodes, seed 1000, ch4 rewards): for each criterion the sweep
# point that learned best over the three opponents together.  KS, UKS, IGR and UIGR
# learn only against static opponents at any threshold the sweep tried (against
# moving ones their trees either never leave the root or explode), so theirs are
# inside their best static range.
CRITERIA: dict[str, CriterionSpec] = {
    spec.name: spec
    for spec in (
        CriterionSpec("ks", ks, unbiased=False, default_threshold=0.1),
        CriterionSpec("igr", igr, unbiased=False, default_threshold=0.0121),
        CriterionSpec("uks", ks, unbiased=True, default_threshold=0.1),
        CriterionSpec("uigr", igr, unbiased=True, default_threshold=0.0121),
        CriterionSpec("sands", sands, unbiased=True, default_threshold=0.003),
        CriterionSpec("smgr", smgr, unbiased=True, default_threshold=0.141),
        CriterionSpec("var", var, unbiased=True, default_threshold=0.00266),
    )
}


def get_criterion(name: str) -> CriterionSpec:
    """The registered criterion ``name``; ``ValueError`` naming the valid ones."""
    try:
        return CRITERIA[name]
    except KeyError:
        raise ValueError(
            f"unknown splitting criterion {name!r}; valid: {', '.join(CRITERIA)}"
        ) from None
