"""The motor schema: force functions, side groups, object behaviours, fusion, eq. 2.6."""

from __future__ import annotations

import numpy as np
import pytest

from agents.insbot.motor import (
    BEHAVIOURS,
    MotorParams,
    Percept,
    attraction_repulsion,
    constant,
    fuse,
    get_behaviour,
    piecewise,
    proportional,
    sensor_forces,
    side_forces,
    side_sums,
    to_wheels,
)
from agents.insbot.perception import sensor_planes
from swarmtree.errors import ConfigError


@pytest.mark.parametrize(
    ("rx", "ry", "k", "v_max", "expected"),
    [
        (0.0, 10.0, 2.0, 40.0, (5.0, 5.0)),
        (1.0, 0.0, 2.0, 40.0, (1.0, -1.0)),
        (-1.0, 0.0, 2.0, 40.0, (-1.0, 1.0)),
        (1.0, 0.0, 1.0, 40.0, (0.5, -0.5)),
        (2.0, 10.0, 2.0, 40.0, (7.0, 3.0)),
        (0.0, -20.0, 2.0, 40.0, (-10.0, -10.0)),
        (0.0, 100.0, 2.0, 40.0, (40.0, 40.0)),  # saturated: both scaled by 0.8
        (30.0, 40.0, 2.0, 40.0, (40.0, -8.0)),  # (50, -10) scaled by 0.8
        (-30.0, 40.0, 2.0, 20.0, (-4.0, 20.0)),  # (-10, 50) scaled by 0.4
    ],
)
def test_to_wheels_eq_2_6(
    rx: float, ry: float, k: float, v_max: float, expected: tuple[float, float]
) -> None:
    wheels = to_wheels(np.array([rx]), np.array([ry]), k=k, v_max=v_max)
    np.testing.assert_allclose(wheels[0], expected)


def test_to_wheels_saturation_keeps_the_ratio() -> None:
    rng = np.random.default_rng(0)
    rx, ry = rng.normal(0, 60, 500), rng.normal(0, 60, 500)
    free = to_wheels(rx, ry, v_max=1e12)
    capped = to_wheels(rx, ry, v_max=40.0)
    assert np.all(np.abs(capped) <= 40.0 + 1e-9)
    # Same direction in the (v_l, v_r) plane: the cross product vanishes.
    np.testing.assert_allclose(
        free[:, 0] * capped[:, 1] - free[:, 1] * capped[:, 0], 0.0, atol=1e-9
    )
    fast = np.abs(free).max(axis=1) > 40
    np.testing.assert_allclose(np.abs(capped[fast]).max(axis=1), 40.0)
    np.testing.assert_allclose(capped[~fast], free[~fast])


S = np.array([0.0, 0.2, 0.5, 0.8])


@pytest.mark.parametrize(
    ("values", "expected"),
    [
        (constant(S, 3.0), [3.0, 3.0, 3.0, 3.0]),
        (proportional(S, 2.0), [0.0, 0.4, 1.0, 1.6]),
        (proportional(S, -1.0), [0.0, -0.2, -0.5, -0.8]),
        (piecewise(S, 4.0, -1.0, 0.5), [-1.0, -1.0, -1.0, 4.0]),
        (attraction_repulsion(S, 2.0, 1.0), [-1.0, -0.6, 0.0, 0.6]),
        (attraction_repulsion(S, -10.0, -5.0), [5.0, 3.0, 0.0, -3.0]),
    ],
)
def test_force_functions(values: np.ndarray, expected: list[float]) -> None:
    np.testing.assert_allclose(values, expected)


@pytest.mark.parametrize(
    ("sensor", "force"),
    [(0, (0, 1)), (1, (0, 1)), (2, (0, 1)), (4, (1, 0)), (7, (0, -1)), (9, (-1, 0)), (11, (-1, 0))],
)
def test_each_sensor_pushes_along_its_side(sensor: int, force: tuple[float, float]) -> None:
    per_sensor = np.zeros((1, 12))
    per_sensor[0, sensor] = 1.0
    rx, ry = sensor_forces(per_sensor)
    assert (rx[0], ry[0]) == force


def test_side_groups() -> None:
    per_sensor = np.arange(12.0)[None]
    np.testing.assert_array_equal(side_sums(per_sensor), [[3, 12, 21, 30]])
    rx, ry = side_forces(np.array([[3.0, 12.0, 21.0, 30.0]]))
    assert (rx[0], ry[0]) == (12 - 30, 3 - 21)


def _percept(
    ir: np.ndarray | None = None,
    *,
    n: int = 1,
    cockroach: tuple[int, ...] = (),
    wall: tuple[int, ...] = (),
    obstacle: tuple[int, ...] = (),
    robots: tuple[int, ...] = (),
    direction: float = 1.0,
) -> Percept:
    def mask(sides: tuple[int, ...]) -> np.ndarray:
        m = np.zeros((n, 4), dtype=bool)
        m[:, list(sides)] = True
        return m

    planes = sensor_planes(np.zeros((n, 12)) if ir is None else ir)
    return Percept(
        planes, mask(cockroach), mask(wall), mask(obstacle), mask(robots), np.full(n, direction)
    )


M = MotorParams()


def test_fusion_is_the_weighted_sum() -> None:
    p = _percept(robots=(1,))
    rx, ry = fuse({"move_forward": 2.0, "robot_following": 0.5, "turn_in_place": -1.0})(p, M)
    assert rx[0] == pytest.approx(0.5 * M.robot + M.turn)
    assert ry[0] == pytest.approx(2.0 * M.forward)


def test_fusion_of_nothing_is_no_force() -> None:
    rx, ry = fuse({})(_percept(n=3), M)
    assert rx.tolist() == [0.0] * 3 and ry.tolist() == [0.0] * 3


def test_composed_behaviours_are_sums_of_their_parts() -> None:
    ir = np.random.default_rng(1).random((5, 12))
    p = _percept(ir, n=5, obstacle=(0, 1), wall=(1,))
    for name, parts in (
        ("obstacle_avoidance", ("avoidance", "move_forward")),
        ("wall_following", ("wall_distance", "move_forward")),
    ):
        rx, ry = BEHAVIOURS[name](p, M)
        sx = sum(BEHAVIOURS[q](p, M)[0] for q in parts)
        sy = sum(BEHAVIOURS[q](p, M)[1] for q in parts)
        np.testing.assert_allclose(rx, sx)
        np.testing.assert_allclose(ry, sy)


def test_unknown_behaviour_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown behaviour 'dance'.*move_forward"):
        fuse({"move_forward": 1.0, "dance": 1.0})
    with pytest.raises(ConfigError, match="wall_following"):
        get_behaviour("wall-following")


def test_move_forward_and_turn_in_place() -> None:
    rx, ry = BEHAVIOURS["move_forward"](_percept(), M)
    assert (rx[0], ry[0]) == (0.0, M.forward)
    ccw = to_wheels(*BEHAVIOURS["turn_in_place"](_percept(direction=1.0), M))
    cw = to_wheels(*BEHAVIOURS["turn_in_place"](_percept(direction=-1.0), M))
    assert ccw[0, 0] < 0 < ccw[0, 1] and ccw[0, 1] == -ccw[0, 0]  # counter-clockwise
    np.testing.assert_array_equal(cw, -ccw)


def test_avoidance_pushes_away_from_obstacles() -> None:
    ir = np.zeros((3, 12))
    ir[0, 3:6] = 0.5  # right
    ir[1, 0:3] = 0.5  # front, dead ahead
    ir[2, 0] = 0.5  # front-left corner only
    p = _percept(ir, n=3, obstacle=(0, 1))
    rx, ry = BEHAVIOURS["avoidance"](p, M)
    assert rx[0] < 0 and ry[0] == 0
    assert rx[1] == 0 and ry[1] < 0
    assert rx[2] > 0 and ry[2] < 0  # steers right, away from the front-left corner
    # Only the sides where an obstacle was detected push.
    rx, ry = BEHAVIOURS["avoidance"](_percept(ir, n=3), M)
    assert not rx.any() and not ry.any()


def test_cockroach_avoidance_ignores_walls() -> None:
    ir = np.full((1, 12), 0.5)
    rx, ry = BEHAVIOURS["cockroach_avoidance"](_percept(ir, obstacle=(0, 1, 2, 3), wall=(1,)), M)
    assert rx[0] == 0 and ry[0] == 0
    rx, ry = BEHAVIOURS["cockroach_avoidance"](_percept(ir, cockroach=(3,)), M)
    assert rx[0] > 0 and ry[0] == 0


@pytest.mark.parametrize(("reading", "sign"), [(0.3, 1), (0.4, 0), (0.6, -1)])
def test_wall_distance_keeps_the_set_point(reading: float, sign: int) -> None:
    ir = np.zeros((1, 12))
    ir[0, 4] = reading  # right top sensor
    rx, ry = BEHAVIOURS["wall_distance"](_percept(ir, wall=(1,)), MotorParams(wall_setpoint=0.4))
    assert np.sign(round(rx[0], 9)) == sign and ry[0] == 0


def test_wall_ahead_turns_away_from_the_wall_side() -> None:
    ir = np.zeros((2, 12))
    ir[:, 1] = 0.4  # front top, at the set point
    ir[0, 4] = 0.4  # wall on the right too
    ir[1, 10] = 0.4  # wall on the left too
    p = Percept(
        sensor_planes(ir),
        np.zeros((2, 4), bool),
        np.array([[1, 1, 0, 0], [1, 0, 0, 1]], bool),
        np.zeros((2, 4), bool),
        np.zeros((2, 4), bool),
        np.ones(2),
    )
    rx, _ = BEHAVIOURS["wall_distance"](p, M)
    assert rx[0] < 0 < rx[1]  # left when the wall is on the right, and vice versa


def test_robot_following_attracts() -> None:
    rx, ry = BEHAVIOURS["robot_following"](_percept(robots=(0, 3)), M)
    assert (rx[0], ry[0]) == (-M.robot, M.robot)


def test_motor_params_validated() -> None:
    with pytest.raises(ConfigError, match="avoid"):
        MotorParams(avoid=-1.0)
    with pytest.raises(ConfigError, match="wall_setpoint"):
        MotorParams(wall_setpoint=1.5)
