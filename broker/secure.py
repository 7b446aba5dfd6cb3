"""Zenoh settings for mutual TLS between the broker and its clients, from ``broker.pki``.

``tls_settings`` is the fragment a secure session adds to its configuration;
``router_settings`` and ``client_settings`` lay it over those of
``broker.config`` (same lease, message size, scouting off, fail fast), so a
secure session differs from a plain one only by what is written here.  All
return plain dicts; ``broker.config.to_config`` makes a ``zenoh.Config``.

The fragment (Zenoh 1.x keys, ``transport/link``; checked against
``zenoh.Config()`` of the installed Zenoh and by a real router and client in
``tests/broker/test_pki.py``)::

    protocols: ["tls"]                  no link but TLS is opened or accepted
    tls: {
      root_ca_certificate: DIR/ca.pem   the only CA trusted, both ways
      listen_private_key, listen_certificate     a broker's pair, to accept links
      connect_private_key, connect_certificate   the session's pair, to open links
      enable_mtls: true                 a broker asks every client for a certificate
                                        of the CA; a client presents its own
      verify_name_on_connect: true      a client checks the broker's certificate is
                                        for the host it dialled (subjectAltName)
      close_link_on_expiration: true    a link closes when the peer's certificate expires
    }

What the tests showed (Zenoh 1.10, rustls): EC P-256 keys work; a client
without a certificate, or with one of another CA (even with a legitimate
CN), or trusting another CA, or with an expired certificate, gets no session
(``zenoh.open`` raises ``zenoh.ZError``).  The router's access control may
then name a subject by its certificate's CN (``cert_common_names``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from broker import config
from broker.pki import Identity
from swarmtree.errors import ConfigError

DEFAULT_LISTEN: tuple[str, ...] = ("tls/127.0.0.1:7447",)
"""A secure router's endpoints unless told otherwise: Zenoh's port, TLS, loopback."""

DEFAULT_CONNECT: tuple[str, ...] = DEFAULT_LISTEN
"""Where secure clients look for the router unless told otherwise."""


def _check_tls(endpoints: Sequence[str], *, listen: bool) -> list[str]:
    if isinstance(endpoints, str):
        raise ConfigError(f"give a list of endpoints, not the string {endpoints!r}")
    for endpoint in endpoints:
        config.check_endpoint(endpoint, listen=listen)
        if not endpoint.startswith("tls/"):
            raise ConfigError(
                f"{endpoint!r} is not a TLS endpoint: a secure session uses only"
                " tls/HOST:PORT, e.g. tls/127.0.0.1:7447"
            )
    return list(endpoints)


def tls_settings(identity: Identity, *, listen: bool) -> dict[str, Any]:
    """The ``transport/link`` settings of a mutual TLS session of ``identity``.

    Paths are absolute (Zenoh would read a relative one from its working
    directory).

    Parameters
    ----------
    identity
        The session's own key and certificate, and the CA beside them.
    listen
        Whether the session accepts links (a broker): then the identity's
        pair is also its ``listen_*`` pair, and it must be a broker's (only a
        broker's certificate is valid for serving TLS).

    Raises
    ------
    ConfigError
        If ``listen`` is asked of an identity that is not a broker's.

    Examples
    --------
    >>> import datetime as dt
    >>> from pathlib import Path
    >>> me = Identity("r1", "robot", Path("/pki"), dt.datetime(2030, 1, 1, tzinfo=dt.UTC))
    >>> tls = tls_settings(me, listen=False)["transport"]["link"]["tls"]
    >>> tls["root_ca_certificate"], tls["connect_certificate"], tls["enable_mtls"]
    ('/pki/ca.pem', '/pki/robot-r1.pem', True)
    """
    if listen and identity.role != "broker":
        raise ConfigError(
            f"only a broker's certificate can listen for TLS links, not the {identity.role}"
            f" {identity.id!r}'s: issue one with role='broker'"
        )
    tls: dict[str, Any] = {
        "root_ca_certificate": str(identity.ca.absolute()),
        "connect_private_key": str(identity.key.absolute()),
        "connect_certificate": str(identity.certificate.absolute()),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
    }
    if listen:
        tls["listen_private_key"] = tls["connect_private_key"]
        tls["listen_certificate"] = tls["connect_certificate"]
    return {"transport": {"link": {"protocols": ["tls"], "tls": tls}}}


def router_settings(
    identity: Identity,
    listen: Sequence[str] = DEFAULT_LISTEN,
    lease_ms: int = config.DEFAULT_LEASE_MS,
    max_message_size: int = config.DEFAULT_MAX_MESSAGE_SIZE,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A secure router's Zenoh configuration: ``broker.config.router_settings`` over TLS.

    Parameters
    ----------
    identity
        The broker's identity (role ``broker``).
    listen
        TLS endpoints to listen on (``tls/HOST:PORT``; port 0: a free port).
    lease_ms, max_message_size
        As ``broker.config.router_settings``.
    extra
        Zenoh settings laid over the built ones (``broker.config.merge``).

    Raises
    ------
    ConfigError
        On an endpoint that is not TLS, an identity that is not a broker's,
        or as ``broker.config.router_settings``.
    """
    tls = tls_settings(identity, listen=True)
    settings = config.router_settings(
        _check_tls(listen, listen=True), lease_ms, max_message_size, tls
    )
    return config.merge(settings, extra or {})


def client_settings(
    identity: Identity,
    connect: Sequence[str] = DEFAULT_CONNECT,
    lease_ms: int = config.DEFAULT_LEASE_MS,
    max_message_size: int = config.DEFAULT_MAX_MESSAGE_SIZE,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A secure client's Zenoh configuration: ``broker.config.client_settings`` over TLS.

    Parameters
    ----------
    identity
        The client's identity (a robot's, the coordinator's, a reader's).
    connect
        TLS endpoints of the broker (``tls/HOST:PORT``); HOST must be one of
        the subject alternative names of the broker's certificate.
    lease_ms, max_message_size
        As ``broker.config.client_settings``.
    extra
        Zenoh settings laid over the built ones (``broker.config.merge``).

    Raises
    ------
    ConfigError
        On an endpoint that is not TLS, or as ``broker.config.client_settings``.
    """
    tls = tls_settings(identity, listen=False)
    settings = config.client_settings(
        _check_tls(connect, listen=False), lease_ms, max_message_size, tls
    )
    return config.merge(settings, extra or {})
