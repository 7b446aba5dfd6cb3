"""Benchmark: CLASS balance and prune against the tree size, and against Algorithm 2.

Run ``python benchmarks/class_balance.py`` from the repository root.  It times
``balance`` (similarity factor) and ``prune`` at L = 250 ... 8,000 leaves on
two kinds of trees:

* *learned*: snapshots of one U-Tree (SANDS, threshold 0.005) learning
  against midfielders, taken as it passes each size;
* *random*: U-Tree-like random splits over the football features;

times the pre-issue-25 balance (``agents/classtree/reference_pipeline.py``) on
the same trees, fits the exponent k of time ~ L^k of both (target: at most 2.5,
and ours at most the pre-issue-25 one's; the thesis's Algorithm 2 is O(L^4),
its Figure 5.11), and times a direct implementation of Algorithm 2
(``agents/classtree/reference.py``) beside ours at small L.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TypeVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.classtree import reference_pipeline as reference
from agents.classtree.balance import balance, solve
from agents.classtree.boxes import node_boxes
from agents.classtree.prune import prune
from agents.classtree.reference import algorithm2
from agents.loop import run_episode
from agents.utree.learner import UTree, UTreeConfig
from agents.utree.tree import Tree
from env.football import rules
from env.football.game import FootballConfig, SingleLearnerTask

T = TypeVar("T")
DOMAIN = (7, 5, 8, 5, 2, 7, 5, 7, 5)  # largest value of each midfielder feature


def random_tree(leaves: int, seed: int) -> Tree:
    """Random splits at k + 0.5 inside the football feature domain."""
    rng = np.random.default_rng(seed)
    tree = Tree(len(DOMAIN), rules.N_ACTIONS)
    while tree.n_leaves < leaves:
        lo, hi = node_boxes(tree)
        leaf = int(rng.choice(tree.leaves()))
        f = int(rng.integers(len(DOMAIN)))
        low, high = max(lo[leaf, f], -0.5), min(hi[leaf, f], DOMAIN[f] + 0.5)
        cuts = [c + 0.5 for c in range(DOMAIN[f]) if low < c + 0.5 < high]
        if cuts:
            tree.split(leaf, f, float(rng.choice(cuts)))
    tree.q[: tree.n_nodes] = rng.normal(size=(tree.n_nodes, rules.N_ACTIONS))
    return tree


def learned_trees(sizes: list[int]) -> dict[int, tuple[Tree, np.ndarray]]:
    """Snapshots (tree, leaf sample counts) of a midfielder U-Tree at each size."""
    task = SingleLearnerTask(FootballConfig(opponents=("midfielder", "midfielder")), seed=1)
    learner = UTree(9, 6, UTreeConfig(criterion="sands", threshold=0.005), np.random.default_rng(2))
    snapshots: dict[int, tuple[Tree, np.ndarray]] = {}
    pending = sorted(sizes)
    while pending:
        run_episode(learner, task)
        if learner.size >= pending[0]:
            tree = Tree.from_arrays(9, 6, learner.tree.arrays())
            mass = np.zeros(tree.n_nodes)
            for leaf in tree.leaves().tolist():
                mass[leaf] = learner.store.size(learner.block_of[leaf])
            snapshots[pending.pop(0)] = (tree, mass)
    return snapshots


REPEATS = 3
"""Timings per tree in the scaling table, the fastest kept (a balance of a few hundred
leaves takes a millisecond: one timing on a busy machine is mostly noise)."""


def best_of(repeats: int, fn: Callable[[], T]) -> tuple[float, T]:
    """The fastest of ``repeats`` runs of ``fn`` (seconds), and what it returned."""
    best, out = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    assert out is not None
    return best, out


def _fit(sizes: list[int], times: list[float]) -> float:
    slope, _ = np.polyfit(np.log(sizes), np.log(times), 1)
    return float(slope)


def scaling(sizes: list[int]) -> None:
    """The scaling table for both kinds of trees."""
    print("## Balance and prune against the number of leaves\n")
    print(f"Each time: the fastest of {REPEATS}.\n")
    print(
        "| trees | leaves | boxes searched | balance s | pre-issue-25 balance s | ratio | "
        "prune s | depth before -> after |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    fits: dict[str, tuple[float, float]] = {}
    start = time.perf_counter()
    learned = learned_trees(sizes)
    print(f"<!-- learned snapshots grown in {time.perf_counter() - start:.0f} s -->")
    balance(*learned[sizes[0]], "similarity")  # the compiled kernels load once
    for kind in ("learned", "random"):
        times, before = [], []
        for size in sizes:
            if kind == "learned":
                tree, mass = learned[size]
            else:
                tree, mass = random_tree(size, seed=size), np.ones(random_tree(size, size).n_nodes)
            ours, balanced = best_of(REPEATS, partial(balance, tree, mass, "similarity"))
            balanced_mass = np.zeros(balanced[0].n_nodes)
            balanced_mass[balanced[0].leaves()] = 1.0
            pruning, _ = best_of(REPEATS, partial(prune, balanced[0], balanced_mass))
            old, _ = best_of(REPEATS, partial(reference.balance, tree, mass, "similarity"))
            lo, hi = node_boxes(tree)
            leaves = tree.leaves()
            found = solve(lo[leaves], hi[leaves], tree.q[leaves], mass[leaves], "similarity")
            times.append(ours)
            before.append(old)
            print(
                f"| {kind} | {tree.n_leaves:,} | {len(found):,} | {ours:.4f} | {old:.2f} | "
                f"{old / ours:.0f} | {pruning:.4f} | {tree.depth()} -> {balanced[0].depth()} |"
            )
        leaves_of = [learned[s][0].n_leaves if kind == "learned" else s for s in sizes]
        fits[kind] = (_fit(leaves_of, times), _fit(leaves_of, before))
    print(
        "\nFitted exponent k of balance time ~ L^k (target: at most 2.5, and at most the "
        "pre-issue-25 balance's; Algorithm 2: 4):\n"
    )
    for kind, (k, k_before) in fits.items():
        met = k <= 2.5 and k <= k_before
        verdict = "met" if met else "MISSED"
        print(f"- {kind} trees: k = {k:.2f}, pre-issue-25 {k_before:.2f} ({verdict})")
    print()


def against_algorithm2(sizes: list[int]) -> None:
    """Ours beside the direct Algorithm 2 on the same small trees."""
    print("## Against a direct implementation of Algorithm 2 (same trees, same optimum)\n")
    print("| leaves | Algorithm 2 s | ours s | ratio | same best factor |")
    print("| ---: | ---: | ---: | ---: | --- |")
    theirs, ours = [], []
    for size in sizes:
        tree = random_tree(size, seed=100 + size)
        lo, hi = node_boxes(tree)
        leaves = tree.leaves()
        mass = np.ones(len(leaves))
        q = tree.q[leaves]
        t0 = time.perf_counter()
        reference = algorithm2(lo[leaves], hi[leaves], q, mass, "similarity")
        t1 = time.perf_counter()
        found = solve(lo[leaves], hi[leaves], q, mass, "similarity")
        t2 = time.perf_counter()
        same = reference[0] == found.similarity[0]
        theirs.append(t1 - t0)
        ours.append(t2 - t1)
        print(
            f"| {size} | {t1 - t0:.3f} | {t2 - t1:.4f} | {(t1 - t0) / (t2 - t1):,.1f} | "
            f"{'yes' if same else 'NO'} |"
        )
    print(
        f"\nFitted exponents on these sizes: Algorithm 2 k = {_fit(sizes, theirs):.2f}, "
        f"ours k = {_fit(sizes, ours):.2f}.\n"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="250,500,1000,2000,4000,8000")
    parser.add_argument("--small", default="32,64,128,256,512")
    args = parser.parse_args()
    warm = random_tree(64, seed=0)  # the compiled kernels load (or compile) before timing
    warm, _ = balance(warm, np.ones(warm.n_nodes), "similarity")
    prune(warm, np.ones(warm.n_nodes))
    against_algorithm2([int(s) for s in args.small.split(",")])
    scaling([int(s) for s in args.sizes.split(",")])
