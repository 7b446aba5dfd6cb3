"""The mazes of thesis ch. 3 as data: walls, start poses and the path of the lamp.

Each maze is one simple polygon (the walls are its edges, zero thickness) with the
robot inside, a list of start poses and a closed path along which the lamp is moved.
The thesis shows the mazes only as photographs (Figs 3.3, 3.5, 3.7) and gives no
dimensions; the ones below are chosen, each with its reason in ``Maze.note``.

References
----------
Thesis 3.5 (Fig. 3.3, the rectangle of light-attraction), 3.6 (Figs 3.5 and 3.7, the
cross and H mazes: "The H-maze is a narrow labyrinth [...] The cross-maze is simpler and
its walls are at farther distance to each other"), 3.8 (the cross maze with the lamp
moved "along the periphery of the maze").
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarmtree.errors import ConfigError

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Maze:
    """One maze: a polygon of walls, start poses and the lamp's path (mm, radians)."""

    name: str
    vertices: tuple[tuple[float, float], ...]
    """The wall polygon, counter-clockwise; wall k joins vertex k to vertex k + 1."""
    starts: tuple[tuple[float, float, float], ...]
    """Start poses ``(x, y, heading)``; robot i starts at ``starts[i % len(starts)]``."""
    light_path: tuple[tuple[float, float], ...]
    """A closed polyline the lamp travels at constant speed (outside the walls)."""
    note: str
    """Why these dimensions."""

    def __post_init__(self) -> None:
        if len(self.vertices) < 3 or len(self.light_path) < 2 or not self.starts:
            raise ConfigError(f"maze {self.name!r} needs >= 3 vertices, a light path, a start")

    def walls(self) -> F64:
        """Wall segments as an ``(S, 2, 2)`` array of ``[[x0, y0], [x1, y1]]``."""
        v = np.asarray(self.vertices, dtype=float)
        return np.stack([v, np.roll(v, -1, axis=0)], axis=1)

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the walls and the lamp's path."""
        pts = np.asarray(self.vertices + self.light_path, dtype=float)
        return (*pts.min(axis=0).tolist(), *pts.max(axis=0).tolist())

    def light_length(self) -> float:
        """Length of the lamp's closed path, mm."""
        p = np.asarray(self.light_path, dtype=float)
        return float(np.hypot(*(np.roll(p, -1, axis=0) - p).T).sum())

    def light_at(self, s: F64) -> F64:
        """Lamp positions ``(..., 2)`` at path lengths ``s`` (mm, taken modulo the length).

        Examples
        --------
        >>> MAZES["rectangle"].light_at(np.array([0.0, 40.0])).round(1).tolist()
        [[-40.0, -40.0], [0.0, -40.0]]
        """
        p, seg, lengths, ends = _path_arrays(self.light_path)
        s = np.mod(np.asarray(s, dtype=float), ends[-1])
        k = np.minimum(np.searchsorted(ends, s, side="right"), len(p) - 1)
        before = ends[k] - lengths[k]
        frac = ((s - before) / lengths[k])[..., None]
        out: F64 = p[k] + frac * seg[k]
        return out


@functools.cache
def _path_arrays(path: tuple[tuple[float, float], ...]) -> tuple[F64, F64, F64, F64]:
    """Vertices, segment vectors, lengths and cumulative lengths of a closed path."""
    p = np.asarray(path, dtype=float)
    seg = np.roll(p, -1, axis=0) - p
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    return p, seg, lengths, np.cumsum(lengths)


@functools.cache
def _polygon_arrays(vertices: tuple[tuple[float, float], ...]) -> tuple[F64, F64, F64]:
    """Start vertices, end vertices and the inverse slopes of a polygon's edges."""
    v = np.asarray(vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (w[:, 0] - v[:, 0]) / (w[:, 1] - v[:, 1])
    return v, w, slope


def inside(maze: Maze, xy: F64) -> NDArray[np.bool_]:
    """Whether points ``(..., 2)`` lie strictly inside the wall polygon (even-odd rule)."""
    v, w, slope = _polygon_arrays(maze.vertices)
    x, y = xy[..., 0:1], xy[..., 1:2]
    crosses = (v[:, 1] > y) != (w[:, 1] > y)
    with np.errstate(invalid="ignore"):
        x_at = v[:, 0] + (y - v[:, 1]) * slope
    odd: NDArray[np.bool_] = (np.sum(crosses & (x < x_at), axis=-1) % 2) == 1
    return odd


def wall_distance(walls: F64, xy: F64) -> F64:
    """Distance from points ``(..., 2)`` to the nearest wall segment, mm.

    Examples
    --------
    >>> wall_distance(MAZES["rectangle"].walls(), np.array([[100.0, 30.0]])).tolist()
    [30.0]
    """
    a, b = walls[:, 0], walls[:, 1]
    ab = b - a
    p = xy[..., None, :]
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    near = a + t[..., None] * ab
    d: F64 = np.min(np.hypot(p[..., 0] - near[..., 0], p[..., 1] - near[..., 1]), axis=-1)
    return d


def _offset(
    vertices: tuple[tuple[float, float], ...], by: float
) -> tuple[tuple[float, float], ...]:
    """A rectilinear polygon grown outward by ``by`` mm (its corners moved diagonally)."""
    v = np.asarray(vertices, dtype=float)
    prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)

    def normal(d: F64) -> F64:  # outward normal of a counter-clockwise edge
        n = np.stack([d[:, 1], -d[:, 0]], axis=1)
        out: F64 = n / np.hypot(n[:, 0], n[:, 1])[:, None]
        return out

    n = normal(v - prev) + normal(nxt - v)
    return tuple((float(x), float(y)) for x, y in (v + by * n).round(6))


_RECT = ((0.0, 0.0), (400.0, 0.0), (400.0, 300.0), (0.0, 300.0))
_CROSS = (
    (180.0, 0.0),
    (300.0, 0.0),
    (300.0, 180.0),
    (480.0, 180.0),
    (480.0, 300.0),
    (300.0, 300.0),
    (300.0, 480.0),
    (180.0, 480.0),
    (180.0, 300.0),
    (0.0, 300.0),
    (0.0, 180.0),
    (180.0, 180.0),
)
_H_WIDTH = 45.0
_H = (
    (0.0, 0.0),
    (_H_WIDTH, 0.0),
    (_H_WIDTH, 180.0 - _H_WIDTH / 2),
    (360.0 - _H_WIDTH, 180.0 - _H_WIDTH / 2),
    (360.0 - _H_WIDTH, 0.0),
    (360.0, 0.0),
    (360.0, 360.0),
    (360.0 - _H_WIDTH, 360.0),
    (360.0 - _H_WIDTH, 180.0 + _H_WIDTH / 2),
    (_H_WIDTH, 180.0 + _H_WIDTH / 2),
    (_H_WIDTH, 360.0),
    (0.0, 360.0),
)
_UP, _DOWN, _LEFT = math.pi / 2, -math.pi / 2, math.pi

MAZES: dict[str, Maze] = {
    m.name: m
    for m in (
        Maze(
            "rectangle",
            _RECT,
            ((200.0, 150.0, 0.0), (100.0, 75.0, _UP), (300.0, 225.0, _LEFT), (100.0, 225.0, 0.0)),
            _offset(_RECT, 40.0),
            "40 x 30 cm, about 18 by 14 robot lengths: a plain open box (Fig. 3.3); the lamp "
            "circles it 4 cm outside the walls",
        ),
        Maze(
            "cross",
            _CROSS,
            (
                (240.0, 240.0, 0.0),
                (240.0, 60.0, _UP),
                (420.0, 240.0, _LEFT),
                (240.0, 420.0, _DOWN),
                (60.0, 240.0, 0.0),
            ),
            _offset(_CROSS, 40.0),
            "a plus 48 cm across with arms 12 cm wide (5.5 robot widths): the walls 'at "
            "farther distance' of the simpler maze, so a centred robot sees no side wall; "
            "for light-search the lamp follows the outline 4 cm outside",
        ),
        Maze(
            "h",
            _H,
            (
                (180.0, 180.0, 0.0),
                (22.5, 60.0, _UP),
                (337.5, 300.0, _DOWN),
                (22.5, 300.0, _DOWN),
            ),
            _offset(_H, 40.0),
            "an H 36 x 36 cm of corridors 4.5 cm wide (about twice the robot's width, so "
            "a centred robot has 1.2 cm on each side): the 'narrow labyrinth' of Fig. 3.7, "
            "with four dead ends the robot must turn out of.  (Corridors of 6 cm were "
            "tried first; the H maze was then hardly harder than the cross.)",
        ),
    )
}
"""The mazes by name."""


def get_maze(name: str) -> Maze:
    """The maze called ``name``; a ``ConfigError`` names the valid ones."""
    try:
        return MAZES[name]
    except KeyError:
        raise ConfigError(f"unknown maze {name!r}; valid: {', '.join(MAZES)}") from None
