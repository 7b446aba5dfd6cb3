"""How many of a U-Tree's pending splits are splits on noise.

Usage: python docs/results/value_resolution/trace.py RUN_DIR

Loads RUN_DIR/learner.ckpt and scores every leaf holding enough samples to
split, as the next processing phase would.  Prints, for several cut-offs, the
share of those leaves (and of those whose best split passes the threshold)
whose sample values V(T) all lie within the cut-off of each other, and the
within-leaf spread of the action values.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from agents.utree.learner import UTree
from swarmtree.run.checkpoints import load_run


def main() -> None:
    run = load_run(Path(sys.argv[1]))
    learner = run.learner
    if not isinstance(learner, UTree):
        raise SystemExit(f"{run.path}: not a U-Tree run")
    store, tree = learner.store, learner.tree
    spans, passing = [], []
    for leaf in tree.leaves().tolist():
        rows = store.rows(learner.block_of[leaf])
        if len(rows) < 2 * learner.config.min_side:
            continue
        values = learner.values(rows)
        found = learner.config.spec.score(
            store.obs[rows],
            store.action[rows],
            values,
            learner.params,
            tree.q[[leaf]],
            segments=np.zeros(len(rows), dtype=np.int64),
        )
        span = float(values.max() - values.min())
        spans.append(span)
        if found.score.size and found.score.max() > learner.threshold:
            passing.append(span)
    q = tree.q[tree.leaves()]
    print(
        f"{run.path}: {tree.n_leaves:,} leaves after {run.episodes:,} episodes; "
        f"action values {q.min():.4f} to {q.max():.4f}, "
        f"median spread within a leaf {np.median(q.max(1) - q.min(1)):.2g}"
    )
    print(f"{len(spans):,} leaves can split; the best split of {len(passing):,} passes")
    print("| sample values within | of the leaves that can split | of those that would split |")
    print("| ---: | ---: | ---: |")
    a, p = np.array(spans), np.array(passing)
    for cut in (1e-6, 1e-4, 1e-3, 1e-2):
        share = f"{np.mean(p < cut):.1%}" if len(p) else "-"
        print(f"| {cut:g} | {np.mean(a < cut):.1%} | {share} |")


if __name__ == "__main__":
    main()
