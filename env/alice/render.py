"""Top view of an Alice maze as an RGB array: walls, lamp, robots and their trails."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from env.alice.mazes import Maze, inside, wall_distance

U8 = NDArray[np.uint8]
F64 = NDArray[np.float64]

FLOOR = (250, 250, 245)
OUTSIDE = (225, 225, 225)
WALL = (60, 60, 60)
LAMP = (240, 190, 0)
ROBOTS = ((30, 90, 200), (200, 60, 40), (40, 150, 60), (150, 60, 170))
TRAIL = ((150, 180, 235), (235, 165, 150), (160, 215, 170), (210, 170, 220))


def top_view(
    maze: Maze,
    xy: F64,
    heading: F64,
    radius: float,
    lamp: F64 | None = None,
    trail: Sequence[F64] = (),
    pixels: int = 400,
) -> U8:
    """Draw the maze from above (``pixels`` wide, uint8 RGB).

    Robots are discs (a white mark at the front), one colour each; ``trail`` is a
    sequence of past ``(n, 2)`` positions drawn as dots of a lighter shade; ``lamp``
    the lamp positions ``(n, 2)`` (yellow discs).
    """
    x0, y0, x1, y1 = maze.bounds()
    pad = 15.0
    x0, y0, x1, y1 = x0 - pad, y0 - pad, x1 + pad, y1 + pad
    scale = pixels / (x1 - x0)
    height = max(1, round((y1 - y0) * scale))
    ys, xs = np.mgrid[0:height, 0:pixels]
    world = np.stack([x0 + (xs + 0.5) / scale, y1 - (ys + 0.5) / scale], axis=-1)
    img = np.empty((height, pixels, 3), dtype=np.uint8)
    img[:] = OUTSIDE
    img[inside(maze, world)] = FLOOR
    img[wall_distance(maze.walls(), world) <= max(1.5, 1.2 / scale)] = WALL
    for step in trail:
        for i, (x, y) in enumerate(np.asarray(step).reshape(-1, 2)):
            col, row = int((x - x0) * scale), int((y1 - y) * scale)
            if 0 <= row < height and 0 <= col < pixels:
                img[row : row + 2, col : col + 2] = TRAIL[i % len(TRAIL)]
    if lamp is not None:
        for x, y in np.unique(np.asarray(lamp).reshape(-1, 2), axis=0):
            img[np.hypot(world[..., 0] - x, world[..., 1] - y) <= 9.0] = LAMP
    for i, ((x, y), phi) in enumerate(zip(np.asarray(xy), np.asarray(heading), strict=True)):
        d = np.hypot(world[..., 0] - x, world[..., 1] - y)
        img[d <= radius] = ROBOTS[i % len(ROBOTS)]
        nx, ny = x + 0.6 * radius * np.cos(phi), y + 0.6 * radius * np.sin(phi)
        img[np.hypot(world[..., 0] - nx, world[..., 1] - ny) <= radius / 3] = (255, 255, 255)
    return img
