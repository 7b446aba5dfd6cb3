"""society_v0 and its parts: sensors against their documented curves, the cockroach
model's rates, the batched simulator's invariants, PettingZoo's checks."""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from env import society_v0
from env.society import sensors
from env.society.params import (
    ArenaParams,
    CockroachParams,
    ShelterParams,
    SocietyParams,
    two_shelters,
)
from env.society.sim import REST, Society
from swarmtree.errors import ConfigError


def robot_at(xy: tuple[float, float], heading: float, **kw: object) -> Society:
    p = society_v0.make_params("dark-bright", 0.1)
    s = Society(p, 0, 1, 1, np.random.default_rng(0), **kw)  # type: ignore[arg-type]
    s.rxy[0, 0] = xy
    s.rphi[0, 0] = heading
    return s


# ------------------------------------------------------------------ sensors


@pytest.mark.parametrize(
    ("d", "wall", "cockroach", "robot"),
    [
        (0.0, 1.0, 0.9, 0.9),
        (35.0, 0.25, 0.0, 0.0),
        (10.0, (6 / 7) ** 2, 0.9 * 0.6**1.5, 0.9 * (2 / 3) ** 1.5),
        (70.0, 0.0, 0.0, 0.0),
        (25.0, (45 / 70) ** 2, 0.0, 0.9 * (1 / 6) ** 1.5),
    ],
)
def test_reading_curves_are_the_documented_formulas(
    d: float, wall: float, cockroach: float, robot: float
) -> None:
    x = np.array([d])
    assert sensors.wall_curve(x)[0] == pytest.approx(wall)
    assert sensors.cockroach_curve(x)[0] == pytest.approx(cockroach)
    assert sensors.robot_curve(x)[0] == pytest.approx(robot)


def test_a_cockroach_reads_low_on_the_top_sensor_and_only_close() -> None:
    """A cockroach straight ahead of the front-left bottom sensor (x = -12 mm)."""
    s = robot_at((0.0, -300.0), np.pi / 2)  # facing +y: robot-frame x is world x
    s.nc = 1
    sensor_x, front = -12.0, -300.0 + 20.5

    def place(gap: float) -> np.ndarray:
        s.cx, s.cy = np.array([[sensor_x]]), np.array([[front + 10.0 + gap]])
        readings: np.ndarray = s.ir()[0, 0]
        return readings

    ir = place(10.0)
    assert ir[0] == pytest.approx(sensors.cockroach_curve(np.array([10.0]))[0], rel=1e-6)
    assert ir[0] - ir[1] > 0.15  # detectable closer than 1.5 cm
    assert ir[3:].max() == 0.0  # nothing on the other sides
    ir = place(20.0)  # seen, but not told from the wall
    assert 0 < ir[0] - ir[1] < 0.15
    assert place(26.0).max() == 0.0  # beyond 2.5 cm: invisible


def test_the_wall_reads_alike_on_top_and_bottom_and_fades_by_7_cm() -> None:
    # facing the wall (+x) with the front 30 mm from it
    s = robot_at((500.0 - 20.5 - 30.0, 0.0), 0.0)
    ir = s.ir()[0, 0]
    assert ir[1] == pytest.approx(sensors.wall_curve(np.array([30.0]))[0], rel=1e-3)
    assert abs(ir[1] - (ir[0] + ir[2]) / 2) < 0.02
    far = robot_at((500.0 - 20.5 - 75.0, 0.0), 0.0)
    assert far.ir()[0, 0].max() == 0.0


def test_the_light_rises_from_a_shelters_centre_to_its_border() -> None:
    arena = ArenaParams()
    dark = arena.shelters[0]
    r = np.array([0.0, 0.5, 0.99]) * dark.radius
    pts = np.stack([dark.x + r, np.zeros(3)], axis=-1)
    light = sensors.light_at(
        pts,
        np.array([[dark.x, dark.y]]),
        np.array([dark.radius]),
        np.array([arena.light_centre_dark]),
        arena.light_border,
        arena.light_open,
    )
    assert light[0] == pytest.approx(0.2)
    assert light[1] == pytest.approx(0.5)  # halfway out, a dark shelter reads bright
    assert light[2] < 0.8 < arena.light_open


def test_robots_hear_each_other_within_the_ellipse_only() -> None:
    p = society_v0.make_params("dark-bright", 0.1)
    s = Society(p, 0, 2, 500, np.random.default_rng(1))
    s.rxy[:, 0] = (0.0, -300.0)
    s.rphi[:] = np.pi / 2
    s.rxy[:, 1] = (100.0, -300.0)  # 10 cm to robot 0's right
    heard = np.array([s._heard() for _ in range(20)])  # (20, B, 2, 2)
    got = heard[:, :, 0, 1]
    assert set(np.unique(got)) <= {-1.0, 1.0}  # heard on the right side, or not
    share = (got >= 0).mean()
    expected = -np.expm1(-7.0 * (1 - 100 / 225) ** 2 * p.dt)  # rate (1 - rho)^2 at 7 Hz
    assert share == pytest.approx(expected, rel=0.1)
    s.rxy[:, 1] = (0.0, -300.0 + 160.0)  # 16 cm ahead: beyond the 15 cm front range
    assert (s._heard()[:, 0, 1] == -1).all()


# --------------------------------------------------------- cockroach model


@pytest.mark.parametrize("kind", ["bright", "dark"])
def test_a_lone_cockroach_leaves_its_shelter_at_theta(kind: str) -> None:
    """The resting bout of a lone cockroach is exponential with rate theta (Table 2.1):
    the censored maximum-likelihood rate over 2,000 individuals within 10%."""
    params = SocietyParams(arena=ArenaParams(shelters=(ShelterParams(0.0, 0.0, kind),)), dt=0.1)
    trials = 2000
    s = Society(params, 1, 0, trials, np.random.default_rng(7))
    s.cx[:], s.cy[:] = 0.0, 0.0
    s.cmode[:] = REST
    s.cshelter[:] = 0
    left_at = np.full(trials, np.nan)
    for k in range(1, 601):
        s.step()
        first = np.isnan(left_at) & (s.cmode[:, 0] != REST)
        left_at[first] = k * params.dt
    events = int((~np.isnan(left_at)).sum())
    exposure = np.nansum(left_at) + np.isnan(left_at).sum() * 60.0
    theta = CockroachParams().theta(kind)
    assert events / exposure == pytest.approx(theta, rel=0.1)


def test_more_neighbours_slow_leaving_as_eq_2_4() -> None:
    """With lambda 4, C 10, f 2, five other residents halve the leaving rate
    (1 + 4 (5/10)^2 = 2); measured over 2 s, while the count barely changes."""
    p = SocietyParams(
        arena=ArenaParams(shelters=(ShelterParams(0.0, 0.0, "bright"),)),
        cockroach=CockroachParams(lam=4.0, capacity=10.0, f=2.0),
        dt=0.1,
    )
    rates = []
    for n, trials in ((1, 6000), (6, 2000)):
        s = Society(p, n, 0, trials, np.random.default_rng(3))
        s.cx[:], s.cy[:] = 0.0, 0.0
        s.cmode[:] = REST
        s.cshelter[:] = 0
        for _ in range(20):
            s.step()
        left = (s.cmode != REST).mean()
        rates.append(-np.log1p(-left) / 2.0)
    theta = p.cockroach.theta_bright
    assert rates[0] == pytest.approx(theta, rel=0.15)
    assert rates[1] == pytest.approx(theta / 2, rel=0.15)


def test_bodies_stay_inside_the_wall_and_sheltered_counts_add_up() -> None:
    p = society_v0.make_params("identical", 0.1)
    s = Society(p, 12, 4, 20, np.random.default_rng(5))
    rng = np.random.default_rng(6)
    for _ in range(600):
        s.step(rng.uniform(-40, 40, (20, 4, 2)))
    assert (np.hypot(s.cx, s.cy) <= 500.0 - 10.0 + 1e-6).all()
    assert (np.hypot(s.rxy[..., 0], s.rxy[..., 1]) <= 500.0 - 18.0 + 1e-6).all()
    c, r = s.occupancy()
    assert (s.sheltered() <= c + r).all()
    assert (s.cshelter[s.cmode != REST] == -1).all()
    assert (s.cshelter[s.cmode == REST] >= 0).all()


def test_cockroaches_aggregate_under_shelters() -> None:
    """A control that the model aggregates at all: after 30 simulated minutes most of a
    group of 16 rests under a shelter, against about 4.5% of the floor the shelters
    cover."""
    p = society_v0.make_params("identical", 0.1)
    s = Society(p, 16, 0, 50, np.random.default_rng(2))
    for _ in range(18000):
        s.step()
    sheltered = s.sheltered().sum(axis=1) / 16
    assert sheltered.mean() > 0.5


def test_a_seed_reproduces_a_batch_bit_for_bit() -> None:
    p = society_v0.make_params("dark-bright", 0.1)
    runs = []
    for _ in range(2):
        s = Society(p, 12, 4, 3, np.random.default_rng(11))
        wheels = np.random.default_rng(12).uniform(-30, 30, (400, 3, 4, 2))
        for w in wheels:
            s.observe()
            s.step(w)
        runs.append((s.cx.copy(), s.cy.copy(), s.rxy.copy(), s.cmode.copy()))
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a, b)


# ------------------------------------------------------------------ the env


def test_pettingzoo_checks_pass() -> None:
    parallel_api_test(society_v0.parallel_env(duration_s=30.0), num_cycles=400)
    api_test(society_v0.env(duration_s=5.0), num_cycles=60)
    parallel_seed_test(lambda: society_v0.parallel_env(duration_s=10.0))


def test_the_env_is_registered() -> None:
    env = (
        pettingzoo.make_parallel(society_v0.ENV_ID)
        if hasattr(pettingzoo, "make_parallel")
        else None
    )
    assert society_v0.ENV_ID in pettingzoo.parallel_registry
    if env is not None:
        assert env.metadata["name"] == "society_v0"


def play(seed: int, steps: int) -> list[np.ndarray]:
    env = society_v0.parallel_env(duration_s=1000.0)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace = []
    for _ in range(steps):
        acts = {a: rng.uniform(-40, 40, 2).astype(np.float32) for a in env.agents}
        obs, *_ = env.step(acts)
        trace.append(np.concatenate([obs[a] for a in env.possible_agents]))
    assert env.sim is not None
    trace.append(env.sim.cxy.ravel())
    return trace


def test_many_steps_are_deterministic_under_a_seed() -> None:
    a, b, c = play(3, 500), play(3, 500), play(4, 500)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[-1], c[-1])


def test_truncation_after_the_duration_and_snapshots_every_minute() -> None:
    env = society_v0.parallel_env(duration_s=180.0, dt=0.5)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, _, terms, truncs, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        steps += 1
        assert all(type(v) is bool for v in terms.values())
    assert steps == 360
    assert all(truncs.values()) and not any(terms.values())
    assert [t for t, _, _ in env.snapshots] == [0.0, 60.0, 120.0, 180.0]
    assert infos["robot_0"]["time_s"] == pytest.approx(180.0)


def test_a_stopped_robot_under_a_shelter_is_a_sheltered_congener() -> None:
    env = society_v0.parallel_env(n_cockroaches=0, n_robots=1)
    env.reset(seed=0)
    assert env.sim is not None
    env.sim.rxy[0, 0] = (env.params.arena.shelters[0].x, 0.0)
    _, _, _, _, infos = env.step({"robot_0": np.zeros(2, np.float32)})
    assert infos["robot_0"]["sheltered"] == [1, 0]
    _, _, _, _, infos = env.step({"robot_0": np.array([10.0, 10.0], np.float32)})
    assert infos["robot_0"]["sheltered"] == [0, 0]
    assert infos["robot_0"]["under"]["robots"] == [1, 0]


def test_the_top_view_is_a_png(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = society_v0.parallel_env(render_mode="rgb_array", trails=True)
    env.reset(seed=0)
    for _ in range(30):
        env.step({a: np.array([17.6, 17.6], np.float32) for a in env.agents})
    img = env.render()
    assert img is not None and img.shape == (400, 400, 3) and img.dtype == np.uint8
    assert (img == np.array([30, 90, 200], np.uint8)).all(axis=-1).sum() > 50  # robots
    path = env.save_png(tmp_path / "top.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    idat = data.index(b"IDAT")
    length = int.from_bytes(data[idat - 4 : idat], "big")
    raw = zlib.decompress(data[idat + 4 : idat + 4 + length])
    assert len(raw) == 400 * (1 + 400 * 3)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"n_robots": 0}, "n_robots"),
        ({"n_cockroaches": -1}, "n_cockroaches"),
        ({"shelters": "three"}, "identical, dark-bright"),
        ({"render_mode": "human"}, "render_mode"),
        ({"dt": 0.0}, "dt"),
        ({"duration_s": 0.0}, "duration_s"),
    ],
)
def test_bad_arguments_are_one_line_config_errors(kwargs: dict[str, object], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        society_v0.parallel_env(**kwargs)


def test_shelters_must_fit_and_kinds_are_checked() -> None:
    with pytest.raises(ConfigError, match="does not fit"):
        ArenaParams(shelters=(ShelterParams(480.0, 0.0),))
    with pytest.raises(ConfigError, match="dark, bright"):
        ShelterParams(0.0, 0.0, "grey")
    assert [s.kind for s in two_shelters("identical")] == ["dark", "dark"]
    assert dataclasses.replace(CockroachParams(), lam=0.0).lam == 0.0
