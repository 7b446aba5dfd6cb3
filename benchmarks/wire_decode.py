"""Benchmark: the wall and CPU time of decoding snapshots, valid and mutated.

Run ``python benchmarks/wire_decode.py`` from the repository root.  In one process:

1. snapshots of small trained learners of every kind (the sizes the fuzz test of
   ``tests/broker/test_wire.py`` decodes), with and without their samples:
   ``wire.decode_snapshot`` and ``wire.decode_tree`` (which refuses a snapshot
   holding samples) against the anchor, what any decoder must at least do:
   ``msgpack.unpackb`` of the envelope and of its payload, and the payload's SHA-256;
2. ``--mutations`` payloads made from them by changing bytes inside the envelope
   (its checksum made right again, so that the decoder reads the payload): the
   median and slowest decode, in wall time and in this thread's CPU time;
3. snapshots of the service's sizes (``--leaves``: random valid SANDS U-Trees of
   ``benchmarks/service.py``, about 44 samples per leaf as learned trees hold), in
   this thread's CPU time (best of ``--repeats``), what a loaded machine stretches
   least: the robot's ``encode_snapshot`` and the receiver's ``decode_snapshot``
   (with samples: a gather) and ``decode_tree`` (without: ``tree get``), each beside
   the anchor of the same bytes.

The fuzz test asserts only the CPU time of its slowest decode (under 1 s): wall
time on a loaded machine measures the machine (1.26 s was seen for a decode that
costs 40 ms of CPU).  The figures here are for reading, not for asserting.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import random
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.loop import run_episode
from agents.utree.learner import UTreeConfig
from broker import wire
from swarmtree.errors import WireError
from swarmtree.run.config import RunConfig

LEARNERS: dict[str, tuple[int, dict[str, Any]]] = {
    "sarsa": (30, {}),
    "utree": (80, {"utree": UTreeConfig(criterion="var", threshold=-1.0)}),
    "ensemble": (60, {"members": (("sands", 0.01), ("var", -1.0))}),
}
"""Learner kind: the episodes it is trained for and its run-configuration fields."""


def snapshots() -> dict[str, bytes]:
    """Encoded snapshots of each learner of ``LEARNERS``, with and without samples."""
    out = {}
    for kind, (episodes, fields) in LEARNERS.items():
        config = RunConfig(opponents="offender", max_cycles=60, learner=kind, **fields)
        task = config.make_task(1)
        learner = config.make_learner(task, np.random.default_rng(2))
        for _ in range(episodes):
            run_episode(learner, task)
        snap = wire.snapshot_of(
            learner, robot="a", trial="t1", episode=learner.episodes, version=1, round=1,
            sent=1.7e9, feature_names=task.feature_names, action_names=task.action_names,
            expertness=(0.0, 0.0, 0.0, 0.0),
        )  # fmt: skip
        out[f"{kind}, samples"] = wire.encode_snapshot(snap)
        out[f"{kind}, no samples"] = wire.encode_snapshot(snap, samples=False)
    return out


def timed(fn: Callable[[], Any]) -> tuple[float, float, bool]:
    """Wall and CPU seconds (this thread's) of one call, and whether it raised
    ``WireError`` (a refusal is an outcome, not a failure)."""
    wall, cpu = time.perf_counter(), time.thread_time()
    refused = False
    try:
        fn()
    except WireError:
        refused = True
    return time.perf_counter() - wall, time.thread_time() - cpu, refused


def parse(data: bytes) -> Any:
    """The anchor: the envelope and its payload unpacked, the payload's checksum taken."""
    envelope = msgpack.unpackb(data, raw=False)
    hashlib.sha256(envelope["payload"]).hexdigest()
    return msgpack.unpackb(envelope["payload"], raw=False)


def best(fn: Callable[[], Any], repeats: int) -> float:
    """The least wall time of ``repeats`` calls, in seconds."""
    return min(timed(fn)[0] for _ in range(repeats))


def mutated(data: bytes, rng: random.Random) -> bytes:
    """``data`` with one to eight bytes of its payload changed, or the payload cut short,
    and the envelope's checksum recomputed."""
    envelope = msgpack.unpackb(data, raw=False)
    inner = bytearray(envelope["payload"])
    if rng.random() < 0.2:
        del inner[rng.randrange(len(inner)) :]
    else:
        for _ in range(rng.randint(1, 8)):
            inner[rng.randrange(len(inner))] = rng.randrange(256)
    envelope["payload"] = bytes(inner)
    envelope["sha256"] = hashlib.sha256(inner).hexdigest()
    packed: bytes = msgpack.packb(envelope, use_bin_type=True)
    return packed


def valid_table(payloads: dict[str, bytes], repeats: int) -> None:
    print(f"## Decoding valid snapshots (best of {repeats}, wall time)\n")
    print("| snapshot | bytes | anchor ms | decode_snapshot ms | ratio |", end="")
    print(" decode_tree ms | ratio |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name, data in payloads.items():
        anchor = best(partial(parse, data), repeats)
        snap = best(partial(wire.decode_snapshot, data), repeats)
        tree = f"| {'refused':>7} | - |"
        if not timed(partial(wire.decode_tree, data))[2]:
            t = best(partial(wire.decode_tree, data), repeats)
            tree = f"| {t * 1e3:.2f} | {t / anchor:.1f} |"
        print(
            f"| {name} | {len(data):,} | {anchor * 1e3:.2f} | {snap * 1e3:.2f} | "
            f"{snap / anchor:.1f} {tree}"
        )


def mutated_table(payloads: dict[str, bytes], count: int, seed: int) -> None:
    rng = random.Random(seed)
    bases = list(payloads.values())
    wall: list[float] = []
    cpu: list[float] = []
    refused = 0
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # overflow in mutated values
        for _ in range(count):
            data = mutated(rng.choice(bases), rng)
            w, c, no = timed(partial(wire.decode_snapshot, data))
            wall.append(w)
            cpu.append(c)
            refused += no
    print(f"\n## Decoding {count:,} mutated snapshots ({refused:,} refused), decode_snapshot\n")
    print("| time | median ms | 99th percentile ms | slowest ms |")
    print("| --- | ---: | ---: | ---: |")
    for name, values in (("wall", wall), ("CPU (this thread)", cpu)):
        p99 = statistics.quantiles(values, n=100)[98]
        print(
            f"| {name} | {statistics.median(values) * 1e3:.2f} | {p99 * 1e3:.2f} | "
            f"{max(values) * 1e3:.2f} |"
        )


def cpu_best(fn: Callable[[], Any], repeats: int) -> float:
    """The least CPU time of this thread over ``repeats`` calls, in seconds."""
    return min(timed(fn)[1] for _ in range(repeats))


def sized_table(sizes: list[int], repeats: int) -> None:
    # By path: importing benchmarks.service would make mypy see service.py twice.
    spec = importlib.util.spec_from_file_location("service", Path(__file__).with_name("service.py"))
    assert spec is not None and spec.loader is not None
    service = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(service)
    synthetic_learner = service.synthetic_learner

    print(f"\n## Snapshots of the service's sizes (CPU time of this thread, best of {repeats})\n")
    print(
        "| leaves | samples | MB with / without samples | encode with / without ms "
        "| anchor ms | decode_snapshot ms | ratio | anchor without ms | decode_tree ms | ratio |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for leaves in sizes:
        learner = synthetic_learner(leaves, 44.0, seed=leaves, threshold=1e9)
        snap = wire.snapshot_of(
            learner, robot="a", trial="t1", episode=0, version=1, round=1, sent=1.7e9,
            feature_names=[f"f{i}" for i in range(9)], action_names=[f"a{i}" for i in range(6)],
            expertness=(0.0, 0.0, 0.0, 0.0),
        )  # fmt: skip
        full, bare = wire.encode_snapshot(snap), wire.encode_snapshot(snap, samples=False)
        enc1 = cpu_best(partial(wire.encode_snapshot, snap), repeats)
        enc0 = cpu_best(partial(wire.encode_snapshot, snap, samples=False), repeats)
        anchor1, anchor0 = (
            cpu_best(partial(parse, full), repeats),
            cpu_best(partial(parse, bare), repeats),
        )
        snap1 = cpu_best(partial(wire.decode_snapshot, full), repeats)
        tree0 = cpu_best(partial(wire.decode_tree, bare), repeats)
        print(
            f"| {leaves:,} | {wire.samples_held(learner):,} | {len(full) / 1e6:.1f} / "
            f"{len(bare) / 1e6:.1f} | {enc1 * 1e3:.1f} / {enc0 * 1e3:.1f} | {anchor1 * 1e3:.1f} | "
            f"{snap1 * 1e3:.1f} | {snap1 / anchor1:.1f} | {anchor0 * 1e3:.1f} | "
            f"{tree0 * 1e3:.1f} | {tree0 / anchor0:.1f} |"
        )


def main(mutations: int, repeats: int, seed: int, sizes: list[int]) -> None:
    payloads = snapshots()
    valid_table(payloads, repeats)
    mutated_table(payloads, mutations, seed)
    if sizes:
        sized_table(sizes, repeats)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mutations", type=int, default=2000, help="mutated payloads decoded")
    parser.add_argument("--repeats", type=int, default=20, help="timings of each valid one")
    parser.add_argument("--seed", type=int, default=0, help="seed of the mutations")
    parser.add_argument(
        "--leaves", default="2000,10000", help="sizes of the third table ('' for none)"
    )
    args = parser.parse_args()
    main(args.mutations, args.repeats, args.seed, [int(x) for x in args.leaves.split(",") if x])
