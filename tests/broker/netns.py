"""Network namespaces for tests of the service across hosts, on one machine.

``Hosts(n)`` makes ``n`` network namespaces, the *hosts*, each with one
interface ``eth0`` at ``10.77.0.<10 + i>/24``, joined by veth pairs to a bridge
that lives in a namespace of its own (the *switch*), and loopback up.  TCP
flows between the hosts; the machine's own namespace reaches none of them, so
every process of such a test runs inside one (``Hosts.args``, ``ip netns exec``).
``cut(i)`` sets the switch's end of host ``i``'s cable down (its ``eth0`` loses
carrier, nothing it sends arrives, as when a cable is pulled) and ``restore(i)``
sets it up again.  Leaving the ``with`` block deletes every namespace it made
(their interfaces go with them), however the block ends; processes started in
them must be stopped first (by pid, ``tests.broker.service.process``).

Names carry the test process's pid, so two test runs never share one.  Needs
root and ``ip`` (iproute2); ``unavailable()`` says why not, for a skip.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from collections.abc import Sequence
from types import TracebackType

SUBNET = "10.77.0"
"""The /24 the hosts' addresses are taken from (nothing outside the namespaces uses it)."""

COMMAND_TIMEOUT_S = 10.0
"""Longest an ``ip`` command may take."""


def ip(*args: str) -> str:
    """Run ``ip ARGS``; its stdout, or ``RuntimeError`` with its stderr."""
    done = subprocess.run(
        ["ip", *args], capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout


def unavailable() -> str | None:
    """Why network namespaces cannot be made here, or None if they can."""
    if shutil.which("ip") is None:
        return "no 'ip' command (iproute2) to make network namespaces"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    probe = f"st{os.getpid()}probe"
    try:
        ip("netns", "add", probe)
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as error:
        return f"'ip netns add' fails here: {error}"
    with contextlib.suppress(RuntimeError, OSError, subprocess.TimeoutExpired):
        ip("netns", "del", probe)
    return None


class Hosts:
    """``n`` network namespaces on one bridge, as ``n`` hosts of one lab network."""

    def __init__(self, n: int) -> None:
        if not 1 <= n <= 200:
            raise ValueError(f"between 1 and 200 hosts, not {n}")
        tag = f"st{os.getpid()}"
        self.switch = f"{tag}sw"
        self.names = [f"{tag}h{i}" for i in range(n)]
        self.addresses = [f"{SUBNET}.{10 + i}" for i in range(n)]
        self._made: list[str] = []

    def __enter__(self) -> Hosts:
        try:
            self._make()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()

    def _add(self, name: str) -> None:
        ip("netns", "add", name)
        self._made.append(name)
        ip("-n", name, "link", "set", "lo", "up")

    def _make(self) -> None:
        self._add(self.switch)
        ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
        ip("-n", self.switch, "link", "set", "br0", "up")
        for i, (name, address) in enumerate(zip(self.names, self.addresses, strict=True)):
            self._add(name)
            port = self.port(i)
            ip("link", "add", "eth0", "netns", name, "type", "veth", "peer", port, "netns",
               self.switch)  # fmt: skip
            ip("-n", self.switch, "link", "set", port, "master", "br0")
            ip("-n", self.switch, "link", "set", port, "up")
            ip("-n", name, "addr", "add", f"{address}/24", "dev", "eth0")
            ip("-n", name, "link", "set", "eth0", "up")

    @staticmethod
    def port(i: int) -> str:
        """The name of host ``i``'s cable end on the switch."""
        return f"h{i}"

    def args(self, i: int, command: Sequence[str]) -> list[str]:
        """``command`` run inside host ``i`` (``ip netns exec`` execs it: same pid)."""
        return ["ip", "netns", "exec", self.names[i], *command]

    def cut(self, i: int) -> None:
        """Pull host ``i``'s cable: the switch's end of it goes down."""
        ip("-n", self.switch, "link", "set", self.port(i), "down")

    def restore(self, i: int) -> None:
        """Plug host ``i``'s cable back in."""
        ip("-n", self.switch, "link", "set", self.port(i), "up")

    def close(self) -> None:
        """Delete every namespace made (and so their interfaces); safe to call twice."""
        while self._made:
            name = self._made.pop()
            with contextlib.suppress(RuntimeError, OSError, subprocess.TimeoutExpired):
                ip("netns", "del", name)
