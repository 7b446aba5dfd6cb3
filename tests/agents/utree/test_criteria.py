"""Each criterion against a brute-force version written the slow obvious way.

The brute-force functions loop over features and thresholds and recompute
every statistic from the samples on each side, straight from the thesis's
equations; Hypothesis draws the leaves.  KS and information gain are also
checked against scipy.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from agents.utree import criteria
from agents.utree.criteria import CRITERIA, CriterionParams, get_criterion, table
from agents.utree.reference import (
    candidate_splits,
    igr_distinct_slow,
    igr_slow,
    ks_slow,
    sands_slow,
    smgr_slow,
    var_slow,
)


def igr_distinct(x, actions, values, params, fallback, segments=None):
    return criteria.igr(
        x, actions, values, replace(params, igr_values="distinct"), fallback, segments=segments
    )


def ks_with_dense_cells(cells: int):
    """KS with ``KS_DENSE_CELLS`` set to ``cells`` for the call (-1: always stream)."""

    def score(*args, **kwargs):
        saved = criteria.KS_DENSE_CELLS
        criteria.KS_DENSE_CELLS = cells
        try:
            return criteria.ks(*args, **kwargs)
        finally:
            criteria.KS_DENSE_CELLS = saved

    return score


ks_streaming = ks_with_dense_cells(-1)
"""KS forced onto its streaming path (large continuous leaves take it)."""


SLOW = {
    "sands": sands_slow,
    "smgr": smgr_slow,
    "var": var_slow,
    "ks": ks_slow,
    "ks-streaming": ks_slow,
    "igr": igr_slow,
    "igr-distinct": igr_distinct_slow,
}
FAST = {
    "sands": criteria.sands,
    "smgr": criteria.smgr,
    "var": criteria.var,
    "ks": criteria.ks,
    "ks-streaming": ks_streaming,
    "igr": criteria.igr,
    "igr-distinct": igr_distinct,
}


# ------------------------------------------------------------ random leaves


@st.composite
def leaves(draw):
    m = draw(st.integers(2, 70))
    d = draw(st.integers(1, 3))
    n_actions = draw(st.integers(1, 6))
    integer = draw(st.booleans())
    if integer:
        x = draw(st.lists(st.integers(0, 6), min_size=m * d, max_size=m * d))
    else:
        x = draw(st.lists(st.floats(-5, 5, allow_subnormal=False), min_size=m * d, max_size=m * d))
    pool = draw(st.lists(st.floats(-1, 1, allow_subnormal=False), min_size=1, max_size=m))
    values = draw(st.lists(st.sampled_from(pool), min_size=m, max_size=m))
    actions = draw(st.lists(st.integers(0, n_actions - 1), min_size=m, max_size=m))
    fallback = draw(st.lists(st.floats(-1, 1), min_size=n_actions, max_size=n_actions))
    params = CriterionParams(
        n_actions=n_actions,
        tau=draw(st.sampled_from([0.05, 0.1, 0.5, 2.0])),
        min_side=draw(st.integers(1, 4)),
        bins=draw(st.integers(1, 12)),
    )
    return (
        np.array(x, dtype=float).reshape(m, d),
        np.array(actions, dtype=np.int64),
        np.array(values, dtype=float),
        params,
        np.array(fallback, dtype=float),
    )


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SLOW))
@settings(max_examples=150, deadline=None)
@given(leaf=leaves())
def test_fast_equals_brute_force(name: str, leaf) -> None:
    x, actions, values, params, fallback = leaf
    m, d = x.shape
    fast = table(FAST[name](x, actions, values, params, fallback), m, d)
    expected = np.full((m - 1, d), -np.inf)
    thresholds = np.full((m - 1, d), np.nan)
    for row, j, threshold, left in candidate_splits(x, params.min_side):
        expected[row, j] = SLOW[name](actions, values, left, params, fallback)
        thresholds[row, j] = threshold
    finite = np.isfinite(expected)
    assert np.array_equal(np.isfinite(fast.scores), finite)
    np.testing.assert_allclose(fast.scores[finite], expected[finite], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fast.thresholds[finite], thresholds[finite], rtol=0, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(leaf=leaves())
def test_ks_statistic_equals_scipy(leaf) -> None:
    x, actions, values, params, fallback = leaf
    fast = table(criteria.ks(x, actions, values, params, fallback), *x.shape)
    for row, j, _, left in candidate_splits(x, params.min_side):
        n1, n2 = int(left.sum()), int((~left).sum())
        d = stats.ks_2samp(values[left], values[~left]).statistic
        assert fast.scores[row, j] == pytest.approx(math.sqrt(n1 * n2 / (n1 + n2)) * d, abs=1e-9)


@pytest.mark.slow
@settings(max_examples=100, deadline=None)
@given(leaf=leaves())
def test_information_gain_equals_scipy_entropy(leaf) -> None:
    x, actions, values, params, fallback = leaf
    fast = table(criteria.igr(x, actions, values, params, fallback), *x.shape)
    bins = criteria.value_bins(values, params.bins)

    def h(labels):
        return stats.entropy(np.bincount(labels, minlength=params.bins), base=2)

    m = len(values)
    for row, j, _, left in candidate_splits(x, params.min_side):
        n1 = int(left.sum())
        gain = h(bins) - n1 / m * h(bins[left]) - (m - n1) / m * h(bins[~left])
        split = stats.entropy([n1, m - n1], base=2)
        assert fast.scores[row, j] == pytest.approx(gain / split, abs=1e-9)


@pytest.mark.parametrize("name", sorted(SLOW))
@settings(max_examples=60, deadline=None)
@given(parts=st.lists(leaves(), min_size=1, max_size=4), shuffle=st.randoms())
def test_many_leaves_at_once_equal_one_at_a_time(name: str, parts, shuffle) -> None:
    """Scoring several leaves in one call (``segments``) changes nothing."""
    n_actions = max(p[3].n_actions for p in parts)
    d = min(p[0].shape[1] for p in parts)
    params = CriterionParams(
        n_actions=n_actions,
        tau=parts[0][3].tau,
        min_side=parts[0][3].min_side,
        bins=parts[0][3].bins,
    )
    xs, acts, vals, segs, fbs, expected = [], [], [], [], [], []
    for i, (x, a, v, _, fb) in enumerate(parts):
        fallback = np.resize(fb, n_actions)
        found = FAST[name](x[:, :d], a, v, params, fallback)
        expected += [
            (i, f, n, t, s)
            for f, t, n, s in zip(
                found.feature, found.threshold, found.n_left, found.score, strict=True
            )
        ]
        xs.append(x[:, :d])
        acts.append(a)
        vals.append(v)
        segs.append(np.full(len(a), i))
        fbs.append(fallback)
    idx = np.arange(sum(len(a) for a in acts))
    shuffle.shuffle(idx)  # samples of a leaf need not be contiguous
    batch = FAST[name](
        np.concatenate(xs)[idx],
        np.concatenate(acts)[idx],
        np.concatenate(vals)[idx],
        params,
        np.array(fbs),
        segments=np.concatenate(segs)[idx],
    )
    got = sorted(
        zip(batch.segment, batch.feature, batch.n_left, batch.threshold, batch.score, strict=True)
    )
    expected.sort()
    assert [g[:3] for g in got] == [e[:3] for e in expected]
    np.testing.assert_allclose([g[3] for g in got], [e[3] for e in expected], atol=1e-12)
    np.testing.assert_allclose([g[4] for g in got], [e[4] for e in expected], rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------ properties


def test_registry_names_and_stores() -> None:
    assert list(CRITERIA) == ["ks", "igr", "uks", "uigr", "sands", "smgr", "var"]
    assert not CRITERIA["ks"].unbiased and not CRITERIA["igr"].unbiased
    assert all(CRITERIA[n].unbiased for n in ("uks", "uigr", "sands", "smgr", "var"))
    assert CRITERIA["uks"].score is CRITERIA["ks"].score


def test_unknown_criterion_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="valid: ks, igr, uks, uigr, sands, smgr, var"):
        get_criterion("gini")


def score_table(name, x, actions, values):
    found = CRITERIA[name].score(x, actions, values, CriterionParams(n_actions=2), np.zeros(2))
    return table(found, *x.shape)


def deciding_leaf(per_action: bool):
    """Feature 1 decides (at x <= 3) either the value or the best action; feature 0 is noise."""
    rng = np.random.default_rng(0)
    m = 360
    x = np.column_stack([rng.integers(1, 8, m), rng.integers(1, 8, m)]).astype(float)
    actions = rng.integers(0, 2, m)
    if per_action:  # action 0 is right on the left side, action 1 on the right
        good = np.where(x[:, 1] <= 3, 0, 1)
        values = np.where(actions == good, 1.0, 0.0)
    else:
        values = np.where(x[:, 1] <= 3, 1.0, 0.0)
    return x, actions, values + rng.normal(0, 0.05, m)


@pytest.mark.parametrize("name", ["ks", "igr", "uks", "uigr", "var"])
def test_the_feature_that_decides_the_value_scores_highest(name: str) -> None:
    """Value-driven criteria. (SANDS and SMGR score policy changes: here both actions
    are worth the same on each side, so the policy does not change.)"""
    x, actions, values = deciding_leaf(per_action=False)
    scores = score_table(name, x, actions, values)
    row, j = np.unravel_index(np.argmax(scores.scores), scores.scores.shape)
    assert (j, scores.thresholds[row, j]) == (1, 3.5)


@pytest.mark.parametrize("name", ["sands", "smgr", "var"])
def test_per_action_criteria_see_which_action_is_best(name: str) -> None:
    x, actions, values = deciding_leaf(per_action=True)
    scores = score_table(name, x, actions, values)
    row, j = np.unravel_index(np.argmax(scores.scores), scores.scores.shape)
    assert j == 1
    # SMGR divides by the split information, which favours the lopsided but purer
    # split x <= 1.5 here; SANDS and VAR find the boundary itself.
    assert scores.thresholds[row, j] == (1.5 if name == "smgr" else 3.5)


@pytest.mark.parametrize("name", ["ks", "igr"])
def test_value_distribution_criteria_are_blind_to_the_best_action(name: str) -> None:
    """The thesis's argument for SANDS, SMGR and VAR (sec. 4.7): both sides hold the
    same mixture of values, so KS and IGR find nothing significant."""
    x, actions, values = deciding_leaf(per_action=True)
    scores = score_table(name, x, actions, values)
    per_action = score_table("sands", x, actions, values)
    best_row = np.argmax(per_action.scores[:, 1])
    limit = 1.63 if name == "ks" else 0.01  # KS: the 1% level; IGR: a hundredth of a bit
    assert scores.scores[best_row, 1] < limit


@pytest.mark.parametrize("name", list(CRITERIA))
def test_inputs_are_not_mutated(name: str) -> None:
    rng = np.random.default_rng(1)
    x, a, v = rng.integers(0, 5, (50, 3)).astype(float), rng.integers(0, 3, 50), rng.random(50)
    fb = np.zeros(3)
    copies = [arr.copy() for arr in (x, a, v, fb)]
    CRITERIA[name].score(x, a, v, CriterionParams(n_actions=3), fb)
    CRITERIA[name].score(
        x, a, v, CriterionParams(n_actions=3), np.zeros((2, 3)), segments=np.arange(50) % 2
    )
    for before, after in zip(copies, (x, a, v, fb), strict=True):
        np.testing.assert_array_equal(before, after)


@pytest.mark.parametrize("name", ["ks", "igr"])
def test_a_value_resolution_ignores_noise_but_keeps_real_differences(name: str) -> None:
    """KS and IGR are blind to the size of a difference: a feature that shifts the
    values by 1e-6 scores as high as one that shifts them by 1.  With a resolution
    of 0.01 the noise-sized shift scores nothing and the real one keeps its score."""
    x, actions, _ = deciding_leaf(per_action=False)
    step = np.where(x[:, 1] <= 3, 1.0, 0.0)
    noise = -0.2 + 1e-6 * step  # the no-reward fixed point, split by rounding noise
    spec = CRITERIA[name]

    def best(v: np.ndarray, resolution: float) -> float:
        params = CriterionParams(n_actions=2, resolution=resolution)
        return float(spec.score(x, actions, v, params, np.zeros(2)).score.max())

    assert best(noise, 0.0) == pytest.approx(best(step, 0.0))
    assert best(noise, 0.01) == 0.0
    assert best(step, 0.01) == pytest.approx(best(step, 0.0))


def test_ks_streaming_equals_dense_on_a_large_continuous_leaf() -> None:
    """The path large leaves take (checked to be taken) gives the dense matrix's
    scores exactly, on several leaves at once with one feature continuous."""
    rng = np.random.default_rng(7)
    m = 4000
    x = np.column_stack([rng.normal(size=m), rng.integers(0, 5, m)])
    actions, values = rng.integers(0, 6, m), rng.normal(size=m)
    params = CriterionParams(n_actions=6)
    segments = rng.integers(0, 3, m)
    fallback = np.zeros((3, 6))
    streamed = criteria.ks(x, actions, values, params, fallback, segments=segments)
    u = max(np.unique(values[segments == s]).size for s in range(3))
    assert len(streamed.score) * u > criteria.KS_DENSE_CELLS
    dense = ks_with_dense_cells(1 << 62)(x, actions, values, params, fallback, segments=segments)
    for a, b in zip(dense, streamed, strict=True):
        np.testing.assert_array_equal(a, b)


def test_igr_discretisations_on_a_four_value_leaf() -> None:
    """Issue 9's example values -0.01, -0.0095, 0.9, 1.0 on x = 0..3, by hand.

    Distinct values (eq. 4.4 as written): four classes, so every split scores 1.
    Ten equal-width bins over [-0.01, 1.0]: bins 0, 0, 9, 9.  Split 2 | 2 is pure
    (gain 1 bit, split information 1 bit: 1); split 1 | 3 gains
    1 - 3/4 H(1/3, 2/3) = 0.3113 over H(1/4, 3/4) = 0.8113: 0.3837; 3 | 1 alike."""
    x = np.array([[0.0], [1.0], [2.0], [3.0]])
    values = np.array([-0.01, -0.0095, 0.9, 1.0])
    actions = np.zeros(4, dtype=np.int64)

    def scores(how: str) -> list[float]:
        params = CriterionParams(n_actions=1, min_side=1, igr_values=how)
        return criteria.igr(x, actions, values, params, np.zeros(1)).score.tolist()

    assert scores("distinct") == pytest.approx([1.0, 1.0, 1.0])
    lopsided = (1 - 0.75 * stats.entropy([1, 2], base=2)) / stats.entropy([1, 3], base=2)
    assert lopsided == pytest.approx(0.3837, abs=1e-4)
    assert scores("bins") == pytest.approx([lopsided, 1.0, lopsided])


def test_unknown_igr_discretisation_names_the_valid_ones() -> None:
    x, a, v = np.zeros((4, 1)), np.zeros(4, dtype=np.int64), np.zeros(4)
    with pytest.raises(ValueError, match="valid: bins, distinct"):
        criteria.igr(x, a, v, CriterionParams(n_actions=1, igr_values="dense"), np.zeros(1))
