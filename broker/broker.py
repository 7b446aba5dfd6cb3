"""The swarmtree broker: a Zenoh router that the robots and the coordinator connect to.

Zenoh 1.x has no ``zenohd`` here; a router is a Zenoh session opened in
router mode, which routes between the client sessions connected to it for
as long as it is open.  ``main`` opens it, prints one line naming the
endpoints it really listens on::

    swarmtree broker listening on tcp/127.0.0.1:7447

and runs until SIGINT or SIGTERM, then closes the session and returns 0.  An
endpoint that cannot be used (port in use, unknown host, malformed) ends in
one line on stderr naming it, and 1.

Security
--------
With ``secure`` (``--secure DIR --id ID --roster FILE``) the router loads its
own identity ``DIR/broker-ID.pem`` (``broker.pki``), listens on TLS endpoints
only (default ``tls/127.0.0.1:7447``), accepts only clients holding a
certificate of the same CA (mutual TLS, ``broker.secure``) and grants each of
them what its role in the roster allows, denying everything else
(``broker.acl``).  Without ``secure`` anyone who reaches the router may read
and write every key, so it refuses to listen anywhere but loopback
(127.0.0.0/8, ::1, ``localhost``, or a name that resolves only to them)
unless given ``insecure``, and then warns on stderr.  The check is made on the
endpoints of the final configuration (a ``--config`` file's included), before
the session, and so any socket, is opened.

With ``users`` (``--users FILE --roster FILE``, a lab's alternative) the router
accepts only clients proving a password of the users file (``broker.usrpwd``:
a challenge/response, the password never crosses the link) and applies the
roster's access control by user name.  It serves plain ``tcp/``: every message
still crosses the link in the clear, so the loopback rule above holds for it
too (``insecure`` to listen beyond, with a warning).  With
``RUST_LOG=zenoh_transport::unicast::establishment::accept=debug`` it logs why
it refused a client ("Invalid password.", "Invalid user.", "Expected
extension." for no credentials).

With a roster (either way) the router also forwards at most ``publish_limit`` puts a
second on each key a robot publishes on (its heartbeats and late results), from each
link, and drops the rest uncounted (``broker.acl.publish_limits``): a robot flooding its
own keys never queues ahead of the other robots' traffic on the coordinator's link.

Zenoh's log goes to stdout when ``RUST_LOG`` is set: with
``RUST_LOG=zenoh::net::routing::interceptor::access_control=trace`` every
message the access control denies is logged ("... CertCommonName(r1) ... is
unauthorized to Put (ingress) on ...").  Trap: when a key expression is first
declared, the same words are logged for every message kind, after a line
"caching permissions for ..."; those are verdicts computed ahead, not denials.

It runs as ``swarmtree broker`` (``swarmtree --help`` lists its flags); the
command line calls ``main`` with a ``BrokerConf``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import ipaddress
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

from broker import acl, keys, launch, pki, secure, usrpwd
from broker.config import (
    DEFAULT_LEASE_MS,
    DEFAULT_LISTEN,
    DEFAULT_MAX_MESSAGE_SIZE,
    DEFAULT_PUBLISH_LIMIT,
    check_endpoint,
    endpoint_host,
    merge,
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
class BrokerConf:
    """Configuration of the broker process."""

    listen: tuple[str, ...] = DEFAULT_LISTEN
    """Endpoints to listen on, e.g. ``tcp/127.0.0.1:7447``; port 0 picks a free port."""
    config_file: Path | None = None
    """A Zenoh JSON5 configuration laid over the built one (its settings win), or None."""
    lease_ms: int = DEFAULT_LEASE_MS
    """Link lease in milliseconds (``broker.config`` says why 2,000)."""
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE
    """Largest message the router accepts, in bytes (``broker.config`` says why 256 MiB)."""
    secure: Path | None = None
    """A PKI directory (``broker.pki``): serve mutual TLS with the broker identity
    ``secure_id`` and the access control of ``roster``; ``listen`` must then be TLS
    endpoints (``broker.secure.DEFAULT_LISTEN``).  None: plain TCP, loopback only."""
    secure_id: str | None = None
    """The broker's id in ``secure`` (its files ``broker-<id>.key`` and ``.pem``)."""
    roster: Path | None = None
    """The roster file (TOML, ``broker.acl``) the access control is built from."""
    users: Path | None = None
    """A users file (``broker.usrpwd``, lines ``user:password``, mode 0600): accept only
    clients proving one of its passwords, and apply the roster's access control by user
    name; plain ``tcp/`` endpoints, so loopback only unless ``insecure`` (passwords are
    challenge/response, the traffic is in the clear).  Excludes ``secure``."""
    insecure: bool = False
    """Without ``secure``, listen beyond loopback all the same (with a warning)."""
    publish_limit: float = DEFAULT_PUBLISH_LIMIT
    """With a roster (``secure`` or ``users``): most puts a second the router forwards
    on each key a robot publishes on (its heartbeats, its late results), from each link
    (``broker.acl.publish_limits``); 0: no limit.  Above the robots' two heartbeats a
    second and the coordinator's ``rate_limit`` (20), so that an honest robot never meets
    it and the coordinator still sees, and logs, a robot that sends too much."""
    peers: tuple[str, ...] = ()
    """Other hosts' brokers to connect to, router to router (``--peer``): the mesh of
    a lab on several hosts (``peer_settings``); with ``secure`` TLS endpoints only."""

    def __post_init__(self) -> None:
        # Validate first: tuple() of a string would make a tuple of characters.
        router_settings(self.listen, self.lease_ms, self.max_message_size)
        object.__setattr__(self, "listen", tuple(self.listen))
        peer_settings(self.peers, secure=self.secure is not None)
        object.__setattr__(self, "peers", tuple(self.peers))
        if not 0 <= self.publish_limit < float("inf"):  # also refuses NaN
            raise ConfigError(
                f"--publish-limit is a number of puts a second, 0 or more (0: no limit), not"
                f" {self.publish_limit}"
            )
        for name in ("config_file", "secure", "roster", "users"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, Path(getattr(self, name)))
        if self.secure is not None and self.users is not None:
            raise ConfigError(
                "--users contradicts --secure: give one of them (mutual TLS, or user/password"
                " for a lab)"
            )
        if self.secure is not None:
            if self.secure_id is None or self.roster is None:
                raise ConfigError(
                    "--secure DIR needs --id (the broker's id: DIR/broker-ID.pem) and"
                    " --roster FILE (who may do what)"
                )
            keys.check_name(self.secure_id, "broker id")
            if self.insecure:
                raise ConfigError("--insecure contradicts --secure: give one of them")
        elif self.users is not None:
            if self.roster is None or self.secure_id is not None:
                raise ConfigError(
                    "--users FILE needs --roster FILE (who may do what, by user name) and"
                    " takes no --id (that names a certificate of --secure DIR)"
                )
            for endpoint in self.listen:
                if endpoint.startswith("tls/"):
                    raise ConfigError(
                        f"--users serves tcp/ endpoints, not {endpoint}: for TLS use --secure"
                        " DIR (mutual TLS)"
                    )
        elif self.secure_id is not None or self.roster is not None:
            raise ConfigError("--id and --roster belong to --secure DIR: give it too")


PEER_RETRY_MS = (250, 1_000)
"""First and longest wait in ms between two attempts to reach a peer broker."""


def peer_settings(peers: Sequence[str], *, secure: bool = False) -> dict[str, Any]:
    """The ``connect`` settings that mesh a router with the brokers of other hosts.

    A router connects to every peer as Zenoh routers do, router to router
    (scouting is off, so it meets no broker it is not told of); its clients'
    declarations and data are routed through the mesh.  It keeps trying in the
    background (``timeout_ms: -1``, ``exit_on_failure: false``): a peer not up
    yet, or whose link is cut, is reached once it answers (every 250 ms at
    first, then every second), so a host that comes back rejoins the mesh.

    Raises
    ------
    ConfigError
        On a malformed endpoint, port 0, or (``secure``) one that is not TLS.

    Examples
    --------
    >>> peer_settings([])
    {}
    >>> peer_settings(["tcp/10.77.0.2:7447"])["connect"]["endpoints"]
    ['tcp/10.77.0.2:7447']
    """
    if isinstance(peers, str):
        raise ConfigError(f"give a list of peer endpoints, not the string {peers!r}")
    for endpoint in peers:
        check_endpoint(endpoint, listen=False)
        if secure != endpoint.startswith("tls/"):
            need = "a tls/ endpoint with --secure" if secure else "tcp/ without --secure"
            raise ConfigError(f"peer broker {endpoint!r}: give {need}")
    if not peers:
        return {}
    first, longest = PEER_RETRY_MS
    return {
        "connect": {
            "endpoints": list(peers),
            "timeout_ms": -1,
            "exit_on_failure": False,
            "retry": {
                "period_init_ms": first,
                "period_max_ms": longest,
                "period_increase_factor": 2,
            },
        }
    }


def settings_of(conf: BrokerConf) -> dict[str, Any]:
    """The router's Zenoh settings: built from ``conf``, its file laid over them.

    With ``conf.secure`` they are ``broker.secure.router_settings`` of the
    broker's identity with the roster's ``access_control`` (``broker.acl``);
    the identity and the roster are read and checked here.  With
    ``conf.users`` they are plain ones with user/password authentication
    (``broker.usrpwd.router_settings``) and the roster's ``access_control`` by
    user name; the users file and the roster are read and checked here.

    Raises
    ------
    ConfigError
        If the file cannot be read or Zenoh rejects it, or if it sets a mode
        other than router; with ``secure``, if the identity or the roster is
        not valid, or an endpoint is not TLS; with ``users``, if the users file
        or the roster is not valid.
    """
    if conf.users is not None and conf.roster is not None:
        roster = acl.read_roster(conf.roster)
        auth = merge(
            usrpwd.router_settings(conf.users),
            {"access_control": acl.access_control(roster, match="usernames")},
        )
        auth = merge(auth, _limits(roster, conf.publish_limit))
        settings = router_settings(conf.listen, conf.lease_ms, conf.max_message_size, auth)
    elif conf.secure is None or conf.secure_id is None or conf.roster is None:
        settings = router_settings(conf.listen, conf.lease_ms, conf.max_message_size)
    else:
        identity = pki.load_identity(conf.secure, role="broker", id=conf.secure_id)
        roster = acl.read_roster(conf.roster)
        access = merge(
            {"access_control": acl.access_control(roster)}, _limits(roster, conf.publish_limit)
        )
        settings = secure.router_settings(
            identity, conf.listen, conf.lease_ms, conf.max_message_size, access
        )
    settings = merge(settings, peer_settings(conf.peers, secure=conf.secure is not None))
    if conf.config_file is not None:
        built = settings
        settings = merge_file(settings, conf.config_file)
        if settings.get("mode") != "router":
            raise ConfigError(
                f"{conf.config_file} sets mode {settings.get('mode')!r}: the broker runs only"
                " as 'router'"
            )
        if conf.secure is not None or conf.users is not None:
            check_not_weakened(built, settings, conf.config_file)
    return settings


def _limits(roster: acl.Roster, publish_limit: float) -> dict[str, Any]:
    """The ``downsampling`` settings of a roster's router; none for ``publish_limit`` 0."""
    rules = acl.publish_limits(roster, publish_limit) if publish_limit else []
    return {"downsampling": rules} if rules else {}


GUARDED: tuple[tuple[str, ...], ...] = (
    ("access_control",),
    ("downsampling",),
    ("transport", "link", "tls"),
    ("transport", "link", "protocols"),
    ("transport", "auth"),
    ("listen", "endpoints"),
)
"""The settings of a secure (or user/password) broker that a ``--config`` file may not
change: access control, TLS and its client certificates, authentication, and where it
listens (a ``tcp/`` endpoint beside the ``tls/`` ones would take plain links), and the
publish limit (``--publish-limit`` sets it)."""


def check_not_weakened(built: dict[str, Any], merged: dict[str, Any], source: Path) -> None:
    """Refuse a config file that changes what a secure broker's security rests on
    (``GUARDED``): laid over ``--secure`` it could switch off access control or client
    certificates without a word.

    Raises
    ------
    ConfigError
        Naming the file and the first setting it changes.

    Examples
    --------
    >>> check_not_weakened({"access_control": {"enabled": True}},
    ...                    {"access_control": {"enabled": False}}, Path("lab.json5"))
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: lab.json5 changes access_control of a secure broker: \
refused (it would weaken what --secure or --users set up); leave it out of the file
    """
    for path in GUARDED:
        if _at(built, path) != _at(merged, path):
            raise ConfigError(
                f"{source} changes {'/'.join(path)} of a secure broker: refused (it would"
                " weaken what --secure or --users set up); leave it out of the file"
            )


def _at(settings: dict[str, Any], path: tuple[str, ...]) -> Any:
    value: Any = settings
    for name in path:
        if not isinstance(value, dict):
            return None
        value = value.get(name)
    return value


def _listen_endpoints(settings: dict[str, Any]) -> list[str]:
    # Zenoh allows one list for every mode or a list per mode.
    endpoints = settings.get("listen", {}).get("endpoints", [])
    if isinstance(endpoints, dict):
        endpoints = endpoints.get("router", [])
    return [str(endpoint) for endpoint in endpoints]


def is_exposed(endpoint: str) -> bool:
    """Whether a router listening on ``endpoint`` would accept links from other hosts.

    Loopback addresses (127.0.0.0/8, ::1) and ``localhost`` are not exposed; a
    wildcard (0.0.0.0, ::) or any other address is.  Another name is exposed if
    it resolves to an address that is not loopback; one that does not resolve
    cannot be listened on at all (Zenoh will say so), so it is not.

    Examples
    --------
    >>> [is_exposed(e) for e in ("tcp/127.0.0.2:0", "tls/[::1]:7447", "tcp/localhost:0")]
    [False, False, False]
    >>> [is_exposed(e) for e in ("tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/192.0.2.1:7447")]
    [True, True, True]
    """
    host = endpoint_host(endpoint)
    if host.lower() == "localhost":
        return False
    try:
        return not ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass  # a name
    try:
        found = socket.getaddrinfo(host, None)
    except (OSError, UnicodeError):
        return False
    return any(not ipaddress.ip_address(str(info[4][0])).is_loopback for info in found)


def check_exposure(conf: BrokerConf, settings: dict[str, Any]) -> list[str]:
    """The endpoints of ``settings`` served in the clear beyond loopback ([] with ``secure``).

    Raises
    ------
    ConfigError
        If there are any and ``conf.insecure`` is not set.
    """
    if conf.secure is not None:
        return []
    exposed = [e for e in _listen_endpoints(settings) if is_exposed(e)]
    if exposed and not conf.insecure and conf.users is not None:
        raise ConfigError(
            f"refusing to listen on {', '.join(exposed)} with --users alone: user/password"
            " authenticates each client, but every message then crosses the network in the"
            " clear (readable, and a session can be taken over); give --insecure to accept"
            " that on a lab network, or --secure DIR --id ID --roster FILE for mutual TLS"
        )
    if exposed and not conf.insecure:
        raise ConfigError(
            f"refusing to listen on {', '.join(exposed)} without --secure: in the clear the"
            " broker serves loopback only (127.0.0.0/8, ::1, localhost); give --secure DIR"
            " --id ID --roster FILE for mutual TLS and access control, or --insecure to let"
            " anyone who reaches it read and write every key"
        )
    return exposed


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


def main(conf: BrokerConf, *, stdout: TextIO | None = None, stderr: TextIO | None = None) -> int:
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
        0 after a clean shutdown; 1 if the configuration is invalid, would
        serve beyond loopback in the clear without ``insecure``, or an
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
        exposed = check_exposure(conf, settings)
    except ConfigError as error:
        print(f"swarmtree broker: {error}", file=err, flush=True)
        return 1
    if exposed:
        who = (
            "clients must prove a password of --users, but anyone on the path reads every message"
            if conf.users is not None
            else "anyone who reaches it can read and write every key"
        )
        print(
            f"swarmtree broker: warning: listening on {', '.join(exposed)} in the clear"
            f" (--insecure): {who}",
            file=err,
            flush=True,
        )
    endpoints = _listen_endpoints(settings)
    zenoh.try_init_log_from_env()  # type: ignore[no-untyped-call]  # stdout; needs RUST_LOG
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
            print(launch.broker_ready_line(locators), file=out, flush=True)
            wait_for_signal()
    return 0
