"""football_v1: PettingZoo's checks, v0 as a special case, and table tests of the team rules."""

from __future__ import annotations

import collections
import functools
import itertools
import types
from typing import Any

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
)
from pettingzoo.utils import parallel_to_aec

from env import football_v0, football_v1
from env.football import render, rules, team
from env.football.game import REWARD_PRESETS
from env.football.rules import DOWN, FREE, LEFT, LEFT_GOAL, NO_GOAL, PICK, PUT, RIGHT, UP, State
from env.football.team import PASS, TeamConfig, make_layout
from swarmtree.errors import ConfigError

CONFIGS: dict[str, dict[str, Any]] = {
    "1v1": {"team_size": (1, 1)},
    "2v2": {"team_size": (2, 2)},
    "3v3": {"team_size": (3, 3)},
    "mixed": {
        "team_size": (2, 3),
        "scripted": {"blue_1": "midfielder", "red_0": "intelligent", "red_2": "static"},
    },
}


def make(name: str, **kwargs: Any) -> football_v1.FootballTeamEnv:
    return football_v1.parallel_env(**CONFIGS[name], **kwargs)


def set_state(env: football_v1.FootballTeamEnv, players: Any, ball: Any, holder: int) -> None:
    env.state = State(tuple(players), ball, holder)


# ---------------------------------------------------------------- PettingZoo's checks


@pytest.mark.parametrize("name", CONFIGS)
def test_api(name: str) -> None:
    api_test(football_v1.env(**CONFIGS[name]), num_cycles=1000)
    api_test(football_v1.raw_env(**CONFIGS[name], order="fixed"), num_cycles=200)


@pytest.mark.parametrize("name", CONFIGS)
def test_parallel_api(name: str) -> None:
    parallel_api_test(make(name), num_cycles=1000)


@pytest.mark.parametrize("name", CONFIGS)
def test_seed(name: str) -> None:
    seed_test(functools.partial(football_v1.env, **CONFIGS[name]), num_cycles=500)
    parallel_seed_test(functools.partial(football_v1.parallel_env, **CONFIGS[name]))


def _seeded_module(name: str, seed: int) -> types.SimpleNamespace:
    """Constructors whose envs are seeded once: max_cycles_test resets without a seed, and
    an unseeded game could score inside its 4 cycles."""

    def par(**kwargs: Any) -> football_v1.FootballTeamEnv:
        env = make(name, **kwargs)
        env.reset(seed=seed)
        return env

    def aec(**kwargs: Any) -> Any:
        return parallel_to_aec(par(**kwargs))

    return types.SimpleNamespace(parallel_env=par, env=aec)


@pytest.mark.parametrize("name", CONFIGS)
def test_max_cycles(name: str) -> None:
    max_cycles_test(_seeded_module(name, seed=1))


@pytest.mark.parametrize("name", CONFIGS)
def test_render(name: str) -> None:
    render_test(functools.partial(football_v1.env, **CONFIGS[name]))


def test_rgb_frame_has_team_colours() -> None:
    env = make("2v2", render_mode="rgb_array", field=(9, 7))
    env.reset(seed=0)
    set_state(env, ((1, 1), (2, 1), (3, 1), (4, 1)), (9, 7), FREE)
    image = env.render()
    assert isinstance(image, np.ndarray)
    assert image.dtype == np.uint8 and image.shape == (9 * 24, 11 * 24, 3)
    centre = 24 * 7 + 12  # the row of cells y = 1; x = k has its centre at 24 k + 12
    colours = [tuple(image[centre, 24 * x + 12]) for x in (1, 2, 3, 4)]
    assert colours == [render.TEAM_COLORS[0]] * 2 + [render.TEAM_COLORS[1]] * 2


def test_registered_with_pettingzoo() -> None:
    par = pettingzoo.make("parallel", football_v1.ENV_ID, team_size=(1, 2))
    aec = pettingzoo.make("aec", football_v1.ENV_ID)
    assert football_v1.ENV_ID == "swarmtree/football-v1"
    assert isinstance(par, football_v1.FootballTeamEnv)
    assert par.possible_agents == ["blue_0", "red_0", "red_1"]
    assert isinstance(aec, pettingzoo.AECEnv)


def test_public_constants() -> None:
    env = football_v1.parallel_env()
    assert football_v1.N_ACTIONS == 7 and football_v1.PASS == 6
    assert env.action_names == ("Left", "Right", "Up", "Down", "Pick", "Put", "Pass")
    assert env.possible_agents == ["blue_0", "blue_1", "red_0", "red_1"]
    assert all(env.action_space(a).n == 7 for a in env.possible_agents)


# ---------------------------------------------------------------- determinism


def _trajectory(name: str, seed: int, steps: int = 600, **kwargs: Any) -> list[Any]:
    env = make(name, max_cycles=60, **kwargs)
    n = len(env.possible_agents)
    actions = np.random.default_rng(99).integers(7, size=(steps, n))
    obs, _ = env.reset(seed=seed)
    out: list[Any] = [{a: o.tolist() for a, o in obs.items()}]
    for row in actions:
        if not env.agents:
            obs, _ = env.reset()
            out.append(("reset", {a: o.tolist() for a, o in obs.items()}))
        step = env.step(dict(zip(env.agents, row.tolist(), strict=True)))
        obs, rewards, terms, truncs, infos = step
        out.append(({a: o.tolist() for a, o in obs.items()}, rewards, terms, truncs, infos))
    return out


@pytest.mark.parametrize("name", CONFIGS)
def test_same_seed_same_trajectory_for_600_steps(name: str) -> None:
    """parallel_seed_test compares one step only; this runs 600 across resets."""
    first = _trajectory(name, 7)
    assert first == _trajectory(name, 7)
    assert first != _trajectory(name, 8)
    assert (
        sum(1 for s in first if isinstance(s, tuple) and s[0] == "reset") >= 9
    )  # several episodes covered


# ---------------------------------------------------------------- v0 as a special case

V0_CASES = [
    ("static", ("static", "static")),
    ("offender", ("offender", "offender")),
    ("midfielder", ("midfielder", "midfielder")),
    ("intelligent", ("intelligent_v0",)),
    (("static", "midfielder"), ("static", "midfielder")),
]
V0_IDS = ["static", "offender", "midfielder", "intelligent", "mixed"]
# Uniform actions, and actions that pick and run left (or right) more often, so that
# the learner also scores, in both goals.
ACTION_PROBS = [None, [0.3, 0.15, 0.1, 0.1, 0.3, 0.05], [0.15, 0.3, 0.1, 0.1, 0.3, 0.05]]


def _v1_for_v0(kinds: tuple[str, ...], **kwargs: Any) -> football_v1.FootballTeamEnv:
    scripted = {f"red_{i}": kind for i, kind in enumerate(kinds)}
    return football_v1.parallel_env(
        team_size=(1, len(kinds)), scripted=scripted, order="fixed", **kwargs
    )


@pytest.mark.parametrize("preset", ["ch4", "ch5"])
@pytest.mark.parametrize(("v0_opponents", "v1_kinds"), V0_CASES, ids=V0_IDS)
def test_one_learner_against_scripted_reds_is_v0(
    v0_opponents: Any, v1_kinds: tuple[str, ...], preset: str
) -> None:
    """Same seeds, same actions: v0's states, observations, rewards and ends, step for step.

    The holder code is the one difference: v1 says 3 (an opponent) where v0 says 2
    (another player); the learner has no teammate, so v1 never says 2 here.
    """
    outcomes: collections.Counter[str] = collections.Counter()
    # A clumsier intelligent opponent too, so that the learner scores against it.
    errors = (0.4, 0.9) if v1_kinds == ("intelligent_v0",) else (0.4,)
    for seed, probs, error in itertools.product(range(3), ACTION_PROBS, errors):
        kwargs = {"reward_preset": preset, "max_cycles": 80, "intelligent_error": error}
        v0 = football_v0.parallel_env(opponents=v0_opponents, **kwargs)
        v1 = _v1_for_v0(v1_kinds, **kwargs)
        assert v1.possible_agents == ["blue_0"]
        assert v1.feature_names("blue_0") == v0.feature_names
        obs0, _ = v0.reset(seed=seed)
        obs1, _ = v1.reset(seed=seed)
        actions = np.random.default_rng(1000 + seed).choice(6, size=2000, p=probs)
        for action in actions.tolist():
            if not v0.agents:
                assert not v1.agents
                obs0, _ = v0.reset()
                obs1, _ = v1.reset()
                outcomes["episodes"] += 1
            assert v1.state == v0.game.state
            seen = obs1["blue_0"].copy()
            assert seen[4] != 2
            seen[4] = 2 if seen[4] == 3 else seen[4]
            assert seen.tolist() == obs0["player_0"].tolist()
            obs0, rew0, term0, trunc0, info0 = v0.step({"player_0": action})
            obs1, rew1, term1, trunc1, info1 = v1.step({"blue_0": action})
            assert rew1["blue_0"] == rew0["player_0"]
            assert term1["blue_0"] is term0["player_0"]
            assert trunc1["blue_0"] is trunc0["player_0"]
            i0, i1 = info0["player_0"], info1["blue_0"]
            assert (i1["goal"], i1["cycles"]) == (i0["goal"], i0["cycles"])
            if i0["goal"]:
                learner = i0["scorer"] == "player_0"
                assert i1["scorer"] == ("blue_0" if learner else f"red_{i0['scorer'][-1]}")
                outcomes[f"{'learner' if learner else 'opponent'}_{i0['goal']}"] += 1
        assert v1.state == v0.game.state
        assert v1.np_random.random() == v0.game.np_random.random()  # the same draws
    assert outcomes["episodes"] >= 100
    assert outcomes["learner_left"] > 0 and outcomes["learner_right"] > 0
    if v1_kinds == ("intelligent_v0",):
        assert outcomes["opponent_left"] > 0 and outcomes["opponent_right"] > 0


@pytest.mark.parametrize(("v0_opponents", "v1_kinds"), V0_CASES, ids=V0_IDS)
def test_v0_special_case_renders_as_v0(v0_opponents: Any, v1_kinds: tuple[str, ...]) -> None:
    v0 = football_v0.parallel_env(opponents=v0_opponents, render_mode="ansi")
    v1 = _v1_for_v0(v1_kinds, render_mode="ansi")
    v0.reset(seed=5)
    v1.reset(seed=5)
    assert v1.render() == v0.render()
    v0.render_mode = v1.render_mode = "rgb_array"
    assert np.array_equal(v1.render(), v0.render())


def test_team_aware_intelligent_is_not_v0s() -> None:
    """The team-aware red heads for the right goal, v0's for the left one."""
    for kind, move in (("intelligent", RIGHT), ("intelligent_v0", LEFT)):
        layout = make_layout((1, 1), [None, kind], (7, 5))
        state = State(((6, 1), (4, 3)), (4, 3), 1)
        assert team.scripted_distribution(kind, state, 1, layout, 0.0) == ((move, 1.0),)


# ---------------------------------------------------------------- moves and passes


def test_moves_are_v0s_on_v0s_field() -> None:
    """Brute force: every non-Pass action from many states, against ``rules.apply_action``."""
    layout = make_layout((2, 1), [None, None, None], (7, 5))
    rng = np.random.default_rng(0)
    for _ in range(400):
        state = rules.sample_start(1, ("midfielder", "midfielder"), rng)
        holder = int(rng.integers(-1, 3))
        if holder != FREE:
            state = state._replace(ball=state.players[holder], holder=holder)
        for player, action in itertools.product(range(3), range(6)):
            expected = rules.apply_action(state, player, action)
            assert team.apply_action(state, player, action, layout) == expected


def test_every_action_keeps_players_on_distinct_field_cells() -> None:
    config = TeamConfig(team_size=(4, 4), field=(9, 7))
    layout = config.layout
    rng = np.random.default_rng(1)
    for _ in range(200):
        state = team.sample_start(layout, rng)
        for _ in range(20):
            player, action = int(rng.integers(8)), int(rng.integers(team.STAY + 1))
            new, goal = team.apply_action(state, player, action, layout)
            assert len(set(new.players)) == 8
            assert all(cell in layout.cells for cell in new.players)
            if new.holder != FREE:
                assert new.ball == new.players[new.holder]
            if goal:
                assert new.ball in layout.goals and state.holder == player
                break
            state = new


# (name, players of a 3v3 game (blue 0-2, red 3-5), passer, holder, expected receiver)
PASS_TABLE = [
    (
        "nearest teammate on the row and column",
        ((2, 3), (5, 3), (2, 5), (7, 1), (6, 5), (1, 1)),
        0,
        0,
        2,
    ),
    (
        "a teammate off the lines is ignored",
        ((2, 3), (3, 4), (6, 3), (7, 1), (7, 5), (1, 1)),
        0,
        0,
        2,
    ),
    ("adjacent", ((2, 3), (3, 3), (6, 1), (7, 1), (7, 5), (1, 1)), 0, 0, 1),
    ("tie goes to the lower index", ((2, 3), (4, 3), (2, 1), (7, 1), (7, 5), (1, 5)), 0, 0, 1),
    ("tie, the other way round", ((2, 3), (2, 5), (4, 3), (7, 1), (7, 5), (1, 1)), 0, 0, 1),
    ("an opponent between blocks", ((2, 3), (5, 3), (6, 1), (4, 3), (7, 5), (1, 1)), 0, 0, FREE),
    (
        "the nearest is blocked: no pass, though a farther one is clear",
        ((2, 2), (4, 2), (2, 5), (3, 2), (7, 5), (1, 1)),
        0,
        0,
        FREE,
    ),
    (
        "an opponent beyond the receiver does not block",
        ((2, 3), (4, 3), (6, 1), (6, 3), (7, 5), (1, 1)),
        0,
        0,
        1,
    ),
    ("no teammate on a line", ((2, 3), (3, 4), (6, 1), (7, 1), (7, 5), (1, 1)), 0, 0, FREE),
    ("not the holder: nothing", ((2, 3), (4, 3), (6, 1), (7, 1), (7, 5), (1, 1)), 0, 1, FREE),
    ("a free ball: nothing", ((2, 3), (4, 3), (6, 1), (7, 1), (7, 5), (1, 1)), 0, FREE, FREE),
    ("red passes to red", ((1, 1), (1, 2), (6, 1), (3, 4), (3, 1), (5, 4)), 3, 3, 5),
]


@pytest.mark.parametrize(
    ("players", "passer", "holder", "receiver"),
    [row[1:] for row in PASS_TABLE],
    ids=[row[0] for row in PASS_TABLE],
)
def test_pass(players: Any, passer: int, holder: int, receiver: int) -> None:
    layout = make_layout((3, 3), [None] * 6, (7, 5))
    ball = players[holder] if holder != FREE else (4, 5)
    state = State(players, ball, holder)
    new, goal = team.apply_action(state, passer, PASS, layout)
    assert goal == NO_GOAL
    if receiver == FREE:
        assert new == state
    else:  # the teammate holds the ball, on its cell
        assert new == State(players, players[receiver], receiver)


def test_a_pass_is_reported_and_the_receiver_plays_on() -> None:
    env = make("2v2", order="fixed")
    env.reset(seed=0)
    set_state(env, ((4, 3), (1, 3), (6, 1), (6, 5)), (4, 3), 0)
    _, rewards, terms, _, infos = env.step({"blue_0": PASS, "blue_1": LEFT, "red_0": 0, "red_1": 0})
    # blue_0 passes to blue_1, which then carries the ball into the left goal.
    assert infos["red_0"]["passes"] == [("blue_0", "blue_1")]
    assert infos["red_0"]["goal"] == "left" and infos["red_0"]["scorer"] == "blue_1"
    assert rewards == {"blue_0": 1.0, "blue_1": 1.0, "red_0": -0.01, "red_1": -0.01}
    assert all(terms.values()) and env.agents == []


def test_a_pass_leaves_the_receiver_holding() -> None:
    env = make("2v2", order="fixed")
    env.reset(seed=0)
    set_state(env, ((4, 3), (4, 1), (6, 1), (6, 5)), (4, 3), 0)
    obs, *_, infos = env.step({"blue_0": PASS, "blue_1": PICK, "red_0": 2, "red_1": 3})
    assert env.state is not None and env.state.holder == 1
    assert obs["blue_1"][2:5].tolist() == [4, 1, team.HOLDER_SELF]
    assert obs["blue_0"][4] == team.HOLDER_MATE and obs["red_0"][4] == team.HOLDER_OPPONENT
    assert infos["blue_0"]["passes"] == [("blue_0", "blue_1")]


def test_pass_without_the_ball_reports_nothing() -> None:
    env = make("2v2", order="fixed")
    env.reset(seed=0)
    set_state(env, ((4, 3), (4, 1), (6, 1), (6, 5)), (2, 2), FREE)
    before = env.state
    *_, infos = env.step(dict.fromkeys(env.agents, PASS))
    assert env.state == before
    assert all(info["passes"] == [] for info in infos.values())


# ---------------------------------------------------------------- resolution order


def _contested(order: str, seed: int, n: int = 300) -> list[bool]:
    """blue_0 at (3, 3) and red_0 at (5, 3) both move into (4, 3): who gets it, step by step."""
    env = make("1v1", order=order, max_cycles=10_000)
    env.reset(seed=seed)
    blue_first = []
    for _ in range(n):
        set_state(env, ((3, 3), (5, 3)), (1, 1), FREE)
        env.step({"blue_0": RIGHT, "red_0": LEFT})
        assert env.state is not None
        blue_first.append(env.state.players[0] == (4, 3))
    return blue_first


def test_random_order_is_drawn_from_the_envs_generator() -> None:
    outcomes = _contested("random", seed=3)
    assert 0.4 < sum(outcomes) / len(outcomes) < 0.6  # both orders, about equally often
    assert outcomes == _contested("random", seed=3)  # from the seeded generator
    assert outcomes != _contested("random", seed=4)


def test_fixed_order_takes_learners_by_index() -> None:
    assert all(_contested("fixed", seed=3))
    layout = TeamConfig(team_size=(2, 2), scripted={"blue_0": "static"}).layout
    assert team.fixed_order(layout) == (1, 2, 3, 0)


def test_every_order_is_drawn() -> None:
    rng = np.random.default_rng(0)
    counts = collections.Counter(team.draw_order(3, rng) for _ in range(6000))
    assert set(counts) == set(itertools.permutations(range(3)))
    assert max(counts.values()) - min(counts.values()) < 150  # ~1000 each


def test_scripted_players_see_the_positions_of_their_turn() -> None:
    # blue_0 carries the ball from (5, 3) to (5, 4); the red intelligent player at (7, 5),
    # acting after it, steps Left toward (5, 4), not Down toward (5, 3).
    env = football_v1.parallel_env(
        team_size=(1, 1), scripted={"red_0": "intelligent"}, intelligent_error=0.0, order="fixed"
    )
    env.reset(seed=0)
    set_state(env, ((5, 3), (7, 5)), (5, 3), 0)
    env.step({"blue_0": UP})
    assert env.state is not None and env.state.players == ((5, 4), (6, 5))


def test_the_step_ends_at_the_first_score() -> None:
    env = make("2v2", order="fixed")
    env.reset(seed=0)
    set_state(env, ((1, 3), (4, 4), (6, 1), (6, 5)), (1, 3), 0)
    env.step({"blue_0": LEFT, "blue_1": UP, "red_0": UP, "red_1": DOWN})
    assert env.state is not None and env.state.players == ((1, 3), (4, 4), (6, 1), (6, 5))


# ---------------------------------------------------------------- scripted players

# (name, team size, kinds, state, player, expected greedy action)
GREEDY_TABLE = [
    (
        "red holding: toward the right goal",
        (1, 1),
        "intelligent",
        ((6, 1), (4, 3)),
        (4, 3),
        1,
        1,
        RIGHT,
    ),
    (
        "blue holding: toward the left goal",
        (1, 1),
        "intelligent",
        ((4, 3), (6, 1)),
        (4, 3),
        0,
        0,
        LEFT,
    ),
    ("red holding, goal row first", (1, 1), "intelligent", ((1, 1), (6, 5)), (6, 5), 1, 1, DOWN),
    (
        "v0's kind holding: left, whatever its team",
        (1, 1),
        "intelligent_v0",
        ((6, 1), (4, 3)),
        (4, 3),
        1,
        1,
        LEFT,
    ),
    (
        "the free ball on its cell: pick",
        (1, 1),
        "intelligent",
        ((6, 1), (4, 3)),
        (4, 3),
        FREE,
        1,
        PICK,
    ),
    (
        "toward an opponent holding the ball",
        (1, 1),
        "intelligent",
        ((2, 3), (4, 3)),
        (2, 3),
        0,
        1,
        LEFT,
    ),
    (
        "toward a teammate holding the ball",
        (1, 2),
        "intelligent",
        ((1, 1), (4, 3), (4, 5)),
        (4, 5),
        2,
        1,
        UP,
    ),
]


@pytest.mark.parametrize(
    ("size", "kind", "players", "ball", "holder", "player", "expected"),
    [row[1:] for row in GREEDY_TABLE],
    ids=[row[0] for row in GREEDY_TABLE],
)
def test_intelligent_is_team_aware(
    size: tuple[int, int],
    kind: str,
    players: Any,
    ball: Any,
    holder: int,
    player: int,
    expected: int,
) -> None:
    kinds: list[str | None] = [None] * sum(size)
    kinds[player] = kind
    layout = make_layout(size, kinds, (7, 5))
    dist = team.scripted_distribution(kind, State(players, ball, holder), player, layout, 0.4)
    probs = dict(dist)
    assert probs[expected] == pytest.approx(0.6)
    assert PASS not in probs and team.STAY not in probs
    assert len(probs) == 6 and sum(probs.values()) == pytest.approx(1.0)


@pytest.mark.parametrize("kind", team.SCRIPTED_KINDS)
def test_scripted_players_never_pass(kind: str) -> None:
    """Not even holding the ball, in any state (a learning teammate may pass to them)."""
    layout = TeamConfig(team_size=(2, 2), scripted={"blue_1": kind}).layout
    rng = np.random.default_rng(2)
    for _ in range(300):
        state = team.sample_start(layout, rng)
        state = state._replace(ball=state.players[1], holder=int(rng.choice([FREE, 0, 1, 2])))
        if state.holder == FREE:
            state = state._replace(ball=(4, 5) if (4, 5) not in state.players else (1, 1))
        elif state.holder != 1:
            state = state._replace(ball=state.players[state.holder])
        assert PASS not in dict(team.scripted_distribution(kind, state, 1, layout, 0.4))


def test_a_scripted_holder_keeps_the_ball_and_never_passes() -> None:
    env = football_v1.parallel_env(
        team_size=(2, 1), scripted={"blue_1": "midfielder"}, max_cycles=5000, order="fixed"
    )
    env.reset(seed=0)
    set_state(env, ((4, 3), (4, 1), (7, 5)), (4, 3), 0)
    *_, infos = env.step({"blue_0": PASS, "red_0": PUT})
    assert infos["red_0"]["passes"] == [("blue_0", "blue_1")]
    for _ in range(300):
        if not env.agents:
            break
        *_, infos = env.step({"blue_0": UP, "red_0": PUT})
        assert infos["red_0"]["passes"] == []


# ---------------------------------------------------------------- rewards

MIXED = {"blue_1": "midfielder", "red_1": "intelligent"}
# (name, team size, scripted, goal, scorer, ch4 rewards, ch5 rewards) per player index
REWARD_TABLE = [
    ("blue scores left", (2, 2), {}, LEFT_GOAL, 0, (1, 1, -0.01, -0.01), (1, 1, -0.1, -0.1)),
    ("blue own goal", (2, 2), {}, rules.RIGHT_GOAL, 1, (-1, -1, 1, 1), (-0.1, -0.1, 1, 1)),
    ("red scores right", (2, 2), {}, rules.RIGHT_GOAL, 2, (-0.01, -0.01, 1, 1), (-0.1, -0.1, 1, 1)),
    ("red own goal", (2, 2), {}, LEFT_GOAL, 3, (1, 1, -1, -1), (1, 1, -0.1, -0.1)),
    (
        "scripted red scores right",
        (2, 2),
        MIXED,
        rules.RIGHT_GOAL,
        3,
        (-0.01, -0.01, 1, 1),
        (-0.1, -0.1, 1, 1),
    ),
    ("scripted red own goal", (2, 2), MIXED, LEFT_GOAL, 3, (1, 1, -1, -1), (1, 1, -0.1, -0.1)),
    (
        "scripted blue scores left",
        (2, 2),
        MIXED,
        LEFT_GOAL,
        1,
        (1, 1, -0.01, -0.01),
        (1, 1, -0.1, -0.1),
    ),
    (
        "v0's intelligent scores left",
        (1, 1),
        {"red_0": "intelligent_v0"},
        LEFT_GOAL,
        1,
        (-0.01, 1),
        (-0.1, 1),
    ),
    (
        "v0's intelligent scores right",
        (1, 1),
        {"red_0": "intelligent_v0"},
        rules.RIGHT_GOAL,
        1,
        (-0.01, 1),
        (-0.1, 1),
    ),
    ("no goal", (2, 2), MIXED, NO_GOAL, FREE, (-0.01,) * 4, (-0.0001,) * 4),
]


@pytest.mark.parametrize(
    ("size", "scripted", "goal", "scorer", "ch4", "ch5"),
    [row[1:] for row in REWARD_TABLE],
    ids=[row[0] for row in REWARD_TABLE],
)
def test_team_rewards(
    size: tuple[int, int],
    scripted: dict[str, str],
    goal: int,
    scorer: int,
    ch4: tuple[float, ...],
    ch5: tuple[float, ...],
) -> None:
    layout = TeamConfig(team_size=size, scripted=scripted).layout
    assert team.team_rewards(layout, REWARD_PRESETS["ch4"], goal, scorer) == ch4
    assert team.team_rewards(layout, REWARD_PRESETS["ch5"], goal, scorer) == ch5


@pytest.mark.parametrize("preset", sorted(REWARD_PRESETS))
@pytest.mark.parametrize("kind", team.SCRIPTED_KINDS)
def test_a_conceded_goal_costs_the_same_whether_the_scorer_learns_or_not(
    preset: str, kind: str
) -> None:
    """Issue 27: ch4 charged -0.01 for a scripted scorer's goal and -1 for a learner's."""
    rewards = REWARD_PRESETS[preset]
    for goal, scorer in ((rules.RIGHT_GOAL, 2), (LEFT_GOAL, 0)):  # each into its target
        by_learner = TeamConfig(team_size=(2, 2)).layout
        name = by_learner.names[scorer]
        by_script = TeamConfig(team_size=(2, 2), scripted={name: kind}).layout
        learned = team.team_rewards(by_learner, rewards, goal, scorer)
        scripted = team.team_rewards(by_script, rewards, goal, scorer)
        assert learned == scripted
        conceding = [p for p, t in enumerate(by_learner.teams) if t != by_learner.teams[scorer]]
        assert {learned[p] for p in conceding} == {rewards.opponent}


def test_own_goals_cost_a_wrong_score_whether_the_scorer_learns_or_not() -> None:
    ch4 = REWARD_PRESETS["ch4"]
    learning = TeamConfig(team_size=(2, 2)).layout
    scripted = TeamConfig(team_size=(2, 2), scripted={"blue_1": "intelligent"}).layout
    for layout in (learning, scripted):
        assert team.team_rewards(layout, ch4, rules.RIGHT_GOAL, 1) == (-1.0, -1.0, 1.0, 1.0)


@pytest.mark.parametrize(
    ("preset", "holder", "move", "expected", "counts_for"),
    [
        ("ch4", 1, LEFT, {"blue_0": 1.0, "blue_1": 1.0, "red_0": -0.01, "red_1": -0.01}, "blue"),
        ("ch5", 1, RIGHT, {"blue_0": -0.1, "blue_1": -0.1, "red_0": 1.0, "red_1": 1.0}, "red"),
        ("ch5", 3, LEFT, {"blue_0": 1.0, "blue_1": 1.0, "red_0": -0.1, "red_1": -0.1}, "blue"),
        ("ch4", 3, RIGHT, {"blue_0": -0.01, "blue_1": -0.01, "red_0": 1.0, "red_1": 1.0}, "red"),
    ],
    ids=["blue scores", "blue own goal", "red own goal", "red scores"],
)
def test_a_goal_ends_the_episode_for_everyone(
    preset: str, holder: int, move: int, expected: dict[str, float], counts_for: str
) -> None:
    env = make("2v2", reward_preset=preset, order="fixed")
    env.reset(seed=0)
    cell = (1, 3) if move == LEFT else (7, 3)
    players = [(3, 1), (4, 1), (5, 1), (6, 1)]
    players[holder] = cell
    set_state(env, players, cell, holder)
    actions = dict.fromkeys(env.agents, PUT)
    actions[env.layout.names[holder]] = move
    obs, rewards, terms, truncs, infos = env.step(actions)
    assert rewards == expected
    assert all(t is True for t in terms.values()) and all(t is False for t in truncs.values())
    info = infos["blue_0"]
    assert info["goal"] == ("left" if move == LEFT else "right")
    assert info["scorer"] == env.layout.names[holder] and info["team"] == counts_for
    assert obs["red_1"][2:5].tolist() == [0 if move == LEFT else 8, 3, 0]  # ball in the goal
    assert env.agents == []


def test_step_penalty_and_truncation() -> None:
    env = make("2v2", reward_preset="ch5", max_cycles=3)
    env.reset(seed=0)
    for i in range(3):
        _, rewards, terms, truncs, infos = env.step(dict.fromkeys(env.agents, PUT))
        assert set(rewards.values()) == {-0.0001}
        assert not any(terms.values())
        assert all(t is (i == 2) for t in truncs.values())
        assert infos["red_1"] == {
            "goal": None,
            "scorer": None,
            "team": None,
            "passes": [],
            "cycles": i + 1,
        }
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


# ---------------------------------------------------------------- observations


def test_observation_layout_and_holder_codes() -> None:
    env = make("2v2")
    env.reset(seed=0)
    assert env.feature_names("blue_0") == (
        *("x", "y", "ball_x", "ball_y", "holder"),
        *("mate1_x", "mate1_y", "opp1_x", "opp1_y", "opp2_x", "opp2_y"),
    )
    players = ((4, 2), (2, 2), (6, 4), (7, 1))
    layout = env.layout
    state = State(players, (6, 4), 2)  # red_0 holds the ball
    assert team.observe(state, 0, layout) == (4, 2, 6, 4, 3, 2, 2, 6, 4, 7, 1)
    assert team.observe(state, 2, layout) == (6, 4, 6, 4, 1, 7, 1, 4, 2, 2, 2)
    assert team.observe(state, 3, layout) == (7, 1, 6, 4, 2, 6, 4, 4, 2, 2, 2)
    assert team.observe(State(players, (5, 5), FREE), 1, layout)[4] == team.HOLDER_FREE
    # Through the env: arrays of the space's dtype.
    set_state(env, players, (6, 4), 2)
    obs, *_ = env.step(dict.fromkeys(env.agents, PICK))
    assert obs["red_1"].dtype == np.int64
    assert obs["red_1"].tolist() == [7, 1, 6, 4, 2, 6, 4, 4, 2, 2, 2]


def test_observations_name_teammates_then_all_opponents() -> None:
    env = make("mixed")
    assert env.possible_agents == ["blue_0", "red_1"]
    assert env.feature_names("blue_0")[5:] == (
        *("mate1_x", "mate1_y"),
        *("opp1_x", "opp1_y", "opp2_x", "opp2_y", "opp3_x", "opp3_y"),
    )
    assert env.feature_names("red_1")[5:] == (
        *("mate1_x", "mate1_y", "mate2_x", "mate2_y"),
        *("opp1_x", "opp1_y", "opp2_x", "opp2_y"),
    )
    with pytest.raises(ValueError, match="valid: blue_0, blue_1, red_0, red_1, red_2"):
        env.feature_names("red_3")


@pytest.mark.parametrize("name", CONFIGS)
def test_observations_lie_in_their_space(name: str) -> None:
    env = make(name, max_cycles=200, field=(9, 5))
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(1500):
        if not env.agents:
            obs, _ = env.reset()
        for agent in env.agents:
            space = env.observation_space(agent)
            assert space is env.observation_space(agent)
            assert obs[agent].shape == space.shape and obs[agent].dtype == space.dtype
            assert space.contains(obs[agent])
            assert len(env.feature_names(agent)) == space.shape[0]
        obs, *_ = env.step({a: int(rng.integers(7)) for a in env.agents})


# ---------------------------------------------------------------- larger fields


def test_larger_field_has_its_goals_on_the_middle_row() -> None:
    env = make("1v1", field=(9, 7), order="fixed", render_mode="ansi")
    env.reset(seed=0)
    assert env.layout.goals == {(0, 4): LEFT_GOAL, (10, 4): rules.RIGHT_GOAL}
    assert env.observation_space("blue_0").high[:5].tolist() == [9, 7, 10, 7, 3]
    set_state(env, ((1, 3), (5, 5)), (1, 3), 0)
    env.step({"blue_0": LEFT, "red_0": PUT})  # beside the goal row: the ball drops
    assert env.state == State(((1, 3), (5, 5)), (1, 3), FREE)
    text = env.render()
    assert isinstance(text, str)
    assert [line.startswith("[") for line in text.splitlines()] == [False] * 3 + [True] + [
        False
    ] * 3
    set_state(env, ((1, 4), (9, 4)), (9, 4), 1)
    _, rewards, terms, *_ = env.step({"blue_0": PUT, "red_0": RIGHT})
    assert env.state is not None and env.state.ball == (10, 4)
    assert rewards == {"blue_0": -0.01, "red_0": 1.0} and terms["red_0"]


def test_larger_game_start_placement() -> None:
    scripted = {
        "blue_0": "static",
        "blue_1": "static",
        "blue_2": "offender",
        "red_0": "static",
        "red_1": "offender",
        "red_2": "offender",
        "red_3": "intelligent",
    }
    layout = TeamConfig(team_size=(4, 4), scripted=scripted, field=(9, 7)).layout
    rng = np.random.default_rng(4)
    for _ in range(300):
        s = team.sample_start(layout, rng)
        assert s.players[0] == (8, 3) and s.players[1] == (8, 5) and s.players[4] == (2, 3)
        assert s.players[2][1] == 3 and s.players[5][1] == 3 and s.players[6][1] == 5
        assert len(set(s.players)) == 8 and all(c in layout.cells for c in s.players)
        assert s.holder == FREE and s.ball not in s.players and s.ball in layout.cells


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"team_size": (0, 2)}, r"1 to 4 players each, got \(0, 2\)"),
        ({"team_size": (5, 1)}, "1 to 4 players each"),
        ({"team_size": (2,)}, "team_size must be"),
        ({"field": (7, 6)}, r"odd height >= 5, got \(7, 6\)"),
        ({"field": (6, 5)}, "width >= 7"),
        ({"scripted": {"red_0": "goalie"}}, "unknown scripted kind 'goalie' for red_0; valid: s"),
        ({"scripted": {"red_5": "static"}}, "unknown slot 'red_5'.*valid: blue_0, blue_1, red_0"),
        ({"scripted": ["red_0"]}, "scripted must map slot names to kinds"),
        (
            {"team_size": (1, 1), "scripted": {"blue_0": "static", "red_0": "offender"}},
            "every slot is scripted; at least one of blue_0, red_0 must be learning",
        ),
        (
            {"team_size": (1, 3), "scripted": dict.fromkeys(("red_0", "red_1", "red_2"), "static")},
            "at most 2 static",
        ),
        ({"reward_preset": "ch6"}, "valid: ch4, ch5"),
        ({"max_cycles": 0}, "positive integer"),
        ({"intelligent_error": 1.5}, r"\[0, 1\]"),
        ({"order": "alphabetical"}, "valid: random, fixed"),
        ({"render_mode": "video"}, "valid: human, ansi, rgb_array"),
    ],
)
def test_bad_arguments_name_the_valid_values(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message) as raised:
        football_v1.parallel_env(**kwargs)
    assert "\n" not in str(raised.value)


def test_a_missing_action_names_the_agents() -> None:
    env = make("2v2")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="no action given for blue_1, red_1"):
        env.step({"blue_0": 0, "red_0": 1})


def test_invalid_action_is_refused() -> None:
    env = make("1v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"valid: 0\.\.6"):
        env.step({"blue_0": 7, "red_0": 0})
