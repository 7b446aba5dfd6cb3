"""Pruning: sibling leaves with the same greedy action become one leaf (thesis 5.3.2).

Bottom-up: an internal node whose two children are leaves with the same
greedy action (the first largest value) becomes a leaf whose values are its
children's weighted by their mass (eq. 5.1), with the sums of their visits,
history and mass; its parent may then be folded in turn.  A mass-weighted
average of two value vectors that share an argmax keeps that argmax, so every
observation keeps its greedy action.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]


def prune(tree: Tree, mass: FloatArray) -> tuple[Tree, FloatArray]:
    """The pruned tree and the mass of each of its nodes."""
    n = tree.n_nodes
    feature = tree.feature[:n].copy()
    q = tree.q[:n].copy()
    visits = tree.visits[:n].copy()
    history = tree.history[:n].copy()
    m = np.asarray(mass[:n], dtype=np.float64).copy()
    left, right = tree.left[:n], tree.right[:n]
    for node in range(n - 1, -1, -1):  # children have larger ids: they come first
        if feature[node] < 0:
            continue
        lc, rc = int(left[node]), int(right[node])
        m[node] = m[lc] + m[rc]
        if feature[lc] >= 0 or feature[rc] >= 0 or np.argmax(q[lc]) != np.argmax(q[rc]):
            continue
        total = m[lc] + m[rc]
        w1 = 0.5 if total == 0 else m[lc] / total
        q[node] = w1 * q[lc] + (1 - w1) * q[rc]
        visits[node] = visits[lc] + visits[rc]
        history[node] = history[lc] + history[rc]
        feature[node] = -1
    return compact(tree, feature, q, visits, history, m)


def compact(
    tree: Tree,
    feature: NDArray[np.int32],
    q: FloatArray,
    visits: NDArray[np.int64],
    history: FloatArray,
    mass: FloatArray,
) -> tuple[Tree, FloatArray]:
    """Rebuild the nodes reachable under ``feature`` (-1 marks new leaves), renumbered."""
    out = Tree(tree.n_features, tree.n_actions, capacity=max(64, tree.n_nodes))
    new_mass = [float(mass[0])]
    stack = [(0, 0)]  # (old node, new node)
    while stack:
        old, new = stack.pop()
        out.q[new], out.visits[new], out.history[new] = q[old], visits[old], history[old]
        if feature[old] < 0:
            continue
        lo, hi = out.split(new, int(feature[old]), float(tree.threshold[old]))
        out.q[new] = q[old]
        new_mass += [float(mass[tree.left[old]]), float(mass[tree.right[old]])]
        stack.append((int(tree.right[old]), hi))
        stack.append((int(tree.left[old]), lo))
    return out, np.array(new_mass)
