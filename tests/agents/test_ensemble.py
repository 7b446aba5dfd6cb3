"""Ensembles of trees: averaged action distributions, every tree learns every step."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from agents.checkpoint import decode, encode
from agents.ensemble import Ensemble, parse_members
from agents.learners import restore
from agents.loop import run_episode
from agents.sarsa import SarsaConfig
from agents.utree.learner import UTreeConfig
from env.football.game import FootballConfig, SingleLearnerTask
from swarmtree.errors import ConfigError


def make(members: str = "sands:0.01,var:0.004", seed: int = 0, epsilon: float = 0.1) -> Ensemble:
    return Ensemble(
        7, 6, parse_members(members), np.random.default_rng(seed), SarsaConfig(epsilon=epsilon)
    )


def test_acts_by_the_average_of_the_members_distributions() -> None:
    ensemble = make(epsilon=0.0)
    ensemble.trees[0].tree.q[0] = [1, 0, 0, 0, 0, 0]
    ensemble.trees[1].tree.q[0] = [0, 1, 0, 0, 0, 0]
    counts = collections.Counter(ensemble.begin((1,) * 7) for _ in range(20_000))
    assert set(counts) == {0, 1}
    assert abs(counts[0] / 20_000 - 0.5) < 0.015
    # With exploration each member spreads epsilon over the six actions.
    ensemble = make(epsilon=0.3)
    ensemble.trees[0].tree.q[0] = [1, 0, 0, 0, 0, 0]
    ensemble.trees[1].tree.q[0] = [1, 0, 0, 0, 0, 0]
    counts = collections.Counter(ensemble.begin((1,) * 7) for _ in range(30_000))
    assert abs(counts[0] / 30_000 - (0.7 + 0.3 / 6)) < 0.015


def test_every_transition_updates_every_tree() -> None:
    ensemble = make()
    task = SingleLearnerTask(
        FootballConfig(opponents=("intelligent",), reward_preset="ch5", max_cycles=300), seed=2
    )
    steps = sum(run_episode(ensemble, task).actions for _ in range(40))
    for tree in ensemble.trees:
        assert int(tree.tree.visits[tree.tree.leaves()].sum()) == steps
        assert tree.episodes == 40
    assert ensemble.size == sum(t.size for t in ensemble.trees)


def test_greedy_is_a_majority_vote() -> None:
    ensemble = make("sands,smgr,var")
    for tree, best in zip(ensemble.trees, (2, 2, 4), strict=True):
        tree.tree.q[0] = np.eye(6)[best]
    rng = np.random.default_rng(0)
    assert {ensemble.greedy((1,) * 7, rng) for _ in range(50)} == {2}


def test_restored_ensemble_continues_identically() -> None:
    config = FootballConfig(opponents=("intelligent",), reward_preset="ch5", max_cycles=200)
    ensemble, task = make(), SingleLearnerTask(config, seed=3)
    for _ in range(30):
        run_episode(ensemble, task)
    copy = restore(decode(encode(ensemble.state())))
    task2 = SingleLearnerTask(config, seed=0)
    task2.np_random = np.random.Generator(np.random.PCG64())
    task2.np_random.bit_generator.state = task.np_random.bit_generator.state
    for _ in range(20):
        assert run_episode(ensemble, task) == run_episode(copy, task2)


@pytest.mark.parametrize(
    ("text", "message"),
    [("gini:0.1", "valid criteria: ks"), ("sands:abc", "not a number")],
)
def test_bad_members(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_members(text)


def test_members_share_the_base_settings() -> None:
    members = parse_members("sands:0.02,smgr", UTreeConfig(min_side=5, tau=0.2))
    assert [(m.criterion, m.threshold, m.min_side, m.tau) for m in members] == [
        ("sands", 0.02, 5, 0.2),
        ("smgr", None, 5, 0.2),
    ]
