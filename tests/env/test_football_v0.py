"""PettingZoo's own checks, a multi-step determinism test and the env's contract."""

from __future__ import annotations

import functools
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

from env import football_v0
from env.football.game import FootballConfig, SingleLearnerTask
from swarmtree.errors import ConfigError

OPPONENTS = ["static", "offender", "midfielder", "intelligent", ("static", "midfielder")]
IDS = ["static", "offender", "midfielder", "intelligent", "mixed"]


@pytest.mark.parametrize("opponents", OPPONENTS, ids=IDS)
def test_api(opponents: Any) -> None:
    api_test(football_v0.env(opponents=opponents), num_cycles=1000)


@pytest.mark.parametrize("opponents", OPPONENTS, ids=IDS)
def test_parallel_api(opponents: Any) -> None:
    parallel_api_test(football_v0.parallel_env(opponents=opponents), num_cycles=1000)


@pytest.mark.parametrize("opponents", OPPONENTS, ids=IDS)
def test_seed(opponents: Any) -> None:
    seed_test(functools.partial(football_v0.env, opponents=opponents), num_cycles=500)
    parallel_seed_test(functools.partial(football_v0.parallel_env, opponents=opponents))


def test_max_cycles() -> None:
    max_cycles_test(football_v0)
    # The same with opponents that move (max_cycles_test itself uses the defaults).
    module = types.SimpleNamespace(
        env=functools.partial(football_v0.env, opponents="midfielder"),
        parallel_env=functools.partial(football_v0.parallel_env, opponents="midfielder"),
    )
    max_cycles_test(module)


def test_render() -> None:
    render_test(football_v0.env)
    frame = football_v0.parallel_env(render_mode="rgb_array")
    frame.reset(seed=0)
    image = frame.render()
    assert isinstance(image, np.ndarray)
    assert image.dtype == np.uint8 and image.shape == (7 * 24, 9 * 24, 3)


def test_registered_with_pettingzoo() -> None:
    par = pettingzoo.make("parallel", football_v0.ENV_ID, opponents="offender")
    aec = pettingzoo.make("aec", football_v0.ENV_ID)
    assert isinstance(par, football_v0.FootballParallelEnv)
    assert isinstance(aec, pettingzoo.AECEnv)


@pytest.mark.parametrize("opponents", OPPONENTS, ids=IDS)
def test_same_seed_same_trajectory_for_1000_steps(opponents: Any) -> None:
    """parallel_seed_test compares one step only; this runs 1,000 across resets."""

    def trajectory(seed: int) -> list[Any]:
        env = football_v0.parallel_env(opponents=opponents, max_cycles=60)
        actions = np.random.default_rng(99).integers(6, size=1000)
        obs, _ = env.reset(seed=seed)
        steps: list[Any] = [obs["player_0"].tolist()]
        for a in actions:
            if not env.agents:
                obs, _ = env.reset()
                steps.append(("reset", obs["player_0"].tolist()))
            obs, rew, term, trunc, info = env.step({"player_0": int(a)})
            steps.append(
                (
                    obs["player_0"].tolist(),
                    rew["player_0"],
                    term["player_0"],
                    trunc["player_0"],
                    info["player_0"],
                )
            )
        return steps

    first = trajectory(7)
    assert first == trajectory(7)
    assert first != trajectory(8)
    assert sum(1 for s in first if s[0] == "reset") >= 10  # several episodes covered


def test_single_learner_task_follows_the_env() -> None:
    """The fast path the runner uses and the PettingZoo env give the same episodes."""
    config = FootballConfig(opponents=("midfielder", "midfielder"), max_cycles=50)
    task = SingleLearnerTask(config, seed=11)
    env = football_v0.parallel_env(opponents="midfielder", max_cycles=50)
    obs, _ = env.reset(seed=11)
    assert tuple(obs["player_0"].tolist()) == task.reset()
    for a in np.random.default_rng(0).integers(6, size=400):
        if not env.agents:
            obs, _ = env.reset()
            assert tuple(obs["player_0"].tolist()) == task.reset()
        o, r, te, tr, info = env.step({"player_0": int(a)})
        o2, r2, te2, tr2, outcome = task.step(int(a))
        assert tuple(o["player_0"].tolist()) == o2
        assert (r["player_0"], te["player_0"], tr["player_0"]) == (r2, te2, tr2)
        goal, scorer = info["player_0"]["goal"], info["player_0"]["scorer"]
        if goal is None:
            assert outcome == "" and scorer is None
        else:
            who = "learner" if scorer == "player_0" else "opponent"
            assert outcome == f"{who}_{goal}"


def test_scoring_info_and_termination() -> None:
    env = football_v0.parallel_env(opponents="static")
    env.reset(seed=0)
    env.game._state = env.game.state._replace(
        players=((1, 3), (2, 2), (2, 4)), ball=(1, 3), holder=0
    )
    obs, rew, term, trunc, info = env.step({"player_0": 0})
    assert rew == {"player_0": 1.0}
    assert term == {"player_0": True} and trunc == {"player_0": False}
    assert info["player_0"]["goal"] == "left" and info["player_0"]["scorer"] == "player_0"
    assert obs["player_0"][2:5].tolist() == [0, 3, 0]  # the ball lies in the goal
    assert env.agents == []


def test_truncation_after_max_cycles() -> None:
    env = football_v0.parallel_env(opponents="static", max_cycles=3)
    env.reset(seed=0)
    for i in range(3):
        _, _, term, trunc, info = env.step({"player_0": 5})  # Put without the ball
        assert not term["player_0"]
        assert trunc["player_0"] == (i == 2)
        assert info["player_0"]["cycles"] == i + 1


def test_observations_lie_in_their_space() -> None:
    env = football_v0.parallel_env(opponents="intelligent", max_cycles=200)
    space = env.observation_space("player_0")
    obs, _ = env.reset(seed=3)
    for a in np.random.default_rng(1).integers(6, size=2000):
        if not env.agents:
            obs, _ = env.reset()
        assert space.contains(obs["player_0"])
        obs, *_ = env.step({"player_0": int(a)})
    assert space.contains(obs["player_0"])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"opponents": "goalie"}, "valid: static, offender, midfielder, intelligent"),
        ({"reward_preset": "ch6"}, "valid: ch4, ch5"),
        ({"max_cycles": 0}, "positive integer"),
        ({"intelligent_error": 1.5}, r"\[0, 1\]"),
        ({"render_mode": "video"}, "valid: human, ansi, rgb_array"),
        ({"opponents": ["static"] * 3}, "at most 2 static"),
    ],
)
def test_bad_arguments_name_the_valid_values(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        football_v0.parallel_env(**kwargs)


def test_invalid_action_is_refused() -> None:
    env = football_v0.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"valid: 0\.\.5"):
        env.step({"player_0": 6})
