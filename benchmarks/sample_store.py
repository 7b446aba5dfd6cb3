"""Benchmark: the sample store's memory and speed, growing with its samples or at capacity.

Run ``python benchmarks/sample_store.py`` from the repository root.  The
service's robot learner (SANDS against two offenders, seed 0) learns until it
has ``--leaves`` leaves (default 2,000) twice, once with today's store
(``agents.utree.samples``: rows reserved as samples arrive) and once with the
pre-issue-25 store reserved at capacity (``agents.utree.samples_reference``);
the table gives, for each, the bytes of the store's arrays when learning
stops, after a restore from the learner's state (what a coordinator holds for
each robot), and the learning speed (the faster of ``--repeats`` runs, the two
stores alternating).  Both runs learn the same episodes (the
tests check it to the byte); the table says whether the states agree.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import agents.utree.learner as learner_module
from agents.loop import run_episode
from agents.utree.learner import UTree, UTreeConfig
from agents.utree.samples import SampleStore
from agents.utree.samples_reference import SampleStore as ReferenceStore
from swarmtree.run.config import RunConfig, streams

MIB = 2**20
REFERENCE_ARRAYS = ("obs", "next_obs", "action", "reward", "done", "next_leaf", "fill", "added")


def store_bytes(store: SampleStore | ReferenceStore) -> int:
    """Bytes held by a store's arrays."""
    if isinstance(store, SampleStore):
        return store.nbytes()
    return sum(getattr(store, name).nbytes for name in REFERENCE_ARRAYS)


def learn(store: type, leaves: int) -> tuple[UTree, float, int]:
    """The robot's learner grown to ``leaves`` leaves with ``store``; CPU seconds, steps."""
    config = RunConfig(
        opponents="offender",
        learner="utree",
        utree=UTreeConfig(criterion="sands"),
        seed=0,
        episodes=10**7,
    )
    seeds = streams(0)
    task = config.make_task(seeds["task"])
    before = getattr(learner_module, "SampleStore")  # noqa: B009 (not re-exported)
    setattr(learner_module, "SampleStore", store)  # noqa: B010
    try:
        learner = config.make_learner(task, np.random.default_rng(seeds["learner"]))
        assert isinstance(learner, UTree)
        steps, start = 0, time.process_time()
        while learner.size < leaves:
            steps += run_episode(learner, task).actions
        return learner, time.process_time() - start, steps
    finally:
        setattr(learner_module, "SampleStore", before)  # noqa: B010


def restored_bytes(learner: UTree, store: type) -> int:
    """Bytes of ``store`` loaded from the learner's store arrays (a restore)."""
    s = store(
        learner.n_features,
        learner.n_actions,
        learner.config.capacity,
        learner.store.unbiased,
        learner.store.track_refs,
    )
    s.load(learner.store.arrays())
    return store_bytes(s)


def same(a: Any, b: Any) -> bool:
    """Exact equality of nested dicts and arrays."""
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and bool(np.array_equal(a, b))
    return bool(a == b)


def main(argv: Sequence[str] | None = None) -> int:
    """Learn with both stores and print the table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--leaves", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=2, help="runs per store (fastest kept)")
    args = parser.parse_args(argv)
    load = os.getloadavg()
    stores = (("today", SampleStore), ("at capacity", ReferenceStore))
    runs: dict[str, tuple[UTree, float, int]] = {}
    for _ in range(args.repeats):  # alternated, so that both see the same machine
        for name, kind in stores:
            run = learn(kind, args.leaves)
            if name not in runs or run[1] < runs[name][1]:
                runs[name] = run
    print(
        f"## Sample store of one {args.leaves:,}-leaf robot tree ({os.cpu_count()} cores, load "
        f"average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f})\n"
    )
    print("| store | samples | MiB after learning | MiB restored | steps per CPU s |")
    print("| --- | ---: | ---: | ---: | ---: |")
    figures = {}
    for name, (learner, seconds, steps) in runs.items():
        store = learner.store
        held = int(store.fill[: store.n_blocks].sum())
        cls = type(store)
        figures[name] = (store_bytes(store), restored_bytes(learner, cls), steps / seconds)
        print(
            f"| {name} | {held:,} | {figures[name][0] / MIB:.1f} | {figures[name][1] / MIB:.1f} | "
            f"{steps / seconds:,.0f} |"
        )
    new, old = figures["today"], figures["at capacity"]
    print(
        f"\nAt capacity over today: {old[0] / new[0]:.1f} times the memory after learning, "
        f"{old[1] / new[1]:.1f} times restored; speed today / at capacity "
        f"{new[2] / old[2]:.2f}.  Samples x 169 bytes a row: "
        f"{held * 169 / MIB:.1f} MiB.  Same learner state: "
        f"{'yes' if same(runs['today'][0].state(), runs['at capacity'][0].state()) else 'NO'}."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
