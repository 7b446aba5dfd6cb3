"""The array tree: lookup, splitting, depth, round trips, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.utree.tree import Tree
from swarmtree.errors import TreeError


def random_tree(seed: int, splits: int, n_features: int = 3) -> Tree:
    rng = np.random.default_rng(seed)
    tree = Tree(n_features, 2)
    for _ in range(splits):
        leaves = tree.leaves()
        leaf = int(rng.choice(leaves))
        tree.split(leaf, int(rng.integers(n_features)), float(rng.integers(0, 10)) + 0.5)
    tree.q[: tree.n_nodes] = rng.normal(size=(tree.n_nodes, 2))
    return tree


def boxes(tree: Tree) -> dict[int, list[tuple[float, float]]]:
    """Each leaf's hyper-rectangle, walking from the root (low < x <= high)."""
    out = {}
    stack = [(0, [(-np.inf, np.inf)] * tree.n_features)]
    while stack:
        node, box = stack.pop()
        if tree.is_leaf(node):
            out[node] = box
            continue
        f, t = int(tree.feature[node]), float(tree.threshold[node])
        lo, hi = box[f]
        left, right = list(box), list(box)
        left[f], right[f] = (lo, min(hi, t)), (max(lo, t), hi)
        stack += [(int(tree.left[node]), left), (int(tree.right[node]), right)]
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), splits=st.integers(0, 40))
def test_lookup_finds_the_leaf_whose_box_holds_the_observation(seed: int, splits: int) -> None:
    tree = random_tree(seed, splits)
    rng = np.random.default_rng(seed + 1)
    obs = rng.integers(-1, 11, size=(200, 3)).astype(float)
    leaf_boxes = boxes(tree)
    assert len(leaf_boxes) == tree.n_leaves == splits + 1
    batch = tree.leaves_of(obs)
    for row, leaf in zip(obs, batch, strict=True):
        assert tree.leaf(row) == leaf
        assert all(lo < v <= hi for v, (lo, hi) in zip(row, leaf_boxes[int(leaf)], strict=True))


def test_split_children_start_from_the_parent_values() -> None:
    tree = Tree(2, 3)
    tree.q[0] = [1.0, 2.0, 3.0]
    tree.visits[0] = [4, 5, 6]
    left, right = tree.split(0, 0, 0.5)
    np.testing.assert_array_equal(tree.q[left], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(tree.q[right], [1.0, 2.0, 3.0])
    assert (
        tree.visits[left].sum() == 0
        and tree.leaf((0.5, 9)) == left
        and tree.leaf((0.6, 9)) == right
    )


def test_split_refuses_internal_nodes_and_bad_features() -> None:
    tree = Tree(2, 2)
    tree.split(0, 1, 3.0)
    with pytest.raises(TreeError, match="not a leaf"):
        tree.split(0, 0, 1.0)
    with pytest.raises(TreeError, match=r"outside 0\.\.1"):
        tree.split(1, 2, 1.0)


def test_a_very_deep_tree_needs_no_recursion() -> None:
    tree = Tree(1, 2)
    leaf = 0
    for i in range(5000):  # a chain: x <= i goes left (a leaf), the rest continues right
        _, leaf = tree.split(leaf, 0, i + 0.5)
    assert tree.depth() == 5000 and tree.n_leaves == 5001
    assert tree.leaf((4999.7,)) == leaf
    copy = Tree.from_arrays(1, 2, tree.arrays())
    assert copy.leaf((4999.7,)) == leaf and copy.depth() == 5000


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), splits=st.integers(0, 30))
def test_array_round_trip(seed: int, splits: int) -> None:
    tree = random_tree(seed, splits)
    copy = Tree.from_arrays(3, 2, tree.arrays())
    for name, array in tree.arrays().items():
        np.testing.assert_array_equal(copy.arrays()[name], array)
    copy.split(int(copy.leaves()[0]), 0, 1.5)  # the copy keeps working
    assert copy.n_leaves == tree.n_leaves + 1


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda a: a.pop("left"), "missing tree arrays: left"),
        (lambda a: a.__setitem__("parent", a["parent"][:-1]), "shape"),
        (lambda a: a["feature"].__setitem__(0, 7), "features must lie"),
        (lambda a: a["left"].__setitem__(0, 0), "larger ids"),
        (lambda a: a["threshold"].__setitem__(0, np.nan), "finite"),
        (lambda a: a["q"].__setitem__((1, 0), np.inf), "finite"),
        (lambda a: a["parent"].__setitem__(1, 2), "parent links"),
        (lambda a: a["visits"].__setitem__((0, 0), -1), "non-negative"),
    ],
)
def test_invalid_arrays_are_refused(damage, message: str) -> None:
    arrays = random_tree(3, 4).arrays()
    damage(arrays)
    with pytest.raises(TreeError, match=message):
        Tree.from_arrays(3, 2, arrays)
