"""Pruning: sibling leaves with the same greedy action become one leaf (thesis 5.3.2).

Bottom-up: an internal node whose two children are leaves with the same
greedy action (the first largest value) becomes a leaf whose values are its
children's weighted by their mass (eq. 5.1), with the sums of their visits,
history and mass; its parent may then be folded in turn.  A mass-weighted
average of two value vectors that share an argmax keeps that argmax, so every
observation keeps its greedy action.  Both passes are compiled loops
(``agents.classtree.kernels``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.classtree import compiled
from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def prune(tree: Tree, mass: FloatArray) -> tuple[Tree, FloatArray]:
    """The pruned tree and the mass of each of its nodes."""
    pruned, pruned_mass, _ = prune_mapped(tree, mass)
    return pruned, pruned_mass


def prune_mapped(tree: Tree, mass: FloatArray) -> tuple[Tree, FloatArray, IntArray]:
    """``prune``, and for each node of ``tree`` the node of the pruned tree holding it:
    itself if kept, else the kept ancestor it was folded into (a leaf)."""
    n = tree.n_nodes
    feature = tree.feature[:n].copy()
    q = tree.q[:n].copy()
    visits = tree.visits[:n].copy()
    history = tree.history[:n].copy()
    m = np.asarray(mass[:n], dtype=np.float64).copy()
    kernels = compiled()
    kernels.fold(feature, tree.left[:n], tree.right[:n], q, visits, history, m)
    old_of, left, right, parent = kernels.renumber(feature, tree.left[:n], tree.right[:n])
    pruned, pruned_mass = _rebuilt(
        tree, old_of, feature, left, right, parent, q, visits, history, m
    )
    return pruned, pruned_mass, kernels.held_by(tree.parent[:n], old_of)


def compact(
    tree: Tree,
    feature: NDArray[np.int32],
    q: FloatArray,
    visits: NDArray[np.int64],
    history: FloatArray,
    mass: FloatArray,
) -> tuple[Tree, FloatArray]:
    """Rebuild the nodes reachable under ``feature`` (-1 marks new leaves), renumbered
    in pre-order (a node's children take the next two ids when it is reached)."""
    n = tree.n_nodes
    old_of, left, right, parent = compiled().renumber(feature, tree.left[:n], tree.right[:n])
    return _rebuilt(tree, old_of, feature, left, right, parent, q, visits, history, mass)


def _rebuilt(
    tree: Tree,
    old_of: IntArray,
    feature: NDArray[np.int32],
    left: NDArray[np.int32],
    right: NDArray[np.int32],
    parent: NDArray[np.int32],
    q: FloatArray,
    visits: NDArray[np.int64],
    history: FloatArray,
    mass: FloatArray,
) -> tuple[Tree, FloatArray]:
    inner = left >= 0
    out = Tree.from_arrays(
        tree.n_features,
        tree.n_actions,
        {
            "feature": np.where(inner, feature[old_of], -1).astype(np.int32),
            "threshold": np.where(inner, tree.threshold[old_of], 0.0),
            "left": left,
            "right": right,
            "parent": parent,
            "q": q[old_of],
            "visits": visits[old_of],
            "history": history[old_of],
        },
    )
    new_mass: FloatArray = np.asarray(mass, dtype=np.float64)[old_of]
    return out, new_mass
