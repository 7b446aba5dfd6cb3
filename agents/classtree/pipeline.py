"""The CLASS pipeline over two U-Tree learners (thesis sec. 5.3.2 and 5.4.2).

Balance (similarity) and prune each input, merge them, balance and prune the
result.  The samples of both learners are pooled: they weigh the leaves (eq.
5.1 uses sample fractions), split the inputs' records between merged leaves,
and become the sample lists of the resulting learner, which continues from
the first input's configuration, exploration rate and episode count, so it
can go on learning (``swarmtree run --resume``).

The samples are sent down each tree once: a balanced tree's masses are its
input's, moved along ``balance``'s leaf mapping, and a pruned tree's are
``prune``'s sums, so each fold descends only the merged tree.  The result is
the one the pre-issue-25 pipeline (``agents.classtree.reference_pipeline``)
gives, sample for sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.classtree import compiled
from agents.classtree.balance import balance
from agents.classtree.merge import blend, overlay, per_robot
from agents.classtree.prune import prune_mapped
from agents.utree.learner import UTree
from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Samples:
    """Pooled transitions of both inputs."""

    obs: FloatArray
    next_obs: FloatArray
    action: NDArray[np.int64]
    reward: FloatArray
    done: NDArray[np.bool_]
    origin: NDArray[np.int64]

    def where(self, mask: NDArray[np.bool_]) -> Samples:
        """The samples selected by ``mask``."""
        return Samples(
            self.obs[mask],
            self.next_obs[mask],
            self.action[mask],
            self.reward[mask],
            self.done[mask],
            self.origin[mask],
        )


@dataclass(frozen=True)
class ClassResult:
    """The combined learner and the leaf counts at every stage."""

    learner: UTree
    stages: dict[str, Any]

    @property
    def reduction(self) -> float:
        """Percentage of the merged leaves that pruning removed (thesis Table 5.2)."""
        merged, pruned = self.stages["merged"], self.stages["merged_pruned"]
        return 100.0 * (merged - pruned) / merged if merged else 0.0


def pooled_samples(learners: Sequence[UTree]) -> Samples:
    """Every stored sample of the learners, tagged with its origin (0, 1, ...): each
    learner's blocks in the order of its leaves, each block segment by segment."""
    rows = []
    for learner in learners:
        blocks = np.asarray(learner.block_of, dtype=np.int64)
        rows.append(learner.store.rows_of(blocks[blocks >= 0]))
    total = sum(len(r) for r in rows)
    d = learners[0].n_features if learners else 0
    out = Samples(
        np.empty((total, d)),
        np.empty((total, d)),
        np.empty(total, dtype=np.int64),
        np.empty(total),
        np.empty(total, dtype=bool),
        np.repeat(np.arange(len(learners)), [len(r) for r in rows]),
    )
    at = 0
    for learner, mine in zip(learners, rows, strict=True):
        store, part = learner.store, slice(at, at + len(mine))
        for name in ("obs", "next_obs", "action", "reward", "done"):
            # gathered straight into the pooled column (take copies rows of 2-D
            # arrays twice as fast as indexing)
            np.take(getattr(store, name), mine, axis=0, out=getattr(out, name)[part])
        at += len(mine)
    return out


def descend(tree: Tree, obs: FloatArray) -> IntArray:
    """``tree.leaves_of(obs)`` as a compiled loop (the same leaves)."""
    n = tree.n_nodes
    leaves: IntArray = compiled().leaves_of(
        tree.feature[:n], tree.threshold[:n], tree.left[:n], tree.right[:n], obs
    )
    return leaves


def leaf_mass(tree: Tree, obs: FloatArray) -> FloatArray:
    """Samples per node (leaves only; internal nodes 0)."""
    return np.bincount(descend(tree, obs), minlength=tree.n_nodes).astype(np.float64)


def balanced_pruned(tree: Tree, mass: FloatArray, factor: str) -> tuple[Tree, FloatArray, IntArray]:
    """Balance by ``factor``, then prune; the pruned tree, its masses, and for each
    leaf of ``tree`` the leaf of the pruned tree that holds its box.

    ``mass``: the samples in each leaf of ``tree`` (``leaf_mass``).  The balanced
    tree's leaves are the same boxes, so their masses move along the mapping.
    """
    balanced, mapping = balance(tree, mass, factor)
    leaves = tree.leaves()
    moved = np.zeros(balanced.n_nodes)
    moved[mapping[leaves]] = mass[leaves]
    pruned, pruned_mass, held = prune_mapped(balanced, moved)
    leaf_map = np.full(tree.n_nodes, -1, dtype=np.int64)
    leaf_map[leaves] = held[mapping[leaves]]
    return pruned, pruned_mass, leaf_map


def balance_and_prune(tree: Tree, obs: FloatArray, factor: str = "similarity") -> Tree:
    """Balance by ``factor``, then prune (leaves weighed by the samples ``obs``)."""
    return balanced_pruned(tree, leaf_mass(tree, obs), factor)[0]


def shares(
    merged: Tree, source: IntArray, in_merged: FloatArray, in_base: FloatArray
) -> FloatArray:
    """Fraction of each base leaf's samples inside each merged leaf (even split if none).

    ``source``: the base leaf of each merged node; ``in_merged``, ``in_base``: the
    samples in each node of the merged and the base tree.
    """
    leaves = merged.leaves()
    src = source[leaves]
    pieces = np.bincount(src, minlength=len(in_base)).astype(float)
    out = np.zeros(merged.n_nodes)
    out[leaves] = np.where(
        in_base[src] > 0,
        in_merged[leaves] / np.maximum(in_base[src], 1.0),
        1.0 / np.maximum(pieces[src], 1.0),
    )
    return out


def _shares(merged: Tree, source: NDArray[np.int64], base: Tree, obs: FloatArray) -> FloatArray:
    """Fraction of each base leaf's samples inside each merged leaf (even split if none)."""
    return shares(merged, source, leaf_mass(merged, obs), leaf_mass(base, obs))


def run_class(
    first: UTree,
    second: UTree,
    *,
    expertness: str = "absolute",
    weighting: str = "all",
    factor: str = "similarity",
    seed: int = 0,
) -> ClassResult:
    """CLASS on two learners: balance and prune each, merge, balance and prune."""
    result = class_many(
        (first, second), expertness=expertness, weighting=weighting, factor=factor, seed=seed
    )
    st = result.stages
    return ClassResult(
        result.learner,
        {
            "first": st["inputs"][0],
            "second": st["inputs"][1],
            "first_pruned": st["inputs_pruned"][0],
            "second_pruned": st["inputs_pruned"][1],
            "merged": st["merged"],
            "merged_pruned": st["merged_pruned"],
        },
    )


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
    lists; its visits and reward history are those of one robot (``merge.per_robot``).
    With two inputs this is ``run_class`` exactly.  The result has the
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
    # the pooled samples come origin by origin: input k's are rows begin[k]:end[k]
    end = np.searchsorted(samples.origin, np.arange(1, len(learners) + 1)).tolist()
    begin = [0, *end[:-1]]
    inputs = [
        balanced_pruned(t.tree, leaf_mass(t.tree, samples.obs[begin[k] : end[k]]), factor)
        for k, t in enumerate(learners)
    ]
    stages: dict[str, Any] = {
        "inputs": [t.size for t in learners],
        "inputs_pruned": [t.n_leaves for t, _, _ in inputs],
        "folds": [],
    }
    folded, folded_mass, _ = inputs[0]
    merged_leaves = folded.n_leaves
    leaf = np.zeros(0, dtype=np.int64)
    for k in range(1, len(learners)):
        tree, mass, _ = inputs[k]
        overlaid = overlay(folded, tree)
        n = overlaid.tree.n_nodes
        leaf = descend(overlaid.tree, samples.obs[: end[k]])  # those folded in, and k's
        in_folded = np.bincount(leaf[: begin[k]], minlength=n).astype(np.float64)
        in_own = np.bincount(leaf[begin[k] :], minlength=n).astype(np.float64)
        share1 = shares(overlaid.tree, overlaid.source1, in_folded, folded_mass)
        share2 = shares(overlaid.tree, overlaid.source2, in_own, mass)
        merged = blend(folded, tree, overlaid, share1, share2, expertness, weighting).tree
        merged_leaves = merged.n_leaves
        folded, folded_mass, leaf_map = balanced_pruned(merged, in_folded + in_own, factor)
        leaf = leaf_map[leaf]  # each sample's leaf, now in the folded tree
        stages["folds"].append(folded.n_leaves)
    stages["merged"] = merged_leaves
    stages["merged_pruned"] = folded.n_leaves
    per_robot(folded, len(learners))
    where = (leaf, descend(folded, samples.next_obs))
    learner = _learner(learners[0], folded, samples, np.random.default_rng(seed), where)
    return ClassResult(learner, stages)


def _learner(
    template: UTree,
    tree: Tree,
    samples: Samples,
    rng: np.random.Generator,
    where: tuple[IntArray, IntArray] | None = None,
) -> UTree:
    """A U-Tree with ``tree``, the pooled samples in its leaves, ``template``'s settings.

    ``where``: the leaves of the samples' observations and next observations, if
    known (``tree.leaves_of`` finds them otherwise).  Each leaf, ascending, gets a
    new block; a list over capacity keeps a random subset drawn from ``rng``.
    """
    learner = UTree(template.n_features, template.n_actions, template.config, rng, template.sarsa)
    learner.tree = tree
    learner.epsilon = template.epsilon
    learner.episodes = template.episodes
    learner.splits = tree.n_nodes // 2
    if where is None:
        where = (tree.leaves_of(samples.obs), tree.leaves_of(samples.next_obs))
    leaf, next_leaf = where
    next_leaf = np.where(samples.done, 0, next_leaf)
    store = learner.store
    store.clear()
    leaves = tree.leaves()
    blocks = store.load_blocks(
        np.searchsorted(leaves, leaf),
        len(leaves),
        samples.obs,
        samples.next_obs,
        samples.action,
        samples.reward,
        samples.done,
        next_leaf,
        rng,
    )
    block_of = np.full(tree.n_nodes, -1, dtype=np.int64)
    block_of[leaves] = blocks
    learner.block_of = block_of.tolist()
    learner.reindex()
    learner.dirty = set(leaves.tolist())
    return learner
