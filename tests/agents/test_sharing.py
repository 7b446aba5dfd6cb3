"""Weighted strategy sharing: table tests with hand-computed weights."""

from __future__ import annotations

import numpy as np
import pytest

from agents import sharing

# Rewards of three learners; hand-computed expertness per measure.
REWARDS = [[1.0, -2.0, 3.0], [-1.0, -1.0], [0.5, 0.5, 0.5, -0.5]]
EXPERTNESS = {
    "normal": [2.0, -2.0, 1.0],
    "absolute": [6.0, 2.0, 2.0],
    "positive": [4.0, 0.0, 1.5],
    "negative": [2.0, 2.0, 0.5],
}


@pytest.mark.parametrize(("measure", "expected"), EXPERTNESS.items())
def test_expertness_measures(measure: str, expected: list[float]) -> None:
    sums = np.array([sharing.reward_sums(r) for r in REWARDS])
    assert sharing.expertness(measure, sums).tolist() == expected


WEIGHT_TABLE = [
    # (weighting, expertness, kwargs, expected W)
    ("average", [6.0, 2.0, 2.0], {}, [[1 / 3] * 3] * 3),
    ("all", [6.0, 2.0, 2.0], {}, [[0.6, 0.2, 0.2]] * 3),
    ("all", [2.0, -2.0, 1.0], {}, [[4 / 7, 0.0, 3 / 7]] * 3),  # shifted by -min
    ("all", [0.0, 0.0], {}, [[0.5, 0.5]] * 2),
    (
        "experts",
        [6.0, 2.0, 2.0],
        {"alpha": 0.3},
        [[1.0, 0.0, 0.0], [0.3, 0.7, 0.0], [0.3, 0.0, 0.7]],
    ),
    (
        "experts",
        [1.0, 2.0, 4.0],
        {"alpha": 0.4},
        [[0.6, 0.1, 0.3], [0.0, 0.6, 0.4], [0.0, 0.0, 1.0]],
    ),
    (
        "experts",
        [1.0, 2.0, 4.0],
        {"alpha": [0.0, 1.0, 0.5]},
        [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]],
    ),
]


@pytest.mark.parametrize(("name", "e", "kwargs", "expected"), WEIGHT_TABLE)
def test_weightings(name: str, e, kwargs, expected) -> None:
    w = sharing.weighting(name)(e, **kwargs)
    np.testing.assert_allclose(w, expected, atol=1e-12)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)


def test_share_blends_flat_q_tables_across_agents() -> None:
    q = np.array([np.full((4, 2), 1.0), np.full((4, 2), 3.0), np.full((4, 2), 5.0)])
    out = sharing.share(q, sharing.weights_all([1.0, 1.0, 2.0]))
    np.testing.assert_allclose(out, np.full((3, 4, 2), 3.5))
    experts = sharing.share(q, sharing.weights_experts([1.0, 2.0, 4.0], alpha=0.4))
    np.testing.assert_allclose(experts[:, 0, 0], [0.6 + 0.3 + 1.5, 1.8 + 2.0, 5.0])


def test_robust_forms_resist_one_hostile_participant() -> None:
    honest = [np.array([1.0, 2.0]), np.array([1.2, 2.2]), np.array([0.8, 1.8])]
    hostile = np.array([1e6, -1e6])
    stacked = np.array([*honest, hostile])
    # The hostile value only shifts the order statistics by one place.
    np.testing.assert_allclose(sharing.robust(stacked, "median"), [1.1, 1.9])
    np.testing.assert_allclose(sharing.robust(stacked, "trimmed", trim=0.25), [1.1, 1.9])
    assert abs(sharing.share(stacked, sharing.weights_average([1] * 4))[0, 0]) > 1e5


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: sharing.expertness("karma", [[1, 2, 3, 4]]), "valid: normal, absolute"),
        (lambda: sharing.weighting("vote"), "valid: average, all, experts"),
        (lambda: sharing.weights_experts([1, 2], alpha=2.0), r"alpha must lie in \[0, 1\]"),
        (lambda: sharing.robust([[1.0]], "mode"), "valid: median, trimmed"),
        (lambda: sharing.share([[1.0], [2.0]], np.eye(3)), "do not fit 2 learners"),
    ],
)
def test_errors_name_the_valid_choices(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()
