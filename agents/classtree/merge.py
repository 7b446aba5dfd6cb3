"""Merging two abstraction trees (thesis Algorithm 1).

``T3 = T1 + T2`` overlays the two partitions: T1's structure on top, and
below each leaf L of T1 the splits of T2 that cut L's box, in T2's pre-order
(a split of T2 that does not cut the box leads on into the one child of T2
that overlaps it).  This is what Algorithm 1 builds by inserting T2's nodes
into T1 one by one; it is not commutative, the partition is.  The walk is a
compiled loop (``agents.classtree.kernels``).

Every leaf of T3 is the intersection of one leaf of each input; its action
values blend theirs by weighted strategy sharing with *leaf expertness*
(``agents.sharing``; default: absolute expertness, learning from all, so a
leaf's weight is the magnitude of the rewards it has received).  T3 takes
T1's row of the weight matrix (T1 learns from T2, which matters only for
``weighting="experts"``).  Its visits and reward history are the inputs'
shares, split in proportion to each input's samples inside it; at the end of a fold of
n trees they are divided by n (``per_robot``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agents import sharing
from agents.classtree import compiled
from agents.classtree.boxes import node_boxes
from agents.utree.tree import Tree


@dataclass(frozen=True)
class MergeResult:
    """The merged tree and, for each of its nodes, the input leaves it came from."""

    tree: Tree
    source1: NDArray[np.int64]
    """Leaf of T1 containing each node of T3 (-1 for T3's internal nodes above T1's leaves)."""
    source2: NDArray[np.int64]
    """Leaf of T2 for each leaf of T3 (-1 for internal nodes)."""


def overlay(t1: Tree, t2: Tree) -> MergeResult:
    """The merged structure (values still those of T1's leaves)."""
    if (t1.n_features, t1.n_actions) != (t2.n_features, t2.n_actions):
        raise ValueError("trees over different features or actions cannot be merged")
    lo, hi = node_boxes(t1)
    n1, n2 = t1.n_nodes, t2.n_nodes
    n, node, feature, threshold, source1, source2 = compiled().overlay(
        t1.feature[:n1],
        t1.threshold[:n1],
        t1.left[:n1],
        t1.right[:n1],
        lo,
        hi,
        t2.feature[:n2],
        t2.threshold[:n2],
        t2.left[:n2],
        t2.right[:n2],
    )
    arrays = {name: np.resize(a, (n, *a.shape[1:])) for name, a in t1.arrays().items()}
    added = np.arange(n1, n, dtype=np.int64)
    for name, fill in (("feature", -1), ("threshold", 0.0), ("left", -1), ("right", -1)):
        arrays[name][n1:] = fill
    for name in ("q", "visits", "history"):
        arrays[name][n1:] = 0
    arrays["feature"][node] = feature
    arrays["threshold"][node] = threshold
    arrays["left"][node] = added[0::2]
    arrays["right"][node] = added[1::2]
    arrays["parent"][added] = np.repeat(node, 2)
    # Tree.split gives both children their parent's values; parents come first.
    compiled().copy_down(arrays["parent"], arrays["q"], n1)
    return MergeResult(Tree.from_arrays(t1.n_features, t1.n_actions, arrays), source1, source2)


def blend(
    t1: Tree,
    t2: Tree,
    result: MergeResult,
    share1: NDArray[np.float64] | None = None,
    share2: NDArray[np.float64] | None = None,
    expertness: str = "absolute",
    weighting: str = "all",
) -> MergeResult:
    """``result`` (an ``overlay(t1, t2)``) with its leaf values, visits and history set
    (``merge``); the overlay's tree is changed in place and returned."""
    tree = result.tree
    leaves = tree.leaves()
    s1 = result.source1[leaves]
    s2 = result.source2[leaves]
    e1 = sharing.expertness(expertness, t1.history[s1])
    e2 = sharing.expertness(expertness, t2.history[s2])
    w = sharing.first_rows(weighting, np.column_stack([e1, e2]))
    tree.q[leaves] = w[:, :1] * t1.q[s1] + w[:, 1:] * t2.q[s2]
    f1 = np.ones(len(leaves)) if share1 is None else share1[leaves]
    f2 = np.ones(len(leaves)) if share2 is None else share2[leaves]
    tree.visits[leaves] = np.round(
        f1[:, None] * t1.visits[s1] + f2[:, None] * t2.visits[s2]
    ).astype(np.int64)
    tree.history[leaves] = f1[:, None] * t1.history[s1] + f2[:, None] * t2.history[s2]
    return result


def merge(
    t1: Tree,
    t2: Tree,
    share1: NDArray[np.float64] | None = None,
    share2: NDArray[np.float64] | None = None,
    expertness: str = "absolute",
    weighting: str = "all",
) -> MergeResult:
    """``T1 + T2`` with leaf values blended by weighted strategy sharing.

    ``share1[n]`` is the fraction of T1-leaf ``source1[n]``'s samples that lie
    in T3-leaf ``n`` (likewise ``share2``); they split visits and history.
    Without them, shares are 1 (each T3 leaf gets its input leaves' full record).
    """
    sharing.weighting(weighting)  # an unknown weighting fails before any work
    return blend(t1, t2, overlay(t1, t2), share1, share2, expertness, weighting)


def per_robot(tree: Tree, n: int) -> Tree:
    """``tree`` (the fold of ``n`` trees) with its visits and reward history divided by
    ``n``, in place: the record of one robot of the ``n``, not their sum.

    Every robot adopts the merged tree and the next round merges their trees again, so
    a summed record would count the shared part once per robot in every round: it grew
    ``n``-fold a round (measured: visit counts past the wire's limit, 2**48, after 35
    rounds of two robots).  Divided, it grows by the robots' mean new experience a
    round.  Within one merge the scale is uniform, so the leaves' weights (ratios of
    history) and masses are unchanged; visits are rounded to integers.
    """
    m = tree.n_nodes
    tree.visits[:m] = np.rint(tree.visits[:m] / n).astype(np.int64)
    tree.history[:m] /= n
    return tree
