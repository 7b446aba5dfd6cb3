"""Node boundaries: the hyper-rectangle of the observation space each node covers.

A box is ``(lo, hi]`` on every feature: an observation is inside when
``lo < x <= hi`` (the root is unbounded).  A split ``x_f <= a`` sends the left
child ``(lo, a]`` and the right child ``(a, hi]``; a box is *splittable* by
``x_f = a`` when ``lo_f < a < hi_f``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.classtree import compiled
from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]


def node_boxes(tree: Tree) -> tuple[FloatArray, FloatArray]:
    """``(lo, hi)`` of every node, each ``(n_nodes, n_features)``.

    Children have larger ids than their parents, so one forward pass fills
    them (no recursion; a compiled loop, ``agents.classtree.kernels``).
    """
    n = tree.n_nodes
    lo, hi = compiled().node_boxes(
        tree.feature[:n], tree.threshold[:n], tree.left[:n], tree.right[:n], tree.n_features
    )
    return lo, hi


def contains(lo: FloatArray, hi: FloatArray, obs: FloatArray) -> NDArray[np.bool_]:
    """Whether each box holds each observation: ``(boxes, observations)``."""
    inside: NDArray[np.bool_] = np.all(
        (lo[:, None, :] < obs[None, :, :]) & (obs[None, :, :] <= hi[:, None, :]), axis=2
    )
    return inside
