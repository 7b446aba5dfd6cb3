"""SARSA's update rule by hand, its schedule, and learning on small tasks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.loop import greedy_episode, run_episode
from agents.sarsa import Sarsa, SarsaConfig
from swarmtree.errors import ConfigError


class Corridor:
    """States 0..n-1 in a row; action 1 moves right, 0 left; reaching n-1 pays 1."""

    feature_names = ("position",)
    n_actions = 2

    def __init__(self, n: int = 5, limit: int = 100) -> None:
        self.n, self.limit = n, limit
        self.np_random = np.random.default_rng(0)
        self.pos = 0
        self.t = 0

    def reset(self) -> tuple[int, ...]:
        self.pos, self.t = 0, 0
        return (0,)

    def step(self, action: int) -> tuple[tuple[int, ...], float, bool, bool, str]:
        self.t += 1
        self.pos = max(0, self.pos + (1 if action == 1 else -1))
        if self.pos == self.n - 1:
            return (self.pos,), 1.0, True, False, "goal"
        return (self.pos,), -0.01, False, self.t >= self.limit, ""


def test_update_rule_by_hand() -> None:
    cfg = SarsaConfig(alpha=0.5, gamma=0.9, epsilon=0.0)
    learner = Sarsa(2, cfg, np.random.default_rng(0))
    learner.table.q[learner.table.row((0,))] = [0.0, 2.0]
    learner.table.q[learner.table.row((1,))] = [0.0, 4.0]
    assert learner.begin((0,)) == 1
    assert learner.step(-1.0, (1,)) == 1  # greedy in (1,)
    # Q(0, 1) = 2 + 0.5 * (-1 + 0.9 * 4 - 2) = 2.3
    assert math.isclose(learner.table.q[0, 1], 2.3)
    learner.end(5.0, (2,), terminated=True)
    # terminal: Q(1, 1) = 4 + 0.5 * (5 - 4) = 4.5
    assert math.isclose(learner.table.q[1, 1], 4.5)
    assert learner.table.find((2,)) is None  # the terminal observation is not stored


def test_truncation_bootstraps_from_the_next_state() -> None:
    cfg = SarsaConfig(alpha=1.0, gamma=0.5, epsilon=0.0)
    learner = Sarsa(2, cfg, np.random.default_rng(0))
    learner.table.q[learner.table.row((7,))] = [3.0, 1.0]
    learner.begin((6,))
    learner.end(1.0, (7,), terminated=False)
    assert math.isclose(learner.table.q[learner.table.find((6,)), learner._action], 1.0 + 0.5 * 3.0)


def test_epsilon_decays_once_per_episode() -> None:
    learner = Sarsa(2, SarsaConfig(epsilon=0.2, epsilon_decay=0.5), np.random.default_rng(0))
    task = Corridor()
    for _ in range(3):
        run_episode(learner, task)
    assert math.isclose(learner.epsilon, 0.2 * 0.5**3)
    assert learner.episodes == 3


@pytest.mark.parametrize("kind", ["sarsa", "utree", "ensemble"])
def test_epsilon_decays_once_per_step_when_asked(kind: str) -> None:
    """``epsilon_decay_per="step"``: after an episode of n actions, epsilon is eps0 x d^n."""
    from agents.ensemble import Ensemble
    from agents.utree.learner import UTree, UTreeConfig

    cfg = SarsaConfig(epsilon=0.2, epsilon_decay=0.99, epsilon_decay_per="step")
    rng = np.random.default_rng(0)
    learner: Sarsa | UTree | Ensemble
    if kind == "sarsa":
        learner = Sarsa(2, cfg, rng)
    elif kind == "utree":
        learner = UTree(1, 2, UTreeConfig(capacity=20, min_side=2), rng, cfg)
    else:
        learner = Ensemble(1, 2, [UTreeConfig(capacity=20, min_side=2)] * 2, rng, cfg)
    task = Corridor()
    actions = sum(run_episode(learner, task).actions for _ in range(3))
    assert actions > 3
    assert math.isclose(learner.epsilon, 0.2 * 0.99**actions)


def test_learns_the_corridor_and_greedy_does_not_learn() -> None:
    learner = Sarsa(2, SarsaConfig(epsilon=0.3, epsilon_decay=0.99), np.random.default_rng(3))
    task = Corridor(n=6)
    for _ in range(300):
        run_episode(learner, task)
    before = learner.table.values().copy()
    episode = greedy_episode(learner, task, np.random.default_rng(4))
    assert episode.actions == 5 and episode.outcome == "goal"
    np.testing.assert_array_equal(learner.table.values(), before)


def test_same_seed_same_learning() -> None:
    def final_values(seed: int) -> np.ndarray:
        learner = Sarsa(2, SarsaConfig(), np.random.default_rng(seed))
        task = Corridor(n=8)
        for _ in range(50):
            run_episode(learner, task)
        return learner.table.values().copy()

    np.testing.assert_array_equal(final_values(1), final_values(1))
    assert not np.array_equal(final_values(1), final_values(2))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"alpha": 0.0}, "alpha must be positive"),
        ({"gamma": 1.5}, r"gamma must lie in \[0.0, 1.0\]"),
        ({"epsilon": -0.1}, "epsilon must lie"),
        ({"epsilon_decay_per": "action"}, "valid: episode, step"),
    ],
)
def test_bad_config(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        SarsaConfig(**kwargs)
