"""Action selection: ties at random, exploration at the configured rate."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from agents.policy import epsilon_greedy, greedy


def test_greedy_takes_the_unique_best_without_drawing() -> None:
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert greedy([0.1, -3.0, 0.7, 0.2], rng) == 2
    assert rng.bit_generator.state == state


def test_greedy_breaks_ties_uniformly() -> None:
    rng = np.random.default_rng(1)
    counts = collections.Counter(greedy([1.0, 0.0, 1.0, 1.0], rng) for _ in range(30_000))
    assert set(counts) == {0, 2, 3}
    for action in (0, 2, 3):
        assert abs(counts[action] / 30_000 - 1 / 3) < 0.015


@pytest.mark.parametrize("epsilon", [0.0, 0.2, 1.0])
def test_epsilon_greedy_explores_at_rate_epsilon(epsilon: float) -> None:
    rng = np.random.default_rng(2)
    n = 40_000
    best = sum(epsilon_greedy([0.0, 0.0, 9.0, 0.0, 0.0, 0.0], epsilon, rng) == 2 for _ in range(n))
    expected = (1 - epsilon) + epsilon / 6
    assert abs(best / n - expected) < 0.01
