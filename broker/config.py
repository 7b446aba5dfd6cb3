"""Zenoh configurations of the service: the router's and the clients', built as plain dicts.

Every setting the service depends on is written out here, with why, rather
than left to Zenoh's defaults (``zenoh.Config()`` prints them; the keys are
those of Zenoh 1.x's ``DEFAULT_CONFIG.json5``).  ``router_settings`` and
``client_settings`` are pure functions returning dicts (easy to test and to
print); ``router_config`` and ``client_config`` turn them into a
``zenoh.Config`` via ``zenoh.Config.from_json5(json.dumps(settings))``.

Defaults
--------
listen ``tcp/127.0.0.1:7447``
    Zenoh's own port, on loopback only: a router reachable from other hosts
    is a deliberate choice (``--listen tcp/0.0.0.0:7447`` plus access
    control), never a default.
lease 2,000 ms (Zenoh's default is 10,000 ms)
    A killed process's liveliness token vanishes within milliseconds whatever
    the lease (its TCP connection closes), but a hung, stopped or unplugged
    robot is noticed only when its lease expires.  2 s lets the coordinator
    re-plan within one heartbeat period; it costs a keep-alive every 500 ms
    (a quarter lease).  A callback that is merely slow keeps the session
    (measured: 3.5 s under a 2 s lease with nothing queued for it), but one
    that blocks longer than the lease while data is queued for it gets its
    link closed, and messages are then lost even with ``BLOCK`` (42 of 300 in a
    3 s stall): callbacks must only hand work to a queue and never block.
    Much shorter leases risk expiry on a loaded host.
max message size 256 MiB (Zenoh's default is 1 GiB)
    A tree with its stored samples can be tens of MB, so the limit must be
    far above that; 1 GiB lets one bad message make a receiver allocate a
    gigabyte.  A message over the *receiver's* limit is dropped silently
    (the sender's limit does not matter; a get answered by an oversized reply
    just ends with no reply), so the wire encoder must check sizes itself.
shared memory off
    Zenoh 1.x (on by default) may move payloads over 3 KiB between sessions
    of one host through shared memory, out of the network queues and around
    ``max_message_size``: measured, with the router and two clients in one
    process, a 2 MB put arrived under a 1 MB limit (with the router in its
    own process it was dropped).  Off, a test on one host sees the same
    limits and congestion as a deployment across hosts.
multicast and gossip scouting off
    Every session connects to the endpoints it is given and to nothing it
    discovers: no surprise peers on a shared network, and tests on loopback
    never meet another test's router.
"""

from __future__ import annotations

import copy
import json
import re
import socket
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import zenoh

from broker import json5
from swarmtree.errors import ConfigError

DEFAULT_LISTEN: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
"""The router's endpoints unless told otherwise: Zenoh's port, loopback only."""

DEFAULT_CONNECT: tuple[str, ...] = DEFAULT_LISTEN
"""Where clients look for the router unless told otherwise."""

DEFAULT_LEASE_MS = 2_000
"""Link lease in milliseconds: how long a silent peer is believed alive (see above)."""

DEFAULT_MAX_MESSAGE_SIZE = 256 * 2**20
"""Largest message a session accepts, in bytes: 256 MiB (see above)."""

DEFAULT_PUBLISH_LIMIT = 50.0
"""Puts a second a roster's broker forwards on each robot key from each link, by default
(``broker.broker.BrokerConf.publish_limit``, ``broker.acl.publish_limits``)."""

PROTOCOLS = ("tcp", "tls", "udp", "quic")
"""The link protocols an endpoint may name."""

_ENDPOINT = re.compile(
    r"(?P<protocol>[a-z]+)/"
    r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?)"
    r":(?P<port>[0-9]{1,5})"
    r"(?:[?#].*)?"
)
_VALID_ENDPOINTS = (
    "use PROTOCOL/HOST:PORT with PROTOCOL one of tcp, tls, udp, quic, HOST a name, an IPv4"
    " address or an [IPv6] address, PORT 0-65535 (0 only to listen), e.g. tcp/127.0.0.1:7447"
)


def check_endpoint(endpoint: str, *, listen: bool = True) -> str:
    """Return ``endpoint`` if it looks like a Zenoh endpoint, else raise ``ConfigError``.

    Only the form is checked (Zenoh finds out whether the host resolves and
    the port can be bound).  Port 0 asks the system for a free port, which
    makes sense only for listening.

    Parameters
    ----------
    endpoint
        For example ``tcp/127.0.0.1:7447`` or ``tls/[::1]:7447``; a Zenoh
        ``?metadata`` or ``#config`` suffix is allowed.
    listen
        Whether the endpoint is to listen on (port 0 allowed) or to connect to.

    Examples
    --------
    >>> check_endpoint("tcp/127.0.0.1:0")
    'tcp/127.0.0.1:0'
    >>> check_endpoint("tcp/127.0.0.1:0", listen=False)
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: cannot connect to port 0 in 'tcp/127.0.0.1:0': use \
PROTOCOL/HOST:PORT with PROTOCOL one of tcp, tls, udp, quic, HOST a name, an IPv4 \
address or an [IPv6] address, PORT 0-65535 (0 only to listen), e.g. tcp/127.0.0.1:7447
    >>> check_endpoint("127.0.0.1:7447")
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: '127.0.0.1:7447' is not an endpoint: use ...
    """
    match = _ENDPOINT.fullmatch(endpoint) if isinstance(endpoint, str) else None
    if match is None or match["protocol"] not in PROTOCOLS or int(match["port"]) > 65535:
        raise ConfigError(f"{endpoint!r} is not an endpoint: {_VALID_ENDPOINTS}")
    if not listen and int(match["port"]) == 0:
        raise ConfigError(f"cannot connect to port 0 in {endpoint!r}: {_VALID_ENDPOINTS}")
    return endpoint


def endpoint_host(endpoint: str) -> str:
    """The host an endpoint names, brackets of an IPv6 address removed.

    Raises
    ------
    ConfigError
        As ``check_endpoint``.

    Examples
    --------
    >>> endpoint_host("tls/[::1]:7447#iface=lo"), endpoint_host("tcp/localhost:0")
    ('::1', 'localhost')
    """
    check_endpoint(endpoint)
    match = _ENDPOINT.fullmatch(endpoint)
    assert match is not None  # check_endpoint has matched it
    return match["host"].strip("[]")


def _check_endpoints(endpoints: Sequence[str], *, listen: bool) -> list[str]:
    if isinstance(endpoints, str) or len(endpoints) == 0:
        what = "listen on" if listen else "connect to"
        raise ConfigError(f"give a list of at least one endpoint to {what}: {_VALID_ENDPOINTS}")
    return [check_endpoint(endpoint, listen=listen) for endpoint in endpoints]


def _check_positive(value: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ConfigError(f"{what} must be a positive integer, not {value!r}")
    return value


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``base`` with ``override`` laid over it; neither is modified.

    Dicts merge key by key, recursively; any other value of ``override``
    (lists included) replaces the one in ``base``.

    Examples
    --------
    >>> merge({"a": {"b": 1, "c": [1]}}, {"a": {"c": [2], "d": 3}})
    {'a': {'b': 1, 'c': [2], 'd': 3}}
    """
    merged = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _common(lease_ms: int, max_message_size: int) -> dict[str, Any]:
    return {
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {
            "link": {
                "tx": {"lease": _check_positive(lease_ms, "lease_ms")},
                "rx": {"max_message_size": _check_positive(max_message_size, "max_message_size")},
            },
            "shared_memory": {"enabled": False},
        },
    }


def router_settings(
    listen: Sequence[str] = DEFAULT_LISTEN,
    lease_ms: int = DEFAULT_LEASE_MS,
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The router's Zenoh configuration as a dict.

    Besides the common settings (module docstring): listening fails at once
    if an endpoint cannot be bound (``listen/timeout_ms: 0``,
    ``listen/exit_on_failure: true``: ``zenoh.open`` then raises rather than
    retrying in the background), and the admin space is readable (not
    writable), as ``zenohd`` has it by default: the router reads the
    endpoints it really listens on from ``@/<zid>/router`` (port 0).

    Parameters
    ----------
    listen
        Endpoints to listen on (port 0: a free port).
    lease_ms
        Link lease in milliseconds.
    max_message_size
        Largest message accepted, in bytes.
    extra
        Zenoh settings laid over the built ones (``merge``).

    Raises
    ------
    ConfigError
        On a malformed endpoint or a non-positive lease or size.

    Examples
    --------
    >>> settings = router_settings(["tcp/127.0.0.1:0"])
    >>> settings["mode"], settings["listen"]["endpoints"]
    ('router', ['tcp/127.0.0.1:0'])
    >>> settings["transport"]["link"]["tx"]["lease"]
    2000
    """
    settings = merge(
        _common(lease_ms, max_message_size),
        {
            "mode": "router",
            "listen": {
                "endpoints": _check_endpoints(listen, listen=True),
                "timeout_ms": 0,
                "exit_on_failure": True,
            },
            "adminspace": {"enabled": True, "permissions": {"read": True, "write": False}},
        },
    )
    return merge(settings, extra or {})


def client_settings(
    connect: Sequence[str] = DEFAULT_CONNECT,
    lease_ms: int = DEFAULT_LEASE_MS,
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A client's (robot's, coordinator's, test's) Zenoh configuration as a dict.

    A client talks only through the router it connects to.  If no endpoint
    can be reached, ``zenoh.open`` raises at once (``connect/timeout_ms: 0``,
    ``connect/exit_on_failure: true``) instead of waiting for a router.

    Parameters
    ----------
    connect
        Router endpoints to connect to (port 0 is refused).
    lease_ms
        Link lease in milliseconds.
    max_message_size
        Largest message accepted, in bytes.
    extra
        Zenoh settings laid over the built ones (``merge``).

    Raises
    ------
    ConfigError
        On a malformed endpoint or a non-positive lease or size.

    Examples
    --------
    >>> settings = client_settings(["tcp/127.0.0.1:7447"])
    >>> settings["mode"], settings["connect"]["endpoints"]
    ('client', ['tcp/127.0.0.1:7447'])
    >>> settings["scouting"]["multicast"]["enabled"]
    False
    """
    settings = merge(
        _common(lease_ms, max_message_size),
        {
            "mode": "client",
            "connect": {
                "endpoints": _check_endpoints(connect, listen=False),
                "timeout_ms": 0,
                "exit_on_failure": True,
            },
        },
    )
    return merge(settings, extra or {})


def read_settings(path: Path) -> dict[str, Any]:
    """The settings a JSON5 Zenoh configuration file sets, as a dict.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not JSON5, or is not an object.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"cannot read the Zenoh configuration {path}: {error}") from None
    try:
        settings = json5.loads(text)
    except ConfigError as error:
        raise ConfigError(f"{path}: {error}") from None
    if not isinstance(settings, dict):
        raise ConfigError(f"{path}: a Zenoh configuration is a JSON5 object {{...}}")
    return settings


def merge_file(settings: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """Lay the settings of a user's JSON5 file over built ``settings`` (the file wins).

    Raises
    ------
    ConfigError
        As ``read_settings``, and if Zenoh rejects the merged configuration.
    """
    merged = merge(settings, read_settings(path))
    to_config(merged, source=str(path))
    return merged


def to_config(settings: Mapping[str, Any], source: str = "the built settings") -> zenoh.Config:
    """Turn settings into a ``zenoh.Config``; Zenoh validates every key and value.

    Raises
    ------
    ConfigError
        If Zenoh rejects the settings (an unknown key, a wrong type).
    """
    try:
        return zenoh.Config.from_json5(json.dumps(settings))
    except zenoh.ZError as error:
        raise ConfigError(f"Zenoh rejects the configuration from {source}: {error}") from None


def router_config(
    listen: Sequence[str] = DEFAULT_LISTEN,
    lease_ms: int = DEFAULT_LEASE_MS,
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE,
    extra: Mapping[str, Any] | None = None,
) -> zenoh.Config:
    """``router_settings`` as a ``zenoh.Config``."""
    return to_config(router_settings(listen, lease_ms, max_message_size, extra))


def client_config(
    connect: Sequence[str] = DEFAULT_CONNECT,
    lease_ms: int = DEFAULT_LEASE_MS,
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE,
    extra: Mapping[str, Any] | None = None,
) -> zenoh.Config:
    """``client_settings`` as a ``zenoh.Config``."""
    return to_config(client_settings(connect, lease_ms, max_message_size, extra))


def check_security(connect: Sequence[str], *, secure: bool) -> list[str]:
    """Return ``connect`` if its endpoints suit a client with (or without) ``--secure``.

    A secure broker listens on TLS only (``tls/``) and a plain one on TCP:
    a client without an identity is refused a TLS endpoint (it would present
    no certificate), and a client with one is refused anything but TLS (it
    would send its traffic in the clear, to a broker that checks no one).

    Raises
    ------
    ConfigError
        Naming the endpoint and the fix, in one line.

    Examples
    --------
    >>> check_security(["tls/127.0.0.1:7447"], secure=True)
    ['tls/127.0.0.1:7447']
    >>> check_security(["tls/127.0.0.1:7447"], secure=False)
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: tls/127.0.0.1:7447 is a secure broker's TLS endpoint: give \
--secure DIR (your key and certificate and the CA, 'swarmtree pki'), or connect to a plain \
broker's tcp/HOST:PORT
    """
    endpoints = _check_endpoints(connect, listen=False)
    for endpoint in endpoints:
        tls = endpoint.startswith("tls/")
        if tls and not secure:
            raise ConfigError(
                f"{endpoint} is a secure broker's TLS endpoint: give --secure DIR (your key"
                " and certificate and the CA, 'swarmtree pki'), or connect to a plain"
                " broker's tcp/HOST:PORT"
            )
        if secure and not tls:
            raise ConfigError(
                f"--secure connects over TLS only, and {endpoint} is not a tls/ endpoint:"
                " connect to the secure broker's tls/HOST:PORT (e.g. tls/127.0.0.1:7447),"
                " or leave out --secure for a plain broker"
            )
    return endpoints


def connect_endpoints(settings: Mapping[str, Any]) -> list[str]:
    """The endpoints ``settings`` connect a client to."""
    # Zenoh allows one list for every mode or a list per mode.
    endpoints = settings.get("connect", {}).get("endpoints", [])
    if isinstance(endpoints, Mapping):
        endpoints = endpoints.get("client", [])
    return [str(endpoint) for endpoint in endpoints]


def endpoint_answers(endpoint: str, timeout: float = 1.0) -> bool:
    """Whether something accepts a TCP connection at a ``tcp/`` or ``tls/`` endpoint."""
    match = _ENDPOINT.fullmatch(endpoint)
    if match is None or match["protocol"] not in ("tcp", "tls"):
        return False
    try:
        with socket.create_connection((match["host"].strip("[]"), int(match["port"])), timeout):
            return True
    except OSError:
        return False
