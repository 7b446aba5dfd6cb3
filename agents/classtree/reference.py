"""Brute-force balance: the thesis's Algorithm 2 (bottom-up, O(L^4)) and an enumeration.

Written the obvious way, as the references the tests hold
``agents.classtree.balance`` to and the anchor of the CLASS benchmark at small
L; nothing else should call them.  ``lists[k]`` holds the boxes made of k+1
leaves; every pair of combinable boxes (disjoint, and their union a box) is
combined, and for each box only the best sub-tree is kept.

``all_trees`` is more naive still: it enumerates every tree that represents
the partition and scores each one directly on its nodes, with no memo.

Greedy actions follow the thesis: a leaf's from its own action values; an
internal node's from its leaves' values weighted by mass (eq. 5.1), their
plain mean when none of them has mass.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass
class Node:
    """A box of Algorithm 2's lists with the best sub-tree found over it."""

    lo: FloatArray
    hi: FloatArray
    members: frozenset[int]
    similarity: int
    cost: float
    mass: float
    qsum: FloatArray
    count: int = 1
    usum: FloatArray = field(default_factory=lambda: np.zeros(0))

    def greedy(self) -> int:
        """The box's greedy action (eq. 5.1; plain mean without mass)."""
        return int(np.argmax(self.qsum if self.mass > 0 else self.usum))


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


def algorithm2(
    lo: FloatArray, hi: FloatArray, q: FloatArray, mass: FloatArray, factor: str
) -> tuple[int, float]:
    """(similarity, cost) of the best tree over all that represent the partition."""
    n = len(lo)
    weight = mass if mass.sum() > 0 else np.ones(n)
    lists: list[dict[bytes, Node]] = [{} for _ in range(n)]
    for i in range(n):
        lists[0][lo[i].tobytes() + hi[i].tobytes()] = Node(
            lo[i], hi[i], frozenset([i]), 0, 0.0, float(weight[i]), q[i] * weight[i], 1, q[i]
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
                    agree = int(a.greedy() == b.greedy())
                    node = Node(
                        lo12,
                        hi12,
                        a.members | b.members,
                        a.similarity + b.similarity + agree,
                        a.cost + b.cost + a.mass + b.mass,
                        a.mass + b.mass,
                        a.qsum + b.qsum,
                        a.count + b.count,
                        a.usum + b.usum,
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


def all_trees(
    lo: FloatArray, hi: FloatArray, q: FloatArray, mass: FloatArray, factor: str
) -> tuple[int, float]:
    """(similarity, cost) of the best of *every* tree over the partition, by enumeration.

    A tree is built top-down: a box of one leaf is that leaf; otherwise every
    coordinate that cuts the box without cutting a leaf is tried as its split.
    Each complete tree is scored on its own nodes: similarity counts internal
    nodes whose children's greedy actions agree, cost is the sum over leaves
    of weight x depth.  Exponential: keep the leaf count small (<= 8).
    """
    n = len(lo)
    weight = mass if mass.sum() > 0 else np.ones(n)

    def node_value(members: list[int]) -> FloatArray:
        m = float(weight[members].sum())
        if m > 0:
            value: FloatArray = (q[members] * weight[members, None]).sum(axis=0) / m
            return value
        mean: FloatArray = q[members].mean(axis=0)
        return mean

    def trees(over: Iterable[int]) -> list[tuple[int, float]]:
        """Every tree over the leaves ``over`` as (similarity, cost)."""
        members = tuple(sorted(over))
        if len(members) == 1:
            return [(0, 0.0)]
        idx = np.array(members)
        out = []
        for f in range(lo.shape[1]):
            for a in np.unique(hi[idx, f]):
                left = [i for i in members if hi[i, f] <= a]
                right = [i for i in members if lo[i, f] >= a]
                if not left or not right or len(left) + len(right) != len(members):
                    continue
                agree = int(np.argmax(node_value(left)) == np.argmax(node_value(right)))
                mass_here = float(weight[idx].sum())
                for ls, lc in trees(left):
                    for rs, rc in trees(right):
                        out.append((ls + rs + agree, lc + rc + mass_here))
        return out

    scored = trees(range(n))
    if factor == "similarity":
        best = max(s for s, _ in scored)
        return best, min(c for s, c in scored if s == best)
    cheapest = min(c for _, c in scored)
    return max(s for s, c in scored if c == cheapest), cheapest
