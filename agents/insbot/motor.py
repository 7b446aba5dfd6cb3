"""The motor schema of InsBot (thesis sec. 2.4.2): potential-field behaviours and their fusion.

Forces are in the robot frame: ``R_x`` to the right, ``R_y`` forward.  The layers
of thesis Fig. 2.8, bottom up:

1. *primitive behaviours*: a force function ``f(s)`` of one sensor's value, pushing
   along the direction the sensor points (its side's outward normal; a negative
   value is a repulsion): ``constant``, ``proportional``, ``piecewise`` (eq. 2.5),
   ``attraction_repulsion``;
2. *side groups*: the sum of a side's primitives, a force towards (or from) the
   front, right, back or left (``side_sums``, ``side_forces``);
3. *object behaviours*, over what the perceptual schema found (a ``Percept``):
   registered by name in ``BEHAVIOURS``, each ``(percept, params) -> (R_x, R_y)``;
4. *fusion*: ``fuse({name: weight})`` is the weighted sum of the named behaviours'
   forces, itself a behaviour.

``to_wheels`` maps the resultant force to wheel speeds (eq. 2.6).  Every function
works on a batch of ``n`` robots.

Registered behaviours: ``move_forward``, ``turn_in_place``, ``avoidance``,
``cockroach_avoidance``, ``wall_distance``, ``robot_following``, and the composed
``obstacle_avoidance`` (avoidance + move-forward) and ``wall_following``
(wall-distance + move-forward).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agents.insbot.perception import N_SIDES, SIDE_X, SIDE_Y, BoolArray, FloatArray
from swarmtree.errors import ConfigError

Forces = tuple[FloatArray, FloatArray]
"""``(R_x, R_y)``, each ``(n,)``."""

FRONT, RIGHT, BACK, LEFT = 0, 1, 2, 3


# Layer 1: force functions of a sensor value (thesis sec. 2.4.2, "Behavior Layers").


def constant(s: NDArray[np.floating], a: float) -> FloatArray:
    """``f(s) = a``.

    Examples
    --------
    >>> constant(np.array([0.0, 0.7]), 2.0).tolist()
    [2.0, 2.0]
    """
    return np.full(np.shape(s), float(a))


def proportional(s: NDArray[np.floating], a: float) -> FloatArray:
    """``f(s) = a * s``.

    Examples
    --------
    >>> proportional(np.array([0.0, 0.5]), -2.0).tolist()
    [-0.0, -1.0]
    """
    return np.asarray(a * s, dtype=np.float64)


def piecewise(s: NDArray[np.floating], a: float, b: float, c: float) -> FloatArray:
    """``f(s) = a`` if ``s > c`` else ``b`` (thesis eq. 2.5).

    Examples
    --------
    >>> piecewise(np.array([0.1, 0.5, 0.9]), 3.0, -1.0, 0.5).tolist()
    [-1.0, -1.0, 3.0]
    """
    return np.where(s > c, float(a), float(b))


def attraction_repulsion(s: NDArray[np.floating], a: float, b: float) -> FloatArray:
    """``f(s) = a * s - b``: attraction on one side of ``s = b / a``, repulsion on the other.

    With ``a > 0`` the force attracts when ``s > b / a`` (the thesis's wording); a
    *following* behaviour that keeps a distance wants the opposite (repulsion
    when too close, where the reading is high), so it takes ``a < 0`` and ``b < 0``.

    Examples
    --------
    >>> attraction_repulsion(np.array([0.1, 0.3, 0.5]), -10.0, -3.0).round(6).tolist()
    [2.0, 0.0, -2.0]
    """
    return np.asarray(a * s - b, dtype=np.float64)


# Layer 2: side groups.


def side_sums(per_sensor: NDArray[np.floating]) -> FloatArray:
    """``(n, 4)`` sum of each side's three primitive forces ``(n, 12)``.

    Examples
    --------
    >>> side_sums(np.arange(12.0)[None]).tolist()
    [[3.0, 12.0, 21.0, 30.0]]
    """
    sums: FloatArray = np.asarray(per_sensor, dtype=np.float64).reshape(-1, N_SIDES, 3).sum(axis=2)
    return sums


def side_forces(per_side: NDArray[np.floating]) -> Forces:
    """``(R_x, R_y)`` of forces ``(n, 4)`` along the sides' normals (front, right, back, left).

    Examples
    --------
    >>> rx, ry = side_forces(np.array([[1.0, 2.0, 0.0, 0.5]]))
    >>> rx.tolist(), ry.tolist()
    ([1.5], [1.0])
    """
    return per_side @ SIDE_X, per_side @ SIDE_Y


def sensor_forces(per_sensor: NDArray[np.floating]) -> Forces:
    """``(R_x, R_y)`` of primitive forces ``(n, 12)``, each along its sensor's direction."""
    return side_forces(side_sums(per_sensor))


# Layer 3: object behaviours.


@dataclass(frozen=True)
class Percept:
    """What the perceptual schema hands the motor schema, for ``n`` robots."""

    planes: FloatArray
    """``(3, n, 4)`` proximity readings by sensor (0 first-corner bottom, 1 top, 2 other
    bottom) and side (``agents.insbot.perception.sensor_planes``)."""
    cockroach: BoolArray
    """``(n, 4)`` a cockroach on the side."""
    wall: BoolArray
    """``(n, 4)`` a wall (periphery) on the side."""
    obstacle: BoolArray
    """``(n, 4)`` anything on the side."""
    robots: BoolArray
    """``(n, 4)`` a robot heard recently on the side (IR messages)."""
    turn_direction: FloatArray
    """``(n,)`` +1 to turn counter-clockwise (left), -1 clockwise, for turn-in-place."""

    @property
    def n(self) -> int:
        """Number of robots."""
        return int(self.planes.shape[1])


@dataclass(frozen=True)
class MotorParams:
    """Gains of the object behaviours (forces in mm/s of wheel speed times 2, eq. 2.6)."""

    forward: float = 35.2
    """Move-forward force; ``2 * v`` drives both wheels at ``v`` (35.2: the cruise
    speed 17.6 mm/s, thesis sec. 2.5.2)."""
    turn: float = 30.0
    """Turn-in-place force ``a``; each wheel turns at ``k * a / 2``."""
    avoid: float = 40.0
    """Repulsion per unit of reading from a side with an obstacle (or cockroach)."""
    steer: float = 30.0
    """Sideways push per unit of difference of the front corner readings, away from
    the nearer corner, so that an obstacle ahead is passed rather than faced."""
    wall: float = 100.0
    """Wall-distance gain: the force is ``wall * (wall_setpoint - top reading)``."""
    wall_setpoint: float = 0.4
    """Top reading kept on the wall side (0.4: about 25 mm of the env's wall curve)."""
    wall_turn: float = 40.0
    """Turning push per unit of front wall reading, away from the wall's side."""
    robot: float = 20.0
    """Attraction towards a side a robot was heard on."""

    def __post_init__(self) -> None:
        for name in ("forward", "turn", "avoid", "steer", "wall", "wall_turn", "robot"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not np.isfinite(value) or value < 0:
                raise ConfigError(f"motor gain {name} must be a finite number >= 0, got {value!r}")
        if not 0.0 < self.wall_setpoint < 1.0:
            raise ConfigError(f"wall_setpoint must lie in (0, 1), got {self.wall_setpoint!r}")


Behaviour = Callable[[Percept, MotorParams], Forces]
"""An object behaviour: ``(percept, params) -> (R_x, R_y)``."""


def move_forward(p: Percept, m: MotorParams) -> Forces:
    """Constant attraction of the front side: ``(0, forward)``."""
    return np.zeros(p.n), constant(np.zeros(p.n), m.forward)


def turn_in_place(p: Percept, m: MotorParams) -> Forces:
    """A force to the right (clockwise) or left (counter-clockwise): ``(-dir * turn, 0)``.

    A force to the right turns the robot clockwise (eq. 2.6), so the
    counter-clockwise direction ``+1`` pushes to the left.
    """
    return -p.turn_direction * m.turn, np.zeros(p.n)


def _repulsion(p: Percept, sides: BoolArray, m: MotorParams) -> Forces:
    # Each sensor's proportional repulsion -avoid * s, summed per side (layer 2).
    total = p.planes[0] + p.planes[1] + p.planes[2]
    rx, ry = side_forces(proportional(total, -m.avoid) * sides)
    # The front corners (first-corner sensor: front-left; the other: front-right)
    # push away from the nearer one; without it an obstacle dead ahead only slows
    # the robot down.
    steer = m.steer * (p.planes[0][:, FRONT] - p.planes[2][:, FRONT]) * sides[:, FRONT]
    return rx + steer, ry


def avoidance(p: Percept, m: MotorParams) -> Forces:
    """Repulsion from every side with an obstacle (left-, right-, front-, back-avoidance).

    Each of the side's sensors pushes back proportionally to its reading, and the
    front corners steer away from the nearer corner.
    """
    return _repulsion(p, p.obstacle, m)


def cockroach_avoidance(p: Percept, m: MotorParams) -> Forces:
    """Repulsion from the sides with a cockroach only (walls and robots are left alone)."""
    return _repulsion(p, p.cockroach, m)


def wall_distance(p: Percept, m: MotorParams) -> Forces:
    """Keep the wall at the reading ``wall_setpoint`` on every side with a wall.

    On each wall side the top sensor's ``attraction_repulsion`` force with ``a =
    -wall`` and ``b = -wall * wall_setpoint``: attraction when further than the set
    point, repulsion when nearer.  A wall ahead also turns the robot away from the
    side where the wall is (to the left when the wall is on the right or on
    neither side), so that a frontal approach ends with the wall alongside.
    """
    top = p.planes[1] * p.wall
    rx, ry = side_forces(attraction_repulsion(top, -m.wall, -m.wall * m.wall_setpoint) * p.wall)
    away = np.where(top[:, RIGHT] < top[:, LEFT], 1.0, -1.0)
    return rx + away * m.wall_turn * top[:, FRONT], ry


def robot_following(p: Percept, m: MotorParams) -> Forces:
    """Constant attraction towards each side a robot was heard on."""
    return side_forces(p.robots * m.robot)


def fuse(
    weights: Mapping[str, float], registry: Mapping[str, Behaviour] | None = None
) -> Behaviour:
    """The weighted sum of named behaviours' forces, as one behaviour.

    Parameters
    ----------
    weights
        ``{name: weight}`` of behaviours in ``registry``.
    registry
        Name to behaviour; default ``BEHAVIOURS``.

    Raises
    ------
    ConfigError
        (a ``ValueError``) for an unknown name, naming the valid ones.

    Examples
    --------
    >>> p = Percept(np.zeros((3, 1, 4)), *(np.zeros((1, 4), bool),) * 4, np.ones(1))
    >>> rx, ry = fuse({"move_forward": 0.5, "turn_in_place": 2.0})(p, MotorParams())
    >>> rx.tolist(), ry.tolist()
    ([-60.0], [17.6])

    References
    ----------
    Thesis sec. 2.4.2, "Behavior Fusion" (weighted sum of the force vectors).
    """
    table = BEHAVIOURS if registry is None else registry
    parts = [(get_behaviour(name, table), float(w)) for name, w in weights.items()]

    def fused(p: Percept, m: MotorParams) -> Forces:
        rx, ry = np.zeros(p.n), np.zeros(p.n)
        for behaviour, w in parts:
            bx, by = behaviour(p, m)
            rx += w * bx
            ry += w * by
        return rx, ry

    return fused


def get_behaviour(name: str, registry: Mapping[str, Behaviour] | None = None) -> Behaviour:
    """The behaviour registered as ``name``; ``ConfigError`` naming the valid ones."""
    table = BEHAVIOURS if registry is None else registry
    try:
        return table[name]
    except KeyError:
        raise ConfigError(
            f"unknown behaviour {name!r}; valid: {', '.join(sorted(table))}"
        ) from None


BEHAVIOURS: dict[str, Behaviour] = {
    "move_forward": move_forward,
    "turn_in_place": turn_in_place,
    "avoidance": avoidance,
    "cockroach_avoidance": cockroach_avoidance,
    "wall_distance": wall_distance,
    "robot_following": robot_following,
}
"""Object behaviours by name (thesis Fig. 2.8, layer 3)."""
BEHAVIOURS["obstacle_avoidance"] = fuse({"avoidance": 1.0, "move_forward": 1.0})
BEHAVIOURS["wall_following"] = fuse({"wall_distance": 1.0, "move_forward": 1.0})


def to_wheels(
    rx: NDArray[np.floating], ry: NDArray[np.floating], k: float = 2.0, v_max: float = 40.0
) -> FloatArray:
    """Wheel speeds ``(n, 2)`` (left, right) of the resultant force (thesis eq. 2.6).

    ``F_l = (R_y + k R_x) / 2`` and ``F_r = (R_y - k R_x) / 2``, then mapped to
    feasible speeds: when the faster wheel exceeds ``v_max``, both are scaled down
    by the same factor, which keeps the ratio of the two (the turning curvature).

    Examples
    --------
    >>> to_wheels(np.array([0.0, 1.0, 30.0]), np.array([10.0, 0.0, 40.0])).tolist()
    [[5.0, 5.0], [1.0, -1.0], [40.0, -8.0]]

    References
    ----------
    Thesis eq. 2.6 and Fig. 2.9 (``k = 2`` in the thesis).
    """
    fl = (ry + k * rx) * 0.5
    fr = (ry - k * rx) * 0.5
    fastest = np.maximum(np.abs(fl), np.abs(fr))
    scale = v_max / np.maximum(fastest, v_max)
    return np.stack([fl * scale, fr * scale], axis=1)
