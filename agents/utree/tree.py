"""The abstraction tree as parallel arrays indexed by node id.

Node 0 is the root.  For node ``n``: ``feature[n]`` is the split feature (-1 for
a leaf), ``threshold[n]`` the split value (an observation goes left when
``obs[feature] <= threshold``), ``left[n]``/``right[n]`` the children (-1 for a
leaf), ``parent[n]`` (-1 for the root).  ``q[n]`` holds the node's action
values and ``visits[n]`` how often each action was taken there; an internal
node keeps the values it had when it was split.  ``history[n]`` holds the
sums of the rewards received there (``HISTORY``: their sum, magnitudes,
positive part, negative part), the raw material of per-leaf expertness.

Walking the tree never recurses, so a tree of any depth is safe.  The arrays
are the state; plain-list copies of the four structure arrays serve the
per-step lookup (list indexing is several times faster than numpy scalar
indexing), kept in step by the only method that changes the structure,
``split``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from swarmtree.errors import TreeError

_STRUCTURE = ("feature", "threshold", "left", "right", "parent")
HISTORY = ("normal", "absolute", "positive", "negative")


class Tree:
    """An abstraction tree over ``n_features`` features and ``n_actions`` actions.

    Examples
    --------
    >>> t = Tree(n_features=2, n_actions=3)
    >>> left, right = t.split(0, feature=1, threshold=2.5)
    >>> t.leaf((9, 2)), t.leaf((0, 3)), t.n_leaves, t.depth()
    (1, 2, 2, 1)
    """

    def __init__(self, n_features: int, n_actions: int, capacity: int = 64) -> None:
        self.n_features = n_features
        self.n_actions = n_actions
        self.n_nodes = 1
        self.feature = np.full(capacity, -1, dtype=np.int32)
        self.threshold = np.zeros(capacity, dtype=np.float64)
        self.left = np.full(capacity, -1, dtype=np.int32)
        self.right = np.full(capacity, -1, dtype=np.int32)
        self.parent = np.full(capacity, -1, dtype=np.int32)
        self.q = np.zeros((capacity, n_actions), dtype=np.float64)
        self.visits = np.zeros((capacity, n_actions), dtype=np.int64)
        self.history = np.zeros((capacity, len(HISTORY)), dtype=np.float64)
        self._mirror()

    def _mirror(self) -> None:
        n = self.n_nodes
        self._feature: list[int] = self.feature[:n].tolist()
        self._threshold: list[float] = self.threshold[:n].tolist()
        self._left: list[int] = self.left[:n].tolist()
        self._right: list[int] = self.right[:n].tolist()

    @property
    def n_leaves(self) -> int:
        """Number of leaves (a binary tree has ``(n_nodes + 1) / 2``)."""
        return (self.n_nodes + 1) // 2

    def is_leaf(self, node: int) -> bool:
        """True when ``node`` has no children."""
        return self._feature[node] < 0

    def leaves(self) -> NDArray[np.int64]:
        """Ids of all leaves, ascending."""
        return np.flatnonzero(self.feature[: self.n_nodes] < 0)

    def leaf(self, obs: Sequence[float], start: int = 0) -> int:
        """The leaf ``obs`` falls in, descending from ``start``."""
        feature, threshold, left, right = self._feature, self._threshold, self._left, self._right
        node = start
        f = feature[node]
        while f >= 0:
            node = left[node] if obs[f] <= threshold[node] else right[node]
            f = feature[node]
        return node

    def leaves_of(
        self, obs: NDArray[np.float64], start: NDArray[np.int64] | None = None
    ) -> NDArray[np.int64]:
        """Leaves of many observations ``(m, d)`` at once, each descending from ``start``."""
        n = self.n_nodes
        feature, threshold = self.feature[:n], self.threshold[:n]
        left, right = self.left[:n], self.right[:n]
        nodes = np.zeros(len(obs), dtype=np.int64) if start is None else start.astype(np.int64)
        rows = np.arange(len(obs))
        inner = feature[nodes] >= 0
        while inner.any():
            idx = rows[inner]
            at = nodes[idx]
            go_left = obs[idx, feature[at]] <= threshold[at]
            nodes[idx] = np.where(go_left, left[at], right[at])
            inner[idx] = feature[nodes[idx]] >= 0
        return nodes

    def _grow(self) -> None:
        size = 2 * len(self.feature)
        for name, fill in (
            ("feature", -1),
            ("threshold", 0.0),
            ("left", -1),
            ("right", -1),
            ("parent", -1),
        ):
            old = getattr(self, name)
            new = np.full(size, fill, dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)
        for name in ("q", "visits", "history"):
            old = getattr(self, name)
            new = np.zeros((size, old.shape[1]), dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)

    def split(self, leaf: int, feature: int, threshold: float) -> tuple[int, int]:
        """Split ``leaf`` on ``obs[feature] <= threshold``; return ``(left, right)``.

        Both children start from the leaf's action values, with no visits and
        no reward history (the learner shares those out, ``UTree.split``).
        """
        if not self.is_leaf(leaf):
            raise TreeError(f"node {leaf} is not a leaf")
        if not 0 <= feature < self.n_features:
            raise TreeError(f"feature {feature} outside 0..{self.n_features - 1}")
        while self.n_nodes + 2 > len(self.feature):
            self._grow()
        lo, hi = self.n_nodes, self.n_nodes + 1
        self.n_nodes += 2
        self.feature[leaf], self.threshold[leaf] = feature, threshold
        self.left[leaf], self.right[leaf] = lo, hi
        self.parent[lo] = self.parent[hi] = leaf
        self.q[lo] = self.q[hi] = self.q[leaf]
        self._feature[leaf], self._threshold[leaf] = feature, float(threshold)
        self._left[leaf], self._right[leaf] = lo, hi
        self._feature += [-1, -1]
        self._threshold += [0.0, 0.0]
        self._left += [-1, -1]
        self._right += [-1, -1]
        return lo, hi

    def node_depths(self) -> NDArray[np.int64]:
        """Depth of every node (root 0), by one pass in id order.

        Children always have larger ids than their parent, so one forward pass
        suffices.
        """
        n = self.n_nodes
        depth = np.zeros(n, dtype=np.int64)
        parent = self.parent[:n]
        for node in range(1, n):
            depth[node] = depth[parent[node]] + 1
        return depth

    def depth(self) -> int:
        """Length of the longest root-to-leaf path."""
        return int(self.node_depths().max())

    # ------------------------------------------------------------ arrays

    def arrays(self) -> dict[str, NDArray[np.generic]]:
        """The tree as arrays trimmed to ``n_nodes`` (copies)."""
        n = self.n_nodes
        out: dict[str, NDArray[np.generic]] = {
            name: getattr(self, name)[:n].copy() for name in _STRUCTURE
        }
        out["q"] = self.q[:n].copy()
        out["visits"] = self.visits[:n].copy()
        out["history"] = self.history[:n].copy()
        return out

    @classmethod
    def from_arrays(
        cls, n_features: int, n_actions: int, arrays: dict[str, NDArray[np.generic]]
    ) -> Tree:
        """Rebuild a tree from ``arrays()``; ``TreeError`` if they are not one."""
        validate(n_features, n_actions, arrays)
        n = len(arrays["feature"])
        tree = cls(n_features, n_actions, capacity=max(64, n))
        tree.n_nodes = n
        for name in (*_STRUCTURE, "q", "visits", "history"):
            getattr(tree, name)[:n] = arrays[name]
        tree._mirror()
        return tree


def distinct(values: NDArray[np.generic]) -> bool:
    """Whether no value of the 1-D integer array ``values`` repeats.

    By sorting: numpy 2's ``np.unique`` (a hash table for integers) is about 80
    times slower on the node ids of a 60,000-leaf tree.

    Examples
    --------
    >>> distinct(np.array([3, 1, 2])), distinct(np.array([3, 1, 3])), distinct(np.array([]))
    (True, False, True)
    """
    ordered = np.sort(values)
    return bool(np.all(ordered[1:] != ordered[:-1]))


def validate(n_features: int, n_actions: int, arrays: dict[str, NDArray[np.generic]]) -> None:
    """Check that ``arrays`` describe a binary tree rooted at 0; ``TreeError`` if not.

    Every node but the root has exactly one parent that lists it as a child;
    children have larger ids than their parent (so there are no cycles); a
    node has both children or neither; features lie in range; thresholds and
    values are finite.
    """
    need = (*_STRUCTURE, "q", "visits", "history")
    missing = [name for name in need if name not in arrays]
    if missing:
        raise TreeError(f"missing tree arrays: {', '.join(missing)}")
    if np.ndim(arrays["feature"]) != 1:
        raise TreeError("tree array 'feature' must be one-dimensional")
    n = len(arrays["feature"])
    if n < 1 or n % 2 == 0:
        raise TreeError(f"a binary tree has an odd, positive number of nodes, not {n}")
    for name in _STRUCTURE:
        if arrays[name].shape != (n,):
            raise TreeError(f"tree array {name!r} has shape {arrays[name].shape}, expected ({n},)")
    for name, width in (("q", n_actions), ("visits", n_actions), ("history", len(HISTORY))):
        if arrays[name].shape != (n, width):
            raise TreeError(
                f"tree array {name!r} has shape {arrays[name].shape}, expected ({n}, {width})"
            )
    feature = arrays["feature"].astype(np.int64)
    left, right, parent = (arrays[k].astype(np.int64) for k in ("left", "right", "parent"))
    inner = feature >= 0
    if np.any(feature >= n_features) or np.any(feature < -1):
        raise TreeError(f"split features must lie in -1..{n_features - 1}")
    if np.any(inner != (left >= 0)) or np.any(inner != (right >= 0)):
        raise TreeError("a node must have a feature and both children, or none of them")
    ids = np.arange(n)
    for child in (left[inner], right[inner]):
        if np.any(child <= ids[inner]) or np.any(child >= n):
            raise TreeError("children must have larger ids than their parent, within the tree")
    children = np.concatenate([left[inner], right[inner]])
    if not distinct(children) or len(children) != n - 1:
        raise TreeError("every node but the root must be the child of exactly one node")
    expected_parent = np.full(n, -1)
    expected_parent[left[inner]] = ids[inner]
    expected_parent[right[inner]] = ids[inner]
    if not np.array_equal(expected_parent, parent):
        raise TreeError("parent links disagree with child links")
    if not np.all(np.isfinite(arrays["threshold"][inner])):
        raise TreeError("split thresholds must be finite")
    if not np.all(np.isfinite(arrays["q"])) or not np.all(np.isfinite(arrays["history"])):
        raise TreeError("action values and reward histories must be finite")
    if np.any(np.asarray(arrays["visits"], dtype=np.int64) < 0):
        raise TreeError("visit counts must be non-negative")
