"""The swarmtree broker: a Zenoh router that the robots and the coordinator connect to.

Zenoh 1.x has no ``zenohd`` here; a router is a Zenoh session opened in
router mode, which routes between the client sessions connected to it for
as long as it is open.  ``main`` opens it, prints one line naming the
endpoints it really listens on::

    swarmtree broker listening on tcp/127.0.0.1:7447

and runs until SIGINT or SIGTERM, then closes the session and returns 0.  An
endpoint that cannot be used (port in use, unknown host, malformed) ends in
one line on stderr naming it, and 1.

For manual use: ``python -m broker.router --listen tcp/127.0.0.1:0``; the
``swarmtree`` CLI calls ``main`` with its own flags.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import re
import signal
import socket
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

import zenoh

from broker.config import (
    DEFAULT_LEASE_MS,
    DEFAULT_LISTEN,
    DEFAULT_MAX_MESSAGE_SIZE,
    merge_file,
    router_settings,
    to_config,
)
from swarmtree.errors import ConfigError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop the router cleanly."""

ADMIN_TIMEOUT_S = 2.0
"""How long the router waits for its own admin space to say where it listens."""


@dataclasses.dataclass(frozen=True)
class RouterConf:
    """Configuration of the broker process."""

    listen: tuple[str, ...] = DEFAULT_LISTEN
    """Endpoints to listen on, e.g. ``tcp/127.0.0.1:7447``; port 0 picks a free port."""
    config_file: Path | None = None
    """A Zenoh JSON5 configuration laid over the built one (its settings win), or None."""
    lease_ms: int = DEFAULT_LEASE_MS
    """Link lease in milliseconds (``broker.config`` says why 2,000)."""
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE
    """Largest message the router accepts, in bytes (``broker.config`` says why 256 MiB)."""

    def __post_init__(self) -> None:
        # Validate first: tuple() of a string would make a tuple of characters.
        router_settings(self.listen, self.lease_ms, self.max_message_size)
        object.__setattr__(self, "listen", tuple(self.listen))
        if self.config_file is not None:
            object.__setattr__(self, "config_file", Path(self.config_file))


def settings_of(conf: RouterConf) -> dict[str, Any]:
    """The router's Zenoh settings: built from ``conf``, its file laid over them.

    Raises
    ------
    ConfigError
        If the file cannot be read or Zenoh rejects it, or if it sets a mode
        other than router.
    """
    settings = router_settings(conf.listen, conf.lease_ms, conf.max_message_size)
    if conf.config_file is not None:
        settings = merge_file(settings, conf.config_file)
        if settings.get("mode") != "router":
            raise ConfigError(
                f"{conf.config_file} sets mode {settings.get('mode')!r}: the broker runs only"
                " as 'router'"
            )
    return settings


def _listen_endpoints(settings: dict[str, Any]) -> list[str]:
    # Zenoh allows one list for every mode or a list per mode.
    endpoints = settings.get("listen", {}).get("endpoints", [])
    if isinstance(endpoints, dict):
        endpoints = endpoints.get("router", [])
    return [str(endpoint) for endpoint in endpoints]


def _reason(error: BaseException) -> str:
    """Zenoh's error message on one line, without its Rust source locations."""
    text = re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(error))
    return " ".join(text.split())


def listening_on(session: zenoh.Session, timeout: float = ADMIN_TIMEOUT_S) -> list[str]:
    """The locators a router session really listens on (a port 0 resolved), or [].

    zenoh-python exposes no listener list on ``Session`` or ``SessionInfo``;
    the router's admin space answers ``@/<zid>/router`` with a JSON object whose
    ``locators`` are the bound endpoints.  The admin space must be enabled
    for reading (``router_settings`` does); without it this returns [].
    """
    replies = session.get(f"@/{session.zid()}/router", timeout=timeout)
    for reply in replies:
        sample = reply.ok
        if sample is None:
            continue
        with contextlib.suppress(ValueError):
            state = json.loads(sample.payload.to_bytes())
            locators = state.get("locators") if isinstance(state, dict) else None
            if isinstance(locators, list) and locators:
                return [str(locator) for locator in locators]
    return []


@contextlib.contextmanager
def _stop_signals() -> Iterator[Callable[[], int]]:
    """Catch SIGINT and SIGTERM for the duration; yield a function waiting for one.

    The signal's number reaches a socket through ``signal.set_wakeup_fd``, so
    the wait blocks without polling and a signal that arrives before the wait
    (while the session opens) is not lost.  Must run in the main thread.
    """
    receiver, sender = socket.socketpair()
    sender.setblocking(False)
    previous_fd = signal.set_wakeup_fd(sender.fileno(), warn_on_full_buffer=False)

    def ignore(signum: int, frame: FrameType | None) -> None:
        # The C-level handler has already written signum to the wakeup socket.
        del signum, frame

    previous = {signum: signal.signal(signum, ignore) for signum in STOP_SIGNALS}
    try:
        yield lambda: receiver.recv(1)[0]
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        signal.set_wakeup_fd(previous_fd)
        receiver.close()
        sender.close()


def main(conf: RouterConf, *, stdout: TextIO | None = None, stderr: TextIO | None = None) -> int:
    """Run the broker until SIGINT or SIGTERM; return the process's exit code.

    Parameters
    ----------
    conf
        What to listen on and how.
    stdout, stderr
        Where the "listening" line and errors go (default: the process's).

    Returns
    -------
    int
        0 after a clean shutdown; 1 if the configuration is invalid or an
        endpoint cannot be listened on (one line on stderr says which and why).

    Notes
    -----
    Must run in the main thread (it installs signal handlers); the handlers
    are in place before the session opens, so a SIGTERM during start-up
    still ends in a clean exit 0.  This is the one place that opens and
    closes the router's session.
    """
    out = sys.stdout if stdout is None else stdout
    err = sys.stderr if stderr is None else stderr
    try:
        settings = settings_of(conf)
        config = to_config(settings)
    except ConfigError as error:
        print(f"swarmtree broker: {error}", file=err, flush=True)
        return 1
    endpoints = _listen_endpoints(settings)
    with _stop_signals() as wait_for_signal:
        try:
            session = zenoh.open(config)
        except zenoh.ZError as error:
            reason = _reason(error)
            named = [endpoint for endpoint in endpoints if endpoint in reason] or endpoints
            print(
                f"swarmtree broker: cannot listen on {', '.join(named)}: {reason}",
                file=err,
                flush=True,
            )
            return 1
        with session:  # closes the session however the block ends
            locators = listening_on(session) or endpoints
            print(f"swarmtree broker listening on {' '.join(locators)}", file=out, flush=True)
            wait_for_signal()
    return 0


def _parse(argv: Sequence[str]) -> RouterConf:
    parser = argparse.ArgumentParser(
        prog="python -m broker.router", description="Run the swarmtree Zenoh router."
    )
    parser.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default {DEFAULT_LISTEN[0]}; port 0: a free one)",
    )
    parser.add_argument(
        "--config", type=Path, metavar="FILE", help="Zenoh JSON5 file laid over the built config"
    )
    args = parser.parse_args(argv)
    return RouterConf(
        listen=tuple(args.listen) if args.listen else DEFAULT_LISTEN,
        config_file=args.config,
    )


if __name__ == "__main__":
    try:
        router_conf = _parse(sys.argv[1:])
    except ConfigError as config_error:
        print(f"swarmtree broker: {config_error}", file=sys.stderr)
        sys.exit(1)
    sys.exit(main(router_conf))
