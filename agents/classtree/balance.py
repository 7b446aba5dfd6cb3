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
cut is kept.  Only boxes reachable by valid cuts are visited.  The search and
the rebuilding of the tree are compiled loops (``agents.classtree.kernels``);
``agents.classtree.reference_pipeline`` keeps the numpy implementation they
replaced (issue 25), and the tests hold them to the same trees.

``mass`` is the number of samples per leaf (the thesis estimates
``P(S_i | S)`` by sample fractions); leaves without samples weigh zero in
their ancestors' values.  Masses are counts: with integral masses every cost
is an exact sum, so ties between cuts are decided the same whatever the order
of the additions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agents.classtree import compiled
from agents.classtree.boxes import node_boxes
from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
FACTORS = ("depth", "similarity")


@dataclass(frozen=True)
class Search:
    """Every box the search visited (box 0 is the root) and the best sub-tree over it.

    A box's ``cut`` indexes the cut arrays (-1: a box of one leaf); a cut is
    ``x_feature <= value`` with the boxes ``left`` and ``right`` on its sides.
    """

    count: IntArray
    """Leaves in each box."""
    start: IntArray
    """Where each box's leaves (indices, ascending) begin in ``members``."""
    members: IntArray
    cut: IntArray
    """The best cut of each box, -1 for a single leaf."""
    similarity: IntArray
    """Internal nodes whose children agree, in the best sub-tree of each box."""
    cost: FloatArray
    """Its ``sum_leaves mass * depth`` (depth below the box)."""
    greedy: IntArray
    """Each box's greedy action (eq. 5.1; see the module docstring)."""
    cut_feature: IntArray
    cut_value: FloatArray
    cut_left: IntArray
    cut_right: IntArray

    def __len__(self) -> int:
        return len(self.count)


def coordinate_ranks(lo: FloatArray, hi: FloatArray) -> tuple[IntArray, IntArray, list[FloatArray]]:
    """The leaves' box edges as ranks among each feature's distinct edges, and those edges.

    Ranks compare as the coordinates do, so the search can work on integers.

    Examples
    --------
    >>> lo = np.array([[-np.inf], [0.5]]); hi = np.array([[0.5], [np.inf]])
    >>> r_lo, r_hi, values = coordinate_ranks(lo, hi)
    >>> r_lo.ravel().tolist(), r_hi.ravel().tolist(), values[0].tolist()
    ([0, 1], [1, 2], [-inf, 0.5, inf])
    """
    n, d = lo.shape
    rank_lo = np.empty((n, d), dtype=np.int64)
    rank_hi = np.empty((n, d), dtype=np.int64)
    values = []
    for f in range(d):
        edges = np.unique(np.concatenate([lo[:, f], hi[:, f]]))
        rank_lo[:, f] = np.searchsorted(edges, lo[:, f])
        rank_hi[:, f] = np.searchsorted(edges, hi[:, f])
        values.append(edges)
    return rank_lo, rank_hi, values


def solve(lo: FloatArray, hi: FloatArray, q: FloatArray, mass: FloatArray, factor: str) -> Search:
    """The best sub-tree over every box reachable from the leaves' bounding box.

    ``lo``, ``hi``: the leaves' boxes ``(n, d)``; ``q`` their values, ``mass``
    their samples.  ``ValueError`` for an unknown factor, or leaves that do not
    tile their box.
    """
    if factor not in FACTORS:
        raise ValueError(f"unknown balance factor {factor!r}; valid: {', '.join(FACTORS)}")
    n = len(lo)
    weight = mass if mass.sum() > 0 else np.ones(n)
    weight = np.ascontiguousarray(weight, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    weighted = q * weight[:, None]
    kernels = compiled()
    rank_lo, rank_hi, values = coordinate_ranks(lo, hi)
    (_, count, start, members, cut_start, cut_count, cut_feature, cut_rank, left, right, ok) = (
        kernels.search(rank_lo, rank_hi)
    )
    if not ok:
        raise ValueError("the leaves do not tile their box: not a tree's partition")
    best, similarity, cost, greedy = kernels.score(
        count,
        start,
        members,
        cut_start,
        cut_count,
        left,
        right,
        weight,
        weighted,
        q,
        factor == "similarity",
    )
    cut_value = np.empty(len(cut_feature))
    for f, edges in enumerate(values):
        on_f = cut_feature == f
        cut_value[on_f] = edges[cut_rank[on_f]]
    return Search(
        count, start, members, best, similarity, cost, greedy, cut_feature, cut_value, left, right
    )


def balance(tree: Tree, mass: FloatArray, factor: str = "similarity") -> tuple[Tree, IntArray]:
    """A tree of the same partition maximising ``factor``; and old leaf -> new leaf.

    ``mass`` holds the samples of each node of ``tree`` (only leaves are read).
    Internal nodes get eq. 5.1 values (their leaves' values weighted by mass;
    the plain mean when none has mass), and the sums of their leaves' visits
    and history.
    """
    leaves = tree.leaves()
    lo_all, hi_all = node_boxes(tree)
    mass = np.asarray(mass, dtype=np.float64)
    found = solve(lo_all[leaves], hi_all[leaves], tree.q[leaves], mass[leaves], factor)
    kernels = compiled()
    n = 2 * len(leaves) - 1
    feature, threshold, left, right, parent, holds = kernels.build(
        found.cut,
        found.cut_feature,
        found.cut_value,
        found.cut_left,
        found.cut_right,
        found.start,
        found.members,
        n,
    )
    q = np.zeros((n, tree.n_actions))
    visits = np.zeros((n, tree.n_actions), dtype=np.int64)
    history = np.zeros((n, tree.history.shape[1]))
    mapping = np.full(tree.n_nodes, -1, dtype=np.int64)
    m = tree.n_nodes
    kernels.fill(
        feature,
        left,
        right,
        holds,
        leaves,
        tree.q[:m],
        tree.visits[:m],
        tree.history[:m],
        mass,
        q,
        visits,
        history,
        mapping,
    )
    out = Tree.from_arrays(
        tree.n_features,
        tree.n_actions,
        {
            "feature": feature,
            "threshold": threshold,
            "left": left,
            "right": right,
            "parent": parent,
            "q": q,
            "visits": visits,
            "history": history,
        },
    )
    return out, mapping
