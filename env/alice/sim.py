"""Alice robots in a maze, stepped together as arrays, one learning cycle at a time.

``AliceSim`` moves ``n`` robots by the three actions of ch. 3 (differential drive at
full speed for one 200 ms cycle, each wheel's speed perturbed by clipped Gaussian
noise), keeps them inside the walls, moves the lamp along the maze's path and reads
the sensors.  Robots do not see or block each other: the thesis runs one robot at a
time, so ``n`` robots are ``n`` independent runs sharing the maze (and, unless given
their own ``light_offset``, the lamp).

Containment: a move whose end would bring the body's disc closer to a wall than its
radius, or leave the polygon, is cancelled (the robot stays, having turned); as a
cycle moves less than the body's diameter (``AliceParams`` checks it) no move can jump
over a wall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from env.alice import sensors
from env.alice.mazes import Maze, inside, wall_distance
from env.alice.params import AliceParams
from env.alice.tasks import FORWARD, TURN_LEFT, TURN_RIGHT

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
B8 = NDArray[np.bool_]

_LEFT_WHEEL = np.zeros(3)
_RIGHT_WHEEL = np.zeros(3)
_LEFT_WHEEL[[FORWARD, TURN_RIGHT, TURN_LEFT]] = (1.0, 1.0, -1.0)
_RIGHT_WHEEL[[FORWARD, TURN_RIGHT, TURN_LEFT]] = (1.0, -1.0, 1.0)
"""Wheel directions per action: turn-right spins clockwise (the heading decreases)."""


@dataclass(frozen=True)
class Reading:
    """What the sensors read after a cycle, per robot."""

    distance: F64
    """``(n, 4)`` mm along each ray to a wall (capped at the proximity range)."""
    proximity: I64
    """``(n, 4)`` 8-bit proximity readings."""
    bits: B8
    """``(n, 4)`` obstacle bits: reading above the obstacle threshold."""
    hit: B8
    """``(n,)`` some reading above the hit threshold: closer than 0.5 cm."""
    light: F64
    """``(n, 4)`` ambient-light readings."""
    light_state: I64
    """``(n,)`` the most illuminated sensor."""


class AliceSim:
    """``n`` Alice robots in ``maze``; every random draw comes from ``rng``."""

    def __init__(
        self,
        params: AliceParams,
        maze: Maze,
        n: int,
        rng: np.random.Generator,
        light_offset: F64 | None = None,
    ) -> None:
        self.params, self.maze, self.n, self.rng = params, maze, n, rng
        self.walls = maze.walls()
        self.hit_threshold, self.obstacle_threshold = sensors.thresholds(params.proximity)
        self.light_offset = (
            np.zeros(n) if light_offset is None else np.asarray(light_offset, dtype=float)
        )
        self.xy = np.zeros((n, 2))
        self.heading = np.zeros(n)
        self.cycles = 0
        self.blocked = np.zeros(n, dtype=bool)
        self.place()

    @property
    def time(self) -> float:
        """Simulated seconds since the start."""
        return self.cycles * self.params.dt

    def place(self, poses: F64 | None = None) -> None:
        """Put the robots at ``poses`` ``(n, 3)``, by default the maze's start poses."""
        if poses is None:
            starts = np.asarray(self.maze.starts, dtype=float)
            poses = starts[np.arange(self.n) % len(starts)]
        self.xy = np.array(poses[:, :2], dtype=float)
        self.heading = np.array(poses[:, 2], dtype=float)

    def lamp(self) -> F64:
        """Lamp position seen by each robot, ``(n, 2)``."""
        s = self.params.light.speed * self.time + self.light_offset
        return self.maze.light_at(s)

    def sense(self) -> Reading:
        """Read every sensor of every robot."""
        p = self.params
        origins, directions = sensors.ray_origins(self.xy, self.heading, p.robot)
        distance = sensors.ray_distances(origins, directions, self.walls, p.proximity.range + 1)
        proximity = sensors.proximity_reading(distance, p.proximity)
        light = sensors.light_readings(origins, directions, self.lamp(), p.light)
        return Reading(
            distance=distance,
            proximity=proximity,
            bits=proximity > self.obstacle_threshold,
            hit=np.any(proximity > self.hit_threshold, axis=1),
            light=light,
            light_state=np.argmax(light, axis=1).astype(np.int64),
        )

    def step(self, actions: I64) -> Reading:
        """Run one learning cycle of ``actions`` (0 forward, 1 right, 2 left)."""
        p, r = self.params, self.params.robot
        a = np.asarray(actions, dtype=np.int64)
        sign_l, sign_r = _LEFT_WHEEL[a], _RIGHT_WHEEL[a]
        sigma = r.wheel_noise
        noise = np.clip(self.rng.normal(0.0, 1.0, (self.n, 2)), -3.0, 3.0) * sigma
        vl = r.max_speed * sign_l * (1.0 + noise[:, 0])
        vr = r.max_speed * sign_r * (1.0 + noise[:, 1])
        turn = (vr - vl) / r.axle * p.dt
        ds = (vl + vr) / 2.0 * p.dt
        mid = self.heading + turn / 2.0
        new = self.xy + ds[:, None] * np.stack([np.cos(mid), np.sin(mid)], axis=1)
        ok = inside(self.maze, new) & (wall_distance(self.walls, new) >= r.radius)
        self.blocked = ~ok
        self.xy = np.where(ok[:, None], new, self.xy)
        self.heading = np.mod(self.heading + turn + np.pi, 2 * np.pi) - np.pi
        self.cycles += 1
        return self.sense()
