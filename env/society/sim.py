"""The mixed society stepped as arrays: many trials at once, cockroaches and robots.

``Society`` holds ``B`` independent trials (arenas) of ``n_cockroaches`` cockroaches
and ``n_robots`` InsBots as arrays shaped ``(B, n)``; ``step(wheels)`` moves every
body by ``dt``.  The env (``env.society_v0``) is a batch of one; the chapter-2 lab runs
a thousand trials in one batch.  The cockroaches' rules are in
``env.society.params.CockroachParams``; the robots are moved by their wheel speeds.
Bodies do not collide with one another (they may overlap); everything stays inside the
wall.

A resting cockroach and a stopped robot (both wheels at 0) whose centre is inside a
shelter's disc count as *sheltered* individuals for eqs 2.3-2.4 (robots are congeners,
thesis 2.5.2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from env.society import sensors
from env.society.params import SocietyParams

F = NDArray[np.float64]
I8 = NDArray[np.int8]

WALK, PAUSE, REST = 0, 1, 2
"""Cockroach modes."""


@dataclass
class Bouts:
    """Residence bouts under shelters (thesis Table 2.1, issue's O1).

    A bout starts when an individual stops inside a shelter's disc (a cockroach starts
    resting; a robot's wheels stop) and ends when its centre leaves the disc; a trial
    that ends first leaves the bout censored.
    """

    kind: list[str] = field(default_factory=list)
    shelter: list[int] = field(default_factory=list)
    trial: list[int] = field(default_factory=list)
    duration: list[float] = field(default_factory=list)
    censored: list[bool] = field(default_factory=list)


class Society:
    """``B`` trials of the mixed society; see the module docstring."""

    def __init__(
        self,
        params: SocietyParams,
        n_cockroaches: int,
        n_robots: int,
        trials: int,
        rng: np.random.Generator,
        track_bouts: bool = False,
    ) -> None:
        self.params = params
        self.nc, self.nr, self.b = n_cockroaches, n_robots, trials
        self.rng = rng
        arena = params.arena
        self.shelter_xy = np.array([[s.x, s.y] for s in arena.shelters], dtype=np.float64)
        self.shelter_r = np.array([s.radius for s in arena.shelters], dtype=np.float64)
        self.shelter_kind = [s.kind for s in arena.shelters]
        c = params.cockroach
        self.theta = np.array([c.theta(k) for k in self.shelter_kind])
        self.light_centre = np.array([arena.light_centre(k) for k in self.shelter_kind])
        self.ir_pos, self.ir_dir = sensors.sensor_layout(params.robot.length, params.robot.width)
        self.track_bouts = track_bouts
        self.bouts = Bouts()
        self.time = 0.0
        self.reset()

    # --- state -----------------------------------------------------------------
    def reset(self) -> None:
        """Place everybody uniformly in the open arena (outside shelters), headings random."""
        b, nc, nr = self.b, self.nc, self.nr
        cxy = self._place(b, nc, self.params.cockroach.radius)
        self.cx, self.cy = cxy[..., 0].copy(), cxy[..., 1].copy()
        phi = self.rng.uniform(-np.pi, np.pi, (b, nc))
        self.chx, self.chy = np.cos(phi), np.sin(phi)
        self.cmode = np.zeros((b, nc), dtype=np.int8)
        self.cwall = np.zeros((b, nc), dtype=bool)
        self.cshelter = np.full((b, nc), -1, dtype=np.int8)
        self.crefr = np.full((b, nc), -1, dtype=np.int8)
        self.rxy = self._place(b, nr, self.params.robot.body_radius)
        self.rphi = self.rng.uniform(-np.pi, np.pi, (b, nr))
        self.rwheels = np.zeros((b, nr, 2))
        self.time = 0.0
        self.cbout = np.full((b, nc), np.nan)
        self.cbout_at = np.full((b, nc), -1, dtype=np.int8)
        self.rbout = np.full((b, nr), np.nan)
        self.rbout_at = np.full((b, nr), -1, dtype=np.int8)
        self.bouts = Bouts()

    def _place(self, b: int, n: int, margin: float) -> F:
        """Uniform points in the disc, away from the wall and outside every shelter."""
        radius = self.params.arena.radius - margin
        out = np.empty((b, n, 2))
        todo = np.ones((b, n), dtype=bool)
        while todo.any():
            k = int(todo.sum())
            r = radius * np.sqrt(self.rng.uniform(0, 1, k))
            a = self.rng.uniform(-np.pi, np.pi, k)
            out[todo] = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
            todo = self.disc_of(out) >= 0
        return out

    @property
    def cxy(self) -> F:
        """Cockroach centres (B, n_cockroaches, 2)."""
        return np.stack([self.cx, self.cy], axis=-1)

    def disc_of(self, xy: F) -> I8:
        """The shelter whose disc holds each point (..., 2), or -1."""
        return self.disc_of_xy(xy[..., 0], xy[..., 1])

    def disc_of_xy(self, x: F, y: F) -> I8:
        """The shelter whose disc holds each point (x, y), or -1."""
        idx = np.full(np.shape(x), -1, dtype=np.int8)
        for i, ((sx, sy), r) in enumerate(zip(self.shelter_xy, self.shelter_r, strict=True)):
            dx, dy = x - sx, y - sy
            idx[dx * dx + dy * dy < r * r] = i
        return idx

    def robot_stopped(self) -> NDArray[np.bool_]:
        """Robots whose wheels are both at rest (B, n_robots)."""
        stopped: NDArray[np.bool_] = np.all(np.abs(self.rwheels) < 1e-9, axis=-1)
        return stopped

    def sheltered(self) -> NDArray[np.int64]:
        """Sheltered individuals per trial and shelter (B, P): resting + stopped robots."""
        p = len(self.shelter_r)
        counts = np.zeros((self.b, p), dtype=np.int64)
        rdisc = np.where(self.robot_stopped(), self.disc_of(self.rxy), -1)
        for i in range(p):
            counts[:, i] = np.sum(self.cshelter == i, axis=1) + np.sum(rdisc == i, axis=1)
        return counts

    def occupancy(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Cockroaches and robots whose centre is under each shelter: two (B, P) arrays."""
        p = len(self.shelter_r)
        cd, rd = self.disc_of(self.cxy), self.disc_of(self.rxy)
        c = np.stack([np.sum(cd == i, axis=1) for i in range(p)], axis=1)
        r = np.stack([np.sum(rd == i, axis=1) for i in range(p)], axis=1)
        return c.astype(np.int64), r.astype(np.int64)

    # --- dynamics --------------------------------------------------------------
    def step(self, wheels: NDArray[np.floating[Any]] | None = None) -> None:
        """Advance every trial by ``dt``; ``wheels`` (B, n_robots, 2) in mm/s."""
        dt = self.params.dt
        z = self.sheltered()
        if self.nr:
            if wheels is None:
                raise ValueError("step() needs wheel speeds (B, n_robots, 2) when there are robots")
            self._move_robots(np.asarray(wheels, dtype=np.float64), dt)
        if self.nc:
            self._move_cockroaches(z, dt)
        self.time += dt
        if self.track_bouts:
            self._track_bouts()

    def _move_robots(self, wheels: F, dt: float) -> None:
        rp = self.params.robot
        w = np.clip(wheels, -rp.max_speed, rp.max_speed)
        self.rwheels = w
        v = (w[..., 0] + w[..., 1]) / 2
        omega = (w[..., 1] - w[..., 0]) / rp.width
        # midpoint heading: exact enough for 50 ms at these speeds
        mid = self.rphi + omega * dt / 2
        self.rxy = self.rxy + (v * dt)[..., None] * np.stack([np.cos(mid), np.sin(mid)], axis=-1)
        self.rphi = _wrap(self.rphi + omega * dt)
        self.rxy = _keep_inside(self.rxy, self.params.arena.radius - rp.body_radius)

    def _move_cockroaches(self, z: NDArray[np.int64], dt: float) -> None:
        """Eqs 2.1-2.4, then a walking step; compiled (``env.society.reference``'s
        ``move_cockroaches`` is the numpy statement, with the same draws in the same order).

        Walking is a correlated random walk: headings are unit vectors turned by small
        normal rotations; on the wall a cockroach follows it and leaves it now and then,
        turning 30-90 degrees inwards from the tangent.
        """
        c = self.params.cockroach
        rng = self.rng
        b, n = self.b, self.nc
        u = rng.random((b, n))
        _kernels().cockroach_modes_kernel(
            self.cx, self.cy, self.cmode, self.cshelter, self.crefr,
            np.ascontiguousarray(z), u, self.theta, self.shelter_xy, self.shelter_r,
            float(c.lam), float(c.f), float(c.capacity), float(c.join_rate),
            float(c.pause_rate), float(c.pause_end_rate), float(dt),
        )  # fmt: skip
        moving = self.cmode == WALK
        eps = rng.standard_normal((b, n)) * np.sqrt(2 * c.rotational_diffusion * dt)
        off = self.cwall & moving & (rng.random((b, n)) < -np.expm1(-c.wall_leave_rate * dt))
        turn = rng.uniform(np.pi / 6, np.pi / 2, int(off.sum()))
        _kernels().cockroach_walk_kernel(
            self.cx, self.cy, self.chx, self.chy, self.cwall, self.cmode, eps, off, turn,
            float(c.speed * dt), float(self.params.arena.radius - c.radius),
        )  # fmt: skip

    def _track_bouts(self) -> None:
        now = self.time
        cd = self.disc_of_xy(self.cx, self.cy)
        start = (self.cmode == REST) & np.isnan(self.cbout)
        self.cbout = np.where(start, now, self.cbout)
        self.cbout_at = np.where(start, self.cshelter, self.cbout_at).astype(np.int8)
        ended = ~np.isnan(self.cbout) & (cd != self.cbout_at)
        self._record("cockroach", ended, self.cbout, self.cbout_at, now, False)
        self.cbout = np.where(ended, np.nan, self.cbout)
        if self.nr:
            rd = self.disc_of(self.rxy)
            start_r = self.robot_stopped() & (rd >= 0) & np.isnan(self.rbout)
            self.rbout = np.where(start_r, now, self.rbout)
            self.rbout_at = np.where(start_r, rd, self.rbout_at).astype(np.int8)
            ended_r = ~np.isnan(self.rbout) & (rd != self.rbout_at)
            self._record("insbot", ended_r, self.rbout, self.rbout_at, now, False)
            self.rbout = np.where(ended_r, np.nan, self.rbout)

    def _record(
        self,
        kind: str,
        mask: NDArray[np.bool_],
        started: F,
        at: I8,
        now: float,
        censored: bool,
    ) -> None:
        trials, _ = np.nonzero(mask)
        bouts = self.bouts
        n = len(trials)
        bouts.kind += [kind] * n
        bouts.shelter += at[mask].astype(int).tolist()
        bouts.trial += trials.tolist()
        bouts.duration += (now - started[mask]).tolist()
        bouts.censored += [censored] * n

    def close_bouts(self) -> Bouts:
        """End the trial: record every open bout as censored and return them all."""
        now = self.time
        self._record("cockroach", ~np.isnan(self.cbout), self.cbout, self.cbout_at, now, True)
        self.cbout[:] = np.nan
        if self.nr:
            self._record("insbot", ~np.isnan(self.rbout), self.rbout, self.rbout_at, now, True)
            self.rbout[:] = np.nan
        return self.bouts

    # --- robots' senses --------------------------------------------------------
    def observe(self, mask: NDArray[np.bool_] | None = None) -> NDArray[np.float32]:
        """Every robot's observation (B, n_robots, 14 + n_robots); see ``sensors``.

        ``mask`` (B, n_robots) limits the IR computation to some robots (the others'
        IR entries are 0): the lab's batched runner refreshes a stopped robot's IR only
        when its arbiter reads them.  Light and the IR link are always computed.
        """
        b, nr = self.b, self.nr
        out = np.zeros((b, nr, 14 + nr), dtype=np.float32)
        if not nr:
            return out
        out[..., :12] = self.ir(mask)
        out[..., 12:14] = self.light()
        out[..., 14:] = self._heard()
        return out

    def ir(self, mask: NDArray[np.bool_] | None = None) -> F:
        """The 12 IR readings of every robot (B, n_robots, 12); ``mask`` as in ``observe``.

        Compiled (``env.society.kernels.ir_kernel``); ``env.society.reference.ir`` is the
        numpy statement, equal to the last bit.
        """
        rp, cp = self.params.robot, self.params.cockroach
        out = np.zeros((self.b, self.nr, 12))
        keep = np.ones((self.b, self.nr), dtype=np.bool_) if mask is None else mask
        _kernels().ir_kernel(
            np.ascontiguousarray(self.cx),
            np.ascontiguousarray(self.cy),
            np.ascontiguousarray(self.rxy),
            np.ascontiguousarray(self.rphi),
            np.ascontiguousarray(keep),
            self.ir_pos,
            self.ir_dir,
            float(cp.radius),
            float(rp.body_radius),
            float(np.hypot(rp.length, rp.width)) / 2,
            float(self.params.arena.radius),
            out,
        )
        return out

    def light(self) -> F:
        """The two photodiodes' readings of every robot (B, n_robots, 2); compiled."""
        arena = self.params.arena
        out = np.empty((self.b, self.nr, 2))
        _kernels().light_kernel(
            np.ascontiguousarray(self.rxy),
            np.ascontiguousarray(self.rphi),
            self.shelter_xy,
            self.shelter_r,
            self.light_centre.astype(np.float64),
            float(arena.light_border),
            float(arena.light_open),
            out,
        )
        return out

    def _heard(self) -> F:
        """Robot j's message heard by robot i this cycle: the side (0-3) or -1; compiled."""
        rp = self.params.robot
        nr = self.nr
        u = self.rng.random((self.b, nr, nr))
        out = np.empty((self.b, nr, nr))
        _kernels().heard_kernel(
            np.ascontiguousarray(self.rxy),
            np.ascontiguousarray(self.rphi),
            u,
            float(self.params.dt),
            float(rp.link_rate),
            float(rp.link_range_side),
            float(rp.link_range_front),
            out,
        )
        return out


def _kernels() -> ModuleType:
    """``env.society.kernels``, imported on first use: numba costs every process that
    imports ``env`` (every robot of the service) about 60 MB and 0.4 s otherwise."""
    from env.society import kernels

    return kernels


def _wrap(a: F) -> F:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _keep_inside(xy: F, limit: float) -> F:
    r = np.hypot(xy[..., 0], xy[..., 1])
    scale = np.where(r > limit, limit / np.maximum(r, 1e-9), 1.0)
    return xy * scale[..., None]
