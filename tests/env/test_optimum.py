"""The exact solver: an independent check on the deterministic case, and the
model checked against the env by playing its optimal policy."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest

from env.football import optimum, rules
from env.football.game import FootballConfig, FootballGame
from env.football.rules import State
from lab.stats import mean_ci


def shortest_scoring_path(start: State) -> int:
    """Breadth-first search over the (deterministic) static game."""
    frontier = collections.deque([(start, 0)])
    seen = {start}
    while frontier:
        state, depth = frontier.popleft()
        for action in range(rules.N_ACTIONS):
            new, goal = rules.apply_action(state, 0, action)
            if goal == rules.LEFT_GOAL:
                return depth + 1
            if not goal and new not in seen:
                seen.add(new)
                frontier.append((new, depth + 1))
    raise AssertionError("no scoring path")


def test_static_optimum_equals_breadth_first_search() -> None:
    result = optimum.solve(("static", "static"))
    starts = list(rules.enumerate_starts(1, ("static", "static")))
    expected = sum(p * shortest_scoring_path(s) for s, p in starts)
    assert math.isclose(result.expected_actions, expected, rel_tol=1e-12)
    assert result.start_states == 33 * 32


def test_one_step_from_the_goal() -> None:
    """The holder in front of the left goal needs exactly one action."""
    result = optimum.solve(("static", "static"), keep_policy=True)
    assert result.policy is not None
    state = State(((1, 3), (2, 2), (2, 4)), (1, 3), 0)
    assert result.policy[state] == rules.LEFT


@pytest.mark.slow
@pytest.mark.parametrize("kinds", [("offender", "offender"), ("static", "midfielder")])
def test_optimal_policy_played_in_the_env_matches_the_value(kinds: tuple[str, ...]) -> None:
    """Monte-Carlo: the solver's policy, played in the real game, takes on average
    the solver's expected number of actions and always scores in its own goal."""
    result = optimum.solve(kinds, keep_policy=True)
    assert result.policy is not None
    game = FootballGame(FootballConfig(opponents=kinds), seed=123)
    lengths = []
    for _ in range(4000):
        game.reset()
        while True:
            t = game.step((result.policy[game.state],))
            if t.terminated or t.truncated:
                assert (t.goal, t.scorer) == (rules.LEFT_GOAL, 0)
                lengths.append(game.cycles)
                break
    mean, lo, hi = mean_ci(lengths, 0.999)
    assert lo <= result.expected_actions <= hi, (mean, result.expected_actions)


@pytest.mark.slow
def test_offender_optimum_is_the_known_value() -> None:
    """10.3885 expected actions (docs), below the thesis's best offender figure 14.44."""
    result = optimum.solve(("offender", "offender"))
    assert result.expected_actions == pytest.approx(10.3885432246, abs=1e-9)


def test_intelligent_opponents_are_refused() -> None:
    with pytest.raises(optimum.OptimumError, match="passive opponents only"):
        optimum.solve(("intelligent",))


def test_values_are_finite_and_at_least_one() -> None:
    result = optimum.solve(("static", "static"))
    assert result.residual < 1e-10
    assert np.isfinite(result.expected_actions) and result.expected_actions >= 1.0
