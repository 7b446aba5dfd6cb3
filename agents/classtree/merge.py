"""Merging two abstraction trees (thesis Algorithm 1).

``T3 = T1 + T2`` overlays the two partitions: T1's structure on top, and
below each leaf L of T1 the splits of T2 that cut L's box, in T2's pre-order
(a split of T2 that does not cut the box leads on into the one child of T2
that overlaps it).  This is what Algorithm 1 builds by inserting T2's nodes
into T1 one by one; it is not commutative, the partition is.

Every leaf of T3 is the intersection of one leaf of each input; its action
values blend theirs by weighted strategy sharing with *leaf expertness*
(``agents.sharing``; default: absolute expertness, learning from all, so a
leaf's weight is the magnitude of the rewards it has received).  T3 takes
T1's row of the weight matrix (T1 learns from T2, which matters only for
``weighting="experts"``).  Its visits and reward history are the inputs'
shares, split in proportion to each input's samples inside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from agents import sharing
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
    out = Tree.from_arrays(t1.n_features, t1.n_actions, t1.arrays())
    lo, hi = node_boxes(t1)
    boxes: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = [
        (lo[n], hi[n]) for n in range(t1.n_nodes)
    ]
    source1 = list(range(t1.n_nodes))
    source2 = [-1] * t1.n_nodes
    for leaf in t1.leaves().tolist():
        stack = [(leaf, 0)]
        while stack:
            node, other = stack.pop()
            if t2.is_leaf(other):
                source2[node] = other
                continue
            f, a = int(t2.feature[other]), float(t2.threshold[other])
            box_lo, box_hi = boxes[node]
            if box_lo[f] < a < box_hi[f]:  # splittable: insert T2's split here
                left, right = out.split(node, f, a)
                left_hi, right_lo = box_hi.copy(), box_lo.copy()
                left_hi[f], right_lo[f] = a, a
                boxes += [(box_lo, left_hi), (right_lo, box_hi)]
                source1 += [leaf, leaf]
                source2 += [-1, -1]
                # right first, so that the left subtree is built first (pre-order)
                stack.append((right, int(t2.right[other])))
                stack.append((left, int(t2.left[other])))
            elif a >= box_hi[f]:
                stack.append((node, int(t2.left[other])))
            else:
                stack.append((node, int(t2.right[other])))
    for node in range(t1.n_nodes):
        if not t1.is_leaf(node):
            source1[node] = -1
    return MergeResult(out, np.array(source1, dtype=np.int64), np.array(source2, dtype=np.int64))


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
    weigh = sharing.weighting(weighting)
    result = overlay(t1, t2)
    tree = result.tree
    leaves = tree.leaves()
    s1 = result.source1[leaves]
    s2 = result.source2[leaves]
    e1 = sharing.expertness(expertness, t1.history[s1])
    e2 = sharing.expertness(expertness, t2.history[s2])
    for k, leaf in enumerate(leaves.tolist()):
        w = weigh(np.array([e1[k], e2[k]]))[0]
        tree.q[leaf] = w[0] * t1.q[s1[k]] + w[1] * t2.q[s2[k]]
    f1 = np.ones(len(leaves)) if share1 is None else share1[leaves]
    f2 = np.ones(len(leaves)) if share2 is None else share2[leaves]
    tree.visits[leaves] = np.round(
        f1[:, None] * t1.visits[s1] + f2[:, None] * t2.visits[s2]
    ).astype(np.int64)
    tree.history[leaves] = f1[:, None] * t1.history[s1] + f2[:, None] * t2.history[s2]
    return result
