"""The InsBot controller: the state machine seen through observations and wheel speeds."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from agents.insbot.arbiter import MOVING, RANDOM_DECISION, STOPPED, TURNING
from agents.insbot.controller import InsBotConfig, InsBotController
from agents.insbot.perception import BRIGHT, DARK, NO_SHELTER
from agents.insbot.table import (
    CENTRE,
    PERIPHERY,
    ProbabilityTable,
    derive_table,
    load_default_table,
    save_table,
    swap_dark_bright,
    tables_equal,
)
from swarmtree.errors import ConfigError
from tests.agents.insbot.readings import cockroach, observations, side, table_of, wall


def _controller(
    table: ProbabilityTable, n: int = 1, seed: int = 0, **kwargs: Any
) -> InsBotController:
    return InsBotController(InsBotConfig(table=table, **kwargs), n, np.random.default_rng(seed))


def _wall_ir(n: int, s: int = 1, d: float = 20.0) -> np.ndarray:
    ir = np.zeros((n, 12))
    side(ir, s, wall(d), wall(d), wall(d))
    return ir


def test_decisions_only_every_ten_cycles() -> None:
    ctrl = _controller(table_of((1.0, 0.0, 0.0)), n=3)
    obs = observations(3)
    for cycle in range(35):
        ctrl.act(obs)
        assert ctrl.decisions.tolist() == [cycle // 10 + 1] * 3
        assert ctrl.state.tolist() == [MOVING] * 3


def test_decision_period_is_a_config_field() -> None:
    ctrl = _controller(table_of((1.0, 0.0, 0.0)), cycle_s=0.1, decision_s=0.4)
    for cycle in range(9):
        ctrl.act(observations(1))
        assert ctrl.decisions.tolist() == [cycle // 4 + 1]


def test_moving_in_the_open_cruises() -> None:
    ctrl = _controller(table_of((1.0, 0.0, 0.0)), n=2)
    np.testing.assert_allclose(ctrl.act(observations(2)), [[17.6, 17.6]] * 2, rtol=1e-6)


def test_stopped_robot_outputs_zero() -> None:
    ctrl = _controller(table_of((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), p_stay=1.0), n=4)
    ir = _wall_ir(4)
    ir[:2] = 0.0
    for _ in range(25):
        wheels = ctrl.act(observations(4, ir=ir))
        assert wheels.dtype == np.float32 and wheels.shape == (4, 2)
        assert not wheels.any()
        assert ctrl.state.tolist() == [STOPPED] * 4


def test_moving_robot_reaching_the_periphery_redecides_at_once() -> None:
    ctrl = _controller(table_of(centre=(1.0, 0.0, 0.0), periphery=(0.0, 0.0, 1.0)))
    for _ in range(3):
        ctrl.act(observations(1))
    assert ctrl.decisions.tolist() == [1] and ctrl.state.tolist() == [MOVING]
    wheels = ctrl.act(observations(1, ir=_wall_ir(1)))
    assert ctrl.decisions.tolist() == [2]
    assert ctrl.cell[0, 0] == PERIPHERY and ctrl.state.tolist() == [STOPPED]
    assert not wheels.any()


def test_wall_following_does_not_end_at_the_wall() -> None:
    ctrl = _controller(table_of(centre=(1.0, 0.0, 0.0), periphery=(1.0, 0.0, 0.0)))
    ir = _wall_ir(1)
    for cycle in range(25):
        ctrl.act(observations(1, ir=ir))
        assert ctrl.decisions.tolist() == [cycle // 10 + 1]
        assert ctrl.cell[0, 0] == PERIPHERY


def _turn_cycles(ctrl: InsBotController, limit: int = 100) -> tuple[int, float]:
    """Cycles until the second decision, and the rotation commanded meanwhile."""
    rotation = 0.0
    for cycle in range(limit):
        wheels = ctrl.act(observations(1)).astype(np.float64)
        if ctrl.decisions[0] == 2:
            return cycle, rotation
        rotation += (wheels[0, 1] - wheels[0, 0]) / 30.0 * 0.05
    raise AssertionError("no second decision")


def test_a_small_turn_ends_early_when_its_angle_is_done() -> None:
    # turn_speed 30 mm/s: 2 rad/s, 0.1 rad per cycle; 30 degrees (0.5236 rad) take 6 cycles.
    ctrl = _controller(table_of((0.0, 1.0, 0.0)), turn_angle_deg=(30.0, 30.0), turn_speed=30.0)
    cycles, rotation = _turn_cycles(ctrl)
    assert cycles == 6
    assert abs(rotation) == pytest.approx(math.radians(30), rel=1e-5)


def test_a_big_turn_outlasts_the_decision_period() -> None:
    ctrl = _controller(table_of((0.0, 1.0, 0.0)), turn_angle_deg=(180.0, 180.0), turn_speed=30.0)
    cycles, rotation = _turn_cycles(ctrl)
    assert cycles == math.ceil(math.pi / 0.1)
    assert abs(rotation) == pytest.approx(math.pi, rel=1e-5)


def test_turn_angles_are_uniform_in_the_range_with_random_direction() -> None:
    ctrl = _controller(table_of((0.0, 1.0, 0.0)), n=4000, turn_angle_deg=(30.0, 180.0))
    ctrl.act(observations(4000))
    angles = np.degrees(ctrl.arbiter.target)
    assert np.all((np.abs(angles) >= 30) & (np.abs(angles) <= 180))
    assert abs(np.mean(angles > 0) - 0.5) < 0.05
    assert abs(np.mean(np.abs(angles)) - 105) < 3
    wheels = ctrl.act(observations(4000))
    turning_ccw = wheels[:, 1] > wheels[:, 0]
    np.testing.assert_array_equal(turning_ccw, angles > 0)


def test_wall_avoidance_turns_away_from_the_wall() -> None:
    ctrl = _controller(table_of(centre=(1.0, 0.0, 0.0), periphery=(0.0, 1.0, 0.0)), n=2)
    ir = np.concatenate([_wall_ir(1, s=1), _wall_ir(1, s=3)])
    wheels = ctrl.act(observations(2, ir=ir))
    assert ctrl.state.tolist() == [TURNING] * 2
    np.testing.assert_allclose(np.degrees(ctrl.arbiter.target), [90.0, -90.0])
    assert wheels[0, 0] < wheels[0, 1] and wheels[1, 0] > wheels[1, 1]


def test_decision_cell_of_shelter_and_neighbours() -> None:
    ctrl = _controller(table_of(), n=5)
    ir = np.zeros((5, 12))
    side(ir[1], 0, cockroach(5), 0.3 * cockroach(5), cockroach(5))
    side(ir[1], 2, cockroach(5), 0.3 * cockroach(5), cockroach(5))
    for s in range(4):
        side(ir[4], s, cockroach(5), 0.3 * cockroach(5), cockroach(5))
    heard = np.full((5, 6), -1)
    heard[2, [0, 3]] = 2  # robot 2 hears robots 0 and 3 behind it
    heard[4, 1] = 0  # robot 4: four cockroaches and a robot: ">= 4"
    obs = observations(5, 6, ir=ir, heard=heard)
    obs[:, 12:14] = np.array([[1.0], [0.5], [0.2], [0.5], [0.2]])
    ctrl.act(obs)
    assert ctrl.cell.tolist() == [
        [CENTRE, NO_SHELTER, 0],
        [CENTRE, BRIGHT, 2],
        [CENTRE, DARK, 2],
        [CENTRE, BRIGHT, 0],
        [CENTRE, DARK, 4],
    ]
    assert ctrl.neighbours.tolist() == [0, 2, 2, 0, 4]


def test_robots_heard_stay_neighbours_for_the_window() -> None:
    ctrl = _controller(table_of(), log_window_s=1.0)
    heard = np.full((1, 3), -1)
    heard[0, 1] = 1
    ctrl.act(observations(1, 3, heard=heard))
    counts = [ctrl.neighbours[0]]
    for _ in range(25):
        ctrl.act(observations(1, 3))
        counts.append(ctrl.neighbours[0])
    # Heard at cycle 0; 1 s = 20 cycles later it still counts, then it expires.
    assert counts[:21] == [1] * 21 and counts[21:] == [0] * 5


def test_a_robot_heard_on_a_wall_side_is_no_periphery() -> None:
    ctrl = _controller(table_of())
    heard = np.array([[-1, 1]])
    ctrl.act(observations(1, 2, ir=_wall_ir(1, s=1), heard=heard))
    assert not ctrl.periphery[0] and ctrl.cell[0, 0] == CENTRE
    other = _controller(table_of(), robot_mask_s=0.0)
    other.act(observations(1, 2, ir=_wall_ir(1, s=1), heard=heard))
    assert other.periphery[0] and other.cell[0, 0] == PERIPHERY


def test_calibrate_moves_the_shelter_thresholds() -> None:
    ctrl = _controller(table_of())
    obs = observations(1, light=0.6)
    ctrl.act(obs)
    assert ctrl.shelter.tolist() == [BRIGHT]
    ctrl.calibrate(0.9, 0.75, 0.55)
    ctrl.act(obs)
    assert ctrl.shelter.tolist() == [DARK]


def test_same_seed_same_actions_and_reset_replays() -> None:
    rng = np.random.default_rng(7)
    n, r = 50, 4
    steps = []
    for _ in range(120):
        ir = rng.random((n, 12)) * (rng.random((n, 12)) < 0.2)
        heard = np.where(rng.random((n, r)) < 0.05, rng.integers(0, 4, (n, r)), -1)
        obs = observations(n, r, ir=ir, heard=heard)
        obs[:, 12:14] = rng.choice([1.0, 0.5, 0.2], size=(n, 1))
        steps.append(obs)
    config = InsBotConfig()
    a = InsBotController(config, n, np.random.default_rng(11))
    b = InsBotController(config, n, np.random.default_rng(11))
    c = InsBotController(config, n, np.random.default_rng(12))
    first = [a.act(o) for o in steps]
    for o, w in zip(steps, first, strict=True):
        np.testing.assert_array_equal(b.act(o), w)
    assert any(not np.array_equal(c.act(o), w) for o, w in zip(steps, first, strict=True))
    assert np.all(np.abs(np.array(first)) <= 40.0)
    b.reset()
    b.rng = b.arbiter.rng = np.random.default_rng(11)
    assert b.state.tolist() == [RANDOM_DECISION] * n
    for o, w in zip(steps, first, strict=True):
        np.testing.assert_array_equal(b.act(o), w)


def test_stop_bouts_are_geometric() -> None:
    """Centre, no shelter, no neighbours: (move 0, turn 0, stop 1) with p_stay p.

    A robot stops at every decision it is not stopped, and stays stopped with
    probability p, so its stop bouts last a geometric number of decisions, mean
    1 / (1 - p).
    """
    p, n, decisions = 0.8, 2000, 150
    ctrl = _controller(table_of((0.0, 0.0, 1.0), p_stay=p), n=n, seed=5)
    obs = observations(n)
    states = np.empty((decisions, n), dtype=np.int64)
    for d in range(decisions):
        for _ in range(10):
            ctrl.act(obs)
        states[d] = ctrl.state
    assert np.all(ctrl.cell == [CENTRE, NO_SHELTER, 0])
    assert set(np.unique(states)) == {MOVING, STOPPED}
    bouts = []
    for robot in range(n):
        moves = np.flatnonzero(states[:, robot] == MOVING)
        # Each bout of stops runs from the start or a move to the next move.  Only the
        # bouts that start in the first 100 decisions count (choosing by start time
        # does not bias the lengths, choosing complete bouts would); a bout still
        # running at the end would be longer than 50 decisions: p**50 ~ 1e-5.
        starts = np.concatenate([[0], moves[:-1] + 1])
        bouts.append((moves - starts)[starts < 100])
        assert moves[-1] >= 100
    lengths = np.concatenate(bouts)
    assert np.all(lengths >= 1)  # a move is always followed by a stop
    assert lengths.size > 30_000
    assert lengths.mean() == pytest.approx(1 / (1 - p), abs=0.1)
    assert np.mean(lengths == 1) == pytest.approx(1 - p, abs=0.01)
    assert np.mean(lengths == 2) == pytest.approx(p * (1 - p), abs=0.01)


def test_bright_preference_swaps_the_table(tmp_path: Path) -> None:
    table = derive_table()
    path = tmp_path / "t.json"
    save_table(table, path)
    bright = InsBotController(
        InsBotConfig(table=path, prefer="bright"), 1, np.random.default_rng(0)
    )
    assert tables_equal(bright.table, swap_dark_bright(table))
    default = InsBotController(InsBotConfig(), 1, np.random.default_rng(0))
    assert tables_equal(default.table, load_default_table())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"prefer": "grey"}, "unknown prefer 'grey'; valid: dark, bright"),
        ({"centre_move": {"fly": 1.0}}, "unknown behaviour 'fly'"),
        ({"decision_s": 0.52}, "whole number"),
        ({"cycle_s": 0.0}, "cycle_s"),
        ({"turn_angle_deg": (90.0, 30.0)}, "turn_angle_deg"),
        ({"cruise_speed": 50.0}, "max_speed"),
        ({"log_size": 0}, "log_size"),
    ],
)
def test_config_rejects_bad_values(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        InsBotConfig(**kwargs)


def test_act_rejects_bad_observations() -> None:
    ctrl = _controller(table_of(), n=2)
    with pytest.raises(ConfigError, match=r"shape \(2, 14 \+ R\)"):
        ctrl.act(np.zeros((3, 18), np.float32))
    with pytest.raises(ConfigError, match="R >= 1"):
        ctrl.act(np.zeros((2, 14), np.float32))


def test_read_only_views() -> None:
    ctrl = _controller(table_of())
    ctrl.act(observations(1))
    with pytest.raises(ValueError, match="read-only"):
        ctrl.state[0] = 0


def test_insbot_imports_nothing_from_env_lab_or_broker() -> None:
    import subprocess
    import sys

    code = (
        "import sys, agents.insbot\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('env', 'lab', 'broker'))\n"
        "print(','.join(bad))"
    )
    command = [sys.executable, "-c", code]
    result = subprocess.run(command, capture_output=True, text=True, check=True)
    assert result.stdout.strip() == ""
