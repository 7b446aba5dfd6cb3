"""Node boundaries: the hyper-rectangle of the observation space each node covers.

A box is ``(lo, hi]`` on every feature: an observation is inside when
``lo < x <= hi`` (the root is unbounded).  A split ``x_f <= a`` sends the left
child ``(lo, a]`` and the right child ``(a, hi]``; a box is *splittable* by
``x_f = a`` when ``lo_f < a < hi_f``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]


def node_boxes(tree: Tree) -> tuple[FloatArray, FloatArray]:
    """``(lo, hi)`` of every node, each ``(n_nodes, n_features)``.

    Children have larger ids than their parents, so one forward pass fills
    them (no recursion).
    """
    n, d = tree.n_nodes, tree.n_features
    lo = np.full((n, d), -np.inf)
    hi = np.full((n, d), np.inf)
    feature, threshold, left = tree.feature, tree.threshold, tree.left
    for node in range(n):
        f = int(feature[node])
        if f < 0:
            continue
        a, lc, rc = float(threshold[node]), int(left[node]), int(tree.right[node])
        lo[lc], hi[lc] = lo[node], hi[node]
        lo[rc], hi[rc] = lo[node], hi[node]
        hi[lc, f] = min(hi[node, f], a)
        lo[rc, f] = max(lo[node, f], a)
    return lo, hi


def contains(lo: FloatArray, hi: FloatArray, obs: FloatArray) -> NDArray[np.bool_]:
    """Whether each box holds each observation: ``(boxes, observations)``."""
    inside: NDArray[np.bool_] = np.all(
        (lo[:, None, :] < obs[None, :, :]) & (obs[None, :, :] <= hi[:, None, :]), axis=2
    )
    return inside
