"""Table tests of every football rule (``env.football.rules``)."""

from __future__ import annotations

import collections
import math

import numpy as np
import pytest

from env.football import rules
from env.football.game import REWARD_PRESETS, learner_reward
from env.football.rules import (
    DOWN,
    FREE,
    LEFT,
    LEFT_GOAL,
    NO_GOAL,
    PICK,
    PUT,
    RIGHT,
    RIGHT_GOAL,
    STAY,
    UP,
    State,
)


class FixedDraws:
    """Stands in for a Generator: ``random()`` returns the given values in turn."""

    def __init__(self, *values: float) -> None:
        self.values = list(values)

    def random(self) -> float:
        return self.values.pop(0)


# (name, state, player, action, expected state, expected goal)
MOVE_TABLE = [
    (
        "move into a free cell",
        State(((4, 3), (2, 2)), (6, 6), FREE),
        0,
        UP,
        State(((4, 4), (2, 2)), (6, 6), FREE),
        NO_GOAL,
    ),
    (
        "holder carries the ball",
        State(((4, 3), (2, 2)), (4, 3), 0),
        0,
        RIGHT,
        State(((5, 3), (2, 2)), (5, 3), 0),
        NO_GOAL,
    ),
    (
        "free ball never blocks",
        State(((4, 3), (2, 2)), (3, 3), FREE),
        0,
        LEFT,
        State(((3, 3), (2, 2)), (3, 3), FREE),
        NO_GOAL,
    ),
    (
        "wall ignored, no ball",
        State(((1, 1), (2, 2)), (5, 5), FREE),
        0,
        DOWN,
        State(((1, 1), (2, 2)), (5, 5), FREE),
        NO_GOAL,
    ),
    (
        "top wall",
        State(((3, 5), (2, 2)), (5, 5), FREE),
        0,
        UP,
        State(((3, 5), (2, 2)), (5, 5), FREE),
        NO_GOAL,
    ),
    (
        "wall drops the ball",
        State(((7, 2), (2, 2)), (7, 2), 0),
        0,
        RIGHT,
        State(((7, 2), (2, 2)), (7, 2), FREE),
        NO_GOAL,
    ),
    (
        "occupied cell ignored",
        State(((3, 2), (2, 2)), (5, 5), FREE),
        0,
        LEFT,
        State(((3, 2), (2, 2)), (5, 5), FREE),
        NO_GOAL,
    ),
    (
        "occupied cell drops the ball",
        State(((3, 2), (2, 2)), (3, 2), 0),
        0,
        LEFT,
        State(((3, 2), (2, 2)), (3, 2), FREE),
        NO_GOAL,
    ),
    (
        "holder scores left",
        State(((1, 3), (2, 2)), (1, 3), 0),
        0,
        LEFT,
        State(((1, 3), (2, 2)), (0, 3), FREE),
        LEFT_GOAL,
    ),
    (
        "holder scores right",
        State(((7, 3), (2, 2)), (7, 3), 0),
        0,
        RIGHT,
        State(((7, 3), (2, 2)), (8, 3), FREE),
        RIGHT_GOAL,
    ),
    (
        "no ball: goal cell is outside",
        State(((1, 3), (2, 2)), (5, 5), FREE),
        0,
        LEFT,
        State(((1, 3), (2, 2)), (5, 5), FREE),
        NO_GOAL,
    ),
    (
        "holder beside the goal row drops",
        State(((1, 2), (3, 3)), (1, 2), 0),
        0,
        LEFT,
        State(((1, 2), (3, 3)), (1, 2), FREE),
        NO_GOAL,
    ),
    (
        "pick a free ball on own cell",
        State(((4, 3), (2, 2)), (4, 3), FREE),
        0,
        PICK,
        State(((4, 3), (2, 2)), (4, 3), 0),
        NO_GOAL,
    ),
    (
        "pick with the ball elsewhere",
        State(((4, 3), (2, 2)), (5, 3), FREE),
        0,
        PICK,
        State(((4, 3), (2, 2)), (5, 3), FREE),
        NO_GOAL,
    ),
    (
        "pick a ball another holds",
        State(((4, 3), (2, 2)), (2, 2), 1),
        0,
        PICK,
        State(((4, 3), (2, 2)), (2, 2), 1),
        NO_GOAL,
    ),
    (
        "put drops on own cell",
        State(((4, 3), (2, 2)), (4, 3), 0),
        0,
        PUT,
        State(((4, 3), (2, 2)), (4, 3), FREE),
        NO_GOAL,
    ),
    (
        "put without the ball",
        State(((4, 3), (2, 2)), (4, 3), FREE),
        0,
        PUT,
        State(((4, 3), (2, 2)), (4, 3), FREE),
        NO_GOAL,
    ),
    (
        "scripted player moves too",
        State(((4, 3), (2, 2)), (6, 1), FREE),
        1,
        DOWN,
        State(((4, 3), (2, 1)), (6, 1), FREE),
        NO_GOAL,
    ),
    (
        "stay does nothing",
        State(((4, 3), (2, 2)), (2, 2), 1),
        1,
        STAY,
        State(((4, 3), (2, 2)), (2, 2), 1),
        NO_GOAL,
    ),
    (
        "opponent holder scores left",
        State(((4, 3), (1, 3)), (1, 3), 1),
        1,
        LEFT,
        State(((4, 3), (1, 3)), (0, 3), FREE),
        LEFT_GOAL,
    ),
]


@pytest.mark.parametrize(
    ("state", "player", "action", "expected", "goal"),
    [row[1:] for row in MOVE_TABLE],
    ids=[row[0] for row in MOVE_TABLE],
)
def test_apply_action(state: State, player: int, action: int, expected: State, goal: int) -> None:
    assert rules.apply_action(state, player, action) == (expected, goal)


def test_every_move_keeps_players_on_distinct_field_cells() -> None:
    rng = np.random.default_rng(0)
    for _ in range(300):
        state = rules.sample_start(1, ("midfielder", "midfielder"), rng)
        for player in range(3):
            for action in range(STAY + 1):
                new, goal = rules.apply_action(state, player, action)
                assert len(set(new.players)) == 3
                assert all(cell in rules.FIELD_CELLS for cell in new.players)
                if new.holder != FREE:
                    assert new.ball == new.players[new.holder]
                if goal:
                    assert new.ball in rules.GOAL_CELLS
                    assert state.holder == player


# Intelligent greedy action: (state with the intelligent player at index 1, expected)
GREEDY_TABLE = [
    ("pick the free ball on its cell", State(((6, 1), (4, 4)), (4, 4), FREE), PICK),
    ("toward the ball, larger axis x", State(((6, 1), (4, 4)), (7, 5), FREE), RIGHT),
    ("toward the ball, larger axis y", State(((6, 1), (4, 4)), (5, 1), FREE), DOWN),
    ("toward the ball, tie goes y first", State(((6, 1), (4, 4)), (3, 5), FREE), UP),
    ("toward the learner holding the ball", State(((2, 4), (4, 4)), (2, 4), 0), LEFT),
    ("holding: toward the left goal", State(((6, 1), (4, 3)), (4, 3), 1), LEFT),
    ("holding: reach the goal row first", State(((6, 1), (1, 5)), (1, 5), 1), DOWN),
    ("holding: tie goes y first", State(((6, 1), (2, 1)), (2, 1), 1), UP),
    ("holding beside the goal row", State(((6, 1), (1, 4)), (1, 4), 1), DOWN),
]


@pytest.mark.parametrize(
    ("state", "expected"), [r[1:] for r in GREEDY_TABLE], ids=[r[0] for r in GREEDY_TABLE]
)
def test_intelligent_greedy(state: State, expected: int) -> None:
    assert rules.intelligent_greedy(state, 1) == expected


def test_intelligent_holder_always_reaches_the_left_goal() -> None:
    """Following its greedy moves alone, a holder scores left from every cell."""
    for cell in rules.FIELD_CELLS:
        state = State(((9, 9), cell), cell, 1)  # the learner is parked off-field
        for _ in range(20):
            state, goal = rules.apply_action(state, 1, rules.intelligent_greedy(state, 1))
            assert state.holder == 1 or goal, f"dropped the ball from {cell}"
            if goal:
                assert goal == LEFT_GOAL
                break
        else:
            pytest.fail(f"never scored from {cell}")


@pytest.mark.parametrize("error", [0.0, 0.4, 1.0])
def test_intelligent_distribution(error: float) -> None:
    state = State(((6, 1), (4, 4)), (7, 5), FREE)  # greedy: RIGHT
    dist = dict(rules.scripted_distribution("intelligent", state, 1, error))
    assert math.isclose(sum(dist.values()), 1.0)
    # Thesis 5.4: with probability `error` a *wrong* action, never the intended one.
    assert math.isclose(dist.get(RIGHT, 0.0), 1 - error)
    for action in (LEFT, UP, DOWN, PICK, PUT):
        assert math.isclose(dist.get(action, 0.0), error / 5)


def test_intelligent_errs_with_the_stated_probability() -> None:
    """Over many steps it leaves its intended action 40% of the time (the old rule: 33%)."""
    rng = np.random.default_rng(11)
    state = State(((6, 1), (4, 4)), (7, 5), FREE)
    intended = rules.intelligent_greedy(state, 1)
    dist = rules.scripted_distribution("intelligent", state, 1, 0.4)
    wrong = sum(rules.sample(dist, rng) != intended for _ in range(40_000)) / 40_000
    assert abs(wrong - 0.4) < 0.01


@pytest.mark.parametrize(
    ("kind", "expected"),
    [
        ("static", {STAY: 1.0}),
        ("offender", {LEFT: 0.5, RIGHT: 0.5}),
        ("midfielder", {LEFT: 0.25, RIGHT: 0.25, UP: 0.25, DOWN: 0.25}),
    ],
)
def test_passive_distributions(kind: str, expected: dict[int, float]) -> None:
    state = State(((4, 3), (2, 2)), (2, 2), FREE)  # the ball under the opponent: no picking
    assert dict(rules.scripted_distribution(kind, state, 1, 0.4)) == expected


def test_unknown_kind_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="static, offender, midfielder, intelligent"):
        rules.scripted_distribution("goalie", State(((1, 1),), (2, 2), FREE), 0, 0.4)


def test_sample_follows_the_distribution() -> None:
    rng = np.random.default_rng(5)
    dist = rules.scripted_distribution("intelligent", State(((6, 1), (4, 4)), (7, 5), FREE), 1, 0.4)
    counts = collections.Counter(rules.sample(dist, rng) for _ in range(60_000))
    for action, p in dist:
        assert abs(counts[action] / 60_000 - p) < 0.01


def test_learner_acts_first_then_scripted_in_turn() -> None:
    # Learner at (3, 3) moves Right into (4, 3); the midfielder at (5, 3) then tries
    # Left into (4, 3), now occupied, and stays; the second midfielder sees both.
    state = State(((3, 3), (5, 3), (4, 2)), (1, 1), FREE)
    draws = FixedDraws(0.1, 0.6)  # LEFT for the first midfielder, UP for the second
    result = rules.play_step(state, (RIGHT,), ("midfielder", "midfielder"), 0.4, draws)  # type: ignore[arg-type]
    assert result.state.players == ((4, 3), (5, 3), (4, 2))  # (4, 3) taken: UP ignored too
    assert result.goal == NO_GOAL


def test_step_ends_at_the_first_score() -> None:
    # The learner scores: the midfielder draws nothing and does not move.
    state = State(((1, 3), (5, 3)), (1, 3), 0)
    draws = FixedDraws()
    result = rules.play_step(state, (LEFT,), ("midfielder",), 0.4, draws)  # type: ignore[arg-type]
    assert (result.goal, result.scorer) == (LEFT_GOAL, 0)
    assert result.state.players == ((1, 3), (5, 3))


def test_intelligent_scores_and_later_players_do_not_act() -> None:
    state = State(((5, 5), (1, 3), (6, 1)), (1, 3), 1)
    draws = FixedDraws(0.5)  # below 1 - 0.4 + 0.4/6: greedy LEFT
    result = rules.play_step(state, (UP,), ("intelligent", "midfielder"), 0.4, draws)  # type: ignore[arg-type]
    assert (result.goal, result.scorer) == (LEFT_GOAL, 1)
    assert result.state.players[2] == (6, 1)


def test_observation_layout() -> None:
    state = State(((4, 2), (2, 2), (6, 4)), (6, 4), 2)
    assert rules.observe(state, 0) == (4, 2, 6, 4, 2, 2, 2, 6, 4)
    assert rules.observe(State(((4, 2), (2, 2)), (4, 2), 0), 0) == (4, 2, 4, 2, 1, 2, 2)
    assert rules.observation_names(3) == (
        "x",
        "y",
        "ball_x",
        "ball_y",
        "holder",
        "opp1_x",
        "opp1_y",
        "opp2_x",
        "opp2_y",
    )


# ---------------------------------------------------------------- start states


def test_static_start() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        s = rules.sample_start(1, ("static", "static"), rng)
        assert s.players[1:] == ((2, 2), (2, 4))
        assert s.players[0] not in s.players[1:]
        assert s.ball not in s.players
        assert s.holder == FREE


def test_offender_start_rows() -> None:
    rng = np.random.default_rng(2)
    xs = collections.Counter()
    for _ in range(3000):
        s = rules.sample_start(1, ("offender", "offender"), rng)
        assert s.players[1][1] == 2 and s.players[2][1] == 4
        xs[s.players[1][0]] += 1
        assert s.ball not in s.players
    assert set(xs) == set(range(1, 8))
    assert max(xs.values()) - min(xs.values()) < 150  # ~430 each


@pytest.mark.parametrize("opponents", [("midfielder", "midfielder"), ("intelligent",)])
def test_random_start_cells_are_distinct(opponents: tuple[str, ...]) -> None:
    rng = np.random.default_rng(3)
    for _ in range(500):
        s = rules.sample_start(1, opponents, rng)
        assert len(set(s.players)) == len(s.players)
        assert s.ball not in s.players and s.ball in rules.FIELD_CELLS


def test_enumerated_starts_match_the_sampler() -> None:
    opponents = ("static", "static")
    starts = dict(rules.enumerate_starts(1, opponents))
    assert len(starts) == 33 * 32
    assert math.isclose(sum(starts.values()), 1.0)
    rng = np.random.default_rng(4)
    counts = collections.Counter(rules.sample_start(1, opponents, rng) for _ in range(50_000))
    assert set(counts) <= set(starts)
    # Every start has probability 1/1056; the sample frequencies agree in total variation.
    tv = 0.5 * sum(abs(counts[s] / 50_000 - p) for s, p in starts.items())
    assert tv < 0.08


def test_enumerated_offender_starts() -> None:
    starts = list(rules.enumerate_starts(1, ("offender", "offender")))
    assert len(starts) == 7 * 7 * 33 * 32
    assert math.isclose(sum(p for _, p in starts), 1.0)


# ---------------------------------------------------------------- rewards

REWARD_TABLE = [
    # preset, goal, scorer, expected reward to the learner (player 0)
    ("ch4", LEFT_GOAL, 0, 1.0),
    ("ch4", RIGHT_GOAL, 0, -1.0),
    ("ch4", NO_GOAL, FREE, -0.01),
    ("ch4", LEFT_GOAL, 1, -0.01),
    ("ch5", LEFT_GOAL, 0, 1.0),
    ("ch5", RIGHT_GOAL, 0, -0.1),
    ("ch5", LEFT_GOAL, 1, -0.1),
    ("ch5", RIGHT_GOAL, 1, -0.1),
    ("ch5", NO_GOAL, FREE, -0.0001),
]


@pytest.mark.parametrize(("preset", "goal", "scorer", "expected"), REWARD_TABLE)
def test_rewards(preset: str, goal: int, scorer: int, expected: float) -> None:
    assert learner_reward(REWARD_PRESETS[preset], goal, scorer, 0) == expected
