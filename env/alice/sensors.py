"""Alice's four IR sensors: distance to the wall along each ray, the proximity reading
it gives, the obstacle and hit thresholds, and the ambient-light readings.

All functions are pure and vectorised over a leading batch of robots; the models and
their constants are documented in ``env.alice.params``.

References
----------
Thesis 3.4 (four IR proximity sensors, also reading ambient light), 3.6 (a critic
compares the proximity values with a threshold; hitting is closer than 0.5 cm).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from env.alice.params import LightParams, ProximityParams, RobotParams

F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]


def ray_origins(xy: F64, heading: F64, robot: RobotParams) -> tuple[F64, F64]:
    """Where the sensors sit (on the body's edge) and where they point.

    Returns ``origins (B, 4, 2)`` and unit ``directions (B, 4, 2)``.
    """
    angles = heading[:, None] + np.asarray(robot.sensor_angles)[None, :]
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    origins = xy[:, None, :] + robot.radius * directions
    return origins, directions


def ray_distances(origins: F64, directions: F64, walls: F64, limit: float) -> F64:
    """Distance along each ray to the first wall segment, capped at ``limit`` (mm).

    ``origins`` and ``directions`` are ``(..., 2)``; ``walls`` is ``(S, 2, 2)``.

    Examples
    --------
    >>> walls = np.array([[[10.0, -5.0], [10.0, 5.0]]])
    >>> ray_distances(np.zeros((2, 2)), np.array([[1.0, 0.0], [0.0, 1.0]]), walls, 60.0)
    array([10., 60.])
    """
    a = walls[:, 0]
    e = walls[:, 1] - a
    o = origins[..., None, :]
    d = directions[..., None, :]
    denom = d[..., 0] * e[:, 1] - d[..., 1] * e[:, 0]
    ao = a - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ao[..., 0] * e[:, 1] - ao[..., 1] * e[:, 0]) / denom  # along the ray
        u = (ao[..., 0] * d[..., 1] - ao[..., 1] * d[..., 0]) / denom  # along the wall
    hit = (np.abs(denom) > 1e-12) & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    dist: F64 = np.minimum(np.min(np.where(hit, t, np.inf), axis=-1), limit)
    return dist


def proximity_reading(distance: F64, p: ProximityParams) -> NDArray[np.int64]:
    """The 8-bit proximity reading at ``distance`` mm: ``floor(full (d0/(d+d0))^2)``
    within ``range``, else 0.

    Examples
    --------
    >>> proximity_reading(np.array([0.0, 5.0, 10.0, 25.0, 60.0, 61.0]), ProximityParams())
    array([255, 113,  63,  20,   5,   0])
    """
    d = np.maximum(np.asarray(distance, dtype=float), 0.0)
    r = np.floor(p.full * (p.d0 / (d + p.d0)) ** 2 + 1e-9).astype(np.int64)
    out: NDArray[np.int64] = np.where(d <= p.range, r, 0)
    return out


def thresholds(p: ProximityParams) -> tuple[int, int]:
    """The readings at the hit and the obstacle distances: ``(hit, obstacle)``.

    A reading strictly above ``hit`` means closer than ``hit_distance`` (a hit); a
    reading strictly above ``obstacle`` sets the sensor's obstacle bit.

    Examples
    --------
    >>> thresholds(ProximityParams())
    (113, 20)
    """
    hit, obstacle = proximity_reading(np.array([p.hit_distance, p.obstacle_distance]), p)
    return int(hit), int(obstacle)


def light_readings(origins: F64, directions: F64, lamp: F64, light: LightParams) -> F64:
    """Ambient light at each sensor, ``(B, 4)``, from lamps at ``(B, 2)`` (model in
    ``LightParams``).

    Examples
    --------
    >>> o = np.zeros((1, 4, 2)); d = np.array([[[1.0, 0], [0, 1], [0, -1], [-1, 0]]])
    >>> r = light_readings(o, d, np.array([[100.0, 10.0]]), LightParams())
    >>> int(np.argmax(r[0]))
    0
    """
    v = lamp[:, None, :] - origins
    dist2 = v[..., 0] ** 2 + v[..., 1] ** 2 + light.height**2
    cos = np.sum(v * directions, axis=-1) / np.sqrt(dist2)
    out: F64 = light.power * np.maximum(cos, 0.0) / dist2 + light.ambient
    return out
