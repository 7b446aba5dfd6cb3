"""The perceptual schema of InsBot (thesis sec. 2.4.1): shelters, cockroaches, walls, robots.

Every function takes a batch of ``n`` robots (leading dimension ``n``) and is
pure, except ``NeighbourLog``, the robots' short-term memory of who was heard.

The observation of one robot (the env's public API, restated here because
``agents`` may not import ``env``) is a float32 vector of length ``14 + R``:

* ``[0:12]`` the 12 IR proximity readings in [0, 1] (0: nothing), index
  ``3 * side + k``; sides clockwise seen from above, 0 front (+y in the robot
  frame), 1 right (+x), 2 back, 3 left; ``k = 0`` the bottom sensor at the
  side's first corner going clockwise, ``k = 1`` the top sensor at the side's
  centre, ``k = 2`` the bottom sensor at the other corner.  Every sensor points
  along its side's outward normal.
* ``[12:14]`` the two top photodiodes (1: open arena, lower under a shelter).
* ``[14:14 + R]`` per robot id ``j``: the side (0..3) whose top sensor heard
  robot ``j``'s IR ID message this cycle, -1 if nothing was heard.

The env's reading models, which the default thresholds suit: a wall at ``d``
mm reads ``clip(1 - d/70, 0, 1)**2`` at the bottom and the top alike; a
cockroach (low) reads ``0.9 * clip(1 - d/25, 0, 1)**1.5`` at the bottom and 0.3
times that at the top; another robot (tall) reads ``0.9 * clip(1 - d/30, 0,
1)**1.5`` at both, so it looks like a wall (thesis Fig. 2.7).

Examples
--------
>>> ir = np.zeros((1, 12))
>>> ir[0, 3:6] = 0.42, 0.13, 0.42          # a cockroach 10 mm to the right
>>> detect(ir).cockroach.astype(int).tolist()
[[0, 1, 0, 0]]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from swarmtree.errors import ConfigError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

N_SIDES = 4
"""Sides of the robot: 0 front, 1 right, 2 back, 3 left (clockwise from above)."""
SIDE_X = np.array([0.0, 1.0, 0.0, -1.0])
"""x component (to the right) of each side's outward normal, sides 0..3."""
SIDE_Y = np.array([1.0, 0.0, -1.0, 0.0])
"""y component (forward) of each side's outward normal, sides 0..3."""
N_IR = 12
"""IR proximity sensors: three per side, ``3 * side + k``."""
NO_SHELTER, BRIGHT, DARK = 0, 1, 2
"""Shelter types returned by ``shelter_type``."""
SHELTER_NAMES = ("none", "bright", "dark")


@dataclass(frozen=True)
class ShelterThresholds:
    """Light levels separating the open arena, the bright and the dark shelter.

    A robot whose light (mean of its two photodiodes) is below ``bright`` is
    under a shelter; below ``dark``, under the dark one.
    """

    bright: float = 0.75
    """Light below which the robot is under a shelter (either)."""
    dark: float = 0.35
    """Light below which the shelter is the dark one; must be below ``bright``."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.dark < self.bright <= 1.0:
            raise ConfigError(
                f"shelter thresholds need 0 <= dark < bright <= 1, got "
                f"dark={self.dark!r}, bright={self.bright!r}"
            )


def calibrate(open_light: float, bright_centre: float, dark_centre: float) -> ShelterThresholds:
    """Shelter thresholds midway between three calibration readings (thesis sec. 2.3.3).

    Parameters
    ----------
    open_light, bright_centre, dark_centre
        Light read in the open arena, at the bright shelter's centre and at the
        dark shelter's centre; they must decrease in that order.

    Examples
    --------
    >>> calibrate(1.0, 0.5, 0.2)
    ShelterThresholds(bright=0.75, dark=0.35)

    References
    ----------
    Thesis sec. 2.3.3 (calibration) and 2.4.1 (shelter detection).
    """
    if not 1.0 >= open_light > bright_centre > dark_centre >= 0.0:
        raise ConfigError(
            "calibration needs 1 >= open_light > bright_centre > dark_centre >= 0, got "
            f"{open_light!r}, {bright_centre!r}, {dark_centre!r}"
        )
    return ShelterThresholds(
        bright=(open_light + bright_centre) / 2, dark=(bright_centre + dark_centre) / 2
    )


def shelter_type(light: NDArray[np.floating], thresholds: ShelterThresholds) -> IntArray:
    """The shelter each robot is under: 0 none, 1 bright, 2 dark.

    Uses the mean of the two photodiodes, which stands for the light at the
    robot's centre (the cockroach model counts an individual as sheltered by
    where its body is, not by its edge).  Near a dark shelter's border the light
    reads like a bright shelter's centre, so the robot takes it for the bright
    one, as the thesis reports (and as cockroaches do).

    Parameters
    ----------
    light
        ``(n, 2)`` photodiode readings.
    thresholds
        From ``calibrate``.

    Examples
    --------
    >>> t = ShelterThresholds(bright=0.75, dark=0.35)
    >>> shelter_type(np.array([[1.0, 1.0], [0.5, 0.6], [0.2, 0.3]]), t).tolist()
    [0, 1, 2]

    References
    ----------
    Thesis sec. 2.4.1, "Shelter Detection".
    """
    mean = (light[:, 0] + light[:, 1]) * 0.5
    return (mean < thresholds.bright).astype(np.int64) + (mean < thresholds.dark)


@dataclass(frozen=True)
class IrThresholds:
    """Thresholds of the IR object detection (cockroach, wall, obstacle)."""

    cockroach: float = 0.15
    """A cockroach is on a side when its larger bottom reading exceeds its top reading
    by more than this (the env's cockroach: closer than about 15 mm)."""
    wall: float = 0.25
    """A wall needs a top reading above this (the env's wall: closer than about 35 mm)."""
    tall_tolerance: float = 0.3
    """A side reads a tall object (wall or robot) when ``|top - mean(bottoms)|`` is at
    most this fraction of the larger of the two (thesis Fig. 2.6: the top reads about
    the mean of the bottoms)."""
    obstacle: float = 0.05
    """An obstacle is on a side when any of its three readings exceeds this."""

    def __post_init__(self) -> None:
        for name in ("cockroach", "wall", "tall_tolerance", "obstacle"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not 0.0 <= value <= 1.0:
                raise ConfigError(f"IR threshold {name} must lie in [0, 1], got {value!r}")


class Detection(NamedTuple):
    """Objects detected per side, each ``(n, 4)`` bool (sides 0 front .. 3 left)."""

    cockroach: BoolArray
    wall: BoolArray
    obstacle: BoolArray


def sensor_planes(ir: NDArray[np.floating]) -> FloatArray:
    """``(3, n, 4)`` float64 copy of the readings ``(n, 12)``: plane ``k``, side ``s``.

    Plane 0 holds the bottom sensors at the sides' first corners (going
    clockwise), plane 1 the top sensors, plane 2 the other bottom sensors, so the
    per-side arithmetic runs on whole arrays.

    Examples
    --------
    >>> sensor_planes(np.arange(12.0)[None])[1].tolist()
    [[1.0, 4.0, 7.0, 10.0]]
    """
    n = ir.shape[0]
    # Stored side-major, (3, 4, n): numpy reduces a short row (axis 1 of an (n, 4)
    # array) very slowly, but (n, 4) views of side-major memory reduce fast.
    planes = np.ascontiguousarray(ir.reshape(n, N_SIDES, 3).transpose(2, 1, 0), dtype=np.float64)
    return planes.transpose(0, 2, 1)


def detect(ir: NDArray[np.floating], thresholds: IrThresholds | None = None) -> Detection:
    """Cockroaches, walls and obstacles on each side of each robot.

    * cockroach: ``max(bottoms) - top > thresholds.cockroach`` and the side does not
      read a tall object.  The second condition is ours: a wall seen obliquely
      reads very differently at its two bottom sensors (one corner is nearer), so
      ``max(bottoms) - top`` alone can exceed the threshold (at 45 degrees, with the
      near corner 10 mm from the wall, 0.74 - 0.42 = 0.31 with the env's curve), the
      confusion the thesis warns of beside Fig. 2.6.  A tall object reads at its top
      about the mean of its bottoms; a cockroach reads 0.3 times its bottom.
    * wall: ``top > thresholds.wall`` and ``|top - mean(bottoms)| <=
      thresholds.tall_tolerance * max(top, mean(bottoms))``.  Robots close by look
      the same (thesis Fig. 2.7); the controller tells them apart with the IR
      messages.
    * obstacle: any of the side's readings above ``thresholds.obstacle``.

    Parameters
    ----------
    ir
        ``(n, 12)`` proximity readings, index ``3 * side + k`` (module docstring),
        or their ``(3, n, 4)`` ``sensor_planes``.
    thresholds
        Detection thresholds; the defaults suit the env's reading models.

    Examples
    --------
    >>> ir = np.zeros((1, 12))
    >>> ir[0, 3:6] = 0.74, 0.42, 0.20      # a wall at 45 degrees to the right
    >>> d = detect(ir)
    >>> d.wall[0].tolist(), d.cockroach[0].tolist()
    ([False, True, False, False], [False, False, False, False])

    References
    ----------
    Thesis sec. 2.4.1, "Cockroach Detection" (Fig. 2.4) and "Wall Detection" (Fig. 2.6).
    """
    t = thresholds if thresholds is not None else IrThresholds()
    b0, top, b2 = sensor_planes(ir) if ir.ndim == 2 else ir
    bottom_max = np.maximum(b0, b2)
    bottom_mean = (b0 + b2) * 0.5
    tall = np.abs(top - bottom_mean) <= t.tall_tolerance * np.maximum(top, bottom_mean)
    cockroach = (bottom_max - top > t.cockroach) & ~tall
    wall = (top > t.wall) & tall
    obstacle = np.maximum(bottom_max, top) > t.obstacle
    return Detection(cockroach, wall, obstacle)


def side_bits(sides: NDArray[np.integer]) -> IntArray:
    """``(n, 4)`` bool: which of the sides 0..3 are set in the bit masks ``sides`` ``(n,)``.

    Examples
    --------
    >>> side_bits(np.array([0b0101])).astype(int).tolist()
    [[1, 0, 1, 0]]
    """
    return ((sides[None, :] >> np.arange(N_SIDES)[:, None]) & 1).T


def row_count(mask: BoolArray) -> IntArray:
    """``(n,)`` number of True per row of an ``(n, k)`` bool array, ``mask.sum(axis=1)``.

    Examples
    --------
    >>> row_count(np.array([[True, False, True], [False, False, False]])).tolist()
    [2, 0]
    """
    # Column adds: numpy's reduction of short rows of a row-major array is slow.
    total = np.zeros(mask.shape[0], dtype=np.int64)
    for j in range(mask.shape[1]):
        total += mask[:, j]
    return total


class NeighbourLog:
    """The log tables of ``n`` robots: who was heard, on which side, when.

    Each robot keeps at most ``size`` records ``(id, side, time)``.  Every cycle the
    ids it heard are added: a re-heard id updates its record; a new id takes an
    empty slot or, the table being full, replaces the oldest record.  Records
    older than ``window`` seconds have expired: only robots heard within the last
    ``window`` seconds count as neighbours.

    Parameters
    ----------
    n
        Number of robots.
    size
        Records per robot (L).
    window
        Time window T in seconds.

    Examples
    --------
    >>> log = NeighbourLog(n=1, size=2, window=5.0)
    >>> log.update(np.array([[-1, 2, 0]]), now=0.0)     # robots 1 and 2 heard
    >>> log.count(now=5.0).tolist(), log.count(now=5.5).tolist()
    ([2], [0])

    References
    ----------
    Thesis sec. 2.4.1, "Robot Detection" (log table, neighbourhood range).
    """

    def __init__(self, n: int, size: int = 8, window: float = 5.0) -> None:
        if n < 0 or size < 1 or not window > 0:
            raise ConfigError(f"need n >= 0, size >= 1, window > 0; got {n}, {size}, {window}")
        self.size = size
        self.window = window
        # Stored record-major, (size, n), and shown as (n, size) views: reductions
        # over a robot's records then run over whole rows of memory.
        self._ids = np.full((size, n), -1, dtype=np.int64)
        self._sides = np.zeros((size, n), dtype=np.int64)
        self._times = np.full((size, n), -np.inf, dtype=np.float64)

    @property
    def ids(self) -> IntArray:
        """``(n, size)`` robot id per record, -1 for an empty slot."""
        return self._ids.T

    @property
    def sides(self) -> IntArray:
        """``(n, size)`` side (0..3) whose top sensor heard the record's robot."""
        return self._sides.T

    @property
    def times(self) -> FloatArray:
        """``(n, size)`` time in seconds of the record (-inf for an empty slot)."""
        return self._times.T

    def reset(self) -> None:
        """Forget every record."""
        self._ids.fill(-1)
        self._sides.fill(0)
        self._times.fill(-np.inf)

    def update(self, heard: NDArray[np.number], now: float) -> None:
        """Register the messages of one cycle.

        Parameters
        ----------
        heard
            ``(n, R)``: per robot id ``j`` the side that heard it, or -1.
        now
            The current time in seconds.
        """
        flat = np.flatnonzero(heard >= 0)  # row-major: sorted by row
        if flat.size == 0:
            return
        rows, ids = np.divmod(flat, heard.shape[1])
        sides = heard[rows, ids].astype(np.int64)
        # One round per message rank within a row, so that every fancy-index write of
        # a round touches each row at most once; messages are sparse, so one or two
        # rounds are the rule.
        rank = np.arange(rows.size) - np.searchsorted(rows, rows)
        for r in range(int(rank.max()) + 1):
            take = rank == r
            row, rid = rows[take], ids[take]
            match = self._ids[:, row] == rid
            slot = np.where(
                match.any(axis=0), match.argmax(axis=0), self._times[:, row].argmin(axis=0)
            )
            self._ids[slot, row] = rid
            self._sides[slot, row] = sides[take]
            self._times[slot, row] = now

    def fresh(self, now: float, window: float | None = None) -> BoolArray:
        """``(n, size)``: the records heard within ``window`` (default T) seconds."""
        w = self.window if window is None else window
        return ((self._ids >= 0) & (now - self._times <= w)).T

    def count(self, now: float) -> IntArray:
        """``(n,)``: distinct robots heard within the last T seconds."""
        counts: IntArray = np.add.reduce(self.fresh(now).T, axis=0, dtype=np.int64)
        return counts

    def side_mask(self, now: float, window: float | None = None) -> IntArray:
        """``(n,)`` bit masks of the sides robots were heard on within ``window`` seconds.

        Bit ``s`` is set when a fresh record has side ``s``; ``side_bits`` unpacks it.
        """
        bits = (1 << self._sides) * self.fresh(now, window).T
        mask: IntArray = np.bitwise_or.reduce(bits, axis=0)
        return mask
