"""The compiled senses (env.society.kernels) against the numpy reference, bit for bit."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from env.society import reference
from env.society.params import SocietyParams
from env.society.sim import Society
from env.society_v0 import make_params


def crowded(seed: int, trials: int = 300, shelters: str = "dark-bright") -> Society:
    """Trials whose bodies are packed around a point, near a shelter or the wall."""
    params = make_params(shelters, 0.1, dataclasses.replace(SocietyParams(), dt=0.1))
    rng = np.random.default_rng(seed)
    sim = Society(params, 12, 4, trials, rng)
    radius = params.arena.radius
    # a centre per trial: anywhere up to the wall, a third of them on a shelter
    centre = rng.uniform(-1, 1, (trials, 2)) * radius * 0.7
    on_shelter = rng.random(trials) < 0.33
    centre[on_shelter] = sim.shelter_xy[rng.integers(0, 2, on_shelter.sum())]
    spread = rng.choice([15.0, 40.0, 150.0], trials)[:, None, None]
    cxy = centre[:, None, :] + rng.normal(0, 1, (trials, 12, 2)) * spread
    rxy = centre[:, None, :] + rng.normal(0, 1, (trials, 4, 2)) * spread
    # a tenth of the trials at the wall
    wall = rng.random(trials) < 0.1
    ang = rng.uniform(-np.pi, np.pi, (trials, 1))
    edge = np.stack([np.cos(ang), np.sin(ang)], -1)[:, 0, None, :] * (radius - 30.0)
    cxy[wall] += edge[wall] - centre[wall, None, :]
    rxy[wall] += edge[wall] - centre[wall, None, :]
    for xy, limit in ((cxy, radius - 5.0), (rxy, radius - 20.0)):
        r = np.hypot(xy[..., 0], xy[..., 1])
        xy *= np.where(r > limit, limit / np.maximum(r, 1e-9), 1.0)[..., None]
    sim.cx, sim.cy = cxy[..., 0].copy(), cxy[..., 1].copy()
    sim.rxy = rxy
    sim.rphi = rng.uniform(-np.pi, np.pi, (trials, 4))
    return sim


@pytest.mark.parametrize("seed", range(4))
def test_ir_equals_the_numpy_reference_bit_for_bit(seed: int) -> None:
    sim = crowded(seed)
    full = sim.ir()
    ref = reference.ir(sim)
    assert (full > 0).any(axis=-1).mean() > 0.3  # the check sees many readings
    np.testing.assert_array_equal(full, ref)
    mask = np.random.default_rng(seed).random((sim.b, sim.nr)) < 0.5
    np.testing.assert_array_equal(sim.ir(mask), reference.ir(sim, mask))
    assert not sim.ir(mask)[~mask].any()


@pytest.mark.parametrize("shelters", ["dark-bright", "identical"])
def test_light_equals_the_numpy_reference_bit_for_bit(shelters: str) -> None:
    sim = crowded(7, shelters=shelters)
    light = sim.light()
    assert len(np.unique(light)) > 50  # gradients under the shelters, not only open light
    np.testing.assert_array_equal(light, reference.light(sim))


def test_heard_equals_the_numpy_reference_with_the_same_draws() -> None:
    sim = crowded(11)
    twin = copy.deepcopy(sim.rng)
    got = sim._heard()
    sim.rng = twin
    ref = reference.heard(sim)
    assert (got >= 0).sum() > 100  # messages were heard
    np.testing.assert_array_equal(got, ref)


def state(sim: Society) -> list[np.ndarray]:
    return [sim.cx, sim.cy, sim.chx, sim.chy, sim.cmode, sim.cshelter, sim.crefr, sim.cwall,
            sim.rxy, sim.rphi]  # fmt: skip


@pytest.mark.parametrize(("nc", "nr"), [(16, 0), (12, 4)])
def test_cockroaches_move_as_with_the_reference(nc: int, nr: int) -> None:
    """3,000 steps (5 minutes) of 40 trials: every body's state equal to the last bit."""

    def run(numpy_only: bool) -> tuple[list[np.ndarray], int, int]:
        params = make_params("identical", 0.1, dataclasses.replace(SocietyParams(), dt=0.1))
        sim = Society(params, nc, nr, 40, np.random.default_rng(5))
        if numpy_only:
            reference.use_numpy(sim)
        wheels = np.zeros((40, nr, 2))
        rests = walls = 0
        for k in range(3000):
            if nr:  # robots drive in circles, stopping now and then
                wheels[..., 0], wheels[..., 1] = (8.0, 12.0) if k % 400 < 300 else (0.0, 0.0)
            sim.step(wheels)
            rests += int((sim.cmode == 2).sum())
            walls += int(sim.cwall.sum())
        return state(sim), rests, walls

    fast, rests, walls = run(False)
    ref, _, _ = run(True)
    assert rests > 1000 and walls > 1000  # shelters joined and left, walls followed
    for a, b in zip(fast, ref, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_trial_with_the_kernels_acts_as_with_the_reference() -> None:
    """500 steps of 50 mixed trials: the same wheel speeds whichever code senses and moves."""
    from swarmtree.run.insbot import make_controller

    def run(numpy_only: bool) -> list[np.ndarray]:
        params = make_params("dark-bright", 0.1, dataclasses.replace(SocietyParams(), dt=0.1))
        rng = np.random.default_rng(3)
        sim = Society(params, 12, 4, 50, rng)
        if numpy_only:
            reference.use_numpy(sim)
        ctl = make_controller(params, 200, "dark", rng)
        wheels = []
        for _ in range(500):
            obs = sim.observe(ctl.needs_ir().reshape(50, 4)).reshape(200, -1)
            w = ctl.act(obs).reshape(50, 4, 2)
            sim.step(w)
            wheels.append(w)
        return wheels

    fast, ref = run(False), run(True)
    assert any(np.abs(w).sum() > 0 for w in ref)
    for a, b in zip(fast, ref, strict=True):
        np.testing.assert_array_equal(a, b)
