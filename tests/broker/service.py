"""Helpers for tests of the Zenoh service: free ports, processes, sessions, bounded waits.

Everything here is bounded: a process that does not print its ready line in
time fails the test (with its stderr), and every process started is killed
by its pid when its ``with`` block ends (SIGTERM, then SIGKILL).  Sessions
connect to ``tcp/127.0.0.1`` only, with multicast scouting off
(``broker.config.client_settings``).

The service's own processes are started as an operator would start them,
``swarmtree broker|agent|coordinator ...`` (``broker.launch``: ``broker``, ``agent``,
``coordinator``); ``read_jsonl``, ``read_episodes`` and ``robot_counters``
read what they leave on disk, and ``Heartbeats`` records the robots' status
heartbeats as a test session hears them.
"""

from __future__ import annotations

import contextlib
import csv
import os
import re
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import zenoh

from broker import keys, launch, wire
from broker.config import DEFAULT_LEASE_MS, DEFAULT_MAX_MESSAGE_SIZE, client_config
from swarmtree import files

REPO = Path(__file__).resolve().parents[2]
"""The repository root: processes start there, so ``python -m swarmtree`` imports."""

READY_TIMEOUT_S = launch.READY_TIMEOUT_S
"""How long a process may take to print its ready line (the machine may be loaded)."""

LISTENING = launch.BROKER_READY
"""The broker's ready line."""


free_port = launch.free_port


def wait_until(predicate: Callable[[], bool], timeout: float, interval: float = 0.01) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds pass; return its last value."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(interval)


Process = launch.Child
"""A started child process (``broker.launch.Child``)."""


def process(
    args: Sequence[str],
    ready: re.Pattern[str] | None = None,
    timeout: float = READY_TIMEOUT_S,
    env: dict[str, str] | None = None,
) -> contextlib.AbstractContextManager[Process]:
    """Start ``args``, wait for a stdout line matching ``ready``, stop it at exit.

    The process is stopped by its pid (SIGTERM, then SIGKILL) however the
    block ends, unless it has already exited.
    """
    return launch.running(args, ready, timeout, cwd=REPO, env=env)


def router_args(*extra: str, listen: Sequence[str] = ()) -> list[str]:
    """The command line of ``swarmtree broker`` listening on ``listen``."""
    args = ["broker"]
    for endpoint in listen:
        args += ["--listen", endpoint]
    return launch.command(*args, *extra)


@contextlib.contextmanager
def router(*extra: str, port: int | None = None) -> Iterator[tuple[Process, str]]:
    """A router process on ``tcp/127.0.0.1:PORT`` (a free port by default).

    Yields the process and the endpoint it reported on its ready line.
    """
    endpoint = f"tcp/127.0.0.1:{free_port() if port is None else port}"
    with process(router_args(*extra, listen=[endpoint])) as started:
        match = started.wait_for_line(LISTENING, READY_TIMEOUT_S)
        yield started, match["endpoints"].split()[0]


@contextlib.contextmanager
def client_session(
    endpoint: str,
    lease_ms: int = DEFAULT_LEASE_MS,
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE,
    extra: dict[str, Any] | None = None,
) -> Iterator[zenoh.Session]:
    """A Zenoh client session connected to ``endpoint``, closed at exit.

    ``zenoh.open`` raises ``zenoh.ZError`` at once if nothing listens there.
    """
    with zenoh.open(client_config([endpoint], lease_ms, max_message_size, extra)) as session:
        yield session


def port_is_free(port: int) -> bool:
    """Whether a listening socket can be bound to 127.0.0.1:``port`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        # SO_REUSEADDR: connections in TIME_WAIT do not count, only a listener does.
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def pid_exists(pid: int) -> bool:
    """Whether a process with this pid exists (reaped children do not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


# ---------------------------------------------------------------- the service's processes


def cli_args(*args: str) -> list[str]:
    """The command line of ``swarmtree ARGS`` (``broker.launch.command``)."""
    return launch.command(*args)


@contextlib.contextmanager
def broker(*extra: str, port: int | None = None) -> Iterator[tuple[Process, str]]:
    """``swarmtree broker`` on ``tcp/127.0.0.1:PORT`` (a free port by default).

    Yields the process and the endpoint it reported on its ready line.
    """
    endpoint = f"tcp/127.0.0.1:{free_port() if port is None else port}"
    with process(cli_args("broker", "--listen", endpoint, *extra)) as started:
        match = started.wait_for_line(LISTENING, READY_TIMEOUT_S)
        yield started, match["endpoints"].split()[0]


ROBOT_FLAGS = ("--learner", "utree", "--opponents", "static", "--checkpoint-every", "5")
"""A small robot: a U-Tree against static opponents (about 40 ms an episode)."""


def agent_args(
    endpoint: str, trial: str, robot: str, state_dir: Path | None, *extra: str
) -> list[str]:
    """The command line of ``swarmtree agent`` for ``robot`` (``ROBOT_FLAGS`` unless
    ``extra`` names a learner)."""
    args = ["agent", "--id", robot, "--trial", trial, "--connect", endpoint]
    if state_dir is not None:
        args += ["--state-dir", str(state_dir)]
    base = ROBOT_FLAGS if "--learner" not in extra else ()
    return cli_args(*args, *base, *extra)


def agent_ready(robot: str) -> re.Pattern[str]:
    """The line a robot prints once its session is open and it has declared itself."""
    return launch.agent_ready(robot)


def start_agents(
    stack: contextlib.ExitStack,
    endpoint: str,
    trial: str,
    folder: Path,
    robots: Sequence[str],
    extra: dict[str, Sequence[str]] | None = None,
    common: Sequence[str] = (),
) -> dict[str, Process]:
    """Start one robot process per id (state folders ``folder/<id>``, seeds 0, 1, ...),
    all at once, then wait for every ready line; stopped when ``stack`` closes."""
    extra = extra or {}
    started = {}
    for seed, robot in enumerate(robots):
        args = agent_args(
            endpoint,
            trial,
            robot,
            folder / robot,
            "--seed",
            str(seed),
            *common,
            *extra.get(robot, ()),
        )
        started[robot] = stack.enter_context(process(args))
    for robot, proc in started.items():
        proc.wait_for_line(agent_ready(robot), 3 * READY_TIMEOUT_S)
    return started


def coordinator_args(endpoint: str, trial: str, out: Path, *extra: str) -> list[str]:
    """The command line of ``swarmtree coordinator`` (CLASS rounds unless ``extra`` says)."""
    return cli_args(
        "coordinator", "--trial", trial, "--connect", endpoint, "--out", str(out), *extra
    )


round_line = launch.round_line
"""The coordinator's line at the end of round ``r``."""
ROUND_LINE = launch.ROUND_LINE
"""The line the coordinator prints when a round closes."""


# ---------------------------------------------------------------- what they leave on disk


read_jsonl = files.read_jsonl


def events_of(out: Path, kind: str, robot: str | None = None) -> list[dict[str, Any]]:
    """The coordinator's events of ``kind`` (for ``robot``) in ``out/events.jsonl``."""
    return [
        e
        for e in read_jsonl(out / "events.jsonl")
        if e["event"] == kind and (robot is None or e.get("robot") == robot)
    ]


def read_episodes(state_dir: Path) -> list[dict[str, str]]:
    """A robot's ``episodes.csv`` rows."""
    with (state_dir / "episodes.csv").open() as stream:
        return list(csv.DictReader(stream))


def robot_counters(state_dir: Path) -> dict[str, Any]:
    """The counters in a robot's checkpoint: episode, steps, round, version, adopted.

    Every episode and every adopted round adds one to ``version``, so a robot that
    was never restarted on an older checkpoint adopted ``version - episode`` results.
    """
    from swarmtree.run.checkpoints import load

    robot: dict[str, Any] = load(state_dir / "robot.ckpt")["robot"]
    return robot


# ---------------------------------------------------------------- heartbeats


class Heartbeats:
    """The robots' status heartbeats of one trial, as a test session receives them.

    ``beats[robot]`` is a list of (arrival time in unix seconds, status).
    """

    def __init__(self, session: zenoh.Session, trial: str) -> None:
        self.trial = trial
        self.beats: dict[str, list[tuple[float, wire.Status]]] = {}
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(keys.all_statuses(trial), self._heard)

    def _heard(self, sample: zenoh.Sample) -> None:
        robot = keys.parse_key(str(sample.key_expr)).robot
        if robot is None:
            return
        status = wire.decode_status(sample.payload.to_bytes(), robot=robot, trial=self.trial)
        with self._lock:
            self.beats.setdefault(robot, []).append((time.time(), status))

    def of(self, robot: str) -> list[tuple[float, wire.Status]]:
        """``robot``'s heartbeats so far."""
        with self._lock:
            return list(self.beats.get(robot, []))

    def last(self, robot: str) -> wire.Status | None:
        """``robot``'s latest heartbeat, if any came."""
        beats = self.of(robot)
        return beats[-1][1] if beats else None

    def close(self) -> None:
        """Stop listening."""
        self._sub.undeclare()  # type: ignore[no-untyped-call]


# ---------------------------------------------------------------- whole trials


def descendants(root: int) -> set[int]:
    """The pids of ``root``'s living descendants (from /proc)."""
    parents: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        parents[int(entry)] = int(stat.rpartition(")")[2].split()[1])
    found: set[int] = set()
    frontier = {root}
    while frontier:
        frontier = {pid for pid, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def run_trial(args: list[str], timeout: float) -> tuple[int, str, str, set[int]]:
    """Run a ``swarmtree trial`` process to its end (or stop it and all it started at
    ``timeout``); its exit code, output and every descendant seen while it ran."""
    children: set[int] = set()
    with subprocess.Popen(
        args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as trial:
        deadline = time.monotonic() + timeout
        while trial.poll() is None and time.monotonic() < deadline:
            children |= descendants(trial.pid)
            time.sleep(0.05)
        _stop_tree(trial, children)
        stdout, stderr = trial.communicate(timeout=30)
    return trial.returncode, stdout, stderr, children


def _stop_tree(trial: subprocess.Popen[str], children: set[int]) -> None:
    """A trial still running at the test's deadline: SIGTERM (it stops what it started),
    then SIGKILL to it and to every descendant seen, so a failed test leaves nothing."""
    if trial.poll() is None:
        trial.terminate()
        try:
            trial.wait(60)
        except subprocess.TimeoutExpired:
            trial.kill()
        for pid in children:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
