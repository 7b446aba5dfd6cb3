"""The service's processes as other programs start them: command lines, ready lines, children.

The broker, the robots, the coordinator and the game host are commands of the
``swarmtree`` program (``swarmtree broker``, ``agent``, ``coordinator``,
``game``); ``command`` builds the command line that starts one in a new Python
process, exactly as an operator types it.  Each process prints one *ready line*
once it serves (the broker its endpoints, a robot its learner, the game host its
game); the patterns here are the one place those lines are parsed.  ``Child``
is a started process whose output is read line by line and which is stopped by
its pid, so that whoever starts processes (the trials of ``lab``, the tests, the
benchmarks) leaves none behind.
"""

from __future__ import annotations

import contextlib
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from swarmtree.errors import SwarmtreeError

PROGRAM = "swarmtree"
"""The module ``python -m`` runs: the ``swarmtree`` command line."""

BROKER_READY = re.compile(r"^swarmtree broker listening on (?P<endpoints>\S+(?: \S+)*)$")
"""The broker's ready line (``broker.broker``); ``endpoints`` as it listens on them."""

ROUND_LINE = re.compile(r"^round (?P<round>\d+)/(?P<rounds>\d+): (?P<status>\S+),")
"""The coordinator's line at the end of each round (``broker.coordinator``)."""

STOP_GRACE_S = 10.0
"""How long a child may take to exit after SIGTERM before it gets SIGKILL."""

READY_TIMEOUT_S = 20.0
"""How long a process may take to print its ready line (the machine may be loaded)."""


class LaunchError(SwarmtreeError):
    """A process that did not start: it exited, or printed no ready line in time."""


def command(*args: str) -> list[str]:
    """The command line of ``swarmtree ARGS`` in a new Python process.

    Examples
    --------
    >>> command("broker", "--listen", "tcp/127.0.0.1:0")[1:]
    ['-m', 'swarmtree', 'broker', '--listen', 'tcp/127.0.0.1:0']
    """
    return [sys.executable, "-m", PROGRAM, *args]


def broker_ready_line(endpoints: Sequence[str]) -> str:
    """What the broker prints once it listens on ``endpoints``.

    Examples
    --------
    >>> line = broker_ready_line(["tcp/127.0.0.1:7447"])
    >>> endpoints_of(BROKER_READY.match(line))
    ['tcp/127.0.0.1:7447']
    """
    return f"swarmtree broker listening on {' '.join(endpoints)}"


def endpoints_of(match: re.Match[str] | None) -> list[str]:
    """The endpoints of a matched broker ready line."""
    if match is None:
        raise LaunchError("not a broker ready line")
    return match["endpoints"].split()


def agent_ready(robot: str | None = None, trial: str | None = None) -> re.Pattern[str]:
    """The line a robot prints once its session is open and it has declared itself
    (``broker.agent``): of ``robot`` (any robot if None) in ``trial`` (any if None).

    Examples
    --------
    >>> bool(agent_ready("r1").match("swarmtree agent r1 of trial demo: utree-sands ..."))
    True
    """
    who = r"\S+" if robot is None else re.escape(robot)
    where = r"\S+" if trial is None else re.escape(trial)
    return re.compile(rf"^swarmtree agent {who} of trial {where}: ")


def game_ready(trial: str | None = None) -> re.Pattern[str]:
    """The game host's banner, printed once it serves (``broker.game``)."""
    where = r"\S+" if trial is None else re.escape(trial)
    return re.compile(rf"^swarmtree game {where}: ")


def round_line(r: int) -> re.Pattern[str]:
    """The coordinator's line at the end of round ``r``."""
    return re.compile(rf"^round {r}/\d+: ")


class Child:
    """A started process: stdout and stderr read line by line, stopped by its pid.

    Parameters
    ----------
    args
        The command line (``command(...)`` for a service process).
    name
        What messages call it (default: the command's first words).
    log
        A file that gets every line of both streams as they come; None: none.
    on_line
        Called with every stdout line, from the reading thread.
    cwd, env
        As ``subprocess.Popen``.

    The process runs in its own session, so a Ctrl-C on the terminal reaches the
    program that started it, which stops it (``stop``); nothing else does.
    """

    def __init__(
        self,
        args: Sequence[str],
        *,
        name: str | None = None,
        log: Path | None = None,
        on_line: Callable[[str], None] | None = None,
        cwd: Path | None = None,
        env: Mapping[str, str] | None = None,
    ) -> None:
        self.args = list(args)
        self.name = name or " ".join(Path(a).name for a in self.args[:4])
        self.log_path = log
        self._log: IO[str] | None = None
        if log is not None:
            log.parent.mkdir(parents=True, exist_ok=True)
            self._log = log.open("w")
        self._log_lock = threading.Lock()
        self.on_line = on_line
        self.popen = subprocess.Popen(
            self.args,
            cwd=cwd,
            env=None if env is None else dict(env),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        self.pid = self.popen.pid
        self.stdout_lines: list[str] = []
        self.stderr_lines: list[str] = []
        self._stdout: queue.Queue[str | None] = queue.Queue()
        self._threads = [
            threading.Thread(target=self._pump, args=(self.popen.stdout, True), daemon=True),
            threading.Thread(target=self._pump, args=(self.popen.stderr, False), daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    @property
    def lines(self) -> list[str]:
        """The stdout lines read so far."""
        return self.stdout_lines

    def _pump(self, stream: IO[str] | None, stdout: bool) -> None:
        assert stream is not None
        lines = self.stdout_lines if stdout else self.stderr_lines
        for raw in stream:
            line = raw.rstrip("\n")
            lines.append(line)
            if self._log is not None:
                with self._log_lock:
                    self._log.write(raw if raw.endswith("\n") else raw + "\n")
                    self._log.flush()
            if stdout:
                self._stdout.put(line)
                if self.on_line is not None:
                    self.on_line(line)
        if stdout:
            self._stdout.put(None)  # end of stream

    def wait_for_line(self, pattern: re.Pattern[str], timeout: float) -> re.Match[str]:
        """The first stdout line not yet waited for that matches ``pattern``.

        Raises
        ------
        LaunchError
            After ``timeout`` seconds, or when the process has exited without such a
            line; the message names the process, its exit code and its last lines.
        """
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._stdout.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                self._stdout.put(None)  # a later wait ends at once too
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.popen.wait(timeout=STOP_GRACE_S)
                break
            if match := pattern.search(line):
                return match
        where = f" (log {self.log_path})" if self.log_path is not None else ""
        tail = " | ".join((self.stdout_lines + self.stderr_lines)[-4:])
        raise LaunchError(
            f"{self.name}{where} printed no line matching {pattern.pattern!r} in {timeout:g} s"
            f" (exit code {self.popen.poll()}): {tail}"
        )

    def send(self, signum: int) -> None:
        """Send a signal to the process, by its pid, if it has not been reaped."""
        if self.popen.poll() is None:
            os.kill(self.pid, signum)

    def wait(self, timeout: float) -> int:
        """The exit code, once the process has exited (``TimeoutExpired`` after ``timeout``)."""
        code = self.popen.wait(timeout=timeout)
        for thread in self._threads:
            thread.join(timeout=STOP_GRACE_S)
        return code

    def stderr(self) -> str:
        """What the process has written to stderr so far."""
        return "\n".join(self.stderr_lines)

    def stop(self, grace: float = STOP_GRACE_S) -> int | None:
        """SIGTERM, then SIGKILL after ``grace`` seconds; always reaps; the exit code."""
        if self.popen.poll() is None:
            self.send(signal.SIGTERM)
            try:
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                self.send(signal.SIGKILL)
                self.popen.wait(timeout=STOP_GRACE_S)
        for thread in self._threads:
            thread.join(timeout=STOP_GRACE_S)
        for stream in (self.popen.stdout, self.popen.stderr):
            if stream is not None:
                stream.close()
        if self._log is not None:
            with self._log_lock:
                self._log.close()
        return self.popen.returncode


@contextlib.contextmanager
def running(
    args: Sequence[str],
    ready: re.Pattern[str] | None = None,
    timeout: float = READY_TIMEOUT_S,
    **child: Any,
) -> Iterator[Child]:
    """Start ``args`` (``Child(args, **child)``), wait for a stdout line matching
    ``ready``, and stop the process by its pid however the block ends."""
    started = Child(args, **child)
    try:
        if ready is not None:
            started.wait_for_line(ready, timeout)
        yield started
    finally:
        started.stop()


@contextlib.contextmanager
def broker(
    *extra: str, listen: str = "tcp/127.0.0.1:0", timeout: float = READY_TIMEOUT_S, **child: Any
) -> Iterator[tuple[Child, str]]:
    """``swarmtree broker --listen LISTEN EXTRA``, stopped at the end of the block.

    Yields the process and the first endpoint of its ready line (with port 0 the
    port the system chose).
    """
    with running(command("broker", "--listen", listen, *extra), **child) as started:
        yield started, endpoints_of(started.wait_for_line(BROKER_READY, timeout))[0]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (the system picked it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port
