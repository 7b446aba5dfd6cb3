"""Benchmark: our round transport beside Flower's legacy gRPC server, in the same run.

Run ``python benchmarks/flower.py`` from the repository root, in an environment
holding Flower (``python -m pip install -e ".[bench-flower]"``, in a virtual
environment of its own: flwr 1.42 takes cryptography and packaging below the pins
of ``constraints.txt``; without it the benchmark says so in one line and exits 2).
Issue 25, item 4: our round transport at most half of Flower's (ratio ours /
Flower <= 0.5).

For each client count n (default 2, 4, 8, 16) one set of processes serves every
payload size (default 100 KB, 1 MB and 4 MB):

ours
    A ``swarmtree broker`` on loopback and n client processes (``zenoh-client``
    here), each with a queryable on its robot's gather key (``keys.gather_key``)
    that returns a fixed payload of the size the selector asks for, and one on
    its command key (``keys.command_key``) that takes the payload it is sent and
    answers with a small ``wire.Ack``.  A round is what the coordinator's
    transport does (``broker.coordinator``: ``gather`` then ``push``): one get
    per client to its gather key, all sent at once, each reply's bytes taken as
    it comes; then one get per client to its command key carrying a payload of
    the same size, and every ack decoded.  No learning, no tree codec: the
    transport of the service's keys through the router.
Flower
    Flower's legacy gRPC server (``flwr.server.start_server``, the grpc-bidi
    transport) and n client processes (``flower-client`` here:
    ``flwr.client.start_client`` with a ``NumPyClient`` whose ``fit`` returns a
    fixed array of the size asked for).  The strategy does nothing costly: it
    sends a prebuilt array of the round's size to every client and its
    ``aggregate_fit`` keeps the parameters as they were; no evaluation.  A
    round: from the end of ``configure_fit`` (every client connected) to the
    call of ``aggregate_fit`` (every result back): send, ``fit``, gather.

Both rounds run in one driver process (``driver`` here, started by the
benchmark): each Flower round is paired with one of ours of the same size, ours
before it on even rounds and after it on odd ones, so that both see the same
load.  Each size gets one warm-up round (connections, first allocations) and
``--rounds`` timed ones; the table gives the medians of the timed rounds, and
of our gather and push apart (each a median of its own: they need not add up).

Every process (broker, clients, driver) is stopped by its pid when its count
ends, also on Ctrl-C or SIGTERM.  Flower's telemetry is turned off
(``FLWR_TELEMETRY_ENABLED=0``): nothing leaves loopback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import queue
import re
import signal
import statistics
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from broker import keys, launch, wire
from broker.session import open_client, undeclare

INSTALL = 'python -m pip install -e ".[bench-flower]"'
"""How to install Flower for this benchmark (the benchmark-only extra)."""
READY_S = 120.0
"""How long a process may take to start (16 clients on 2 loaded cores)."""
ROUND_TIMEOUT_S = 300.0
"""How long one round may take before it counts as failed."""
CLIENT_READY = re.compile(r"^swarmtree bench client (?P<robot>\S+) ready$")
"""The ready line of one of our clients (``zenoh-client``)."""
RESULT = re.compile(r"^swarmtree bench flower result (?P<json>\{.*\})$")
"""The driver's last line: every round's times, as JSON."""
FLOWER_ENV = {"FLWR_TELEMETRY_ENABLED": "0"}
"""Set for every process: Flower's telemetry would try to reach its servers."""


def flower_missing() -> str | None:
    """Why Flower cannot be used here (one line), or None when it can."""
    try:
        import flwr
    except ImportError:
        return f"Flower (flwr) is not installed; install it with: {INSTALL}"
    return None if hasattr(flwr, "server") else "flwr imported, but it has no flwr.server"


def machine() -> str:
    """The machine's cores and load, for the table's header."""
    return f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}"


def payload(size: int, seed: int) -> bytes:
    """``size`` random bytes: nothing on either path compresses them away."""
    return np.random.default_rng(seed).bytes(size)


def on_stop() -> threading.Event:
    """An event set on SIGTERM or SIGINT."""
    stop = threading.Event()

    def quit_(signum: int, frame: FrameType | None) -> None:
        stop.set()

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, quit_)
    return stop


# ---------------------------------------------------------------- our clients


def zenoh_client(connect: str, trial: str, robot: str, sizes: Sequence[int]) -> int:
    """Serve ``robot``'s gather and command keys until SIGTERM or SIGINT (``zenoh-client``)."""
    payloads = {size: payload(size, k) for k, size in enumerate(sizes)}
    stop = on_stop()
    with open_client((connect,)) as session:

        def gather(query: zenoh.Query) -> None:
            with query:
                size = int(query.parameters.get("bytes") or sizes[0])
                query.reply(
                    keys.gather_key(trial, robot),
                    payloads[size],
                    encoding=wire.SNAPSHOT.encoding,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )

        def command(query: zenoh.Query) -> None:
            with query:
                got = query.payload.to_bytes() if query.payload is not None else b""
                # the version field carries the bytes received: the driver checks them
                ack = wire.Ack(
                    robot=robot, round=1, ok=True, reason="", episode=0, version=len(got)
                )
                query.reply(
                    keys.command_key(trial, robot),
                    wire.encode_ack(ack),
                    encoding=wire.ACK.encoding,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )

        declared = [
            session.declare_queryable(keys.gather_key(trial, robot), gather),
            session.declare_queryable(keys.command_key(trial, robot), command),
        ]
        print(f"swarmtree bench client {robot} ready", flush=True)
        while not stop.wait(0.2):
            pass
        undeclare(*declared)
    return 0


def gather(session: zenoh.Session, trial: str, robots: Sequence[str], size: int) -> int:
    """One get per robot to its gather key, all at once, replies taken as they come (as
    ``Coordinator._ask``); the bytes received."""
    replies: queue.Queue[tuple[str, zenoh.Reply | None]] = queue.Queue()

    def handler(robot: str) -> zenoh.handlers.Callback[zenoh.Reply]:
        return zenoh.handlers.Callback(
            lambda reply: replies.put((robot, reply)), lambda: replies.put((robot, None))
        )

    deadline = time.time() + ROUND_TIMEOUT_S
    for robot in robots:
        session.get(
            f"{keys.gather_key(trial, robot)}?round=1;samples=1;deadline={deadline:.3f};"
            f"bytes={size}",
            handler(robot),
            timeout=ROUND_TIMEOUT_S,
            congestion_control=zenoh.CongestionControl.BLOCK,
            consolidation=zenoh.ConsolidationMode.NONE,
        )
    waiting, received = set(robots), 0
    while waiting:
        robot, reply = replies.get(timeout=ROUND_TIMEOUT_S + 1)
        if reply is None:
            if robot in waiting:
                raise RuntimeError(f"robot {robot}'s gather ended without a reply")
            continue
        if reply.ok is None:
            raise RuntimeError(f"robot {robot} answered its gather with an error")
        data = reply.ok.payload.to_bytes()
        if len(data) != size:
            raise RuntimeError(f"robot {robot} sent {len(data)} bytes, not {size}")
        received += len(data)
        waiting.discard(robot)
    return received


def push(session: zenoh.Session, trial: str, robots: Sequence[str], data: bytes) -> None:
    """One get per robot to its command key carrying ``data``, all sent first, then every
    ack decoded (as ``Coordinator.push``)."""
    handlers = {
        robot: session.get(
            keys.command_key(trial, robot),
            payload=data,
            encoding=wire.COMMAND.encoding,
            timeout=ROUND_TIMEOUT_S,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        for robot in robots
    }
    for robot, handler in handlers.items():
        acks = [
            wire.decode_ack(reply.ok.payload.to_bytes(), robot=robot)
            for reply in handler
            if reply.ok is not None
        ]
        if [ack.version for ack in acks] != [len(data)]:
            raise RuntimeError(f"robot {robot} did not acknowledge {len(data)} bytes: {acks}")


# ---------------------------------------------------------------- Flower


def flower_client(address: str, sizes: Sequence[int]) -> int:
    """A Flower client whose ``fit`` returns a fixed array of the size asked for, until
    the server ends the run (``flower-client``)."""
    import flwr

    arrays = {size: [np.frombuffer(payload(size, k), np.uint8)] for k, size in enumerate(sizes)}

    class Fixed(flwr.client.NumPyClient):
        def get_parameters(self, config: dict[str, Any]) -> list[np.ndarray]:
            return arrays[sizes[0]]

        def fit(
            self, parameters: list[np.ndarray], config: dict[str, Any]
        ) -> tuple[list[np.ndarray], int, dict[str, Any]]:
            return arrays[int(config["bytes"])], 1, {}

    flwr.client.start_client(server_address=address, client=Fixed().to_client(), insecure=True)
    return 0


def flower_strategy(
    n: int, schedule: Sequence[int], between: Callable[[int, int], None]
) -> tuple[Any, list[float]]:
    """A Flower strategy sending round r's array (``schedule[r - 1]`` bytes) to ``n``
    clients and keeping the parameters as they were, with every round's seconds (send,
    fit, gather); ``between(r, size)`` runs before round r's timing on even rounds and
    after it on odd ones."""
    import flwr
    from flwr.common import FitIns, ndarrays_to_parameters

    sent = {
        size: ndarrays_to_parameters([np.frombuffer(payload(size, 99), np.uint8)])
        for size in sorted(set(schedule))
    }
    seconds: list[float] = []
    started = [0.0]

    class Fixed(flwr.server.strategy.Strategy):
        def initialize_parameters(self, client_manager: Any) -> Any:
            return sent[schedule[0]]

        def configure_fit(self, server_round: int, parameters: Any, client_manager: Any) -> Any:
            size = schedule[server_round - 1]
            if server_round % 2 == 0:
                between(server_round, size)
            clients = client_manager.sample(num_clients=n, min_num_clients=n)
            ins = FitIns(sent[size], {"bytes": size})
            started[0] = time.perf_counter()
            return [(client, ins) for client in clients]

        def aggregate_fit(self, server_round: int, results: Any, failures: Any) -> Any:
            seconds.append(time.perf_counter() - started[0])
            size = schedule[server_round - 1]
            if failures or len(results) != n:
                raise RuntimeError(f"Flower round {server_round}: {len(failures)} failure(s)")
            for _, fit in results:
                got = sum(len(t) for t in fit.parameters.tensors)
                if got < size:
                    raise RuntimeError(f"a Flower client sent {got} bytes, not {size}")
            if server_round % 2 == 1:
                between(server_round, size)
            return sent[size], {}

        def configure_evaluate(
            self, server_round: int, parameters: Any, client_manager: Any
        ) -> Any:
            return []

        def aggregate_evaluate(self, server_round: int, results: Any, failures: Any) -> Any:
            return None, {}

        def evaluate(self, server_round: int, parameters: Any) -> Any:
            return None

    return Fixed(), seconds


# ---------------------------------------------------------------- the driver


def driver(
    connect: str, trial: str, n: int, address: str, sizes: Sequence[int], rounds: int
) -> int:
    """Run both rounds, paired, over ``n`` clients each; print every round's seconds as
    JSON (``driver``)."""
    import flwr

    robots = [f"r{k}" for k in range(n)]
    schedule = [size for size in sizes for _ in range(rounds + 1)]
    pushed = {size: payload(size, 98) for size in sizes}
    ours: list[float] = []
    stages: list[tuple[float, float]] = []  # each of our rounds' gather and push
    with open_client((connect,)) as session:
        deadline = time.monotonic() + READY_S
        while True:  # a queryable's route through the router can lag its ready line
            try:
                gather(session, trial, robots, sizes[0])
                break
            except (RuntimeError, queue.Empty):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

        def our_round(r: int, size: int) -> None:
            start = time.perf_counter()
            gather(session, trial, robots, size)
            gathered = time.perf_counter()
            push(session, trial, robots, pushed[size])
            ours.append(time.perf_counter() - start)
            stages.append((gathered - start, ours[-1] - (gathered - start)))

        strategy, theirs = flower_strategy(n, schedule, our_round)
        config = flwr.server.ServerConfig(num_rounds=len(schedule), round_timeout=ROUND_TIMEOUT_S)
        flwr.server.start_server(server_address=address, config=config, strategy=strategy)
    if len(ours) != len(schedule) or len(theirs) != len(schedule):
        raise RuntimeError(f"{len(ours)} and {len(theirs)} rounds, not {len(schedule)}")
    result = {"schedule": schedule, "ours": ours, "stages": stages, "flower": theirs}
    print(f"swarmtree bench flower result {json.dumps(result)}", flush=True)
    return 0


# ---------------------------------------------------------------- one count


def here(*args: str) -> list[str]:
    """The command line running this file with ``args``."""
    return [sys.executable, str(Path(__file__).resolve()), *args]


@dataclass(frozen=True)
class Medians:
    """One size's median seconds over the timed rounds of one client count."""

    ours: float
    """Our round: gather + push."""
    flower: float
    """Flower's round: send + fit + gather."""
    gather: float
    """Our gather alone."""
    push: float
    """Our push alone."""


def one_count(n: int, sizes: Sequence[int], rounds: int) -> dict[int, Medians]:
    """Every size's medians over ``n`` clients of each."""
    trial = "flower"
    env = {**os.environ, **FLOWER_ENV}
    joined = ",".join(map(str, sizes))
    with contextlib.ExitStack() as stack:

        def start(args: Sequence[str], ready: re.Pattern[str] | None) -> launch.Child:
            return stack.enter_context(launch.running(args, ready, timeout=READY_S, env=env))

        broker = start(launch.command("broker", "--listen", "tcp/127.0.0.1:0"), None)
        endpoint = launch.endpoints_of(broker.wait_for_line(launch.BROKER_READY, READY_S))[0]
        served = ["--connect", endpoint, "--trial", trial, "--sizes", joined]
        clients = [start(here("zenoh-client", *served, "--robot", f"r{k}"), None) for k in range(n)]
        for client in clients:
            client.wait_for_line(CLIENT_READY, READY_S)
        address = f"127.0.0.1:{launch.free_port()}"
        flags = ["--connect", endpoint, "--trial", trial, "--clients", str(n)]
        flags += ["--address", address, "--sizes", joined, "--rounds", str(rounds)]
        drive = start(here("driver", *flags), None)
        for _ in range(n):
            start(here("flower-client", "--address", address, "--sizes", joined), None)
        timeout = READY_S + len(sizes) * (rounds + 1) * 2 * ROUND_TIMEOUT_S
        result = json.loads(drive.wait_for_line(RESULT, timeout)["json"])
    out = {}
    for size in sizes:
        timed = [k for k, s in enumerate(result["schedule"]) if s == size][1:]  # no warm-up
        out[size] = Medians(
            ours=statistics.median(result["ours"][k] for k in timed),
            flower=statistics.median(result["flower"][k] for k in timed),
            gather=statistics.median(result["stages"][k][0] for k in timed),
            push=statistics.median(result["stages"][k][1] for k in timed),
        )
    return out


def table(results: dict[int, dict[int, Medians]], rounds: int, where: str) -> str:
    """The medians as a Markdown table, ours beside Flower's and the ratio."""
    head = (
        f"## One round's transport, ours beside Flower's legacy gRPC server ({where} when it"
        f" started; medians of {rounds} rounds after a warm-up)\n\n"
        "| clients | bytes | ours (s) | Flower (s) | ratio ours/Flower | <= 0.5 "
        "| ours: gather (s) | ours: push (s) |\n"
        "| ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: |\n"
    )
    rows = []
    for n, sizes in results.items():
        for size, m in sizes.items():
            ratio = m.ours / m.flower
            rows.append(
                f"| {n} | {size:,} | {m.ours:.4f} | {m.flower:.4f} | {ratio:.2f} |"
                f" {'met' if ratio <= 0.5 else 'MISSED'} | {m.gather:.4f} | {m.push:.4f} |"
            )
    return head + "\n".join(rows)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt  # unwinds the stack, which stops every process


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the flags and run every count (or be one of its processes)."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("role", nargs="?", help=argparse.SUPPRESS)
    parser.add_argument("--clients", default="2,4,8,16", help="client counts")
    parser.add_argument(
        "--bytes", default="100000,1000000,4000000", help="payload sizes, per client each way"
    )
    parser.add_argument("--rounds", type=int, default=9, help="timed rounds per size")
    parser.add_argument("--sizes", help=argparse.SUPPRESS)  # the processes' flags
    parser.add_argument("--connect", help=argparse.SUPPRESS)
    parser.add_argument("--trial", help=argparse.SUPPRESS)
    parser.add_argument("--robot", help=argparse.SUPPRESS)
    parser.add_argument("--address", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    sizes = [int(x) for x in (args.sizes or args.bytes).split(",")]
    if args.role == "zenoh-client":
        return zenoh_client(args.connect, args.trial, args.robot, sizes)
    if args.role == "flower-client":
        return flower_client(args.address, sizes)
    if args.role == "driver":
        n = int(args.clients)
        return driver(args.connect, args.trial, n, args.address, sizes, args.rounds)
    if args.role is not None:
        parser.error(f"unknown argument {args.role!r}")
    why = flower_missing()
    if why is not None:
        print(f"benchmarks/flower.py: {why}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, _interrupt)
    where = machine()
    results = {}
    try:
        for n in (int(x) for x in args.clients.split(",")):
            results[n] = one_count(n, sizes, args.rounds)
            done = ", ".join(
                f"{size:,} B {m.ours:.4f} / {m.flower:.4f} s" for size, m in results[n].items()
            )
            print(f"{n} clients, ours / Flower: {done}", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        print("interrupted; every process started was stopped", file=sys.stderr)
        return 130
    print(table(results, args.rounds, where))
    return 0


if __name__ == "__main__":
    sys.exit(main())
