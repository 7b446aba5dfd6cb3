"""Benchmark: one CLASS combine over 4 learned trees, compiled against the pre-issue-25 code.

Run ``python benchmarks/class_combine.py`` from the repository root.  For each
size L (default 500, 2,000 and 8,000 leaves) it takes four learned trees with
their samples (seeds 0-3; learned once and kept in ``--cache``):

* ``--trees snapshots`` (default): one learner per seed, SANDS with threshold
  0.005 against two midfielders (``class_balance.py``'s recipe, which reaches
  8,000 leaves in minutes), copied as it first has each size;
* ``--trees robots``: ``benchmarks/service.py``'s robots, SANDS against two
  offenders, one run per size until it has L leaves (about a minute a tree
  to 2,000 leaves; too slow to 8,000 for this benchmark);

and times

* ``agents.classtree.reference_pipeline.class_many``: CLASS as it stood before
  issue 25 (numpy, one pass per box), the anchor;
* ``agents.combine.class_round``: what the coordinator runs (compiled kernels);

on the same four learners in the same run, checks that both give the same
learner (its whole state: tree, values, samples, random stream), and prints
both times, their ratio (target: at least 20 at every size) and the fitted
exponents k of time ~ L^k (target: ours at most the reference's).

The compiled kernels are loaded (or, the first time on a machine, compiled)
before the timings; that one-off cost is printed apart.  Both pipelines build
the result's sample store with today's store (``agents.utree.samples``), which
only flatters the reference.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.classtree import compiled
from agents.classtree import reference_pipeline as reference
from agents.classtree.balance import balance
from agents.classtree.pipeline import leaf_mass, pooled_samples
from agents.combine import class_round
from agents.learners import restore
from agents.loop import run_episode
from agents.utree.learner import UTree, UTreeConfig
from env.football.game import FootballConfig, SingleLearnerTask
from swarmtree.run.checkpoints import load, run_state, save
from swarmtree.run.config import RunConfig, streams

T = TypeVar("T")


def machine() -> str:
    """The machine's cores and load average, for a table's header."""
    load = os.getloadavg()
    return f"{os.cpu_count()} cores, load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}"


def grown(seed: int, leaves: int, cache: Path) -> dict[str, Any]:
    """A run checkpoint of ``benchmarks/service.py``'s robot learner (SANDS against two
    offenders, ``seed``'s streams) learned until it has ``leaves`` leaves; kept in
    ``cache`` under the name that benchmark uses, so either reuses the other's."""
    path = cache / f"utree-sands-offender-s{seed}-{leaves}.ckpt"
    if path.exists():
        return load(path)
    config = RunConfig(
        opponents="offender",
        learner="utree",
        utree=UTreeConfig(criterion="sands"),
        seed=seed,
        episodes=100_000,
    )
    seeds = streams(seed)
    task = config.make_task(seeds["task"])
    learner = config.make_learner(task, np.random.default_rng(seeds["learner"]))
    episodes = steps = 0
    started = time.perf_counter()
    while learner.size < leaves:
        steps += run_episode(learner, task).actions
        episodes += 1
    print(
        f"  (grew seed {seed} to {learner.size:,} leaves in {episodes:,} episodes, "
        f"{time.perf_counter() - started:.0f} s; cached in {path})",
        file=sys.stderr,
        flush=True,
    )
    state = run_state(
        config, learner, episodes, task.feature_names, task.action_names, task.np_random
    )
    state["steps"] = steps
    cache.mkdir(parents=True, exist_ok=True)
    save(path, state)
    return state


def snapshots(seed: int, sizes: Sequence[int], cache: Path) -> dict[int, UTree]:
    """Snapshots of one learner, taken as it first has each size (``class_balance.py``'s
    recipe: SANDS, threshold 0.005, against two midfielders, which reaches 8,000
    leaves in minutes); kept in ``cache``."""
    paths = {size: cache / f"class-combine-s{seed}-{size}.ckpt" for size in sizes}
    if not all(path.exists() for path in paths.values()):
        task = SingleLearnerTask(FootballConfig(opponents=("midfielder", "midfielder")), seed)
        config = UTreeConfig(criterion="sands", threshold=0.005)
        learner = UTree(9, 6, config, np.random.default_rng(seed + 100))
        pending = sorted(sizes)
        started = time.perf_counter()
        cache.mkdir(parents=True, exist_ok=True)
        while pending:
            run_episode(learner, task)
            while pending and learner.size >= pending[0]:
                save(paths[pending.pop(0)], {"learner": learner.state()})
        print(
            f"  (grew seed {seed} to {learner.size:,} leaves in {learner.episodes:,} "
            f"episodes, {time.perf_counter() - started:.0f} s; cached in {cache})",
            file=sys.stderr,
            flush=True,
        )
    out = {}
    for size, path in paths.items():
        restored = restore(load(path)["learner"])
        assert isinstance(restored, UTree)
        out[size] = restored
    return out


def timed(fn: Callable[[], T]) -> tuple[float, float, T]:
    """Wall and CPU seconds ``fn`` took, and what it returned."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, out


def same(a: Any, b: Any) -> bool:
    """Exact equality of nested dicts, lists and arrays (dtype and every element)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and (a.dtype, a.shape) == (b.dtype, b.shape)
            and bool(np.array_equal(a, b))
        )
    if isinstance(a, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(same, a, b))
    return bool(a == b) and type(a) is type(b)


def _fit(sizes: Sequence[float], times: Sequence[float]) -> float:
    slope, _ = np.polyfit(np.log(sizes), np.log(times), 1)
    return float(slope)


def warm_up(learners: list[UTree]) -> float:
    """Seconds to load (or compile) the kernels: one small combine."""
    start = time.perf_counter()
    compiled()
    class_round(learners[:2], seed=1)
    return time.perf_counter() - start


def main(argv: Sequence[str] | None = None) -> int:
    """Time both pipelines at each size and print the table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sizes", default="500,2000,8000", help="leaves per robot")
    parser.add_argument("--robots", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3, help="timings of ours (best kept)")
    parser.add_argument(
        "--trees",
        choices=("snapshots", "robots"),
        default="snapshots",
        help="snapshots: one learner per seed (SANDS 0.005, midfielders) as it passes each "
        "size; robots: benchmarks/service.py's robots (SANDS, offenders), one run per size",
    )
    parser.add_argument(
        "--cache",
        type=Path,
        default=Path(tempfile.gettempdir()) / "swarmtree-bench",
        help="folder of the learned checkpoints (default: %(default)s)",
    )
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    load = os.getloadavg()
    learners: dict[int, list[UTree]] = {}
    if args.trees == "snapshots":
        taken = [snapshots(seed, sizes, args.cache) for seed in range(args.robots)]
        learners = {size: [t[size] for t in taken] for size in sizes}
    else:
        for size in sizes:
            states = [grown(seed, size, args.cache) for seed in range(args.robots)]
            restored = [restore(state["learner"]) for state in states]
            learners[size] = [t for t in restored if isinstance(t, UTree)]
    first = warm_up(learners[sizes[0]])
    kind = {"snapshots": "SANDS 0.005 vs midfielders", "robots": "the service's robots"}
    print(f"## CLASS combine over {args.robots} learned trees, {kind[args.trees]} ({machine()})\n")
    print(
        "| leaves per tree | samples | result leaves | reference s | ours s | ratio | "
        "CPU ratio | same learner |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    rows = []
    for size in sizes:
        trees = learners[size]
        ref_wall, ref_cpu, want = timed(partial(reference.class_many, trees, seed=1))
        best = None
        for _ in range(args.repeats):
            wall, cpu, got = timed(partial(class_round, trees, seed=1))
            if best is None or wall < best[0]:
                best = (wall, cpu)
        assert best is not None
        equal = same(got.stages, want.stages) and same(got.learner.state(), want.learner.state())
        leaves = float(np.mean([t.size for t in trees]))
        held = sum(int(t.store.fill[: t.store.n_blocks].sum()) for t in trees)
        rows.append((leaves, ref_wall, best[0], ref_cpu, best[1]))
        print(
            f"| {leaves:,.0f} | {held:,} | {got.learner.size:,} | {ref_wall:.2f} | "
            f"{best[0]:.3f} | {ref_wall / best[0]:.1f} | {ref_cpu / best[1]:.1f} | "
            f"{'yes' if equal else 'NO'} |"
        )
    ratios = [row[1] / row[2] for row in rows]
    print(
        f"\nOurs: best of {args.repeats}; the reference once.  Load average when the run "
        f"started: {load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f}.  Loading the compiled "
        f"kernels (the first combine of a process): {first:.2f} s."
    )
    print(
        f"Target ratio at least 20 at every size: {'met' if min(ratios) >= 20 else 'MISSED'} "
        f"(smallest {min(ratios):.1f})."
    )
    if len(rows) > 1:
        ks = [_fit([r[0] for r in rows], [r[i] for r in rows]) for i in (1, 2, 3, 4)]
        print(
            f"Fitted exponent k of time ~ L^k, reference / ours: wall {ks[0]:.2f} / {ks[1]:.2f}, "
            f"CPU {ks[2]:.2f} / {ks[3]:.2f} (target: ours at most the reference's; on a "
            "shared machine the CPU fit is the steadier)."
        )
    balance_alone(learners, args.repeats)
    return 0


def balance_alone(learners: dict[int, list[UTree]], repeats: int) -> None:
    """Balance (similarity) of each input tree, weighed by its own samples: ours (the
    fastest of ``repeats``) against the pre-issue-25 balance (once), wall and CPU."""
    print("\n## Balance alone, each input tree weighed by its samples\n")
    print("| leaves per tree | reference s | ours s | ratio | reference CPU s | ours CPU s |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: |")
    sizes: list[float] = []
    walls: list[list[float]] = [[], []]
    cpus: list[list[float]] = [[], []]
    for trees in learners.values():
        totals = np.zeros((2, 2))  # (reference, ours) x (wall, CPU)
        for learner in trees:
            mass = leaf_mass(learner.tree, pooled_samples([learner]).obs)
            wall, cpu, _ = timed(partial(reference.balance, learner.tree, mass))
            totals[0] += wall, cpu
            best = [timed(partial(balance, learner.tree, mass))[:2] for _ in range(repeats)]
            totals[1] += min(best)
        sizes.append(float(np.mean([t.size for t in trees])))
        for i in range(2):
            walls[i].append(totals[i, 0])
            cpus[i].append(totals[i, 1])
        print(
            f"| {sizes[-1]:,.0f} | {totals[0, 0]:.2f} | {totals[1, 0]:.3f} | "
            f"{totals[0, 0] / totals[1, 0]:.0f} | {totals[0, 1]:.2f} | {totals[1, 1]:.3f} |"
        )
    if len(sizes) > 1:
        k = {
            name: [_fit(sizes, ts[i]) for i in range(2)]
            for name, ts in (("wall", walls), ("CPU", cpus))
        }
        print(
            f"\nTimes summed over the {len(next(iter(learners.values())))} trees.  Fitted "
            f"exponent k of balance time ~ L^k, reference / ours: wall {k['wall'][0]:.2f} / "
            f"{k['wall'][1]:.2f}, CPU {k['CPU'][0]:.2f} / {k['CPU'][1]:.2f}."
        )


if __name__ == "__main__":
    raise SystemExit(main())
