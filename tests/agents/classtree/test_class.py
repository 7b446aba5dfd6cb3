"""CLASS invariants on random trees (Hypothesis) and Algorithm 2 as the reference."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.classtree.balance import balance, solve
from agents.classtree.boxes import contains, node_boxes
from agents.classtree.merge import merge
from agents.classtree.prune import prune
from agents.classtree.reference import algorithm2, all_trees
from agents.utree.tree import Tree

DOMAIN = (5, 4, 3)  # integer features 0..DOMAIN[f]


def random_tree(seed: int, leaves: int, n_actions: int = 3, q_levels: int | None = None) -> Tree:
    """Random splits at k + 0.5 inside the integer domain, like U-Tree's."""
    rng = np.random.default_rng(seed)
    tree = Tree(len(DOMAIN), n_actions)
    tries = 0
    while tree.n_leaves < leaves and tries < 50 * leaves:
        tries += 1
        lo, hi = node_boxes(tree)
        leaf = int(rng.choice(tree.leaves()))
        f = int(rng.integers(len(DOMAIN)))
        low, high = max(lo[leaf, f], -0.5), min(hi[leaf, f], DOMAIN[f] + 0.5)
        cuts = [c + 0.5 for c in range(DOMAIN[f]) if low < c + 0.5 < high]
        if cuts:
            tree.split(leaf, f, float(rng.choice(cuts)))
    n = tree.n_nodes
    values = (
        rng.integers(0, q_levels, size=(n, n_actions))
        if q_levels
        else rng.normal(size=(n, n_actions))
    )
    tree.q[:n] = values
    tree.visits[:n] = rng.integers(0, 50, size=(n, n_actions))
    tree.history[:n] = np.abs(rng.normal(size=(n, 4))) * 10
    return tree


def grid(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.integers(0, d + 1, n) for d in DOMAIN]).astype(float)


def leaf_boxes(tree: Tree, leaves) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = node_boxes(tree)
    return lo[leaves], hi[leaves]


trees = st.builds(random_tree, st.integers(0, 10**6), st.integers(1, 25))


@settings(max_examples=60, deadline=None)
@given(t1=trees, t2=trees)
def test_merged_partition_is_the_overlay(t1: Tree, t2: Tree) -> None:
    result = merge(t1, t2)
    t3 = result.tree
    obs = grid(300, 1)
    l1, l2, l3 = t1.leaves_of(obs), t2.leaves_of(obs), t3.leaves_of(obs)
    lo1, hi1 = node_boxes(t1)
    lo2, hi2 = node_boxes(t2)
    lo3, hi3 = node_boxes(t3)
    # each observation's merged leaf is the intersection of its two input leaves
    np.testing.assert_array_equal(lo3[l3], np.maximum(lo1[l1], lo2[l2]))
    np.testing.assert_array_equal(hi3[l3], np.minimum(hi1[l1], hi2[l2]))
    np.testing.assert_array_equal(result.source1[l3], l1)
    np.testing.assert_array_equal(result.source2[l3], l2)
    assert t3.n_leaves <= t1.n_leaves * t2.n_leaves


@settings(max_examples=40, deadline=None)
@given(t1=trees)
def test_merging_with_a_one_leaf_tree_keeps_the_partition(t1: Tree) -> None:
    single = Tree(len(DOMAIN), 3)
    single.history[0] = [1.0, 1.0, 1.0, 0.0]
    for merged in (merge(t1, single).tree, merge(single, t1).tree):
        assert merged.n_leaves == t1.n_leaves
        obs = grid(200, 2)
        lo1, hi1 = node_boxes(t1)
        lo3, hi3 = node_boxes(merged)
        np.testing.assert_array_equal(lo3[merged.leaves_of(obs)], lo1[t1.leaves_of(obs)])
        np.testing.assert_array_equal(hi3[merged.leaves_of(obs)], hi1[t1.leaves_of(obs)])


def test_merged_values_are_blended_by_leaf_expertness() -> None:
    t1, t2 = Tree(1, 2), Tree(1, 2)
    t1.q[0], t1.history[0] = [1.0, 0.0], [0.0, 3.0, 0.0, 0.0]  # absolute expertness 3
    t2.q[0], t2.history[0] = [0.0, 1.0], [0.0, 1.0, 0.0, 0.0]  # 1
    merged = merge(t1, t2).tree
    np.testing.assert_allclose(merged.q[0], [0.75, 0.25])
    merged = merge(t1, t2, weighting="average").tree
    np.testing.assert_allclose(merged.q[0], [0.5, 0.5])
    merged = merge(t1, t2, weighting="experts").tree  # T1 is the more expert: keeps its own
    np.testing.assert_allclose(merged.q[0], [1.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(tree=trees, factor=st.sampled_from(["depth", "similarity"]))
def test_balance_keeps_every_observations_values(tree: Tree, factor: str) -> None:
    mass = np.random.default_rng(0).integers(0, 20, tree.n_nodes).astype(float)
    balanced, mapping = balance(tree, mass, factor)
    assert balanced.n_leaves == tree.n_leaves
    obs = grid(300, 3)
    np.testing.assert_array_equal(balanced.q[balanced.leaves_of(obs)], tree.q[tree.leaves_of(obs)])
    np.testing.assert_array_equal(mapping[tree.leaves_of(obs)], balanced.leaves_of(obs))
    Tree.from_arrays(balanced.n_features, balanced.n_actions, balanced.arrays())  # valid


@settings(max_examples=60, deadline=None)
@given(
    tree=st.builds(
        random_tree,
        st.integers(0, 10**6),
        st.integers(1, 25),
        q_levels=st.sampled_from([2, 3, None]),
    )
)
def test_prune_keeps_every_observations_greedy_action(tree: Tree) -> None:
    mass = np.random.default_rng(1).integers(0, 20, tree.n_nodes).astype(float)
    balanced, _ = balance(tree, mass, "similarity")
    balanced_mass = np.zeros(balanced.n_nodes)
    balanced_mass[balanced.leaves()] = 1.0
    pruned, pruned_mass = prune(balanced, balanced_mass)
    obs = grid(400, 4)
    before = np.argmax(tree.q[tree.leaves_of(obs)], axis=1)
    after = np.argmax(pruned.q[pruned.leaves_of(obs)], axis=1)
    np.testing.assert_array_equal(before, after)
    assert pruned.n_leaves <= tree.n_leaves
    assert pruned_mass[0] == balanced.n_leaves  # mass is conserved
    # no pair of sibling leaves that agree is left
    for node in range(pruned.n_nodes):
        lc, rc = pruned.left[node], pruned.right[node]
        if lc >= 0 and pruned.is_leaf(lc) and pruned.is_leaf(rc):
            assert np.argmax(pruned.q[lc]) != np.argmax(pruned.q[rc])


def test_pruned_values_follow_eq_5_1() -> None:
    tree = Tree(1, 2)
    left, right = tree.split(0, 0, 0.5)
    tree.q[left], tree.q[right] = [1.0, 0.0], [3.0, 2.0]
    mass = np.array([0.0, 1.0, 3.0])
    pruned, pruned_mass = prune(tree, mass)
    assert pruned.n_leaves == 1
    np.testing.assert_allclose(pruned.q[0], [0.25 * 1 + 0.75 * 3, 0.75 * 2])
    assert pruned_mass[0] == 4.0


@settings(max_examples=40, deadline=None)
@given(
    tree=st.builds(
        random_tree, st.integers(0, 10**6), st.integers(1, 9), q_levels=st.sampled_from([2, 3])
    ),
    factor=st.sampled_from(["depth", "similarity"]),
)
def test_balance_finds_the_best_tree_algorithm_2_finds(tree: Tree, factor: str) -> None:
    leaves = tree.leaves()
    lo, hi = leaf_boxes(tree, leaves)
    mass = np.random.default_rng(2).integers(1, 9, len(leaves)).astype(float)
    q = tree.q[leaves]
    found = solve(lo, hi, q, mass, factor)
    similarity, cost = algorithm2(lo, hi, q, mass, factor)
    assert found.similarity[0] == similarity if factor == "similarity" else True
    assert found.cost[0] == pytest.approx(cost)


@settings(max_examples=60, deadline=None)
@given(
    tree=st.builds(
        random_tree, st.integers(0, 10**6), st.integers(1, 7), q_levels=st.sampled_from([2, 3])
    ),
    empty=st.floats(0.0, 1.0),
    seed=st.integers(0, 10**6),
    factor=st.sampled_from(["depth", "similarity"]),
)
def test_balance_with_empty_leaves_is_the_best_of_every_tree(
    tree: Tree, empty: float, seed: int, factor: str
) -> None:
    """Leaves without samples (about ``empty`` of them): the memoised search, Algorithm 2
    and the enumeration of every tree over the partition agree."""
    leaves = tree.leaves()
    lo, hi = leaf_boxes(tree, leaves)
    rng = np.random.default_rng(seed)
    mass = np.where(rng.random(len(leaves)) < empty, 0.0, rng.integers(1, 9, len(leaves)))
    q = tree.q[leaves]
    found = solve(lo, hi, q, mass, factor)
    brute = all_trees(lo, hi, q, mass, factor)
    reference = algorithm2(lo, hi, q, mass, factor)
    if factor == "similarity":
        assert found.similarity[0] == brute[0] == reference[0]
    assert found.cost[0] == pytest.approx(brute[1])
    assert reference[1] == pytest.approx(brute[1])


def _grid_2x2(mass_pr: float = 10.0) -> tuple[Tree, np.ndarray]:
    """Issue 9's example: a 2x2 grid split first on x; P=(x0,y0), Q=(x1,y0), R=(x0,y1),
    S=(x1,y1); P and R hold samples, Q and S none; greedy P=1, Q=1, R=0, S=0."""
    tree = Tree(2, 2)
    x0, x1 = tree.split(0, 0, 0.5)
    p, r = tree.split(x0, 1, 0.5)
    q, s = tree.split(x1, 1, 0.5)
    tree.q[p] = tree.q[q] = [0.0, 1.0]
    tree.q[r] = tree.q[s] = [1.0, 0.0]
    mass = np.zeros(tree.n_nodes)
    mass[[p, r]] = mass_pr
    return tree, mass


def test_balance_takes_an_empty_leafs_greedy_action_from_its_own_values() -> None:
    """The thesis's optimum puts y at the root (similarity 2) and prunes to 2 leaves.
    Weighing an empty leaf's values by its zero mass made it look like action 0:
    x stayed at the root and pruning kept all 4 leaves."""
    tree, mass = _grid_2x2()
    balanced, _ = balance(tree, mass, "similarity")
    assert (balanced.feature[0], balanced.threshold[0]) == (1, 0.5)
    leaves = balanced.leaves()
    lo, hi = leaf_boxes(balanced, leaves)
    new_mass = np.zeros(balanced.n_nodes)
    obs = np.array([[0.0, 0.0]] * 10 + [[0.0, 1.0]] * 10)  # P's and R's samples
    new_mass[: balanced.n_nodes] = np.bincount(balanced.leaves_of(obs), minlength=balanced.n_nodes)
    found = solve(lo, hi, balanced.q[leaves], new_mass[leaves], "similarity")
    assert found.similarity[0] == 2
    pruned, _ = prune(balanced, new_mass)
    assert pruned.n_leaves == 2
    grid_obs = np.array([[x, y] for x in (0.0, 1.0) for y in (0.0, 1.0)])
    np.testing.assert_array_equal(  # every cell keeps its greedy action
        np.argmax(pruned.q[pruned.leaves_of(grid_obs)], axis=1),
        np.argmax(tree.q[tree.leaves_of(grid_obs)], axis=1),
    )


def test_balancing_moves_the_efficient_split_to_the_root() -> None:
    """Thesis Figure 5.3: a split at y first, x at both children; balanced: x at root."""
    tree = Tree(2, 2)
    low, high = tree.split(0, 1, 1.5)  # y
    a, b = tree.split(low, 0, 2.5)  # x on both sides
    c, d = tree.split(high, 0, 2.5)
    tree.q[a] = tree.q[c] = [1.0, 0.0]
    tree.q[b] = tree.q[d] = [0.0, 1.0]
    mass = np.zeros(tree.n_nodes)
    mass[[a, b, c, d]] = 1.0
    balanced, _ = balance(tree, mass, "similarity")
    assert (balanced.feature[0], balanced.threshold[0]) == (0, 2.5)
    pruned, _ = prune(balanced, np.where(balanced.feature < 0, 1.0, 0.0)[: balanced.n_nodes])
    assert pruned.n_leaves == 2


def test_contains() -> None:
    tree = random_tree(5, 10)
    lo, hi = node_boxes(tree)
    obs = grid(50, 5)
    inside = contains(lo, hi, obs)
    leaves = tree.leaves_of(obs)
    assert all(inside[leaf, i] for i, leaf in enumerate(leaves))
    assert (inside[tree.leaves()].sum(axis=0) == 1).all()  # leaves tile the space
