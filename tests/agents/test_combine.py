"""Combining learners for the service's rounds: CLASS over n trees, strategy sharing, adoption."""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest

from agents.classtree.pipeline import run_class
from agents.combine import adopt, class_round, same_structure, wss_tables, wss_trees
from agents.loop import run_episode
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.learner import UTree, UTreeConfig
from env.football.game import FootballConfig, SingleLearnerTask
from swarmtree.errors import ConfigError


def trained(criterion: str, seed: int, episodes: int = 150) -> UTree:
    task = SingleLearnerTask(FootballConfig(opponents="static"), seed)
    learner = UTree(
        len(task.feature_names),
        task.n_actions,
        UTreeConfig(criterion=criterion),
        np.random.default_rng(seed + 100),
    )
    for _ in range(episodes):
        run_episode(learner, task)
    return learner


def trained_sarsa(seed: int, episodes: int = 100) -> Sarsa:
    task = SingleLearnerTask(FootballConfig(opponents="static"), seed)
    learner = Sarsa(task.n_actions, SarsaConfig(), np.random.default_rng(seed))
    for _ in range(episodes):
        run_episode(learner, task)
    return learner


@pytest.fixture(scope="module")
def trees() -> list[UTree]:
    return [trained("sands", 0), trained("ks", 1), trained("var", 2)]


@pytest.mark.slow
def test_class_round_over_two_is_run_class(trees: list[UTree]) -> None:
    a = class_round(trees[:2], seed=3).learner
    b = run_class(trees[0], trees[1], seed=3).learner
    for name, array in a.tree.arrays().items():
        np.testing.assert_array_equal(array, b.tree.arrays()[name])


def test_class_round_over_three_refines_nothing_it_should_not(trees: list[UTree]) -> None:
    """Three trees: the result keeps every input's sample, is a valid tree, and no
    input is changed."""
    before = [copy.deepcopy(t.tree.arrays()) for t in trees]
    result = class_round(trees, seed=0)
    samples = sum(t.store.fill[[b for b in t.block_of if b >= 0]].sum() for t in trees)
    held = result.learner.store.fill[[b for b in result.learner.block_of if b >= 0]].sum()
    assert 0 < held <= samples
    assert len(result.stages["inputs"]) == 3 and len(result.stages["folds"]) == 2
    assert result.stages["merged_pruned"] == result.learner.size
    for tree, saved in zip(trees, before, strict=True):
        for name, array in saved.items():
            np.testing.assert_array_equal(tree.tree.arrays()[name], array)


def test_class_needs_trees() -> None:
    with pytest.raises(ConfigError, match="use --mode wss"):
        class_round([trained_sarsa(0), trained_sarsa(1)])  # type: ignore[list-item]


def test_adopting_a_tree_keeps_the_robots_own_settings_and_stream(trees: list[UTree]) -> None:
    own, incoming = trees[1], class_round(trees, seed=0).learner
    adopted = adopt(own, incoming)
    assert isinstance(adopted, UTree)
    assert adopted.config == own.config and adopted.epsilon == own.epsilon
    assert adopted.episodes == own.episodes
    assert adopted.store.unbiased == own.store.unbiased  # KS keeps its biased store
    np.testing.assert_array_equal(
        adopted.tree.feature[: adopted.tree.n_nodes], incoming.tree.feature[: incoming.tree.n_nodes]
    )
    np.testing.assert_array_equal(
        adopted.tree.q[: adopted.tree.n_nodes], incoming.tree.q[: incoming.tree.n_nodes]
    )
    # it goes on learning with its own criterion
    task = SingleLearnerTask(FootballConfig(opponents="static"), 9)
    for _ in range(5):
        run_episode(adopted, task)
    assert adopted.episodes == own.episodes + 5


def test_wss_over_tables_by_hand() -> None:
    """Two tables, one shared state: robot 0 (expertness 1) and robot 1 (3) learning from
    all take 1/4 and 3/4; a state only robot 1 visited counts 0 for robot 0."""
    a, b = (
        Sarsa(2, SarsaConfig(), np.random.default_rng(0)),
        Sarsa(2, SarsaConfig(), np.random.default_rng(1)),
    )
    a.table.load([(1,)], np.array([[4.0, 0.0]]))
    b.table.load([(1,), (2,)], np.array([[0.0, 8.0], [2.0, 2.0]]))
    new_a, new_b = wss_tables([a, b], [1.0, 3.0], weighting="all")
    assert new_a.table.keys() == [(1,), (2,)]
    np.testing.assert_allclose(new_a.table.values(), [[1.0, 6.0], [1.5, 1.5]])
    np.testing.assert_allclose(new_b.table.values(), new_a.table.values())
    assert a.table.keys() == [(1,)]  # inputs unchanged
    experts = wss_tables([a, b], [1.0, 3.0], weighting="experts", alpha=0.5)
    np.testing.assert_allclose(experts[1].table.values(), b.table.values())  # nobody above it


def test_wss_over_trees_needs_one_structure(trees: list[UTree]) -> None:
    with pytest.raises(ConfigError, match="shared state space"):
        wss_trees(trees[:2])
    merged = class_round(trees[:2], seed=0).learner
    twins = [adopt(trees[0], merged), adopt(trees[1], merged)]
    assert same_structure(twins)
    twins[1].tree.q[twins[1].tree.leaves()] += 1.0
    shared = wss_trees(twins, weighting="average")
    leaves = shared[0].tree.leaves()
    np.testing.assert_allclose(shared[0].tree.q[leaves], twins[0].tree.q[leaves] + 0.5)
    np.testing.assert_allclose(shared[1].tree.q[leaves], shared[0].tree.q[leaves])


def _merged_visits_over_rounds(trees: list[UTree], rounds: int) -> list[int]:
    """Total visits of the merged tree after each of ``rounds`` CLASS rounds in which
    every robot adopts the merge and learns nothing new before the next."""
    robots = list(trees[:2])
    totals = []
    for r in range(rounds):
        merged = class_round(robots, seed=r).learner
        totals.append(int(merged.tree.visits[merged.tree.leaves()].sum()))
        robots = [adopt(robot, merged) for robot in robots]
    return totals


def test_repeated_class_rounds_do_not_count_the_shared_tree_again(trees: list[UTree]) -> None:
    """Robots that adopt a merge and merge again without new experience get the same
    record back (rounding aside), not twice it: summed, the record doubled every round
    and a service's visit counts passed the wire's limit (2**48) after 35 rounds."""
    totals = _merged_visits_over_rounds(trees, 4)
    own = [int(t.tree.visits[t.tree.leaves()].sum()) for t in trees[:2]]
    assert abs(totals[0] - sum(own) / 2) <= trees[0].tree.n_nodes + trees[1].tree.n_nodes
    for later in totals[1:]:
        assert abs(later - totals[0]) <= 0.02 * totals[0], totals


def test_control_a_summed_record_doubles_every_round(
    trees: list[UTree], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The control: with ``per_robot`` taken out, the same rounds double the record."""
    from agents.classtree import pipeline

    monkeypatch.setattr(pipeline, "per_robot", lambda tree, n: tree)
    totals = _merged_visits_over_rounds(trees, 4)
    for before, after in itertools.pairwise(totals):
        assert after >= 1.9 * before, totals
