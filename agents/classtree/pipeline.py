"""The CLASS pipeline over two U-Tree learners (thesis sec. 5.3.2 and 5.4.2).

Balance (similarity) and prune each input, merge them, balance and prune the
result.  The samples of both learners are pooled: they weigh the leaves (eq.
5.1 uses sample fractions), split the inputs' records between merged leaves,
and become the sample lists of the resulting learner, which continues from
the first input's configuration, exploration rate and episode count, so it
can go on learning (``swarmtree run --resume``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.classtree.balance import balance
from agents.classtree.merge import merge
from agents.classtree.prune import prune
from agents.utree.learner import UTree
from agents.utree.tree import Tree

FloatArray = NDArray[np.float64]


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
