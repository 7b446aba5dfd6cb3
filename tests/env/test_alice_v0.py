"""alice_v0 and its model: PettingZoo's checks, determinism, the sensor curves and
thresholds, the state encodings, the rewards of eqs 3.11-3.12 on constructed
situations, containment, bad arguments."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from env import alice_v0
from env.alice import mazes, sensors, sim, tasks
from env.alice.mazes import MAZES, Maze, inside, wall_distance
from env.alice.params import AliceParams, LightParams, ProximityParams, RobotParams
from env.alice.sim import AliceSim
from env.society.render import write_png
from swarmtree.errors import ConfigError

QUIET = AliceParams(robot=RobotParams(wheel_noise=0.0))
"""No wheel noise: hand-computed situations."""


def lamp_maze(lamp: tuple[float, float], base: str = "rectangle") -> Maze:
    """A maze whose lamp stays (within a millimetre) at ``lamp``."""
    x, y = lamp
    return dataclasses.replace(MAZES[base], light_path=((x, y), (x + 1e-3, y)))


def robot(pose: tuple[float, float, float], maze: Maze | None = None) -> AliceSim:
    s = AliceSim(QUIET, maze or MAZES["rectangle"], 1, np.random.default_rng(0))
    s.place(np.array([pose]))
    return s


# ------------------------------------------------------------ PettingZoo


@pytest.mark.parametrize("task", list(tasks.TASKS))
def test_pettingzoo_checks_pass(task: str) -> None:
    parallel_api_test(alice_v0.parallel_env(task=task, n_robots=3, duration_s=60.0), 200)
    api_test(alice_v0.env(task=task, n_robots=2, duration_s=10.0), num_cycles=60)
    parallel_seed_test(lambda: alice_v0.parallel_env(task=task, n_robots=2, duration_s=10.0))


def test_the_env_is_registered() -> None:
    assert alice_v0.ENV_ID in pettingzoo.parallel_registry


def _run(seed: int, steps: int = 500, task: str = "light-search") -> list[object]:
    env = alice_v0.parallel_env(task=task, n_robots=3)
    obs, _ = env.reset(seed=seed)
    actions = np.random.default_rng(99).integers(0, 3, (steps, 3))
    trace: list[object] = [obs]
    for row in actions:
        obs, rew, _, _, info = env.step({a: int(row[i]) for i, a in enumerate(env.agents)})
        trace.append((obs, rew, [(i["xy"], i["heading"], i["proximity"]) for i in info.values()]))
    return trace


def test_500_steps_are_bit_for_bit_under_a_seed() -> None:
    """parallel_seed_test compares only the first step; this compares 500, and a
    control: another seed differs (the noise is live)."""
    assert _run(5) == _run(5)
    assert _run(5) != _run(6)


def test_truncation_after_the_duration() -> None:
    env = alice_v0.parallel_env(duration_s=1.0)
    env.reset(seed=0)
    for k in range(5):
        _, _, terms, truncs, info = env.step({"robot_0": 1})
        assert not terms["robot_0"]
        assert truncs["robot_0"] == (k == 4)
    assert info["robot_0"]["time_s"] == pytest.approx(1.0)
    assert env.agents == []


# ---------------------------------------------------------------- sensors


def test_the_proximity_curve_is_the_documented_formula() -> None:
    p = ProximityParams()
    d = np.linspace(0.0, 60.0, 121)
    expected = np.floor(255 * (10.0 / (d + 10.0)) ** 2 + 1e-9)
    assert np.array_equal(sensors.proximity_reading(d, p), expected.astype(np.int64))
    assert np.all(np.diff(sensors.proximity_reading(d, p)) <= 0)  # falls with distance
    assert sensors.proximity_reading(np.array([60.5, 1e9]), p).tolist() == [0, 0]
    assert sensors.thresholds(p) == (113, 20)


def test_rays_measure_the_distance_to_the_walls() -> None:
    s = robot((50.0, 150.0, 0.0))  # facing +x in the 400 x 300 box, 50 mm from x = 0
    r = s.sense()
    far = ProximityParams().range + 1  # rays are cut beyond the proximity range
    assert r.distance[0].tolist() == pytest.approx([far, far, far, 50.0 - 11.0])
    s.place(np.array([[370.0, 150.0, 0.0]]))
    d = s.sense().distance[0]
    assert d[0] == pytest.approx(30.0 - 11.0)
    # 45 degrees: from the edge point (370 + 11 cos 45) the wall x = 400 is 1/cos 45 away
    side = (30.0 - 11.0 * math.cos(math.pi / 4)) / math.cos(math.pi / 4)
    assert d[1] == pytest.approx(side) and d[2] == pytest.approx(side)


@pytest.mark.parametrize(
    ("gap", "hit", "front_bit"),
    [(4.5, True, True), (5.5, False, True), (24.0, False, True), (26.0, False, False)],
)
def test_hitting_is_closer_than_half_a_centimetre(gap: float, hit: bool, front_bit: bool) -> None:
    """The front sensor ``gap`` mm from the wall x = 400 (the rear sensor sees nothing)."""
    s = robot((400.0 - 11.0 - gap, 150.0, 0.0))
    r = s.sense()
    assert r.distance[0, 0] == pytest.approx(gap)
    assert bool(r.hit[0]) is hit
    assert bool(r.bits[0, 0]) is front_bit
    assert not r.bits[0, 3]


@pytest.mark.parametrize(
    ("angle", "side"),
    [(0.0, 0), (20.0, 0), (-20.0, 0), (30.0, 1), (90.0, 1), (-30.0, 2), (-90.0, 2), (150.0, 3)],
)
def test_the_brightest_side_is_the_lamps_direction(angle: float, side: int) -> None:
    """The lamp 150 mm from the robot at ``angle`` degrees from its heading."""
    a = math.radians(angle + 30.0)  # the robot faces 30 degrees
    lamp = (200.0 + 150.0 * math.cos(a), 150.0 + 150.0 * math.sin(a))
    s = robot((200.0, 150.0, math.radians(30.0)), lamp_maze(lamp))
    assert int(s.sense().light_state[0]) == side


def test_the_light_reading_is_the_documented_formula() -> None:
    light = LightParams()
    o = np.zeros((1, 4, 2))
    d = np.array([[[1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [-1.0, 0.0]]])
    r = sensors.light_readings(o, d, np.array([[60.0, 0.0]]), light)[0]
    v2 = 60.0**2 + 80.0**2
    assert r[0] == pytest.approx(1e6 * (60.0 / math.sqrt(v2)) / v2 + 1.0)
    assert r[1:].tolist() == pytest.approx([1.0, 1.0, 1.0])  # facing away: ambient only


# ---------------------------------------------------------------- states


def test_fifteen_obstacle_states_with_the_all_blocked_case_dropped() -> None:
    bits = np.array([[(c >> k) & 1 for k in range(4)] for c in range(16)], dtype=bool)
    states = tasks.obstacle_state(bits)
    assert states[:15].tolist() == list(range(15))  # codes 0..14 are their own state
    assert states[15] == 7  # all blocked: read as front + both front sides
    assert set(states.tolist()) == set(range(15))
    assert tasks.TASKS["safe-wandering"].n_states == 15


def test_four_light_states_and_the_sixty_state_product() -> None:
    assert tasks.light_state(np.eye(4)).tolist() == [0, 1, 2, 3]
    o, li = np.meshgrid(np.arange(15), np.arange(4), indexing="ij")
    product = tasks.product_state(o.ravel(), li.ravel())
    assert sorted(product.tolist()) == list(range(60))  # a bijection onto 0..59
    assert (product // 4 == o.ravel()).all() and (product % 4 == li.ravel()).all()
    sizes = {t: alice_v0.parallel_env(task=t).observation_space("robot_0").n for t in tasks.TASKS}
    assert sizes == {"light-attraction": 4, "safe-wandering": 15, "light-search": 60}


def test_the_env_observes_the_task_state() -> None:
    env = alice_v0.parallel_env(task="light-search", maze="cross", n_robots=5)
    obs, info = env.reset(seed=0)
    for a, i in info.items():
        bits = np.array(i["obstacle_bits"], dtype=bool)
        expected = tasks.product_state(tasks.obstacle_state(bits), np.array(i["light_side"]))
        assert int(obs[a]) == int(expected)


# ---------------------------------------------------------------- rewards


@pytest.mark.parametrize(
    ("action", "hit", "blocked", "facing", "r_sw", "r_ls"),
    [
        (0, False, False, True, 1, 3),
        (0, False, False, False, 1, 1),
        (1, False, False, True, 0, 1),
        (2, False, False, False, 0, -1),
        (1, True, False, True, -1, -1),
        (0, True, False, False, -1, -3),
        # a forward move the walls cancelled is no forward move (issue 27)
        (0, False, True, True, 0, 1),
        (0, False, True, False, 0, -1),
        (0, True, True, True, -1, -1),
        (1, False, True, True, 0, 1),
    ],
)
def test_rewards_are_eqs_3_11_and_3_12(
    action: int, hit: bool, blocked: bool, facing: bool, r_sw: int, r_ls: int
) -> None:
    a, h, b = np.array([action]), np.array([hit]), np.array([blocked])
    light = np.array([0 if facing else 3])
    assert tasks.reward_safe_wandering(a, h, b).tolist() == [r_sw]
    assert tasks.reward_light_attraction(light).tolist() == [1 if facing else -1]
    assert tasks.reward_light_search(a, h, b, light).tolist() == [r_ls]


def _one_step(task: str, pose: tuple[float, float, float], lamp: tuple[float, float], action: int):  # type: ignore[no-untyped-def]
    env = alice_v0.parallel_env(task=task, params=QUIET)
    env.maze = lamp_maze(lamp)
    env.reset(seed=0)
    assert env.sim is not None
    env.sim.place(np.array([pose]))
    _, rewards, _, _, info = env.step({"robot_0": action})
    return rewards["robot_0"], info["robot_0"]


def test_rewards_in_constructed_situations() -> None:
    open_ = (200.0, 150.0, 0.0)
    ahead, behind = (390.0, 150.0), (10.0, 150.0)
    # in the open: forward +1, turning 0 (eq. 3.11)
    assert _one_step("safe-wandering", open_, ahead, 0)[0] == 1.0
    assert _one_step("safe-wandering", open_, ahead, 1)[0] == 0.0
    # facing the wall x = 400 from 9 mm: forward ends within 0.5 cm, a hit
    near = (400.0 - 11.0 - 9.0, 150.0, 0.0)
    reward, info = _one_step("safe-wandering", near, ahead, 0)
    assert info["hit"] and reward == -1.0
    # from 17.5 mm the 8 mm step would end 9.5 mm from the wall, inside the 11 mm
    # body: cancelled, and the sensor, 6.5 mm from the wall, reads no hit.  No
    # forward move, so 0 (eq. 3.11's "otherwise"); it earned +1 before issue 27.
    short = (400.0 - 17.5, 150.0, 0.0)
    reward, info = _one_step("safe-wandering", short, ahead, 0)
    assert info["blocked"] and not info["hit"] and reward == 0.0
    assert _one_step("light-search", short, ahead, 0)[0] == 1.0  # 2 * 0 + 1
    # light-attraction: +1 facing the lamp after the action, else -1
    assert _one_step("light-attraction", open_, ahead, 0)[0] == 1.0
    assert _one_step("light-attraction", open_, behind, 0)[0] == -1.0
    # turn-left (0.8 rad) toward a lamp 46 degrees to the left: faces it, r_la = +1
    left = (200.0 + 150.0 * math.cos(0.8), 150.0 + 150.0 * math.sin(0.8))
    assert _one_step("light-attraction", open_, left, 2)[0] == 1.0
    assert _one_step("light-attraction", open_, left, 1)[0] == -1.0
    # light-search, eq. 3.12: every case reached by the robot
    assert _one_step("light-search", open_, ahead, 0)[0] == 3.0
    assert _one_step("light-search", open_, behind, 0)[0] == 1.0
    assert _one_step("light-search", open_, left, 2)[0] == 1.0
    assert _one_step("light-search", open_, behind, 2)[0] == -1.0
    assert _one_step("light-search", near, ahead, 0)[0] == -1.0
    assert _one_step("light-search", near, behind, 0)[0] == -3.0


# ------------------------------------------------------------ containment


def _escapes(name: str, steps: int, seed: int) -> int:
    """Robot-steps (of 20 robots moving at random) ending less than a body radius from
    a wall or outside the maze."""
    maze = MAZES[name]
    s = AliceSim(AliceParams(), maze, 20, np.random.default_rng(seed))
    actions = np.random.default_rng(seed + 1).choice(3, (steps, 20), p=[0.7, 0.15, 0.15])
    bad = 0
    for a in actions:
        s.step(a)
        ok = inside(maze, s.xy) & (wall_distance(maze.walls(), s.xy) >= 11.0 - 1e-9)
        bad += int((~ok).sum())
    return bad


@pytest.mark.parametrize("name", list(MAZES))
def test_no_robot_crosses_a_wall(name: str) -> None:
    assert _escapes(name, 3000, seed=1) == 0


def test_containment_control_without_the_wall_check_robots_escape(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The check above fails when the simulator ignores the walls."""
    monkeypatch.setattr(sim, "inside", lambda maze, xy: np.ones(len(xy), dtype=bool))
    monkeypatch.setattr(sim, "wall_distance", lambda walls, xy: np.full(len(xy), np.inf))
    assert _escapes("h", 600, seed=1) > 0


# ------------------------------------------------------- render, errors


def test_the_top_view_draws_maze_lamp_robots_and_trail(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = alice_v0.parallel_env(task="light-search", n_robots=2, render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    for _ in range(50):
        env.step({"robot_0": 0, "robot_1": 0})
    img = env.render()
    assert img is not None and before is not None
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    colours = {tuple(c) for c in img.reshape(-1, 3).tolist()}
    assert {(60, 60, 60), (240, 190, 0), (30, 90, 200), (200, 60, 40)} <= colours
    assert (150, 180, 235) in colours  # robot 0's trail
    path = write_png(tmp_path / "alice.png", img)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    dark = alice_v0.parallel_env(task="safe-wandering", render_mode="rgb_array")
    dark.reset(seed=0)
    view = dark.render()
    assert view is not None and (240, 190, 0) not in {tuple(c) for c in view.reshape(-1, 3)}


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"task": "wander"}, "unknown task 'wander'; valid: light-attraction"),
        ({"maze": "t"}, "unknown maze 't'; valid: rectangle, cross, h"),
        ({"n_robots": 0}, "n_robots must be an integer >= 1"),
        ({"duration_s": -1.0}, "duration_s must be > 0"),
        ({"render_mode": "human"}, "unknown render_mode 'human'"),
        ({"trail": -1}, "trail must be an integer >= 0"),
    ],
)
def test_bad_arguments_are_one_line_config_errors(kwargs: dict[str, object], needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        alice_v0.parallel_env(**kwargs)
    assert needle in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("build", "needle"),
    [
        (lambda: ProximityParams(hit_distance=30.0), "0 < hit_distance < obstacle_distance"),
        (lambda: RobotParams(radius=0.0), "robot radius must be > 0"),
        (lambda: AliceParams(dt=5.0), "dt must be in (0, 1]"),
        (lambda: AliceParams(dt=0.5), "not less than the body's diameter"),
        (lambda: LightParams(speed=0.0), "light speed must be > 0"),
        (lambda: mazes.get_maze("x"), "unknown maze 'x'"),
    ],
)
def test_bad_parameters_are_one_line_config_errors(build: object, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        build()  # type: ignore[operator]
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_bad_actions_are_refused() -> None:
    env = alice_v0.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="invalid action 3"):
        env.step({"robot_0": 3})
    with pytest.raises(ValueError, match="no action given for robot_0"):
        env.step({})
