"""The CLASS pipeline as it stood before issue 25: the reference for the compiled one.

Today's ``agents.classtree`` (``balance``, ``merge``, ``prune``, ``pipeline``)
computes the same trees with compiled loops (``agents.classtree.kernels``).
This module keeps the implementation they replaced, copied unchanged from
``boxes.py``, ``balance.py``, ``merge.py``, ``prune.py`` and ``pipeline.py`` at
commit 90ce9f1 (memoised search over boxes with one numpy pass per box,
trees rebuilt by ``Tree.split`` one node at a time), so that

* the tests hold the compiled pipeline to it: the same result learner, leaf for
  leaf and sample for sample (``tests/agents/classtree/test_class_speed_equal.py``);
* ``benchmarks/class_combine.py`` times it beside the compiled pipeline in the
  same run (issue 25 asks for at least 20 times faster).

Nothing else should call it.  The result types (``Samples``, ``ClassResult``,
``MergeResult``) are the pipeline's own, so results compare field by field;
the learner's sample store is today's (``agents.utree.samples``), filled block
by block through ``SampleStore.load_block`` as before.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents import sharing
from agents.classtree.balance import FACTORS
from agents.classtree.merge import MergeResult, per_robot
from agents.classtree.pipeline import ClassResult, Samples
from agents.utree.learner import UTree
from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


# ------------------------------------------------------------ boxes.py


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


# ------------------------------------------------------------ balance.py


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
    act: int = -1
    """The greedy action of the box's values (eq. 5.1; see the module docstring)."""

    def __post_init__(self) -> None:
        self.act = int(np.argmax(self.qsum if self.mass > 0 else self.usum))

    def greedy(self) -> int:
        """The greedy action of the box's values."""
        return self.act


def _key(lo: FloatArray, hi: FloatArray) -> tuple[bytes, bytes]:
    return lo.tobytes(), hi.tobytes()


SMALL_BOX = 48
"""Boxes of at most this many leaves find their cuts by one comparison of every leaf
with every other (m x m x d booleans); larger ones sort each feature once."""


def _cuts(
    lo: FloatArray, hi: FloatArray, members: IntArray, box_lo: FloatArray, box_hi: FloatArray
) -> list[tuple[int, float]]:
    """Every (feature, coordinate) that splits the box without cutting a leaf, by feature,
    then coordinate.

    A leaf's upper edge ``a`` on feature f cuts the box cleanly when it lies strictly
    inside the box, some leaves start below it (``0 < k < m``), and none of those
    reaches past it.  All features and all candidate edges at once.
    """
    low, high = lo[members], hi[members]  # (m, d)
    m, d = low.shape
    inside = (box_lo < high) & (high < box_hi)
    if m <= SMALL_BOX:
        below = low[None, :, :] < high[:, None, :]  # (candidate i, leaf j, feature)
        k = below.sum(axis=1)
        reach = np.where(below, high[None, :, :], -np.inf).max(axis=1)
    else:
        order = np.argsort(low, axis=0, kind="stable")
        sorted_lo = np.take_along_axis(low, order, axis=0)
        running = np.maximum.accumulate(np.take_along_axis(high, order, axis=0), axis=0)
        k = np.empty((m, d), dtype=np.int64)
        for f in range(d):
            k[:, f] = np.searchsorted(sorted_lo[:, f], high[:, f], side="left")
        reach = np.take_along_axis(running, np.maximum(k - 1, 0), axis=0)
    ok = inside & (k > 0) & (k < m) & (reach <= high)
    rows, features = np.nonzero(ok)
    if rows.size == 0:
        return []
    values = high[rows, features]
    ordered = np.lexsort((values, features))
    f_sorted, v_sorted = features[ordered], values[ordered]
    keep = np.ones(len(ordered), dtype=bool)
    keep[1:] = (f_sorted[1:] != f_sorted[:-1]) | (v_sorted[1:] != v_sorted[:-1])
    return list(zip(f_sorted[keep].tolist(), v_sorted[keep].tolist(), strict=True))


def solve(
    lo: FloatArray, hi: FloatArray, q: FloatArray, mass: FloatArray, factor: str
) -> tuple[dict[tuple[bytes, bytes], _Solved], tuple[bytes, bytes]]:
    """The memo of best sub-trees over the leaves' boxes, and the root's key."""
    if factor not in FACTORS:
        raise ValueError(f"unknown balance factor {factor!r}; valid: {', '.join(FACTORS)}")
    n = len(lo)
    weight = mass if mass.sum() > 0 else np.ones(n)
    weighted = q * weight[:, None]
    root_lo = lo.min(axis=0)
    root_hi = hi.max(axis=0)
    memo: dict[tuple[bytes, bytes], _Solved] = {}
    root = _key(root_lo, root_hi)
    similarity_first = factor == "similarity"
    Pending = list[tuple[int, float, tuple[bytes, bytes], tuple[bytes, bytes]]]
    # Stack entries: (box lo, box hi, member leaves, the cuts with their children's keys, or
    # None when first seen).  A box is pushed again below its children, so it is solved after.
    stack: list[tuple[FloatArray, FloatArray, IntArray, Pending | None]] = [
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
                None, None, None, 0, 0.0, float(weight[leaf]), weighted[leaf], 1, q[leaf]
            )
            continue
        if cuts is None:
            found = _cuts(lo, hi, members, box_lo, box_hi)
            if not found:
                raise ValueError("the leaves do not tile their box: not a tree's partition")
            pending: Pending = []
            stack.append((box_lo, box_hi, members, pending))
            for f, a in found:
                l_hi, r_lo = box_hi.copy(), box_lo.copy()
                l_hi[f], r_lo[f] = a, a
                lk, rk = (key[0], l_hi.tobytes()), (r_lo.tobytes(), key[1])
                pending.append((f, a, lk, rk))
                if lk not in memo:
                    stack.append((box_lo, l_hi, members[hi[members, f] <= a], None))
                if rk not in memo:
                    stack.append((r_lo, box_hi, members[lo[members, f] >= a], None))
            continue
        # Every sub-tree over this box has the same mass and values (they depend only on
        # the leaves covered), so only similarity and cost differ between the cuts.
        box_mass = float(weight[members].sum())
        best = None
        best_similarity, best_cost = -1, np.inf
        for f, a, lk, rk in cuts:
            ls, rs = memo[lk], memo[rk]
            cost = ls.cost + rs.cost + box_mass
            similarity = ls.similarity + rs.similarity + (ls.act == rs.act)
            if best is None:
                better = True
            elif similarity_first and similarity != best_similarity:
                better = similarity > best_similarity
            else:
                better = cost < best_cost - 1e-12
            if better:
                best, best_similarity, best_cost = (f, a, lk, rk), similarity, cost
        assert best is not None
        f, a, lk, rk = best
        memo[key] = _Solved(
            (f, a),
            lk,
            rk,
            best_similarity,
            best_cost,
            box_mass,
            weighted[members].sum(axis=0),
            len(members),
            q[members].sum(axis=0),
        )
    return memo, root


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


# ------------------------------------------------------------ merge.py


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


# ------------------------------------------------------------ prune.py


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


# ------------------------------------------------------------ pipeline.py


def pooled_samples(learners: Sequence[UTree]) -> Samples:
    """Every stored sample of the learners, tagged with its origin (0, 1, ...)."""
    parts = []
    for origin, learner in enumerate(learners):
        store = learner.store
        rows = np.concatenate(
            [store.rows(int(b)) for b in np.asarray(learner.block_of) if b >= 0]
            or [np.zeros(0, dtype=np.int64)]
        )
        parts.append(
            (
                store.obs[rows],
                store.next_obs[rows],
                store.action[rows],
                store.reward[rows],
                store.done[rows],
                np.full(len(rows), origin),
            )
        )
    return Samples(*(np.concatenate(column) for column in zip(*parts, strict=True)))


def leaf_mass(tree: Tree, obs: FloatArray) -> FloatArray:
    """Samples per node (leaves only; internal nodes 0)."""
    return np.bincount(tree.leaves_of(obs), minlength=tree.n_nodes).astype(np.float64)


def balance_and_prune(tree: Tree, obs: FloatArray, factor: str = "similarity") -> Tree:
    """Balance by ``factor``, then prune."""
    balanced, _ = balance(tree, leaf_mass(tree, obs), factor)
    pruned, _ = prune(balanced, leaf_mass(balanced, obs))
    return pruned


def _shares(merged: Tree, source: NDArray[np.int64], base: Tree, obs: FloatArray) -> FloatArray:
    """Fraction of each base leaf's samples inside each merged leaf (even split if none)."""
    leaves = merged.leaves()
    in_merged = np.bincount(merged.leaves_of(obs), minlength=merged.n_nodes).astype(float)
    in_base = np.bincount(base.leaves_of(obs), minlength=base.n_nodes).astype(float)
    pieces = np.bincount(source[leaves], minlength=base.n_nodes).astype(float)
    out = np.zeros(merged.n_nodes)
    src = source[leaves]
    out[leaves] = np.where(
        in_base[src] > 0,
        in_merged[leaves] / np.maximum(in_base[src], 1.0),
        1.0 / np.maximum(pieces[src], 1.0),
    )
    return out


def class_many(
    learners: Sequence[UTree],
    *,
    expertness: str = "absolute",
    weighting: str = "all",
    factor: str = "similarity",
    seed: int = 0,
) -> ClassResult:
    """CLASS folded over n learners, in the order given.

    Each input is balanced and pruned; then ``T = bp(T1)`` and, for k = 2..n,
    ``T = bp(T + bp(Tk))`` (``+`` is Algorithm 1's merge, T's structure on top),
    every merge weighing leaves by the samples of the inputs folded in so far.
    The samples of all inputs are pooled once and become the result's sample
    lists.  With two inputs this is ``run_class`` exactly.  The result has the
    first input's settings, exploration rate and episode count.

    ``stages``: ``inputs`` and ``inputs_pruned`` (leaves of each input before and
    after its balance and pruning), ``merged`` (leaves of the last merge before
    its pruning), ``merged_pruned`` (leaves of the result), ``folds`` (leaves
    after each fold).
    """
    if len(learners) < 2:
        raise ValueError(f"CLASS combines at least two trees, got {len(learners)}")
    shapes = {(t.n_features, t.n_actions) for t in learners}
    if len(shapes) != 1:
        raise ValueError("the learners see different features or actions")
    samples = pooled_samples(learners)
    own = [samples.where(samples.origin == k) for k in range(len(learners))]
    trees = [balance_and_prune(t.tree, own[k].obs, factor) for k, t in enumerate(learners)]
    stages: dict[str, Any] = {
        "inputs": [t.size for t in learners],
        "inputs_pruned": [t.n_leaves for t in trees],
        "folds": [],
    }
    folded, folded_obs = trees[0], own[0].obs
    merged_leaves = folded.n_leaves
    for k in range(1, len(learners)):
        overlaid = merge(folded, trees[k], expertness=expertness, weighting=weighting)
        share1 = _shares(overlaid.tree, overlaid.source1, folded, folded_obs)
        share2 = _shares(overlaid.tree, overlaid.source2, trees[k], own[k].obs)
        merged = merge(
            folded, trees[k], share1, share2, expertness=expertness, weighting=weighting
        ).tree
        merged_leaves = merged.n_leaves
        folded_obs = np.concatenate([folded_obs, own[k].obs])
        folded = balance_and_prune(merged, folded_obs, factor)
        stages["folds"].append(folded.n_leaves)
    stages["merged"] = merged_leaves
    stages["merged_pruned"] = folded.n_leaves
    per_robot(folded, len(learners))  # not as it stood: the record of one robot, as above
    return ClassResult(_learner(learners[0], folded, samples, np.random.default_rng(seed)), stages)


def _learner(template: UTree, tree: Tree, samples: Samples, rng: np.random.Generator) -> UTree:
    """A U-Tree with ``tree``, the pooled samples in its leaves, ``template``'s settings."""
    learner = UTree(template.n_features, template.n_actions, template.config, rng, template.sarsa)
    learner.tree = tree
    learner.epsilon = template.epsilon
    learner.episodes = template.episodes
    learner.splits = tree.n_nodes // 2
    store = learner.store
    store.free.clear()
    store.n_blocks = 0
    where = tree.leaves_of(samples.obs)
    next_leaf = np.where(samples.done, 0, tree.leaves_of(samples.next_obs))
    block_of = [-1] * tree.n_nodes
    for leaf in tree.leaves().tolist():
        block = store.allocate()
        block_of[leaf] = block
        mine = np.flatnonzero(where == leaf)
        store.load_block(
            block,
            samples.obs[mine],
            samples.next_obs[mine],
            samples.action[mine],
            samples.reward[mine],
            samples.done[mine],
            next_leaf[mine],
            rng,
        )
    learner.block_of = block_of
    learner.reindex()
    learner.dirty = set(tree.leaves().tolist())
    return learner
