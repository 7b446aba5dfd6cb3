"""The arbiter's pure parts: choosing a behaviour, the wall-avoidance angle."""

from __future__ import annotations

import numpy as np
import pytest

from agents.insbot.arbiter import MOVING, TURNING, Arbiter, choose, escape_angle
from agents.insbot.table import MOVE, STOP, TURN, derive_table
from swarmtree.errors import ConfigError
from tests.agents.insbot.readings import table_of


@pytest.mark.parametrize(
    ("probs", "p_stay", "was_stopped", "u", "v", "expected"),
    [
        ((0.2, 0.3, 0.5), 0.9, False, 0.0, 0.0, MOVE),
        ((0.2, 0.3, 0.5), 0.9, False, 0.19, 0.0, MOVE),
        ((0.2, 0.3, 0.5), 0.9, False, 0.2, 0.0, TURN),
        ((0.2, 0.3, 0.5), 0.9, False, 0.49, 0.0, TURN),
        ((0.2, 0.3, 0.5), 0.9, False, 0.5, 0.0, STOP),
        ((0.2, 0.3, 0.5), 0.0, False, 0.99, 0.0, STOP),  # p_stay is for stopped robots only
        ((0.2, 0.3, 0.5), 0.9, True, 0.89, 0.99, STOP),
        ((0.2, 0.3, 0.5), 0.9, True, 0.9, 0.39, MOVE),  # leaves: move 0.2 : turn 0.3
        ((0.2, 0.3, 0.5), 0.9, True, 0.9, 0.4, TURN),
        ((0.0, 0.0, 1.0), 0.5, True, 0.7, 0.5, MOVE),  # neither move nor turn: move
        ((0.0, 0.0, 1.0), 0.5, False, 0.7, 0.5, STOP),
        ((1.0, 0.0, 0.0), 1.0, True, 0.999, 0.5, STOP),
    ],
)
def test_choose(
    probs: tuple[float, float, float],
    p_stay: float,
    was_stopped: bool,
    u: float,
    v: float,
    expected: int,
) -> None:
    got = choose(
        np.array([probs]),
        np.array([p_stay]),
        np.array([was_stopped]),
        np.array([u]),
        np.array([v]),
    )
    assert got.tolist() == [expected]


@pytest.mark.parametrize(
    ("wall", "degrees"),
    [
        ((0, 1, 0, 0), 90),  # wall on the right: turn left a quarter
        ((0, 0, 0, 1), -90),
        ((0, 0, 1, 0), 0),  # wall already behind
        ((1, 1, 0, 0), 135),
        ((1, 0, 0, 1), -135),
        ((0, 0, 0, 0), 180),
    ],
)
def test_escape_angle(wall: tuple[int, ...], degrees: float) -> None:
    got = np.degrees(escape_angle(np.array([wall], dtype=float)))[0]
    assert got == pytest.approx(degrees)


def test_arbiter_decides_every_period() -> None:
    arbiter = Arbiter(table_of((1.0, 0.0, 0.0)), 3, np.random.default_rng(0), decision_cycles=4)
    none = np.zeros(3, dtype=np.int64)
    for cycle in range(13):
        arbiter.step(np.zeros(3, bool), none, none, lambda rows: np.zeros(rows.size))
        assert arbiter.decisions.tolist() == [cycle // 4 + 1] * 3
        assert arbiter.state.tolist() == [MOVING] * 3
        arbiter.advance(np.zeros(3))


def test_arbiter_turn_is_due_when_its_angle_is_done() -> None:
    arbiter = Arbiter(table_of((0.0, 1.0, 0.0)), 2, np.random.default_rng(0), turn_range=(1.0, 1.0))
    none = np.zeros(2, dtype=np.int64)
    arbiter.step(np.zeros(2, bool), none, none, lambda rows: np.zeros(rows.size))
    assert arbiter.state.tolist() == [TURNING] * 2
    assert np.abs(arbiter.target).tolist() == [1.0, 1.0]
    arbiter.advance(np.array([0.6, 0.4]) * np.sign(arbiter.target))
    np.testing.assert_allclose(arbiter.turn_left(), [0.4, 0.6])
    assert arbiter.due(np.zeros(2, bool)).tolist() == [False, False]
    arbiter.advance(np.array([0.4, 0.4]) * np.sign(arbiter.target))
    assert arbiter.due(np.zeros(2, bool)).tolist() == [True, False]


def test_arbiter_rejects_bad_settings() -> None:
    with pytest.raises(ConfigError, match="decision_cycles"):
        Arbiter(derive_table(), 1, np.random.default_rng(0), decision_cycles=0)
    with pytest.raises(ConfigError, match="turn_range"):
        Arbiter(derive_table(), 1, np.random.default_rng(0), turn_range=(2.0, 1.0))
