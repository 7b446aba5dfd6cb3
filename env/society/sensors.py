"""InsBot's sensors as pure functions over batches: IR proximity, photodiodes, IR link.

The reading models are ours (the thesis shows measured curves, Figs 2.4 and 2.6, not
formulas); they keep the features the perceptual schema relies on (thesis 2.4.1):

- **wall** (white, 3 cm of it visible): bottom and top sensors both read
  ``w(d) = clip(1 - d / 70, 0, 1) ** 2`` at a distance ``d`` (mm) along the sensor's
  ray, so the top reads about the mean of the bottoms and nothing comes back beyond
  7 cm (Fig. 2.6);
- **cockroach** (dark and low): bottom sensors read ``0.9 clip(1 - d / 25, 0, 1) ** 1.5``
  at ``d`` mm from its body, the top sensor 0.3 of that, so nothing beyond 2.5 cm and a
  bottom-top difference above 0.15 only closer than about 1.5 cm (Fig. 2.4);
- **robot** (tall): every sensor reads ``0.9 clip(1 - d / 30, 0, 1) ** 1.5``, the top as
  the bottom, so a robot looks like a wall (Fig. 2.7).

Objects are seen within 60 degrees of a sensor's axis, the reading falling linearly to
0 at the edge of that cone; readings from several objects combine by maximum.

Sensor layout (the observation's first 12 entries): index ``3 * side + k``, side 0
front, 1 right, 2 back, 3 left (clockwise from above); ``k = 1`` is the top sensor at
the side's centre, ``k = 0`` and ``k = 2`` the bottom sensors at the side's corners in
clockwise order.  Every sensor points along its side's outward normal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

F = NDArray[np.float64]

N_IR = 12
SIDES = ("front", "right", "back", "left")
CONE_COS = 0.5
"""cos(60 deg): the edge of a sensor's cone."""


def sensor_layout(length: float = 41.0, width: float = 30.0) -> tuple[F, F]:
    """Positions (12, 2) and unit directions (12, 2) of the IR sensors, robot frame.

    The robot frame has x to the right and y forward.

    Examples
    --------
    >>> pos, dirs = sensor_layout()
    >>> pos[1].tolist(), dirs[1].tolist()  # the front top sensor
    ([0.0, 20.5], [0.0, 1.0])
    >>> pos[4].tolist(), dirs[4].tolist()  # the right top sensor
    ([15.0, 0.0], [1.0, 0.0])
    """
    hl, hw = length / 2, width / 2
    cx, cy = 0.8 * hw, 0.8 * hl  # bottom sensors sit near the corners
    pos = np.array(
        [
            [-cx, hl], [0.0, hl], [cx, hl],  # front: left corner, top, right corner
            [hw, cy], [hw, 0.0], [hw, -cy],  # right: front, top, back
            [cx, -hl], [0.0, -hl], [-cx, -hl],  # back: right, top, left
            [-hw, -cy], [-hw, 0.0], [-hw, cy],  # left: back, top, front
        ]
    )  # fmt: skip
    normals = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]])
    return pos, np.repeat(normals, 3, axis=0)


TOP = np.array([k % 3 == 1 for k in range(N_IR)])
"""Which of the 12 sensors are top sensors."""


def wall_curve(d: F) -> F:
    """A sensor's reading of the wall at ray distance ``d`` mm."""
    return np.clip(1.0 - d / 70.0, 0.0, 1.0) ** 2


def cockroach_curve(d: F) -> F:
    """A bottom sensor's reading of a cockroach ``d`` mm from its body (top: x 0.3)."""
    return 0.9 * _pow15(np.clip(1.0 - d / 25.0, 0.0, 1.0))


def robot_curve(d: F) -> F:
    """Any sensor's reading of another robot ``d`` mm from its body."""
    return 0.9 * _pow15(np.clip(1.0 - d / 30.0, 0.0, 1.0))


def _pow15(c: F) -> F:
    """``c ** 1.5`` as ``c * sqrt(c)``: both correctly rounded, so the same bits on every
    machine and in the compiled kernels (numpy's vectorised ``power`` differs from the C
    library's in the last bit for about 5% of inputs, by CPU)."""
    return c * np.sqrt(c)


COCKROACH_TOP_FACTOR = 0.3


def to_world(xy: F, heading: F, local: F) -> F:
    """Points ``local`` (K, 2) of robots at ``xy`` (..., 2) facing ``heading`` (...).

    ``heading`` is the world angle of the robot's forward (+y) axis.  Returns
    (..., K, 2).
    """
    c, s = np.cos(heading)[..., None], np.sin(heading)[..., None]
    # forward (local +y) maps to (c, s); right (local +x) maps to (s, -c)
    wx = local[:, 0] * s + local[:, 1] * c
    wy = -local[:, 0] * c + local[:, 1] * s
    return np.stack([xy[..., None, 0] + wx, xy[..., None, 1] + wy], axis=-1)


def rotate(heading: F, local: F) -> F:
    """Directions ``local`` (K, 2) turned into the world frame (..., K, 2)."""
    return to_world(np.zeros((*np.shape(heading), 2)), heading, local)


def wall_readings(pos: F, dirs: F, arena_radius: float) -> F:
    """Readings (..., 12) of the wall for sensors at world ``pos`` along ``dirs``.

    The ray distance to the circle is ``t = -p.u + sqrt((p.u)^2 - |p|^2 + R^2)``.
    """
    pu = np.sum(pos * dirs, axis=-1)
    pp = np.sum(pos * pos, axis=-1)
    t = -pu + np.sqrt(np.maximum(pu * pu - pp + arena_radius**2, 0.0))
    return wall_curve(np.maximum(t, 0.0))


def pair_readings(pos: F, dirs: F, centres: F, radii: F, is_cockroach: NDArray[np.bool_]) -> F:
    """Readings (K, 12) of K sensor sets, each seeing one disc object.

    ``pos``/``dirs`` (K, 12, 2), ``centres`` (K, 1, 2), ``radii`` and ``is_cockroach``
    (K,).  A sensor sees an object within its cone (``CONE_COS``), its reading falling
    linearly to 0 at the cone's edge; bottom sensors read the object's curve at the
    gap between the sensor and the object's body, top sensors the same (a robot) or
    ``COCKROACH_TOP_FACTOR`` of it (a cockroach).
    """
    qx = centres[..., 0] - pos[..., 0]
    qy = centres[..., 1] - pos[..., 1]
    dist = np.sqrt(qx * qx + qy * qy)
    cosb = (qx * dirs[..., 0] + qy * dirs[..., 1]) / np.maximum(dist, 1e-9)
    cone = np.clip((cosb - CONE_COS) / (1.0 - CONE_COS), 0.0, 1.0)
    gap = np.maximum(dist - radii[:, None], 0.0)
    c = is_cockroach[:, None]
    bottom = np.where(c, cockroach_curve(gap), robot_curve(gap)) * cone
    top_factor = np.where(c & TOP, COCKROACH_TOP_FACTOR, 1.0)
    readings: F = bottom * top_factor
    return readings


def light_at(
    xy: F,
    shelters_xy: F,
    shelters_radius: F,
    centre_light: F,
    border_light: float,
    open_light: float,
) -> F:
    """The light (...) at points ``xy`` (..., 2): open light, or a shelter's gradient.

    Under shelter ``i`` at distance ``r`` from its centre the light is
    ``centre_i + (border - centre_i) r / R_i`` (thesis 2.4.1: a gradient from the centre
    to the border); where shelters overlap the darker wins.
    """
    light = np.full(xy.shape[:-1], open_light)
    for (sx, sy), radius, centre in zip(shelters_xy, shelters_radius, centre_light, strict=True):
        r = np.hypot(xy[..., 0] - sx, xy[..., 1] - sy)
        under = centre + (border_light - centre) * r / radius
        light = np.where(r < radius, np.minimum(light, under), light)
    return light


def link_probability(rel: F, dt: float, rate: float, side: float, front: float) -> F:
    """Chance (...) that a message from a robot at ``rel`` (robot frame) arrives in ``dt``.

    The link's range is an ellipse (22.5 cm to the sides, 15 cm front and back, thesis
    2.5.1); the message rate falls from ``rate`` at contact as ``(1 - rho)^2`` with the
    ellipse norm ``rho``.
    """
    rho = np.sqrt((rel[..., 0] / side) ** 2 + (rel[..., 1] / front) ** 2)
    hz = rate * np.clip(1.0 - rho, 0.0, 1.0) ** 2
    return 1.0 - np.exp(-hz * dt)


def side_of(rel: F) -> NDArray[np.int64]:
    """The side (0 front, 1 right, 2 back, 3 left) facing a point ``rel`` (robot frame)."""
    ang = np.arctan2(rel[..., 0], rel[..., 1])  # 0 = straight ahead, +pi/2 = right
    return np.asarray(np.round(ang / (np.pi / 2)).astype(np.int64) % 4)
