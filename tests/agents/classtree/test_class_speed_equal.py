"""The compiled CLASS (issue 25) against the pre-issue-25 one it replaced: the same trees.

``agents.classtree.reference_pipeline`` is the numpy implementation as it stood
before; every step and the whole pipeline must give the same result to the last
bit (structure, values, visits, history, masses, the result learner's samples in
their blocks and its random stream), on random trees (Hypothesis) and on trees
learned at football.  The last test checks that the comparison can fail: the
reference with its tie-break turned round gives other trees.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents import sharing
from agents.classtree import balance as fast_balance
from agents.classtree import compiled
from agents.classtree import merge as fast_merge
from agents.classtree import pipeline as fast
from agents.classtree import prune as fast_prune
from agents.classtree import reference_pipeline as reference
from agents.classtree.boxes import node_boxes
from agents.loop import run_episode
from agents.utree.learner import UTree, UTreeConfig
from agents.utree.tree import Tree
from env.football.game import FootballConfig, SingleLearnerTask
from tests.agents.classtree.test_class import DOMAIN, grid, random_tree


def assert_same(a: Any, b: Any, where: str = "") -> None:
    """``a`` and ``b`` equal exactly: dicts key by key, arrays in dtype, shape and every
    element, everything else by ``==``."""
    if isinstance(a, Mapping):
        assert isinstance(b, Mapping) and list(a) == list(b), where
        for key in a:
            assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray), where
        assert (a.dtype, a.shape) == (b.dtype, b.shape), where
        np.testing.assert_array_equal(a, b, err_msg=where, strict=True)
    elif isinstance(a, list | tuple):
        assert isinstance(b, type(a)) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    else:
        assert a == b and type(a) is type(b), (where, a, b)


def assert_same_tree(a: Tree, b: Tree) -> None:
    assert (a.n_features, a.n_actions, a.n_nodes) == (b.n_features, b.n_actions, b.n_nodes)
    assert_same(a.arrays(), b.arrays(), "tree")


def masses(tree: Tree, seed: int, empty: float) -> np.ndarray:
    """Sample counts per node (integral, as CLASS passes them), about ``empty`` of the
    leaves without any; internal nodes hold junk, which must not be read."""
    rng = np.random.default_rng(seed)
    mass = rng.integers(1, 30, tree.n_nodes).astype(float)
    mass[rng.random(tree.n_nodes) < empty] = 0.0
    return mass


trees = st.builds(
    random_tree,
    st.integers(0, 10**6),
    st.integers(1, 40),
    n_actions=st.sampled_from([1, 2, 3]),
    q_levels=st.sampled_from([2, 3, None]),  # few levels: many ties between cuts
)


@settings(max_examples=150, deadline=None)
@given(
    tree=trees,
    seed=st.integers(0, 10**6),
    empty=st.sampled_from([0.0, 0.3, 1.0]),
    factor=st.sampled_from(["similarity", "depth"]),
)
def test_balance_is_the_reference_balance(tree: Tree, seed: int, empty: float, factor: str) -> None:
    mass = masses(tree, seed, empty)
    got, mapping = fast_balance.balance(tree, mass, factor)
    want, want_mapping = reference.balance(tree, mass, factor)
    assert_same_tree(got, want)
    assert_same(mapping, want_mapping)


@settings(max_examples=100, deadline=None)
@given(tree=trees, seed=st.integers(0, 10**6), empty=st.sampled_from([0.0, 0.5, 1.0]))
def test_prune_is_the_reference_prune(tree: Tree, seed: int, empty: float) -> None:
    balanced, _ = reference.balance(tree, masses(tree, seed, empty), "similarity")
    mass = masses(balanced, seed + 1, empty)
    got, got_mass = fast_prune.prune(balanced, mass)
    want, want_mass = reference.prune(balanced, mass)
    assert_same_tree(got, want)
    assert_same(got_mass, want_mass)


@st.composite
def tree_pairs(draw: st.DrawFn) -> tuple[Tree, Tree]:
    """Two random trees over the same actions."""
    n_actions = draw(st.sampled_from([1, 2, 3]))
    pair = [
        random_tree(
            draw(st.integers(0, 10**6)),
            draw(st.integers(1, 30)),
            n_actions=n_actions,
            q_levels=draw(st.sampled_from([2, None])),
        )
        for _ in range(2)
    ]
    pair[1].history[: pair[1].n_nodes] -= 5.0  # negative sums: "normal" shifts, "experts" ranks
    return pair[0], pair[1]


@settings(max_examples=100, deadline=None)
@given(
    pair=tree_pairs(),
    expertness=st.sampled_from(list(sharing.EXPERTNESS)),
    weighting=st.sampled_from(list(sharing.WEIGHTINGS)),
    with_shares=st.booleans(),
)
def test_merge_is_the_reference_merge(
    pair: tuple[Tree, Tree], expertness: str, weighting: str, with_shares: bool
) -> None:
    t1, t2 = pair
    shares: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
    if with_shares:
        n = reference.overlay(t1, t2).tree.n_nodes
        rng = np.random.default_rng(t1.n_nodes)
        shares = (rng.random(n), rng.random(n))
    got = fast_merge.merge(t1, t2, *shares, expertness=expertness, weighting=weighting)
    want = reference.merge(t1, t2, *shares, expertness=expertness, weighting=weighting)
    assert_same_tree(got.tree, want.tree)
    assert_same(got.source1, want.source1)
    assert_same(got.source2, want.source2)


@settings(max_examples=60, deadline=None)
@given(tree=trees, seed=st.integers(0, 10**6))
def test_boxes_and_descent_are_the_reference_ones(tree: Tree, seed: int) -> None:
    assert_same(node_boxes(tree), reference.node_boxes(tree))
    obs = grid(200, seed)
    assert_same(fast.descend(tree, obs), tree.leaves_of(obs))


@settings(max_examples=200, deadline=None)
@given(
    name=st.sampled_from(list(sharing.WEIGHTINGS)),
    e=st.lists(
        st.lists(st.floats(-1e6, 1e6, allow_subnormal=False), min_size=2, max_size=2),
        min_size=1,
        max_size=20,
    ),
)
def test_first_rows_are_the_weightings_first_rows(name: str, e: list[list[float]]) -> None:
    assert set(sharing.FIRST_ROWS) == set(sharing.WEIGHTINGS)
    e[0] = [e[0][0], e[0][0]]  # a tie
    got = sharing.first_rows(name, e)
    want = np.array([sharing.weighting(name)(np.array(pair))[0] for pair in e])
    assert_same(got, want)


# ------------------------------------------------------------ whole pipelines


def random_learner(seed: int, leaves: int, per_leaf: int, criterion: str) -> UTree:
    """A U-Tree over a random tree whose leaves hold random samples (some leaves over a
    small capacity, so that building the result draws subsets)."""
    rng = np.random.default_rng(seed)
    tree = random_tree(seed, leaves)
    n = rng.integers(0, per_leaf * tree.n_leaves + 1)
    config = UTreeConfig(criterion=criterion, capacity=12, min_side=2)
    template = UTree(len(DOMAIN), tree.n_actions, config, np.random.default_rng(seed))
    template.epsilon, template.episodes = 0.25, int(seed % 1000)
    samples = reference.Samples(
        grid(n, seed + 1),
        grid(n, seed + 2),
        rng.integers(0, tree.n_actions, n),
        rng.normal(size=n),
        rng.random(n) < 0.1,
        np.zeros(n, dtype=np.int64),
    )
    return fast._learner(template, tree, samples, np.random.default_rng(seed + 3))


def assert_same_result(got: fast.ClassResult, want: fast.ClassResult) -> None:
    assert_same(got.stages, want.stages, "stages")
    assert_same_tree(got.learner.tree, want.learner.tree)
    assert_same(got.learner.state(), want.learner.state(), "state")
    assert got.learner.store.refs == want.learner.store.refs


@settings(max_examples=60, deadline=None)
@given(
    seeds=st.lists(st.integers(0, 10**6), min_size=2, max_size=4),
    leaves=st.integers(1, 30),
    per_leaf=st.sampled_from([0, 3, 20]),
    criterion=st.sampled_from(["sands", "ks"]),  # unbiased and biased stores
    factor=st.sampled_from(["similarity", "depth"]),
    weighting=st.sampled_from(list(sharing.WEIGHTINGS)),
)
def test_class_on_random_learners_is_the_reference_class(
    seeds: list[int], leaves: int, per_leaf: int, criterion: str, factor: str, weighting: str
) -> None:
    learners = [random_learner(s, leaves + k, per_leaf, criterion) for k, s in enumerate(seeds)]
    got = fast.class_many(learners, factor=factor, weighting=weighting, seed=seeds[0])
    want = reference.class_many(learners, factor=factor, weighting=weighting, seed=seeds[0])
    assert_same_result(got, want)


def learned(seed: int, episodes: int) -> UTree:
    """A SANDS tree learned against midfielders (a few hundred leaves in seconds)."""
    task = SingleLearnerTask(FootballConfig(opponents=("midfielder", "midfielder")), seed)
    learner = UTree(
        len(task.feature_names),
        task.n_actions,
        UTreeConfig(criterion="sands", threshold=0.005),
        np.random.default_rng(seed + 10),
    )
    for _ in range(episodes):
        run_episode(learner, task)
    return learner


@pytest.fixture(scope="module")
def football() -> list[UTree]:
    return [learned(seed, 300) for seed in range(4)]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("factor", "expertness", "weighting"),
    [("similarity", "absolute", "all"), ("depth", "normal", "experts")],
)
def test_class_on_learned_trees_is_the_reference_class(
    football: list[UTree], factor: str, expertness: str, weighting: str
) -> None:
    assert min(t.size for t in football) >= 50
    kwargs: dict[str, Any] = {"factor": factor, "expertness": expertness, "weighting": weighting}
    got = fast.class_many(football, seed=7, **kwargs)
    want = reference.class_many(football, seed=7, **kwargs)
    assert_same_result(got, want)
    assert got.stages["merged"] > max(t.size for t in football) // 2  # a real merge


def test_the_comparison_sees_a_tie_broken_the_other_way(monkeypatch: pytest.MonkeyPatch) -> None:
    """Control: the reference with its ties between cuts going to the last cut instead
    of the first gives other trees, and ``assert_same_tree`` says so."""
    real_cuts = reference._cuts

    def reversed_cuts(*args: Any) -> list[tuple[int, float]]:
        return real_cuts(*args)[::-1]

    differ = 0
    for seed in range(20):
        tree = random_tree(seed, 12, q_levels=2)
        mass = np.ones(tree.n_nodes)  # equal masses: many cuts tie in cost too
        got, _ = fast_balance.balance(tree, mass, "similarity")
        monkeypatch.setattr(reference, "_cuts", reversed_cuts)
        want, _ = reference.balance(tree, mass, "similarity")
        monkeypatch.setattr(reference, "_cuts", real_cuts)
        assert_same_tree(got, reference.balance(tree, mass, "similarity")[0])
        try:
            assert_same_tree(got, want)
        except AssertionError:
            differ += 1
    assert differ >= 4  # 8 of these 20 trees


def test_kernels_are_imported_only_when_needed() -> None:
    """A robot (which adopts trees, never balances them) need not load numba."""
    import subprocess
    import sys

    code = (
        "import sys, agents.combine, agents.classtree.pipeline; "
        "print('agents.classtree.kernels' in sys.modules, 'numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
    assert compiled().__name__ == "agents.classtree.kernels"
