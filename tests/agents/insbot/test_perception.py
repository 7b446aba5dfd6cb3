"""The perceptual schema: shelters, cockroaches, walls, the log table of robots heard."""

from __future__ import annotations

import numpy as np
import pytest

from agents.insbot.perception import (
    BRIGHT,
    DARK,
    NO_SHELTER,
    IrThresholds,
    NeighbourLog,
    ShelterThresholds,
    calibrate,
    detect,
    row_count,
    sensor_planes,
    shelter_type,
    side_bits,
)
from swarmtree.errors import ConfigError
from tests.agents.insbot.readings import cockroach, robot, side, wall


def test_calibrate_puts_thresholds_midway() -> None:
    t = calibrate(0.9, 0.5, 0.1)
    assert t.bright == pytest.approx(0.7) and t.dark == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("open_light", "bright", "dark"), [(0.5, 0.6, 0.1), (1, 0.5, 0.5), (2, 1, 0)]
)
def test_calibrate_rejects_unordered_readings(
    open_light: float, bright: float, dark: float
) -> None:
    with pytest.raises(ConfigError, match="calibration"):
        calibrate(open_light, bright, dark)


def test_shelter_thresholds_must_be_ordered() -> None:
    with pytest.raises(ConfigError, match="dark < bright"):
        ShelterThresholds(bright=0.3, dark=0.5)


@pytest.mark.parametrize(
    ("light", "expected"),
    [
        ((1.0, 1.0), NO_SHELTER),
        ((0.8, 0.8), NO_SHELTER),
        ((0.6, 0.6), BRIGHT),
        ((0.4, 0.4), BRIGHT),
        ((0.2, 0.2), DARK),
        ((1.0, 0.4), BRIGHT),  # the mean of the two photodiodes: 0.7
        ((0.3, 0.5), BRIGHT),  # a dark shelter's border reads like the bright one's centre
        ((0.2, 0.4), DARK),
    ],
)
def test_shelter_type(light: tuple[float, float], expected: int) -> None:
    thresholds = ShelterThresholds(bright=0.75, dark=0.35)
    assert shelter_type(np.array([light]), thresholds).tolist() == [expected]


def test_sensor_planes_layout() -> None:
    planes = sensor_planes(np.arange(24.0).reshape(2, 12))
    assert planes.shape == (3, 2, 4)
    assert planes[0, 1].tolist() == [12, 15, 18, 21]
    assert planes[1, 0].tolist() == [1, 4, 7, 10]
    assert planes[2, 0].tolist() == [2, 5, 8, 11]


def _cockroach_ir(d: float, s: int) -> np.ndarray:
    ir = np.zeros((1, 12))
    side(ir, s, cockroach(d), 0.3 * cockroach(d), cockroach(d))
    return ir


@pytest.mark.parametrize("s", range(4))
@pytest.mark.parametrize(
    ("d", "seen"),
    [(0, True), (5, True), (10, True), (14, True), (17, False), (20, False), (30, False)],
)
def test_cockroach_detected_closer_than_15_mm(d: float, seen: bool, s: int) -> None:
    found = detect(_cockroach_ir(d, s))
    expected = [i == s and seen for i in range(4)]
    assert found.cockroach[0].tolist() == expected
    assert not found.wall.any()


def test_cockroach_seen_by_one_bottom_sensor() -> None:
    ir = np.zeros((1, 12))
    side(ir, 1, cockroach(8), 0.3 * cockroach(15), 0.0)
    assert detect(ir).cockroach[0].tolist() == [False, True, False, False]


@pytest.mark.parametrize("d", [0, 10, 25, 34])
def test_wall_facing_is_a_wall_not_a_cockroach(d: float) -> None:
    ir = np.zeros((1, 12))
    side(ir, 3, wall(d), wall(d), wall(d))
    found = detect(ir)
    assert found.wall[0].tolist() == [False, False, False, True]
    assert not found.cockroach.any()
    assert found.obstacle[0].tolist() == [False, False, False, True]


@pytest.mark.parametrize("near", [0, 5, 10, 15, 20])
@pytest.mark.parametrize("length", [30, 41])
def test_wall_at_45_degrees_is_a_wall_not_a_cockroach(near: float, length: float) -> None:
    """The corners of a side at 45 degrees are length * sin 45 apart from the wall."""
    far = near + length * np.sqrt(0.5)
    ir = np.zeros((1, 12))
    side(ir, 1, wall(near), wall((near + far) / 2), wall(far))
    found = detect(ir)
    assert found.wall[0].tolist() == [False, True, False, False]
    assert not found.cockroach.any()


def test_far_wall_is_an_obstacle_only() -> None:
    ir = np.zeros((1, 12))
    side(ir, 0, wall(50), wall(50), wall(50))
    found = detect(ir)
    assert not found.wall.any() and found.obstacle[0, 0]


@pytest.mark.parametrize("d", [0, 5, 10, 20, 29])
def test_robot_is_never_a_cockroach(d: float) -> None:
    ir = np.zeros((1, 12))
    side(ir, 2, robot(d), robot(d), robot(d))
    assert not detect(ir).cockroach.any()


def test_detect_is_per_robot_and_accepts_planes() -> None:
    ir = np.zeros((3, 12))
    side(ir[1], 0, cockroach(5), 0.3 * cockroach(5), cockroach(5))
    side(ir[2], 2, wall(5), wall(5), wall(5))
    a, b = detect(ir), detect(sensor_planes(ir), IrThresholds())
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert a.cockroach.tolist() == [[False] * 4, [True, False, False, False], [False] * 4]
    assert a.wall.tolist() == [[False] * 4, [False] * 4, [False, False, True, False]]


def test_ir_thresholds_validated() -> None:
    with pytest.raises(ConfigError, match="cockroach"):
        IrThresholds(cockroach=1.5)


def test_row_count_and_side_bits() -> None:
    mask = np.random.default_rng(0).random((50, 7)) < 0.4
    np.testing.assert_array_equal(row_count(mask), mask.sum(axis=1))
    assert side_bits(np.array([0, 0b1111, 0b1000])).tolist() == [
        [0, 0, 0, 0],
        [1, 1, 1, 1],
        [0, 0, 0, 1],
    ]


def _heard(n: int, r: int, messages: dict[tuple[int, int], int]) -> np.ndarray:
    heard = np.full((n, r), -1)
    for (row, j), s in messages.items():
        heard[row, j] = s
    return heard


def test_log_records_expire_after_the_window() -> None:
    log = NeighbourLog(n=2, size=8, window=5.0)
    log.update(_heard(2, 4, {(0, 1): 2, (0, 3): 0, (1, 2): 1}), now=1.0)
    assert log.count(1.0).tolist() == [2, 1]
    assert log.count(6.0).tolist() == [2, 1]
    assert log.count(6.05).tolist() == [0, 0]


def test_log_reheard_id_updates_its_record() -> None:
    log = NeighbourLog(n=1, size=4, window=5.0)
    log.update(_heard(1, 4, {(0, 1): 2}), now=0.0)
    log.update(_heard(1, 4, {(0, 1): 3}), now=4.0)
    assert (log.ids[0] == 1).sum() == 1
    slot = int(np.flatnonzero(log.ids[0] == 1)[0])
    assert log.sides[0, slot] == 3 and log.times[0, slot] == 4.0
    assert log.count(8.0).tolist() == [1]  # refreshed at 4 s, so still heard at 8 s


def test_log_full_table_drops_the_oldest_record() -> None:
    log = NeighbourLog(n=1, size=2, window=100.0)
    log.update(_heard(1, 5, {(0, 1): 0}), now=0.0)
    log.update(_heard(1, 5, {(0, 2): 1}), now=1.0)
    log.update(_heard(1, 5, {(0, 1): 0}), now=2.0)  # 1 refreshed: 2 is now the oldest
    log.update(_heard(1, 5, {(0, 3): 2}), now=3.0)
    assert sorted(log.ids[0].tolist()) == [1, 3]
    assert log.count(3.0).tolist() == [2]


def test_log_side_mask() -> None:
    log = NeighbourLog(n=2, size=8, window=5.0)
    log.update(_heard(2, 4, {(0, 1): 2, (0, 3): 0}), now=0.0)
    log.update(_heard(2, 4, {(1, 0): 3}), now=0.9)
    assert log.side_mask(1.0, window=0.5).tolist() == [0, 0b1000]
    assert log.side_mask(1.0).tolist() == [0b0101, 0b1000]


def _reference_log(
    messages: list[np.ndarray], size: int, window: float, cycle: float
) -> list[list[int]]:
    """Counts per cycle of a plain per-robot, per-message implementation of the log table.

    A new id takes the first slot of smallest time (an empty slot has time -inf).
    """
    n = messages[0].shape[0]
    tables = [[(-1, -np.inf)] * size for _ in range(n)]
    counts = []
    for t, heard in enumerate(messages):
        now = t * cycle
        for i in range(n):
            table = tables[i]
            for j in np.flatnonzero(heard[i] >= 0):
                known = [k for k, (rid, _) in enumerate(table) if rid == j]
                slot = known[0] if known else min(range(size), key=lambda k: table[k][1])
                table[slot] = (int(j), now)
        counts.append([sum(rid >= 0 and now - v <= window for rid, v in table) for table in tables])
    return counts


def test_log_matches_a_per_robot_reference() -> None:
    rng = np.random.default_rng(3)
    n, r, size, window, cycle = 40, 9, 4, 1.0, 0.05
    messages = []
    for _ in range(200):
        heard = np.where(rng.random((n, r)) < 0.1, rng.integers(0, 4, (n, r)), -1)
        messages.append(heard)
    expected = _reference_log(messages, size, window, cycle)
    log = NeighbourLog(n, size, window)
    for t, heard in enumerate(messages):
        log.update(heard, now=t * cycle)
        assert log.count(t * cycle).tolist() == expected[t]
    for i in range(n):
        ids = log.ids[i][log.ids[i] >= 0]
        assert len(set(ids.tolist())) == len(ids)  # never a duplicate id


def test_log_reset_forgets() -> None:
    log = NeighbourLog(n=1)
    log.update(_heard(1, 3, {(0, 1): 1}), now=0.0)
    log.reset()
    assert log.count(0.0).tolist() == [0]
