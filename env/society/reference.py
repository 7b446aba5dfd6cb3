"""The mixed society's numpy reference: what the compiled kernels must equal, bit for bit.

``env.society.sim.Society`` senses and moves its bodies with the compiled loops of
``env.society.kernels``; the functions here are the same model written as whole-array
numpy on top of ``env.society.sensors``, kept as its readable statement and as the
reference the kernels are tested against (``tests/env/test_society_kernels.py``).  Each
takes a ``Society`` and draws from its ``rng`` in the same order as the kernels' callers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from env.society import sensors
from env.society.sim import PAUSE, REST, WALK, Society

F = NDArray[np.float64]


def move_cockroaches(sim: Society, z: NDArray[np.int64], dt: float) -> None:
    """``Society._move_cockroaches``: eqs 2.1-2.4, then ``walk``."""
    c = sim.params.cockroach
    rng = sim.rng
    b, n = sim.b, sim.nc
    mode = sim.cmode
    disc = sim.disc_of_xy(sim.cx, sim.cy)
    u = rng.random((b, n))
    p = z.shape[1]
    # per-individual counts at its shelter (resting) or at the disc it is in
    shelter = sim.cshelter
    at = np.where(mode == REST, shelter, disc)
    z_here = np.zeros((b, n), dtype=np.float64)
    for i in range(p):
        z_here = np.where(at == i, z[:, i : i + 1], z_here)
    theta = sim.theta[np.maximum(shelter, 0)]
    others = np.maximum(z_here - 1.0, 0.0) / c.capacity
    leave_rate = theta / (1.0 + c.lam * others**c.f)
    join_rate = c.join_rate * np.clip(1.0 - z_here / c.capacity, 0.0, None)
    walking = mode == WALK
    rest = mode == REST
    go = rest & (u < -np.expm1(-leave_rate * dt))
    stop = walking & (disc >= 0) & (sim.crefr != disc) & (u < -np.expm1(-join_rate * dt))
    pause = walking & (disc < 0) & (u < -np.expm1(-c.pause_rate * dt))
    unpause = (mode == PAUSE) & (u < -np.expm1(-c.pause_end_rate * dt))
    new_mode = np.where(stop, REST, np.where(pause, PAUSE, mode))
    new_mode = np.where(go | unpause, WALK, new_mode).astype(np.int8)
    sim.crefr = np.where(go, shelter, np.where(sim.crefr == disc, sim.crefr, -1)).astype(np.int8)
    sim.cshelter = np.where(stop, disc, np.where(go, -1, shelter)).astype(np.int8)
    sim.cmode = new_mode
    walk(sim, new_mode == WALK, dt)


def walk(sim: Society, moving: NDArray[np.bool_], dt: float) -> None:
    """Move the walking individuals one step.

    Headings are unit vectors turned by small rotations, so that a step needs no
    trigonometric function.
    """
    c = sim.params.cockroach
    rng = sim.rng
    limit = sim.params.arena.radius - c.radius
    hx, hy, wall = sim.chx, sim.chy, sim.cwall
    # off the wall: a correlated random walk (rotation by a small normal angle)
    sd = np.sqrt(2 * c.rotational_diffusion * dt)
    eps = rng.standard_normal(hx.shape) * sd * (moving & ~wall)
    cos_e = 1.0 - eps * eps / 2
    hx, hy = hx * cos_e - hy * eps, hx * eps + hy * cos_e
    norm = np.sqrt(hx * hx + hy * hy)
    hx, hy = hx / norm, hy / norm
    x, y = sim.cx, sim.cy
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
    sim.chx = np.where(follow, side * tx, hx)
    sim.chy = np.where(follow, side * ty, hy)
    sim.cwall = wall | out
    sim.cx, sim.cy = x, y


def light(sim: Society) -> F:
    """``Society.light``: ``sensors.light_at`` at the photodiodes."""
    photo = sensors.to_world(sim.rxy, sim.rphi, np.array([[0.0, 10.0], [0.0, -10.0]]))
    arena = sim.params.arena
    return sensors.light_at(
        photo,
        sim.shelter_xy,
        sim.shelter_r,
        sim.light_centre,
        arena.light_border,
        arena.light_open,
    )


def ir(sim: Society, mask: NDArray[np.bool_] | None = None) -> F:
    """``Society.ir``, built from ``env.society.sensors``.

    Only robots near the wall or near another body are evaluated, and only the
    robot-object pairs close enough to register (a robot sees nothing of a cockroach
    beyond 2.5 cm of its body, nor of the wall beyond 7 cm).
    """
    b, nr, nc = sim.b, sim.nr, sim.nc
    rp, cp = sim.params.robot, sim.params.cockroach
    rx, ry = sim.rxy[..., 0], sim.rxy[..., 1]
    ox = np.concatenate([sim.cx, rx], axis=1)  # (B, M)
    oy = np.concatenate([sim.cy, ry], axis=1)
    m = nc + nr
    radii = np.concatenate([np.full(nc, cp.radius), np.full(nr, rp.body_radius)])
    half_diag = float(np.hypot(rp.length, rp.width)) / 2
    reach = half_diag + radii + np.where(np.arange(m) < nc, 25.0, 30.0)
    dx = ox[:, None, :] - rx[..., None]  # (B, R, M)
    dy = oy[:, None, :] - ry[..., None]
    near = dx * dx + dy * dy < reach * reach
    near[:, np.arange(nr), nc + np.arange(nr)] = False
    wall_reach = sim.params.arena.radius - half_diag - 70.0
    near_wall = rx * rx + ry * ry > max(wall_reach, 0.0) ** 2
    if mask is not None:
        near &= mask[..., None]
        near_wall &= mask
    busy = near_wall | near.any(axis=-1)
    out = np.zeros((b * nr, 12))
    rows = np.flatnonzero(busy.ravel())
    if not rows.size:
        return out.reshape(b, nr, 12)
    phi = sim.rphi.ravel()[rows]
    xy = sim.rxy.reshape(-1, 2)[rows]
    pos = sensors.to_world(xy, phi, sim.ir_pos)  # (K, 12, 2)
    dirs = sensors.rotate(phi, sim.ir_dir)
    wall_rows = np.flatnonzero(near_wall.ravel()[rows])
    if wall_rows.size:
        out[rows[wall_rows]] = sensors.wall_readings(
            pos[wall_rows], dirs[wall_rows], sim.params.arena.radius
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


def heard(sim: Society) -> F:
    """``Society._heard`` (the same draw from ``rng``)."""
    rp = sim.params.robot
    d = sim.rxy[:, None, :, :] - sim.rxy[:, :, None, :]  # (B, i, j, 2) world
    c, s = np.cos(sim.rphi)[..., None], np.sin(sim.rphi)[..., None]
    rel = np.stack([d[..., 0] * s - d[..., 1] * c, d[..., 0] * c + d[..., 1] * s], axis=-1)
    p = sensors.link_probability(
        rel, sim.params.dt, rp.link_rate, rp.link_range_side, rp.link_range_front
    )
    nr = sim.nr
    p[:, np.arange(nr), np.arange(nr)] = 0.0
    got = sim.rng.random(p.shape) < p
    return np.where(got, sensors.side_of(rel), -1).astype(np.float64)


def use_numpy(sim: Society) -> None:
    """Make ``sim`` sense and move its cockroaches with these functions instead of the
    compiled kernels (the tests' reference and the benchmark's anchor)."""
    import functools

    sim.ir = functools.partial(ir, sim)  # type: ignore[method-assign]
    sim.light = functools.partial(light, sim)  # type: ignore[method-assign]
    sim._heard = functools.partial(heard, sim)  # type: ignore[method-assign]
    sim._move_cockroaches = functools.partial(move_cockroaches, sim)  # type: ignore[method-assign]
