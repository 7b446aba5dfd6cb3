"""The Taxi-v4 task adapter and its exact optimum."""

from __future__ import annotations

import numpy as np
import pytest

from agents.loop import greedy_episode, run_episode
from agents.sarsa import Sarsa, SarsaConfig
from env.taxi import TaxiTask, optimal_return


def test_optimal_return_is_7_93() -> None:
    assert abs(optimal_return() - 7.93) < 1e-9


def test_task_decodes_and_reproduces() -> None:
    a, b = TaxiTask(seed=4), TaxiTask(seed=4)
    assert a.feature_names == ("taxi_row", "taxi_col", "passenger", "destination")
    for _ in range(5):
        assert a.reset() == b.reset()
        for action in (0, 1, 2, 3, 4, 5, 0, 2):
            assert a.step(action) == b.step(action)


@pytest.mark.slow
def test_sarsa_learns_taxi_near_its_optimum() -> None:
    task = TaxiTask(seed=0)
    learner = Sarsa(6, SarsaConfig(epsilon_decay=0.999), np.random.default_rng(1))
    for _ in range(10_000):
        run_episode(learner, task)
    eval_task, rng = TaxiTask(seed=9), np.random.default_rng(2)
    returns = [greedy_episode(learner, eval_task, rng).reward for _ in range(500)]
    assert np.mean(returns) > 7.93 - 0.5
    assert learner.size == 400  # Taxi's reachable non-terminal states (its docs: 404 - 4)
