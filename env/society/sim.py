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
        # Whole-array arithmetic with masks: fancy indexing of subsets and trigonometric
        # functions dominated the cost of a first version (issue 12, speed).
        c = self.params.cockroach
        rng = self.rng
        b, n = self.b, self.nc
        mode = self.cmode
        disc = self.disc_of_xy(self.cx, self.cy)
        u = rng.random((b, n))
        p = z.shape[1]
        # per-individual counts at its shelter (resting) or at the disc it is in
        shelter = self.cshelter
        at = np.where(mode == REST, shelter, disc)
        z_here = np.zeros((b, n), dtype=np.float64)
        for i in range(p):
            z_here = np.where(at == i, z[:, i : i + 1], z_here)
        theta = self.theta[np.maximum(shelter, 0)]
        others = np.maximum(z_here - 1.0, 0.0) / c.capacity
        leave_rate = theta / (1.0 + c.lam * others**c.f)
        join_rate = c.join_rate * np.clip(1.0 - z_here / c.capacity, 0.0, None)
        walking = mode == WALK
        rest = mode == REST
        go = rest & (u < -np.expm1(-leave_rate * dt))
        stop = walking & (disc >= 0) & (self.crefr != disc) & (u < -np.expm1(-join_rate * dt))
        pause = walking & (disc < 0) & (u < -np.expm1(-c.pause_rate * dt))
        unpause = (mode == PAUSE) & (u < -np.expm1(-c.pause_end_rate * dt))
        new_mode = np.where(stop, REST, np.where(pause, PAUSE, mode))
        new_mode = np.where(go | unpause, WALK, new_mode).astype(np.int8)
        self.crefr = np.where(go, shelter, np.where(self.crefr == disc, self.crefr, -1)).astype(
            np.int8
        )
        self.cshelter = np.where(stop, disc, np.where(go, -1, shelter)).astype(np.int8)
        self.cmode = new_mode
        self._walk(new_mode == WALK, dt)

    def _walk(self, moving: NDArray[np.bool_], dt: float) -> None:
        """Move the walking individuals one step.

        Headings are unit vectors turned by small rotations, so that a step needs no
        trigonometric function.
        """
        c = self.params.cockroach
        rng = self.rng
        limit = self.params.arena.radius - c.radius
        hx, hy, wall = self.chx, self.chy, self.cwall
        # off the wall: a correlated random walk (rotation by a small normal angle)
        sd = np.sqrt(2 * c.rotational_diffusion * dt)
        eps = rng.standard_normal(hx.shape) * sd * (moving & ~wall)
        cos_e = 1.0 - eps * eps / 2
        hx, hy = hx * cos_e - hy * eps, hx * eps + hy * cos_e
        norm = np.sqrt(hx * hx + hy * hy)
        hx, hy = hx / norm, hy / norm
        x, y = self.cx, self.cy
        # on the wall: leave it now and then, turning 30-90 degrees inwards from the tangent
        off = np.flatnonzero(
            (wall & moving).ravel() & (rng.random(hx.size) < -np.expm1(-c.wall_leave_rate * dt))
        )
        if off.size:
            px, py = x.ravel()[off], y.ravel()[off]
            r = np.maximum(np.sqrt(px * px + py * py), 1e-9)
            turn = rng.uniform(np.pi / 6, np.pi / 2, off.size)
            ct, st = np.cos(turn), np.sin(turn)
            fx, fy = hx.ravel(), hy.ravel()
            fx[off], fy[off] = fx[off] * ct - px / r * st, fy[off] * ct - py / r * st
            wall = wall.copy()
            wall.ravel()[off] = False
        step = np.where(moving, c.speed * dt, 0.0)
        x, y = x + step * hx, y + step * hy
        r2 = x * x + y * y
        out = r2 > limit * limit
        scale = np.where(out, limit / np.sqrt(np.maximum(r2, 1e-18)), 1.0)
        x, y = x * scale, y * scale
        # follow the wall: the tangent on the side the individual was heading
        follow = (out | wall) & moving
        tx, ty = -y / limit, x / limit
        side = np.where(hx * tx + hy * ty >= 0, 1.0, -1.0)
        self.chx = np.where(follow, side * tx, hx)
        self.chy = np.where(follow, side * ty, hy)
        self.cwall = wall | out
        self.cx, self.cy = x, y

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
        photo = sensors.to_world(self.rxy, self.rphi, np.array([[0.0, 10.0], [0.0, -10.0]]))
        arena = self.params.arena
        out[..., 12:14] = sensors.light_at(
            photo,
            self.shelter_xy,
            self.shelter_r,
            self.light_centre,
            arena.light_border,
            arena.light_open,
        )
        out[..., 14:] = self._heard()
        return out

    def ir(self, mask: NDArray[np.bool_] | None = None) -> F:
        """The 12 IR readings of every robot (B, n_robots, 12).

        Only robots near the wall or near another body are evaluated, and only the
        robot-object pairs close enough to register (a robot sees nothing of a cockroach
        beyond 2.5 cm of its body, nor of the wall beyond 7 cm).
        """
        b, nr, nc = self.b, self.nr, self.nc
        rp, cp = self.params.robot, self.params.cockroach
        rx, ry = self.rxy[..., 0], self.rxy[..., 1]
        ox = np.concatenate([self.cx, rx], axis=1)  # (B, M)
        oy = np.concatenate([self.cy, ry], axis=1)
        m = nc + nr
        radii = np.concatenate([np.full(nc, cp.radius), np.full(nr, rp.body_radius)])
        half_diag = float(np.hypot(rp.length, rp.width)) / 2
        reach = half_diag + radii + np.where(np.arange(m) < nc, 25.0, 30.0)
        dx = ox[:, None, :] - rx[..., None]  # (B, R, M)
        dy = oy[:, None, :] - ry[..., None]
        near = dx * dx + dy * dy < reach * reach
        near[:, np.arange(nr), nc + np.arange(nr)] = False
        wall_reach = self.params.arena.radius - half_diag - 70.0
        near_wall = rx * rx + ry * ry > max(wall_reach, 0.0) ** 2
        if mask is not None:
            near &= mask[..., None]
            near_wall &= mask
        busy = near_wall | near.any(axis=-1)
        out = np.zeros((b * nr, 12))
        rows = np.flatnonzero(busy.ravel())
        if not rows.size:
            return out.reshape(b, nr, 12)
        phi = self.rphi.ravel()[rows]
        xy = self.rxy.reshape(-1, 2)[rows]
        pos = sensors.to_world(xy, phi, self.ir_pos)  # (K, 12, 2)
        dirs = sensors.rotate(phi, self.ir_dir)
        wall_rows = np.flatnonzero(near_wall.ravel()[rows])
        if wall_rows.size:
            out[rows[wall_rows]] = sensors.wall_readings(
                pos[wall_rows], dirs[wall_rows], self.params.arena.radius
            )
        bi, ri, mi = np.nonzero(near)
        if bi.size:
            flat = bi * nr + ri
            slot = np.searchsorted(rows, flat)  # rows is sorted and holds every flat
            centres = np.stack([ox[bi, mi], oy[bi, mi]], axis=-1)[:, None, :]  # (K, 1, 2)
            seen = sensors.pair_readings(pos[slot], dirs[slot], centres, radii[mi], mi < nc)
            # pairs come in row-major order, so each robot's pairs are one run: a
            # reduceat per run is much faster than np.maximum.at
            starts = np.flatnonzero(np.r_[True, flat[1:] != flat[:-1]])
            rows_hit = flat[starts]
            out[rows_hit] = np.maximum(out[rows_hit], np.maximum.reduceat(seen, starts, axis=0))
        return out.reshape(b, nr, 12)

    def _heard(self) -> F:
        """Robot j's message heard by robot i this cycle: the side (0-3) or -1."""
        rp = self.params.robot
        d = self.rxy[:, None, :, :] - self.rxy[:, :, None, :]  # (B, i, j, 2) world
        c, s = np.cos(self.rphi)[..., None], np.sin(self.rphi)[..., None]
        rel = np.stack([d[..., 0] * s - d[..., 1] * c, d[..., 0] * c + d[..., 1] * s], axis=-1)
        p = sensors.link_probability(
            rel, self.params.dt, rp.link_rate, rp.link_range_side, rp.link_range_front
        )
        nr = self.nr
        p[:, np.arange(nr), np.arange(nr)] = 0.0
        got = self.rng.random(p.shape) < p
        return np.where(got, sensors.side_of(rel), -1).astype(np.float64)


def _wrap(a: F) -> F:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _keep_inside(xy: F, limit: float) -> F:
    r = np.hypot(xy[..., 0], xy[..., 1])
    scale = np.where(r > limit, limit / np.maximum(r, 1e-9), 1.0)
    return xy * scale[..., None]
