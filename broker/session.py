"""Sessions of the service's clients: opened in one place, and closed entities undeclared.

``open_client`` opens a robot's, the coordinator's, the game host's or an
operator's Zenoh session to the broker: plain, over mutual TLS (``broker.secure``)
or with a user and password (``broker.usrpwd``), from the settings of
``broker.config``; when no session opens it says why in one line.
``open_for`` opens one from a process's configuration (``RobotConf``,
``CoordinatorConf``, ``GameConf``).  ``undeclare`` ends declared entities
(subscribers, queryables, tokens).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import zenoh

from broker import config, secure, usrpwd
from broker.config import DEFAULT_LEASE_MS, DEFAULT_MAX_MESSAGE_SIZE
from broker.pki import Identity
from broker.usrpwd import Login
from swarmtree.errors import ConfigError


class ClientConf(Protocol):
    """What a process's configuration holds of how it connects to the broker."""

    @property
    def connect(self) -> Sequence[str]: ...

    @property
    def lease_ms(self) -> int: ...

    @property
    def max_message_size(self) -> int: ...

    @property
    def config_file(self) -> Path | None: ...


def open_for(
    conf: ClientConf, identity: Identity | None = None, login: Login | None = None
) -> zenoh.Session:
    """``open_client`` with the endpoints, lease, message limit and file of ``conf``."""
    return open_client(
        conf.connect, conf.lease_ms, conf.max_message_size, conf.config_file, identity, login
    )


def open_client(
    connect: Sequence[str],
    lease_ms: int = DEFAULT_LEASE_MS,
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE,
    config_file: Path | None = None,
    identity: Identity | None = None,
    login: Login | None = None,
) -> zenoh.Session:
    """Open a client session to the broker at ``connect`` (a JSON5 file laid over it).

    With ``identity`` (``broker.pki.load_identity``, checked by the caller
    before it gets here) the session is a mutual TLS one
    (``broker.secure.client_settings``): it presents that key and certificate
    and trusts only the CA beside them.  The endpoints of the final settings
    (a file's included) must be TLS with an identity and must not be without
    one (``check_security``).  With ``login`` the session presents a user and
    the password of its file (``broker.usrpwd``, read here) to a broker run
    with ``--users``; over ``tcp/``, as such a broker serves.

    Zenoh refuses a wrong password, an unknown user or missing credentials
    exactly as it reports an absent router; when the session fails, a TCP
    connection to the endpoints tells the two apart for the message.

    Raises
    ------
    ConfigError
        On bad settings or endpoints that do not suit ``identity``, on both
        ``identity`` and ``login``, on an unreadable password file or one others
        can read, and when no session opens (the message names the endpoints
        and the likely reason: no broker there, a broker of another CA, a
        refused user or password, a broker that asks for one).
    """
    if identity is not None and login is not None:
        raise ConfigError(
            "give --secure DIR (mutual TLS) or --user NAME --password-file FILE"
            " (user/password), not both"
        )
    config.check_security(connect, secure=identity is not None)
    if login is not None:
        settings = config.client_settings(
            connect, lease_ms, max_message_size, usrpwd.client_settings(login)
        )
    elif identity is None:
        settings = config.client_settings(connect, lease_ms, max_message_size)
    else:
        settings = secure.client_settings(identity, connect, lease_ms, max_message_size)
    if config_file is not None:
        settings = config.merge_file(settings, config_file)
        config.check_security(config.connect_endpoints(settings), secure=identity is not None)
    try:
        return zenoh.open(config.to_config(settings))
    except zenoh.ZError as error:
        first = str(error).splitlines()[0] if str(error) else "no answer"
        first = re.sub(r"\s+at \S+\.rs:\d+\.?", "", first).strip()
        endpoints = config.connect_endpoints(settings) or list(connect)
        where = ", ".join(endpoints)
        answered = any(config.endpoint_answers(endpoint) for endpoint in endpoints)
        if login is not None and answered:
            raise BrokerRefused(
                f"the broker at {where} refused user {login.user!r}: wrong password or"
                " unknown user (Zenoh does not say which: the broker's --users file must"
                f" hold the line {login.user}:<the password in {login.password_file}>), or a"
                " broker without --users"
            ) from None
        if identity is None and answered:
            hint = (
                "something listens there but refused the session: a broker run with --users"
                " asks for --user NAME --password-file FILE, a --secure one for a tls/"
                " endpoint and --secure DIR"
            )
        elif identity is None:
            hint = "is 'swarmtree broker' running there?"
        else:
            hint = (
                "is 'swarmtree broker --secure' running there, and did its CA issue your"
                f" certificate {identity.certificate}? (you trust only {identity.ca}, and the"
                " broker only certificates of its own CA)"
            )
        raise BrokerUnreachable(f"cannot reach the broker at {where} ({first}); {hint}") from None


class BrokerUnreachable(ConfigError):
    """No router answered at the given endpoints."""


class BrokerRefused(BrokerUnreachable):
    """A router answered but refused the session's user and password."""


def undeclare(*declared: Any) -> None:
    """Undeclare Zenoh entities (their ``undeclare`` is untyped in zenoh-python's stubs)."""
    for item in declared:
        item.undeclare()
