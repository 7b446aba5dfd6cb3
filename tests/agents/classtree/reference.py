"""A direct implementation of the thesis's Algorithm 2 (bottom-up balance), O(L^4).

Written the obvious way, for testing ``agents.classtree.balance`` and for the
benchmark's comparison at small L.  ``lists[k]`` holds the boxes made of k+1
leaves; every pair of combinable boxes (disjoint, and their union a box) is
combined, and for each box only the best sub-tree is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Node:
    lo: np.ndarray
    hi: np.ndarray
    members: frozenset
    similarity: int
    cost: float
    mass: float
    qsum: np.ndarray


def _combinable(a: Node, b: Node) -> int | None:
    """The axis along which a and b are adjacent with equal extents elsewhere."""
    if a.members & b.members:
        return None
    axis = None
    for f in range(len(a.lo)):
        if a.lo[f] == b.lo[f] and a.hi[f] == b.hi[f]:
            continue
        if axis is not None:
            return None
        if a.hi[f] == b.lo[f] or b.hi[f] == a.lo[f]:
            axis = f
        else:
            return None
    return axis


def algorithm2(lo, hi, q, mass, factor: str):
    """(similarity, cost) of the best tree over all that represent the partition."""
    n = len(lo)
    weight = mass if mass.sum() > 0 else np.ones(n)
    lists: list[dict[bytes, Node]] = [dict() for _ in range(n)]
    for i in range(n):
        lists[0][lo[i].tobytes() + hi[i].tobytes()] = Node(
            lo[i], hi[i], frozenset([i]), 0, 0.0, float(weight[i]), q[i] * weight[i]
        )
    for i in range(2, n + 1):
        for j in range(i // 2, 0, -1):
            first, second = list(lists[j - 1].values()), list(lists[i - j - 1].values())
            for p, a in enumerate(first):
                for r, b in enumerate(second):
                    if j - 1 == i - j - 1 and r >= p:
                        continue
                    axis = _combinable(a, b)
                    if axis is None:
                        continue
                    lo12, hi12 = np.minimum(a.lo, b.lo), np.maximum(a.hi, b.hi)
                    agree = int(np.argmax(a.qsum) == np.argmax(b.qsum))
                    node = Node(
                        lo12,
                        hi12,
                        a.members | b.members,
                        a.similarity + b.similarity + agree,
                        a.cost + b.cost + a.mass + b.mass,
                        a.mass + b.mass,
                        a.qsum + b.qsum,
                    )
                    key = lo12.tobytes() + hi12.tobytes()
                    best = lists[i - 1].get(key)
                    if best is None or _better(node, best, factor):
                        lists[i - 1][key] = node
    (whole,) = lists[n - 1].values()
    return whole.similarity, whole.cost


def _better(a: Node, b: Node, factor: str) -> bool:
    if factor == "similarity" and a.similarity != b.similarity:
        return a.similarity > b.similarity
    return a.cost < b.cost - 1e-12
