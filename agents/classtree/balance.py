"""Balancing an abstraction tree (thesis Algorithm 2), without its O(L^4) cost.

Many trees represent one partition.  ``balance`` returns, among all of them,
one that maximises a *balance factor*, keeping every leaf (box, values,
visits, history) as it is:

* ``depth``: the inverse of the mass-weighted average leaf depth, i.e. the
  smallest ``sum_leaves mass * depth`` (search-efficient trees);
* ``similarity``: the number of internal nodes whose two children have the
  same greedy action, so that pruning can fold them; ties go to the smaller
  depth cost.  A leaf's greedy action is that of its own action values ("the
  greedy action of a leaf is easily specified from its action-values"); an
  internal node's values are its leaves' values weighted by their mass (eq.
  5.1), or their plain mean when none of its leaves holds a sample (eq. 5.1
  has no weights then).  Either way a node's values depend only on which
  leaves it covers, not on the sub-tree's shape, so the memoised search below
  is exact.

The thesis combines boxes bottom-up over all pairs of sub-results, O(L^4)
(its Figure 5.11).  Here a memoised search starts from the root box: a box's
valid cuts are the coordinates, on each feature, that no leaf inside it
straddles; each cut's two sides are solved once (memo by box) and the best
cut is kept.  Only boxes reachable by valid cuts are visited, and a box's
cuts are found by one sort per feature.  The walk uses an explicit stack.

``mass`` is the number of samples per leaf (the thesis estimates
``P(S_i | S)`` by sample fractions); leaves without samples weigh zero in
their ancestors' values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agents.classtree.boxes import node_boxes
from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
FACTORS = ("depth", "similarity")


@dataclass
class _Solved:
    cut: tuple[int, float] | None  # None: a single leaf
    left: tuple[bytes, bytes] | None
    right: tuple[bytes, bytes] | None
    similarity: int
    cost: float
    mass: float
    qsum: FloatArray  # mass-weighted sum of the leaves' values
    count: int  # leaves covered
    usum: FloatArray  # plain sum of the leaves' values
    act: int = -1
    """The greedy action of the box's values (eq. 5.1; see the module docstring)."""

    def __post_init__(self) -> None:
        self.act = int(np.argmax(self.qsum if self.mass > 0 else self.usum))

    def greedy(self) -> int:
        """The greedy action of the box's values."""
        return self.act


def _key(lo: FloatArray, hi: FloatArray) -> tuple[bytes, bytes]:
    return lo.tobytes(), hi.tobytes()


SMALL_BOX = 48
"""Boxes of at most this many leaves find their cuts by one comparison of every leaf
with every other (m x m x d booleans); larger ones sort each feature once."""


def _cuts(
    lo: FloatArray, hi: FloatArray, members: IntArray, box_lo: FloatArray, box_hi: FloatArray
) -> list[tuple[int, float]]:
    """Every (feature, coordinate) that splits the box without cutting a leaf, by feature,
    then coordinate.

    A leaf's upper edge ``a`` on feature f cuts the box cleanly when it lies strictly
    inside the box, some leaves start below it (``0 < k < m``), and none of those
    reaches past it.  All features and all candidate edges at once.
    """
    low, high = lo[members], hi[members]  # (m, d)
    m, d = low.shape
    inside = (box_lo < high) & (high < box_hi)
    if m <= SMALL_BOX:
        below = low[None, :, :] < high[:, None, :]  # (candidate i, leaf j, feature)
        k = below.sum(axis=1)
        reach = np.where(below, high[None, :, :], -np.inf).max(axis=1)
    else:
        order = np.argsort(low, axis=0, kind="stable")
        sorted_lo = np.take_along_axis(low, order, axis=0)
        running = np.maximum.accumulate(np.take_along_axis(high, order, axis=0), axis=0)
        k = np.empty((m, d), dtype=np.int64)
        for f in range(d):
            k[:, f] = np.searchsorted(sorted_lo[:, f], high[:, f], side="left")
        reach = np.take_along_axis(running, np.maximum(k - 1, 0), axis=0)
    ok = inside & (k > 0) & (k < m) & (reach <= high)
    rows, features = np.nonzero(ok)
    if rows.size == 0:
        return []
    values = high[rows, features]
    ordered = np.lexsort((values, features))
    f_sorted, v_sorted = features[ordered], values[ordered]
    keep = np.ones(len(ordered), dtype=bool)
    keep[1:] = (f_sorted[1:] != f_sorted[:-1]) | (v_sorted[1:] != v_sorted[:-1])
    return list(zip(f_sorted[keep].tolist(), v_sorted[keep].tolist(), strict=True))


def solve(
    lo: FloatArray, hi: FloatArray, q: FloatArray, mass: FloatArray, factor: str
) -> tuple[dict[tuple[bytes, bytes], _Solved], tuple[bytes, bytes]]:
    """The memo of best sub-trees over the leaves' boxes, and the root's key."""
    if factor not in FACTORS:
        raise ValueError(f"unknown balance factor {factor!r}; valid: {', '.join(FACTORS)}")
    n = len(lo)
    weight = mass if mass.sum() > 0 else np.ones(n)
    weighted = q * weight[:, None]
    root_lo = lo.min(axis=0)
    root_hi = hi.max(axis=0)
    memo: dict[tuple[bytes, bytes], _Solved] = {}
    root = _key(root_lo, root_hi)
    similarity_first = factor == "similarity"
    Pending = list[tuple[int, float, tuple[bytes, bytes], tuple[bytes, bytes]]]
    # Stack entries: (box lo, box hi, member leaves, the cuts with their children's keys, or
    # None when first seen).  A box is pushed again below its children, so it is solved after.
    stack: list[tuple[FloatArray, FloatArray, IntArray, Pending | None]] = [
        (root_lo, root_hi, np.arange(n), None)
    ]
    while stack:
        box_lo, box_hi, members, cuts = stack.pop()
        key = _key(box_lo, box_hi)
        if key in memo:
            continue
        if len(members) == 1:
            leaf = int(members[0])
            memo[key] = _Solved(
                None, None, None, 0, 0.0, float(weight[leaf]), weighted[leaf], 1, q[leaf]
            )
            continue
        if cuts is None:
            found = _cuts(lo, hi, members, box_lo, box_hi)
            if not found:
                raise ValueError("the leaves do not tile their box: not a tree's partition")
            pending: Pending = []
            stack.append((box_lo, box_hi, members, pending))
            for f, a in found:
                l_hi, r_lo = box_hi.copy(), box_lo.copy()
                l_hi[f], r_lo[f] = a, a
                lk, rk = (key[0], l_hi.tobytes()), (r_lo.tobytes(), key[1])
                pending.append((f, a, lk, rk))
                if lk not in memo:
                    stack.append((box_lo, l_hi, members[hi[members, f] <= a], None))
                if rk not in memo:
                    stack.append((r_lo, box_hi, members[lo[members, f] >= a], None))
            continue
        # Every sub-tree over this box has the same mass and values (they depend only on
        # the leaves covered), so only similarity and cost differ between the cuts.
        box_mass = float(weight[members].sum())
        best = None
        best_similarity, best_cost = -1, np.inf
        for f, a, lk, rk in cuts:
            ls, rs = memo[lk], memo[rk]
            cost = ls.cost + rs.cost + box_mass
            similarity = ls.similarity + rs.similarity + (ls.act == rs.act)
            if best is None:
                better = True
            elif similarity_first and similarity != best_similarity:
                better = similarity > best_similarity
            else:
                better = cost < best_cost - 1e-12
            if better:
                best, best_similarity, best_cost = (f, a, lk, rk), similarity, cost
        assert best is not None
        f, a, lk, rk = best
        memo[key] = _Solved(
            (f, a),
            lk,
            rk,
            best_similarity,
            best_cost,
            box_mass,
            weighted[members].sum(axis=0),
            len(members),
            q[members].sum(axis=0),
        )
    return memo, root


def balance(tree: Tree, mass: FloatArray, factor: str = "similarity") -> tuple[Tree, IntArray]:
    """A tree of the same partition maximising ``factor``; and old leaf -> new leaf.

    ``mass`` holds the samples of each node of ``tree`` (only leaves are read).
    Internal nodes get eq. 5.1 values (their leaves' values weighted by mass;
    the plain mean when none has mass), and the sums of their leaves' visits
    and history.
    """
    leaves = tree.leaves()
    lo_all, hi_all = node_boxes(tree)
    lo, hi = lo_all[leaves], hi_all[leaves]
    leaf_mass = mass[leaves].astype(np.float64)
    memo, root = solve(lo, hi, tree.q[leaves], leaf_mass, factor)
    # Map each solved leaf box back to its leaf.
    leaf_of = {_key(lo[i], hi[i]): i for i in range(len(leaves))}
    out = Tree(tree.n_features, tree.n_actions, capacity=max(64, tree.n_nodes))
    mapping = np.full(tree.n_nodes, -1, dtype=np.int64)
    node_of_key: list[tuple[int, tuple[bytes, bytes]]] = [(0, root)]
    order: list[tuple[int, list[int]]] = []  # (new node, its leaves) to fill values bottom-up
    while node_of_key:
        node, key = node_of_key.pop()
        solved = memo[key]
        if solved.cut is None:
            i = leaf_of[key]
            old = int(leaves[i])
            out.q[node], out.visits[node], out.history[node] = (
                tree.q[old],
                tree.visits[old],
                tree.history[old],
            )
            mapping[old] = node
            continue
        f, a = solved.cut
        left, right = out.split(node, f, a)
        assert solved.left is not None and solved.right is not None
        node_of_key.append((right, solved.right))
        node_of_key.append((left, solved.left))
        order.append((node, [left, right]))
    mass_of = np.zeros(out.n_nodes)
    count_of = np.zeros(out.n_nodes)
    qsum = np.zeros((out.n_nodes, tree.n_actions))
    usum = np.zeros((out.n_nodes, tree.n_actions))
    for old, new in enumerate(mapping):
        if new >= 0:
            mass_of[new], count_of[new] = mass[old], 1.0
            qsum[new], usum[new] = tree.q[old] * mass[old], tree.q[old]
    for node, (left, right) in reversed(order):  # children before parents
        mass_of[node] = mass_of[left] + mass_of[right]
        count_of[node] = count_of[left] + count_of[right]
        qsum[node] = qsum[left] + qsum[right]
        usum[node] = usum[left] + usum[right]
        out.q[node] = (
            qsum[node] / mass_of[node] if mass_of[node] > 0 else usum[node] / count_of[node]
        )
        out.visits[node] = out.visits[left] + out.visits[right]
        out.history[node] = out.history[left] + out.history[right]
    return out, mapping
