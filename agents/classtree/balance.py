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

    def greedy(self) -> int:
        """The greedy action of the box's values (eq. 5.1; see the module docstring)."""
        return int(np.argmax(self.qsum if self.mass > 0 else self.usum))


def _key(lo: FloatArray, hi: FloatArray) -> tuple[bytes, bytes]:
    return lo.tobytes(), hi.tobytes()


def _cuts(
    lo: FloatArray, hi: FloatArray, members: IntArray, box_lo: FloatArray, box_hi: FloatArray
) -> list[tuple[int, float]]:
    """Every (feature, coordinate) that splits the box without cutting a leaf."""
    cuts = []
    for f in range(lo.shape[1]):
        leaf_lo, leaf_hi = lo[members, f], hi[members, f]
        order = np.argsort(leaf_lo, kind="stable")
        sorted_lo = leaf_lo[order]
        reach = np.maximum.accumulate(leaf_hi[order])
        for a in np.unique(leaf_hi):
            if not box_lo[f] < a < box_hi[f]:
                continue
            k = int(np.searchsorted(sorted_lo, a, side="left"))  # leaves starting below a
            if 0 < k < len(members) and reach[k - 1] <= a:
                cuts.append((f, float(a)))
    return cuts


def solve(
    lo: FloatArray, hi: FloatArray, q: FloatArray, mass: FloatArray, factor: str
) -> tuple[dict[tuple[bytes, bytes], _Solved], tuple[bytes, bytes]]:
    """The memo of best sub-trees over the leaves' boxes, and the root's key."""
    if factor not in FACTORS:
        raise ValueError(f"unknown balance factor {factor!r}; valid: {', '.join(FACTORS)}")
    n = len(lo)
    weight = mass if mass.sum() > 0 else np.ones(n)
    root_lo = lo.min(axis=0)
    root_hi = hi.max(axis=0)
    memo: dict[tuple[bytes, bytes], _Solved] = {}
    root = _key(root_lo, root_hi)
    # Stack entries: (box lo, box hi, member leaves, cuts or None when first seen).
    stack: list[tuple[FloatArray, FloatArray, IntArray, list[tuple[int, float]] | None]] = [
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
                None, None, None, 0, 0.0, float(weight[leaf]), q[leaf] * weight[leaf], 1, q[leaf]
            )
            continue
        if cuts is None:
            cuts = _cuts(lo, hi, members, box_lo, box_hi)
            if not cuts:
                raise ValueError("the leaves do not tile their box: not a tree's partition")
            stack.append((box_lo, box_hi, members, cuts))
            for f, a in cuts:
                left = members[hi[members, f] <= a]
                right = members[lo[members, f] >= a]
                l_hi, r_lo = box_hi.copy(), box_lo.copy()
                l_hi[f], r_lo[f] = a, a
                if _key(box_lo, l_hi) not in memo:
                    stack.append((box_lo, l_hi, left, None))
                if _key(r_lo, box_hi) not in memo:
                    stack.append((r_lo, box_hi, right, None))
            continue
        best: _Solved | None = None
        for f, a in cuts:
            l_hi, r_lo = box_hi.copy(), box_lo.copy()
            l_hi[f], r_lo[f] = a, a
            lk, rk = _key(box_lo, l_hi), _key(r_lo, box_hi)
            ls, rs = memo[lk], memo[rk]
            mass_sum = ls.mass + rs.mass
            cost = ls.cost + rs.cost + mass_sum
            agree = int(ls.greedy() == rs.greedy())
            similarity = ls.similarity + rs.similarity + agree
            candidate = _Solved(
                (f, a),
                lk,
                rk,
                similarity,
                cost,
                mass_sum,
                ls.qsum + rs.qsum,
                ls.count + rs.count,
                ls.usum + rs.usum,
            )
            if best is None or _better(candidate, best, factor):
                best = candidate
        assert best is not None
        memo[key] = best
    return memo, root


def _better(a: _Solved, b: _Solved, factor: str) -> bool:
    if factor == "similarity" and a.similarity != b.similarity:
        return a.similarity > b.similarity
    return a.cost < b.cost - 1e-12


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
