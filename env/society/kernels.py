"""Compiled kernels of the robots' senses (numba): one loop per robot instead of numpy calls.

A step of a thousand mixed trials spent most of its time in numpy's per-call overhead
on small arrays (issue 12, speed): the IR sensors against every body within reach,
the photodiodes and the IR link, and the cockroaches' moves.  These kernels compute
exactly what the numpy reference ``env.society.reference`` computes, with the same
operations in the same order, so readings and positions agree to the last bit (tested
in ``tests/env/test_society_kernels.py``); the random draws stay in numpy, in the same
order, and are passed in.

numba compiles each kernel on its first call (a few seconds, cached on disk after
that).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from env.society.sensors import COCKROACH_TOP_FACTOR, CONE_COS

# The sensor models of env.society.sensors, restated for the compiled loop; the
# reference functions there are the documentation and the tests compare against them.
_WALL_RANGE = 70.0
_COCKROACH_RANGE = 25.0
_ROBOT_RANGE = 30.0
_PEAK = 0.9
_CONE_COS = CONE_COS
_TOP_FACTOR = COCKROACH_TOP_FACTOR
_COCKROACH_REACH = 25.0
_ROBOT_REACH = 30.0
_WALL_REACH = 70.0


@njit(cache=True)
def _clip01(v: float) -> float:
    if v < 0.0:
        return 0.0
    if v > 1.0:
        return 1.0
    return v


@njit(cache=True)
def ir_kernel(
    cx: Any,
    cy: Any,
    rxy: Any,
    rphi: Any,
    mask: Any,
    ir_pos: Any,
    ir_dir: Any,
    c_radius: float,
    r_radius: float,
    half_diag: float,
    arena_radius: float,
    out: Any,
) -> None:
    """The 12 IR readings of every robot whose ``mask`` is set into ``out`` (B, R, 12).

    ``out`` must hold zeros; the masked-out robots' rows stay zero.
    """
    b_count, nc = cx.shape
    nr = rxy.shape[1]
    wall_reach = max(arena_radius - half_diag - _WALL_REACH, 0.0)
    wall_reach2 = wall_reach * wall_reach
    c_reach = half_diag + c_radius + _COCKROACH_REACH
    r_reach = half_diag + r_radius + _ROBOT_REACH
    c_reach2 = c_reach * c_reach
    r_reach2 = r_reach * r_reach
    r2_arena = arena_radius**2
    px = np.empty(12)
    py = np.empty(12)
    ux = np.empty(12)
    uy = np.empty(12)
    for b in range(b_count):
        for i in range(nr):
            if not mask[b, i]:
                continue
            x = rxy[b, i, 0]
            y = rxy[b, i, 1]
            near_wall = x * x + y * y > wall_reach2
            any_near = False
            for m in range(nc):
                dx = cx[b, m] - x
                dy = cy[b, m] - y
                if dx * dx + dy * dy < c_reach2:
                    any_near = True
                    break
            if not any_near:
                for j in range(nr):
                    if j == i:
                        continue
                    dx = rxy[b, j, 0] - x
                    dy = rxy[b, j, 1] - y
                    if dx * dx + dy * dy < r_reach2:
                        any_near = True
                        break
            if not (near_wall or any_near):
                continue
            c = math.cos(rphi[b, i])
            s = math.sin(rphi[b, i])
            for k in range(12):
                lx, ly = ir_pos[k, 0], ir_pos[k, 1]
                px[k] = x + (lx * s + ly * c)
                py[k] = y + (-lx * c + ly * s)
                dlx, dly = ir_dir[k, 0], ir_dir[k, 1]
                ux[k] = dlx * s + dly * c
                uy[k] = -dlx * c + dly * s
            if near_wall:
                for k in range(12):
                    pu = px[k] * ux[k] + py[k] * uy[k]
                    pp = px[k] * px[k] + py[k] * py[k]
                    t = -pu + math.sqrt(max(pu * pu - pp + r2_arena, 0.0))
                    w = _clip01(1.0 - max(t, 0.0) / _WALL_RANGE)
                    out[b, i, k] = w * w
            if not any_near:
                continue
            for m in range(nc + nr):
                if m < nc:
                    ox, oy = cx[b, m], cy[b, m]
                    reach2, radius = c_reach2, c_radius
                else:
                    j = m - nc
                    if j == i:
                        continue
                    ox, oy = rxy[b, j, 0], rxy[b, j, 1]
                    reach2, radius = r_reach2, r_radius
                dx = ox - x
                dy = oy - y
                if not dx * dx + dy * dy < reach2:
                    continue
                for k in range(12):
                    qx = ox - px[k]
                    qy = oy - py[k]
                    dist = math.sqrt(qx * qx + qy * qy)
                    cosb = (qx * ux[k] + qy * uy[k]) / max(dist, 1e-9)
                    cone = _clip01((cosb - _CONE_COS) / (1.0 - _CONE_COS))
                    gap = max(dist - radius, 0.0)
                    if m < nc:
                        f = _clip01(1.0 - gap / _COCKROACH_RANGE)
                        v = _PEAK * (f * math.sqrt(f)) * cone
                        if k % 3 == 1:
                            v = v * _TOP_FACTOR
                    else:
                        f = _clip01(1.0 - gap / _ROBOT_RANGE)
                        v = _PEAK * (f * math.sqrt(f)) * cone
                    if v > out[b, i, k]:
                        out[b, i, k] = v


@njit(cache=True)
def light_kernel(
    rxy: Any,
    rphi: Any,
    shelter_xy: Any,
    shelter_r: Any,
    centre_light: Any,
    border_light: float,
    open_light: float,
    out: Any,
) -> None:
    """The two photodiodes' light (B, R, 2) into ``out``: 10 mm ahead and behind."""
    b_count, nr = rphi.shape
    for b in range(b_count):
        for i in range(nr):
            c = math.cos(rphi[b, i])
            s = math.sin(rphi[b, i])
            for k in range(2):
                ly = 10.0 if k == 0 else -10.0
                # to_world of (0, ly): the local x term is 0 * s and 0 * c
                x = rxy[b, i, 0] + (0.0 * s + ly * c)
                y = rxy[b, i, 1] + (-0.0 * c + ly * s)
                light = open_light
                for q in range(shelter_r.shape[0]):
                    r = math.hypot(x - shelter_xy[q, 0], y - shelter_xy[q, 1])
                    under = centre_light[q] + (border_light - centre_light[q]) * r / shelter_r[q]
                    if r < shelter_r[q]:
                        light = min(light, under)
                out[b, i, k] = light


@njit(cache=True)
def heard_kernel(
    rxy: Any,
    rphi: Any,
    u: Any,
    dt: float,
    rate: float,
    side: float,
    front: float,
    out: Any,
) -> None:
    """Robot j's message heard by robot i (B, R, R): its side (0-3) or -1.

    ``u`` (B, R, R) are the uniform draws deciding each pair's delivery.
    """
    b_count, nr = rphi.shape
    quarter = np.pi / 2
    for b in range(b_count):
        for i in range(nr):
            c = math.cos(rphi[b, i])
            s = math.sin(rphi[b, i])
            for j in range(nr):
                if j == i:
                    out[b, i, j] = -1.0
                    continue
                dx = rxy[b, j, 0] - rxy[b, i, 0]
                dy = rxy[b, j, 1] - rxy[b, i, 1]
                relx = dx * s - dy * c
                rely = dx * c + dy * s
                rho = math.sqrt((relx / side) ** 2 + (rely / front) ** 2)
                hz = rate * _clip01(1.0 - rho) ** 2
                p = 1.0 - math.exp(-hz * dt)
                if u[b, i, j] < p:
                    out[b, i, j] = float(int(np.rint(math.atan2(relx, rely) / quarter)) % 4)
                else:
                    out[b, i, j] = -1.0


@njit(cache=True)
def _disc(x: float, y: float, shelter_xy: Any, shelter_r: Any) -> int:
    """The shelter whose disc holds (x, y), or -1 (the last one wins where they overlap)."""
    at = -1
    for q in range(shelter_r.shape[0]):
        dx = x - shelter_xy[q, 0]
        dy = y - shelter_xy[q, 1]
        if dx * dx + dy * dy < shelter_r[q] * shelter_r[q]:
            at = q
    return at


@njit(cache=True)
def cockroach_modes_kernel(
    cx: Any,
    cy: Any,
    mode: Any,
    shelter: Any,
    refr: Any,
    z: Any,
    u: Any,
    theta: Any,
    shelter_xy: Any,
    shelter_r: Any,
    lam: float,
    f: float,
    capacity: float,
    join_rate: float,
    pause_rate: float,
    pause_end_rate: float,
    dt: float,
) -> None:
    """Eqs 2.1-2.4 for one step, in place: walk, pause or rest, join and leave shelters.

    ``z`` (B, P) are the sheltered individuals per shelter, ``u`` (B, n) one uniform draw
    per cockroach (``env.society.sim.Society._move_cockroaches``).
    """
    b_count, n = cx.shape
    p_pause = -math.expm1(-pause_rate * dt)
    p_unpause = -math.expm1(-pause_end_rate * dt)
    for b in range(b_count):
        for k in range(n):
            disc = _disc(cx[b, k], cy[b, k], shelter_xy, shelter_r)
            m = mode[b, k]
            here = shelter[b, k]
            at = here if m == 2 else disc
            z_here = float(z[b, at]) if at >= 0 else 0.0
            ur = u[b, k]
            if m == 2:
                others = max(z_here - 1.0, 0.0) / capacity
                rate = theta[max(here, 0)] / (1.0 + lam * others**f)
                if ur < -math.expm1(-rate * dt):  # leaves its shelter
                    mode[b, k] = 0
                    refr[b, k] = here
                    shelter[b, k] = -1
                    continue
            elif m == 0:
                if disc >= 0:
                    rate = join_rate * max(1.0 - z_here / capacity, 0.0)
                    if refr[b, k] != disc and ur < -math.expm1(-rate * dt):
                        mode[b, k] = 2
                        shelter[b, k] = disc
                elif ur < p_pause:
                    mode[b, k] = 1
            elif ur < p_unpause:
                mode[b, k] = 0
            if refr[b, k] != disc:
                refr[b, k] = -1


@njit(cache=True)
def cockroach_walk_kernel(
    cx: Any,
    cy: Any,
    hx: Any,
    hy: Any,
    wall: Any,
    mode: Any,
    eps: Any,
    off: Any,
    turn: Any,
    step: float,
    limit: float,
) -> None:
    """Move the walking cockroaches one step, in place (``env.society.reference.walk``).

    ``eps`` (B, n) are the heading's rotations (already scaled; ignored on the wall and
    at rest), ``off`` (B, n) who leaves the wall this step and ``turn`` their turns
    inwards, in row-major order.
    """
    b_count, n = cx.shape
    t = 0
    for b in range(b_count):
        for k in range(n):
            moving = mode[b, k] == 0
            e = eps[b, k] if moving and not wall[b, k] else 0.0
            cos_e = 1.0 - e * e / 2
            x0, y0 = hx[b, k], hy[b, k]
            nx = x0 * cos_e - y0 * e
            ny = x0 * e + y0 * cos_e
            norm = math.sqrt(nx * nx + ny * ny)
            nx, ny = nx / norm, ny / norm
            x, y = cx[b, k], cy[b, k]
            on_wall = wall[b, k]
            if off[b, k]:
                r = max(math.sqrt(x * x + y * y), 1e-9)
                ct, st = math.cos(turn[t]), math.sin(turn[t])
                t += 1
                nx, ny = nx * ct - x / r * st, ny * ct - y / r * st
                on_wall = False
            if moving:
                x, y = x + step * nx, y + step * ny
            else:
                x, y = x + 0.0 * nx, y + 0.0 * ny
            r2 = x * x + y * y
            out = r2 > limit * limit
            if out:
                scale = limit / math.sqrt(max(r2, 1e-18))
                x, y = x * scale, y * scale
            else:
                x, y = x * 1.0, y * 1.0
            if (out or on_wall) and moving:
                tx, ty = -y / limit, x / limit
                side = 1.0 if nx * tx + ny * ty >= 0 else -1.0
                nx, ny = side * tx, side * ty
            hx[b, k], hy[b, k] = nx, ny
            wall[b, k] = on_wall or out
            cx[b, k], cy[b, k] = x, y
