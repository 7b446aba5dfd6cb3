"""Benchmark: the Zenoh service, each figure beside an anchor measured in the same run.

Run ``python benchmarks/service.py [PART ...]`` from the repository root (no part:
all four).  Every part starts a broker (``swarmtree broker``) and the processes it
needs, and stops every one of them by its pid when it ends, also on Ctrl-C or
SIGTERM.

fetch
    A user's ``swarmtree tree get``: a tree query without samples to a real robot
    process (paused, so it does not compete for the CPU) and the tree-only decode
    (``wire.decode_tree``), against a raw Zenoh get of the same bytes from a
    queryable that only returns them; at 1,000, 10,000 and 60,000 leaves (random
    valid U-Trees over the football features, ``--samples-per-leaf`` samples per
    leaf as learned trees hold).  Target: at most 1.5 times the raw get.  Beside
    it, the coordinator's case: the query with samples and ``decode_snapshot``.
gather
    The coordinator's gather: one wildcard tree query with samples to 2, 4, 8 and
    16 robot processes (each resumed from a learned checkpoint of about 2,000
    leaves, then paused) and ``decode_snapshot`` of every reply, against the same
    wildcard get from as many processes returning the robots' bytes.  Target: 16
    robots cost at most 4 times 2 robots.
learn
    A robot's learning speed (steps per second from its ``episodes.csv``) against
    ``swarmtree run`` of the same configuration and seed, one after the other,
    repeated.  Target: ratio at least 0.9.
round
    One CLASS round of a real coordinator over 4 robots of about 2,000 leaves:
    the stage times of its ``rounds.jsonl``, and the same work timed directly in
    this process on trees gathered just before (CLASS split into its stages).

Learned checkpoints (SANDS against offenders, grown until they pass the size)
are kept in ``--cache`` between runs.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import gc
import json
import os
import queue
import re
import resource
import signal
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from types import FrameType
from typing import Any, TypeVar

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.classtree.balance import balance
from agents.classtree.merge import merge
from agents.classtree.pipeline import _learner, _shares, leaf_mass, pooled_samples
from agents.classtree.prune import prune
from agents.combine import class_round
from agents.learners import restore
from agents.loop import run_episode
from agents.utree.learner import UTree, UTreeConfig
from agents.utree.tree import Tree
from broker import keys, launch, wire
from broker.session import open_client, undeclare
from swarmtree.run.checkpoints import load, run_state, save
from swarmtree.run.config import RunConfig, streams

T = TypeVar("T")

ROBOT_FLAGS = ("--learner", "utree", "--criterion", "sands", "--opponents", "offender")
"""The robots' learner and task: a SANDS U-Tree against two offenders."""
DOMAIN = (7, 5, 8, 5, 2, 7, 5, 7, 5)
"""The largest value of each football feature (the smallest is 0)."""
READY_S = 300.0
"""How long a process may take to print its ready line (resuming a large tree, a busy machine)."""
RAW_READY = re.compile(r"^swarmtree bench raw server on (?P<key>\S+)$")
"""The ready line of a raw server (``raw-serve``)."""


FROZEN = ("--threshold", "1e9")
"""Flags of a robot that splits nothing (fetch: the few episodes a robot learns before
its pause command arrives must not grow the tree being measured)."""


def run_config(seed: int, episodes: int = 100_000, threshold: float | None = None) -> RunConfig:
    """The configuration a robot started with ``ROBOT_FLAGS --seed SEED`` runs (and
    ``--threshold THRESHOLD`` when given)."""
    return RunConfig(
        opponents="offender",
        learner="utree",
        utree=UTreeConfig(criterion="sands", threshold=threshold),
        seed=seed,
        episodes=episodes,
    )


def machine() -> str:
    """The machine's cores and load, for a table's header."""
    load1 = os.getloadavg()[0]
    niced = 0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] == "R" and int(fields[16]) > 0:  # running, nice > 0
            niced += 1
    return (
        f"{os.cpu_count()} cores, load average {load1:.1f}, {niced} niced background "
        "process(es) running when the part started"
    )


def timed(fn: Callable[[], T]) -> tuple[float, T]:
    """Seconds ``fn`` took, and what it returned."""
    start = time.perf_counter()
    out = fn()
    return time.perf_counter() - start, out


def median(values: Sequence[float]) -> float:
    """The median."""
    return float(statistics.median(values))


# ---------------------------------------------------------------- trees


def random_tree(leaves: int, rng: np.random.Generator) -> tuple[Tree, np.ndarray, np.ndarray]:
    """Random splits at k + 0.5 inside the football domain until ``leaves`` leaves.

    Returns the tree and every node's box: the smallest and largest value of each
    feature an observation in it can have.
    """
    d = len(DOMAIN)
    tree = Tree(d, 6, capacity=2 * leaves)
    lo: list[list[int]] = [[0] * d]
    hi: list[list[int]] = [list(DOMAIN)]
    open_leaves = [0]
    while tree.n_leaves < leaves and open_leaves:
        i = int(rng.integers(len(open_leaves)))
        leaf = open_leaves[i]
        room = [f for f in range(d) if hi[leaf][f] > lo[leaf][f]]
        if not room:  # a single cell of the grid: it cannot split
            open_leaves[i] = open_leaves[-1]
            open_leaves.pop()
            continue
        f = room[int(rng.integers(len(room)))]
        cut = int(rng.integers(lo[leaf][f], hi[leaf][f]))
        left, right = tree.split(leaf, f, cut + 0.5)
        lo += [lo[leaf], [*lo[leaf][:f], cut + 1, *lo[leaf][f + 1 :]]]
        hi += [[*hi[leaf][:f], cut, *hi[leaf][f + 1 :]], hi[leaf]]
        open_leaves[i] = left
        open_leaves.append(right)
    return tree, np.array(lo), np.array(hi)


def synthetic_learner(
    leaves: int, per_leaf: float, seed: int, threshold: float | None = None
) -> UTree:
    """A SANDS U-Tree of ``leaves`` random leaves, each holding about ``per_leaf``
    samples that lie in it (moves of one step at most, 2 % of them terminal).

    Built as a state and restored, so it passes every check of a real one.
    """
    rng = np.random.default_rng(seed)
    config = UTreeConfig(criterion="sands", threshold=threshold)
    learner = UTree(9, 6, config, np.random.default_rng(seed + 1))
    tree, lo, hi = random_tree(leaves, rng)
    n = tree.n_nodes
    tree.q[:n] = rng.normal(-0.1, 0.1, size=(n, 6))
    tree.visits[:n] = rng.integers(0, 100, size=(n, 6))
    tree.history[:n] = np.abs(rng.normal(size=(n, 4)))
    tree.history[:n, 0] *= -1
    nodes = tree.leaves()
    per_segment = config.capacity // 6
    fill = rng.binomial(per_segment, min(1.0, per_leaf / config.capacity), size=(len(nodes), 6))
    rows = int(fill.sum())
    owner = np.repeat(nodes, fill.sum(axis=1))
    obs = rng.integers(lo[owner], hi[owner] + 1).astype(np.float64)
    step = rng.integers(-1, 2, size=obs.shape)
    next_obs = np.clip(obs + step, 0, np.array(DOMAIN)).astype(np.float64)
    done = rng.random(rows) < 0.02
    block_of = np.full(n, -1, dtype=np.int64)
    block_of[nodes] = np.arange(len(nodes))
    vmax = np.zeros(n)
    vmax[nodes] = tree.q[nodes].max(axis=1)
    state = learner.state()
    state.update(
        tree=tree.arrays(),
        store={
            "obs": obs,
            "next_obs": next_obs,
            "action": np.repeat(np.tile(np.arange(6), len(nodes)), fill.ravel()),
            "reward": np.where(done, rng.choice([-1.0, 1.0], size=rows), -0.01),
            "done": done,
            "next_leaf": np.where(done, 0, tree.leaves_of(next_obs)),
            "fill": fill.astype(np.int64),
            "added": np.zeros(len(nodes), dtype=np.int64),
            "free": np.zeros(0, dtype=np.int64),
        },
        block_of=block_of,
        vmax=vmax,
        dirty=np.zeros(0, dtype=np.int64),
        episodes=5000,
        splits=len(nodes) - 1,
    )
    restored = restore(state)
    assert isinstance(restored, UTree)
    return restored


def grown(seed: int, leaves: int, cache: Path) -> dict[str, Any]:
    """A run checkpoint of a robot's learner (``run_config(seed)``, its own streams)
    learned until it has ``leaves`` leaves; kept in ``cache``."""
    path = cache / f"utree-sands-offender-s{seed}-{leaves}.ckpt"
    if path.exists():
        return load(path)
    config = run_config(seed)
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


def place(state: dict[str, Any], robot: str, trial: str, folder: Path) -> None:
    """Write ``state`` (a run checkpoint) as ``robot``'s checkpoint in its state folder."""
    folder.mkdir(parents=True, exist_ok=True)
    ckpt = {k: v for k, v in state.items() if k != "steps"}
    ckpt["robot"] = {
        "robot": robot,
        "trial": trial,
        "episode": state["episodes"],
        "steps": int(state.get("steps", 0)),
        "round": 0,
        "version": state["episodes"],
        "expertness": np.zeros(4),
    }
    save(folder / "robot.ckpt", ckpt)


def learner_checkpoint(learner: UTree, seed: int) -> dict[str, Any]:
    """A run checkpoint holding ``learner`` (for a robot of ``run_config(seed)`` with the
    learner's threshold)."""
    config = run_config(seed, threshold=learner.config.threshold)
    task = config.make_task(0)
    rng = np.random.default_rng(0)
    return run_state(config, learner, learner.episodes, task.feature_names, task.action_names, rng)


# ---------------------------------------------------------------- processes


class Service:
    """One part's broker, robots and servers; each is stopped by its pid when the part ends."""

    def __init__(self, stack: contextlib.ExitStack) -> None:
        self.stack = stack
        self.endpoint = self._broker()
        self.session: Any = stack.enter_context(open_client((self.endpoint,)))

    def start(self, args: Sequence[str], ready: re.Pattern[str] | None) -> launch.Child:
        """Start ``args`` (stopped by pid when the part ends); wait for its ready line."""
        return self.stack.enter_context(launch.running(args, ready, timeout=READY_S))

    def _broker(self) -> str:
        args = launch.command("broker", "--listen", "tcp/127.0.0.1:0")
        started = self.start(args, None)
        match = started.wait_for_line(launch.BROKER_READY, READY_S)
        return match["endpoints"].split()[0]

    def agent(
        self, robot: str, trial: str, seed: int, state_dir: Path, *extra: str
    ) -> launch.Child:
        """Start a robot process (resumed when ``state_dir`` holds a checkpoint)."""
        args = launch.command("agent", "--id", robot, "--trial", trial)
        args += ["--connect", self.endpoint, "--state-dir", str(state_dir), *ROBOT_FLAGS]
        args += ["--seed", str(seed), *extra]
        return self.start(args, None)

    def raw_server(self, key: str, path: Path) -> launch.Child:
        """Start a process whose queryable on ``key`` returns the bytes of ``path``."""
        args = [sys.executable, str(Path(__file__).resolve()), "raw-serve"]
        args += ["--connect", self.endpoint, "--key", key, "--file", str(path)]
        return self.start(args, RAW_READY)

    def command(self, trial: str, robot: str, kind: str, round_: int = 0) -> wire.Ack:
        """Send a pause, resume or stop command; the robot's acknowledgement."""
        command = wire.Command(kind=kind, round=round_, trial=trial, sent=time.time())
        data = wire.encode_command(command)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # the robot's queryable may not be routed yet
            for reply in self.session.get(
                keys.command_key(trial, robot),
                payload=data,
                encoding=wire.COMMAND.encoding,
                timeout=10.0,
            ):
                if reply.ok is not None:
                    ack = wire.decode_ack(reply.ok.payload.to_bytes(), robot=robot)
                    if not ack.ok:
                        raise RuntimeError(f"robot {robot} refused {kind}: {ack.reason}")
                    return ack
            time.sleep(0.2)
        raise RuntimeError(f"robot {robot} did not acknowledge {kind}")

    def warm(self, selector: str, expect: int, timeout: float = 60.0) -> None:
        """Get ``selector`` until ``expect`` replies come: a queryable's route through the
        router can lag its ready line on a loaded machine."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.fetch(selector, expect)
                return
            except RuntimeError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

    def fetch(self, selector: str, expect: int = 1) -> list[tuple[str, bytes]]:
        """The replies (key, payload) to a get; ``RuntimeError`` unless ``expect`` came."""
        out = []
        errors = []
        for reply in self.session.get(selector, timeout=120.0):
            if reply.ok is None:
                errors.append(reply.err.payload.to_string() if reply.err is not None else "?")
                continue
            out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
        if len(out) != expect:
            raise RuntimeError(f"{selector}: {len(out)} replies, not {expect} ({errors})")
        return out


def start_robots(
    service: Service, trial: str, robots: dict[str, dict[str, Any]], folder: Path
) -> None:
    """Start one resumed robot per ``robots`` entry (id -> run checkpoint), all at once."""
    started = {}
    for k, (robot, state) in enumerate(robots.items()):
        place(state, robot, trial, folder / robot)
        seed = int(state["config"]["seed"])
        started[robot] = service.agent(robot, trial, seed, folder / robot)
        if k % 4 == 3:
            gc.collect()
    for robot, proc in started.items():
        proc.wait_for_line(launch.agent_ready(robot), READY_S)


def raw_key(trial: str, name: str) -> str:
    """A raw server's key (outside the service's ``swarmtree/`` keys)."""
    return f"bench/{trial}/raw/{name}/tree"


def raw_serve(connect: str, key: str, path: Path) -> int:
    """Serve the bytes of ``path`` on ``key`` until SIGTERM or SIGINT (``raw-serve``)."""
    data = path.read_bytes()
    stop = threading.Event()

    def quit_(signum: int, frame: FrameType | None) -> None:
        stop.set()

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, quit_)
    with open_client((connect,)) as session:

        def answer(query: Any) -> None:
            with query:
                query.reply(
                    key,
                    data,
                    encoding=wire.SNAPSHOT.encoding,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )

        queryable = session.declare_queryable(key, answer)
        print(f"swarmtree bench raw server on {key}", flush=True)
        while not stop.wait(0.2):
            pass
        undeclare(queryable)
    return 0


# ---------------------------------------------------------------- fetch


def robot_side(learner: UTree, repeats: int) -> dict[str, float]:
    """Median seconds of what a robot does to answer a tree query: the snapshot
    (``wire.snapshot_of``, its learner's ``state``) without samples and its encoding
    (``tree get``), and the snapshot with samples and its encoding (a gather)."""
    times: dict[str, list[float]] = {"state0": [], "encode0": [], "state1": [], "encode1": []}
    names = [f"f{i}" for i in range(learner.n_features)]
    actions = [f"a{i}" for i in range(learner.n_actions)]
    for _ in range(repeats):
        for samples in (False, True):
            seconds, snap = timed(
                partial(
                    wire.snapshot_of,
                    learner,
                    robot="r",
                    trial="t",
                    episode=0,
                    version=0,
                    round=0,
                    sent=time.time(),
                    feature_names=names,
                    action_names=actions,
                    expertness=[0.0] * 4,
                    samples=samples,
                )
            )
            k = int(samples)
            times[f"state{k}"].append(seconds)
            encode = partial(wire.encode_snapshot, snap, samples=samples)
            times[f"encode{k}"].append(timed(encode)[0])
            del snap
            gc.collect()
    return {k: median(v) for k, v in times.items()}


def fetch_times(service: Service, trial: str, robot: str, repeats: int) -> dict[str, float]:
    """Median seconds of each step of a tree fetch, the raw gets interleaved with ours.

    ``raw0``/``raw1``: raw get of the bytes without/with samples; ``get0``/``get1``: the
    robot's tree query without/with samples; ``tree``: ``decode_tree`` of the first (and
    ``tree_cpu``, the CPU time of this thread it took);
    ``snap0``/``snap1``: ``decode_snapshot`` of each.
    """
    selector = keys.tree_key(trial, robot)
    times: dict[str, list[float]] = {}

    def add(name: str, seconds: float) -> None:
        times.setdefault(name, []).append(seconds)

    for _ in range(repeats):
        add("raw0", timed(partial(service.fetch, raw_key(trial, "s0")))[0])
        seconds, replies = timed(partial(service.fetch, f"{selector}?samples=0"))
        add("get0", seconds)
        data = replies[0][1]
        cpu = time.thread_time()
        add("tree", timed(partial(wire.decode_tree, data, robot=robot))[0])
        add("tree_cpu", time.thread_time() - cpu)
        add("snap0", timed(partial(wire.decode_snapshot, data))[0])
        add("raw1", timed(partial(service.fetch, raw_key(trial, "s1")))[0])
        seconds, replies = timed(partial(service.fetch, f"{selector}?samples=1"))
        add("get1", seconds)
        add("snap1", timed(partial(wire.decode_snapshot, replies[0][1], robot=robot))[0])
        del data, replies
        gc.collect()
    return {k: median(v) for k, v in times.items()}


def fetch_part(sizes: Sequence[int], per_leaf: float, repeats: int) -> None:
    """A user's tree get and the coordinator's full decode, against raw gets."""
    trial = "fetch"
    print(
        f"## Fetching one robot's tree ({machine()}; median of {repeats}, "
        f"about {per_leaf:g} samples per leaf)\n"
    )
    tree_rows, full_rows = [], []
    for leaves in sizes:
        with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            service = Service(stack)
            robot = f"r{leaves}"
            learner = synthetic_learner(leaves, per_leaf, seed=leaves, threshold=1e9)
            held = wire.samples_held(learner)
            inside = robot_side(learner, repeats)
            place(learner_checkpoint(learner, 0), robot, trial, folder / robot)
            del learner
            gc.collect()
            service.agent(robot, trial, 0, folder / robot, *FROZEN).wait_for_line(
                launch.agent_ready(robot), READY_S
            )
            service.command(trial, robot, "pause")
            selector = keys.tree_key(trial, robot)
            raw = {}
            for samples in (0, 1):
                ((_, data),) = service.fetch(f"{selector}?samples={samples}")
                raw[samples] = data
                (folder / f"s{samples}").write_bytes(data)
                service.raw_server(raw_key(trial, f"s{samples}"), folder / f"s{samples}")
            service.warm(raw_key(trial, "s0"), 1)
            service.warm(raw_key(trial, "s1"), 1)
            m = fetch_times(service, trial, robot, repeats)
            ours = m["get0"] + m["tree"]
            tree_rows.append(
                f"| {leaves:,} | {len(raw[0]) / 1e6:.1f} | {m['raw0'] * 1e3:.0f} | "
                f"{m['get0'] * 1e3:.0f} | {m['tree'] * 1e3:.0f} ({m['tree_cpu'] * 1e3:.0f}) | "
                f"{ours * 1e3:.0f} | "
                f"{ours / m['raw0']:.2f} | {'met' if ours <= 1.5 * m['raw0'] else 'MISSED'} | "
                f"{(m['get0'] + m['snap0']) / m['raw0']:.2f} | {inside['state0'] * 1e3:.0f} | "
                f"{inside['encode0'] * 1e3:.0f} |"
            )
            full = m["get1"] + m["snap1"]
            full_rows.append(
                f"| {leaves:,} | {held:,} | {len(raw[1]) / 1e6:.1f} | {m['raw1'] * 1e3:.0f} | "
                f"{m['get1'] * 1e3:.0f} | {m['snap1'] * 1e3:.0f} | {full * 1e3:.0f} | "
                f"{full / m['raw1']:.2f} | {inside['state1'] * 1e3:.0f} | "
                f"{inside['encode1'] * 1e3:.0f} |"
            )
    print("`tree get`: query without samples + `decode_tree`, against a raw get of the bytes\n")
    print(
        "| leaves | MB | raw get ms | service get ms | decode_tree ms (CPU) | ours ms | ratio | "
        "<= 1.5 | ratio with decode_snapshot | robot: snapshot ms | robot: encode ms |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: |")
    print("\n".join(tree_rows))
    print("\nThe coordinator's case: query with samples + `decode_snapshot`, against a raw get\n")
    print(
        "| leaves | samples | MB | raw get ms | service get ms | decode_snapshot ms | ours ms "
        "| ratio | robot: snapshot ms | robot: encode ms |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    print("\n".join(full_rows))
    print(
        "\nrobot: the robot's own work in the service get, timed in this process on the same "
        "learner: the snapshot (`state(samples)` of the learner) and `encode_snapshot`, "
        "without samples for `tree get`, with them for the coordinator's case.\n"
    )


# ---------------------------------------------------------------- gather


def decode_all(replies: list[tuple[str, bytes]], trial: str) -> dict[str, wire.Snapshot]:
    """``decode_snapshot`` of every reply, its sender named by its key (as the coordinator)."""
    out = {}
    for key, data in replies:
        robot = keys.parse_key(key).robot
        assert robot is not None
        out[robot] = wire.decode_snapshot(data, robot=robot, trial=trial)
    return out


def gather_decoding(
    service: Service, selector: str, n: int, trial: str
) -> dict[str, wire.Snapshot]:
    """The coordinator's gather (``Coordinator.gather``): one wildcard get whose replies
    are decoded (``decode_snapshot``) as each comes, while the others are on their way."""
    replies: queue.Queue[zenoh.Reply | None] = queue.Queue()
    service.session.get(
        selector,
        zenoh.handlers.Callback(replies.put, lambda: replies.put(None)),
        timeout=120.0,
        congestion_control=zenoh.CongestionControl.BLOCK,
        consolidation=zenoh.ConsolidationMode.NONE,
    )
    out: dict[str, wire.Snapshot] = {}
    while len(out) < n:
        reply = replies.get(timeout=120.0)
        if reply is None:
            break
        if reply.ok is not None:
            robot = keys.parse_key(str(reply.ok.key_expr)).robot
            assert robot is not None
            out[robot] = wire.decode_snapshot(reply.ok.payload.to_bytes(), robot=robot, trial=trial)
    if len(out) != n:
        raise RuntimeError(f"{selector}: {len(out)} snapshots, not {n}")
    return out


def gather_times(service: Service, trial: str, n: int, repeats: int) -> dict[str, float]:
    """Median seconds of the raw wildcard get (``raw``), the robots' wildcard get
    (``get``) and the decodes after it (``decode``, and the CPU time they took in this
    process, ``user`` and ``sys``), and of the coordinator's gather, decoding each reply
    as it comes (``gather``); and the mean leaves of the trees gathered (``leaves``)."""
    times: dict[str, list[float]] = {}

    def add(name: str, seconds: float) -> None:
        times.setdefault(name, []).append(seconds)

    leaves = 0.0
    selector = f"{keys.all_trees(trial)}?samples=1"
    for _ in range(repeats):
        add("raw", timed(partial(service.fetch, raw_key(trial, "*"), expect=n))[0])
        add("gather", timed(partial(gather_decoding, service, selector, n, trial))[0])
        gc.collect()
        seconds, replies = timed(partial(service.fetch, selector, expect=n))
        add("get", seconds)
        before = resource.getrusage(resource.RUSAGE_SELF)
        seconds, snaps = timed(partial(decode_all, replies, trial))
        after = resource.getrusage(resource.RUSAGE_SELF)
        add("decode", seconds)
        add("user", after.ru_utime - before.ru_utime)
        add("sys", after.ru_stime - before.ru_stime)
        leaves = sum(snap.state_size for snap in snaps.values()) / n
        del replies, snaps
        gc.collect()
    return {**{k: median(v) for k, v in times.items()}, "leaves": leaves}


def gather_part(counts: Sequence[int], leaves: int, repeats: int, cache: Path) -> None:
    """The coordinator's gather from n paused robots, against raw gets from n servers."""
    base = grown(0, leaves, cache)
    learned = restore(base["learner"])
    print(
        f"## Gathering the trees of n robots ({machine()}; each {learned.size:,} leaves, "
        f"{wire.samples_held(learned):,} samples; median of {repeats})\n"
    )
    del learned
    rows: list[tuple[int, int, dict[str, float]]] = []
    for n in counts:
        trial = f"gather{n}"
        robots = {f"r{k:02d}": base for k in range(n)}
        with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            service = Service(stack)
            start_robots(service, trial, robots, folder)
            for robot in robots:
                service.command(trial, robot, "pause")
            size = 0
            for robot in robots:
                ((_, data),) = service.fetch(f"{keys.tree_key(trial, robot)}?samples=1")
                (folder / f"{robot}.bytes").write_bytes(data)
                size += len(data)
            for robot in robots:
                service.raw_server(raw_key(trial, robot), folder / f"{robot}.bytes")
            service.warm(raw_key(trial, "*"), n)
            rows.append((n, size, gather_times(service, trial, n, repeats)))
    print(
        "| robots | leaves each | MB | raw get s | gather s (decoding as they come) | ratio to raw "
        "| growth from the first (raw's) | get s | decode after it s | decode / raw get "
        "| decode CPU user / sys s |"
    )
    print("| ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |")
    first = rows[0][2]
    for n, size, m in rows:
        print(
            f"| {n} | {m['leaves']:,.0f} | {size / 1e6:.1f} | {m['raw']:.3f} | {m['gather']:.3f} | "
            f"{m['gather'] / m['raw']:.2f} | {m['gather'] / first['gather']:.2f} "
            f"({m['raw'] / first['raw']:.2f}) | {m['get']:.3f} | {m['decode']:.3f} | "
            f"{m['decode'] / m['raw']:.2f} | {m['user']:.2f} / {m['sys']:.2f} |"
        )
    last = rows[-1][2]
    growth = last["gather"] / first["gather"]
    verdict = "met" if growth <= 4 else "MISSED"
    slowest = max(m["decode"] / m["raw"] for _, _, m in rows)
    print(
        f"\n{rows[-1][0]} robots cost {growth:.2f} times {rows[0][0]} (target at most 4: "
        f"{verdict}); the raw gets grew {last['raw'] / first['raw']:.2f} times.  The decode "
        f"alone is at most {slowest:.2f} times the raw get (target at most 1: "
        f"{'met' if slowest <= 1 else 'MISSED'}).\n"
    )


# ---------------------------------------------------------------- learn


def robot_rate(folder: Path) -> tuple[float, list[tuple[str, str]]]:
    """Steps per second of a robot from its ``episodes.csv`` (episodes 2..N over the time
    between the first and last episode's end), and its (actions, reward) per episode."""
    with (folder / "episodes.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    times = [float(r["time"]) for r in rows]
    steps = sum(int(r["actions"]) for r in rows[1:])
    return steps / (times[-1] - times[0]), [(r["actions"], r["reward"]) for r in rows]


def run_rate(folder: Path) -> tuple[float, list[tuple[str, str]]]:
    """Steps per second of a ``swarmtree run`` (its summary) and its episodes."""
    summary = json.loads((folder / "summary.json").read_text())
    with (folder / "episodes.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    return float(summary["steps_per_second"]), [(r["actions"], r["reward"]) for r in rows]


def learn_part(episodes: int, repeats: int, seed: int) -> None:
    """A robot learning inside the service against ``swarmtree run``, alternately."""
    print(
        f"## Learning speed, {episodes:,} offender episodes of SANDS, seed {seed} "
        f"({machine()}; one after the other, {repeats} times)\n"
    )
    robot_rates, run_rates, same = [], [], []
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        service = Service(stack)
        for k in range(repeats):
            order = ("robot", "run") if k % 2 == 0 else ("run", "robot")
            got: dict[str, list[tuple[str, str]]] = {}
            for which in order:
                if which == "robot":
                    state_dir = folder / f"robot{k}"
                    robot = service.agent(
                        f"r{k}", "learn", seed, state_dir, "--episodes", str(episodes)
                    )
                    robot.wait(timeout=3600)
                    rate, got["robot"] = robot_rate(state_dir)
                    robot_rates.append(rate)
                else:
                    out = folder / f"run{k}"
                    args = launch.command("run", *ROBOT_FLAGS)
                    args += ["--episodes", str(episodes), "--seed", str(seed), "--out", str(out)]
                    args += ["--greedy-episodes", "0", "--no-progress"]
                    service.start(args, None).wait(timeout=3600)
                    rate, got["run"] = run_rate(out)
                    run_rates.append(rate)
            same.append(got["robot"] == got["run"])
    print("| repeat | robot steps/s | `swarmtree run` steps/s | ratio | same episodes |")
    print("| ---: | ---: | ---: | ---: | --- |")
    for k, (a, b, s) in enumerate(zip(robot_rates, run_rates, same, strict=True)):
        print(f"| {k + 1} | {a:,.0f} | {b:,.0f} | {a / b:.2f} | {'yes' if s else 'NO'} |")
    best = max(robot_rates) / max(run_rates)
    mid = median(robot_rates) / median(run_rates)
    verdict = "met" if max(best, mid) >= 0.9 else "MISSED"
    print(
        f"| best | {max(robot_rates):,.0f} | {max(run_rates):,.0f} | {best:.2f} | |\n"
        f"| median | {median(robot_rates):,.0f} | {median(run_rates):,.0f} | {mid:.2f} | |\n\n"
        f"Target ratio at least 0.9: {verdict}.\n"
    )


# ---------------------------------------------------------------- round


class Stages:
    """Seconds spent in named stages, summed over calls."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def time(self, name: str, fn: Callable[[], T]) -> T:
        """Run ``fn``, adding its time to stage ``name``."""
        seconds, out = timed(fn)
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds
        return out


def class_in_stages(learners: Sequence[UTree], seed: int, stages: Stages) -> UTree:
    """``agents.classtree.pipeline.class_many`` step by step, each step timed (the same
    calls in the same order, default expertness, weighting and factor)."""
    samples = stages.time("pool samples", lambda: pooled_samples(learners))
    own = [samples.where(samples.origin == k) for k in range(len(learners))]

    def balance_and_prune(tree: Tree, obs: np.ndarray) -> Tree:
        balanced, _ = stages.time("balance", lambda: balance(tree, leaf_mass(tree, obs)))
        pruned, _ = stages.time("prune", lambda: prune(balanced, leaf_mass(balanced, obs)))
        return pruned

    trees = [balance_and_prune(t.tree, own[k].obs) for k, t in enumerate(learners)]
    folded, folded_obs = trees[0], own[0].obs
    for k in range(1, len(learners)):

        def merged(k: int = k, folded: Tree = folded, folded_obs: np.ndarray = folded_obs) -> Tree:
            overlaid = merge(folded, trees[k])
            share1 = _shares(overlaid.tree, overlaid.source1, folded, folded_obs)
            share2 = _shares(overlaid.tree, overlaid.source2, trees[k], own[k].obs)
            return merge(folded, trees[k], share1, share2).tree

        tree = stages.time("merge", merged)
        folded_obs = np.concatenate([folded_obs, own[k].obs])
        folded = balance_and_prune(tree, folded_obs)
    return stages.time(
        "build the learner",
        lambda: _learner(learners[0], folded, samples, np.random.default_rng(seed)),
    )


def round_part(robots: int, leaves: int, cache: Path) -> None:
    """One coordinator round over real robots, and the same work timed directly."""
    trial = "round"
    states = {f"r{k}": grown(k, leaves, cache) for k in range(robots)}
    print(f"## One CLASS round over {robots} robots ({machine()})\n")
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        service = Service(stack)
        start_robots(service, trial, states, folder)
        for robot in states:  # paused, so that the direct gather's decodes have the CPU
            service.command(trial, robot, "pause")
        direct_gather, replies = timed(
            lambda: service.fetch(f"{keys.all_trees(trial)}?samples=1", expect=robots)
        )
        decode, snaps = timed(partial(decode_all, replies, trial))
        for robot in states:
            service.command(trial, robot, "resume")
        out = folder / "coordinator"
        args = launch.command("coordinator", "--trial", trial)
        args += ["--mode", "class", "--rounds", "1", "--round-episodes", "1"]
        args += ["--expect", str(robots), "--connect", service.endpoint, "--out", str(out)]
        coordinator = service.start(args, None)
        coordinator.wait(timeout=1800)
        lines = [json.loads(x) for x in (out / "rounds.jsonl").read_text().splitlines()]
    (line,) = lines
    order = sorted(snaps)
    learners = [snaps[p].restored for p in order]
    assert all(isinstance(t, UTree) for t in learners)
    trees: list[UTree] = [t for t in learners if isinstance(t, UTree)]
    stages = Stages()
    stages.time("restore", lambda: [restore(snaps[p].state) for p in order])
    result = stages.time("class_round", lambda: class_round(trees, seed=1))
    parts = Stages()
    again = class_in_stages(trees, 1, parts)
    same = again.tree.n_nodes == result.learner.tree.n_nodes and all(
        np.array_equal(a, b)
        for a, b in zip(
            again.tree.arrays().values(), result.learner.tree.arrays().values(), strict=True
        )
    )
    state = stages.time("state", lambda: result.learner.state())
    stages.time("digest", lambda: wire.digest_of(state))
    command = wire.Command(
        kind="adopt",
        round=1,
        trial=trial,
        sent=time.time(),
        state=state,
        mode="class",
        digest=wire.digest_of(state),
    )
    payload = stages.time("encode adopt", lambda: wire.encode_command(command))
    stages.time("decode adopt", lambda: wire.decode_command(payload, trial=trial))
    s = stages.seconds
    combine = s["restore"] + s["class_round"] + s["state"] + s["digest"]
    c = line.get("class_stages", {})
    print(
        f"Robots' leaves before: {line.get('leaves_before')}; CLASS: inputs pruned to "
        f"{c.get('inputs_pruned')}, folds {c.get('folds')}, result {c.get('merged_pruned')} "
        f"leaves; status {line['status']}.\n"
    )
    print("| stage | coordinator round s | direct s | direct: what was timed |")
    print("| --- | ---: | ---: | --- |")
    print(f"| wait | {line['wait_s']:.2f} | - | every robot's next episode, from heartbeats |")
    print(
        f"| gather | {line['gather_s']:.2f} | {direct_gather + decode:.2f} | one wildcard get "
        f"({direct_gather:.2f} s) + `decode_snapshot` x{robots} ({decode:.2f} s) |"
    )
    print(
        f"| combine | {line['combine_s']:.2f} | {combine:.2f} | restore x{robots} + class_round "
        "+ state + digest |"
    )
    print(f"| - restore | | {s['restore']:.2f} | `restore(snapshot.state)` x{robots} |")
    print(f"| - class_round | | {s['class_round']:.2f} | `agents.combine.class_round` |")
    for name, seconds in parts.seconds.items():
        print(f"| -- {name} | | {seconds:.2f} | pipeline step, summed over the folds |")
    print(f"| - state + digest | | {s['state'] + s['digest']:.2f} | the result's state, sha256 |")
    print(
        f"| push | {line['push_s']:.2f} | {robots * s['encode adopt'] + s['decode adopt']:.2f} | "
        f"`encode_command` x{robots} ({s['encode adopt']:.2f} s each) + one robot's "
        f"`decode_command` ({s['decode adopt']:.2f} s) |"
    )
    total = sum(line[k] for k in ("wait_s", "gather_s", "combine_s", "push_s"))
    print(
        f"| total | {total:.2f} | | |\n\nThe stepwise CLASS gives "
        f"{'the same tree as' if same else 'ANOTHER TREE THAN'} class_round.\n"
    )


# ---------------------------------------------------------------- main


PARTS = ("fetch", "gather", "learn", "round")


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt  # unwinds every part, which stops its processes


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the flags and run the parts asked for (or serve raw bytes: ``raw-serve``)."""
    parser = argparse.ArgumentParser(
        description=(__doc__ or "").splitlines()[0],
        epilog="parts: fetch, gather, learn, round (default: all); see the module docstring",
    )
    parser.add_argument("parts", nargs="*", metavar="PART", help="fetch, gather, learn, round")
    parser.add_argument("--leaves", default="1000,10000,60000", help="fetch: tree sizes")
    parser.add_argument(
        "--samples-per-leaf",
        type=float,
        default=44.0,
        help="fetch: samples per leaf (learned SANDS trees hold about 44)",
    )
    parser.add_argument("--fetch-repeats", type=int, default=5, help="fetch: repeats")
    parser.add_argument("--robots", default="2,4,8,16", help="gather: robot counts")
    parser.add_argument(
        "--robot-leaves", type=int, default=2000, help="gather, round: leaves per robot"
    )
    parser.add_argument("--gather-repeats", type=int, default=3, help="gather: repeats")
    parser.add_argument("--episodes", type=int, default=3000, help="learn: episodes per run")
    parser.add_argument("--learn-repeats", type=int, default=3, help="learn: repeats")
    parser.add_argument("--seed", type=int, default=0, help="learn: seed")
    parser.add_argument("--round-robots", type=int, default=4, help="round: robots")
    parser.add_argument(
        "--cache",
        type=Path,
        default=Path(tempfile.gettempdir()) / "swarmtree-bench",
        help="folder of the learned checkpoints (default: %(default)s)",
    )
    parser.add_argument("--connect", help=argparse.SUPPRESS)  # raw-serve
    parser.add_argument("--key", help=argparse.SUPPRESS)
    parser.add_argument("--file", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.parts == ["raw-serve"]:
        return raw_serve(args.connect, args.key, args.file)
    unknown = [p for p in args.parts if p not in PARTS]
    if unknown:
        parser.error(f"unknown part(s) {', '.join(unknown)}; valid: {', '.join(PARTS)}")
    signal.signal(signal.SIGTERM, _interrupt)
    parts = args.parts or list(PARTS)
    try:
        if "fetch" in parts:
            sizes = [int(x) for x in args.leaves.split(",")]
            fetch_part(sizes, args.samples_per_leaf, args.fetch_repeats)
        if "gather" in parts:
            counts = [int(x) for x in args.robots.split(",")]
            gather_part(counts, args.robot_leaves, args.gather_repeats, args.cache)
        if "learn" in parts:
            learn_part(args.episodes, args.learn_repeats, args.seed)
        if "round" in parts:
            round_part(args.round_robots, args.robot_leaves, args.cache)
    except KeyboardInterrupt:
        print("interrupted; every process started was stopped", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
