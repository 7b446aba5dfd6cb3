"""The service's PKI (``broker.pki``) and mutual TLS with a real Zenoh router (``broker.secure``).

Every certificate is made in the test's temporary directory.  The
``integration`` tests open a router session in this process, listening on
``tls/127.0.0.1:<free port>`` with multicast scouting off, and client
sessions to it; every open and get is bounded and every session closed.
"""

from __future__ import annotations

import datetime as dt
import os
import stat
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from broker import config, pki, secure
from broker.pki import CertificateError, Identity
from swarmtree.errors import ConfigError
from tests.broker.service import free_port, wait_until

KEY = "swarmtree/t1/robots/r1/tree"
"""The key the router's queryable answers on."""

REPLY = b"tree of r1"

GET_TIMEOUT_S = 1.0
"""How long one get waits for replies."""

CONNECT_BOUND_S = 5.0
"""How long a client may take to connect and be answered (the machine may be loaded)."""

OPEN_TIMEOUT_MS = 3_000
"""Bound on ``zenoh.open`` opening a link (Zenoh's default is 10 s)."""

AGO = dt.timedelta(days=10)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _load(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


# --- the CA -----------------------------------------------------------------------------


def test_init_ca_writes_a_private_key_and_a_public_certificate(tmp_path: Path) -> None:
    directory = tmp_path / "pki"
    ca = pki.init_ca(directory, name="lab CA")
    assert ca == directory / "ca.pem"
    assert _mode(directory) == 0o700
    assert _mode(directory / "ca.key") == 0o600
    assert _mode(ca) == 0o644
    certificate = _load(ca)
    assert certificate.subject == certificate.issuer
    assert certificate.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == "lab CA"
    constraints = certificate.extensions.get_extension_for_class(x509.BasicConstraints)
    assert constraints.critical
    assert (constraints.value.ca, constraints.value.path_length) == (True, 0)
    assert not list(directory.glob(".*.tmp"))


def test_key_modes_do_not_depend_on_the_umask(tmp_path: Path) -> None:
    old = os.umask(0)
    try:
        pki.init_ca(tmp_path)
        identity = pki.issue(tmp_path, role="robot", id="r1")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "ca.key") == 0o600
    assert _mode(identity.key) == 0o600
    assert _mode(identity.certificate) == 0o644


def test_init_ca_refuses_to_overwrite_a_ca(tmp_path: Path) -> None:
    pki.init_ca(tmp_path)
    before = (tmp_path / "ca.key").read_bytes(), (tmp_path / "ca.pem").read_bytes()
    with pytest.raises(ConfigError, match=r"a CA exists in .*ca\.key, ca\.pem.*--force"):
        pki.init_ca(tmp_path)
    assert ((tmp_path / "ca.key").read_bytes(), (tmp_path / "ca.pem").read_bytes()) == before


def test_a_forced_new_ca_no_longer_accepts_what_the_old_one_issued(tmp_path: Path) -> None:
    pki.init_ca(tmp_path)
    identity = pki.issue(tmp_path, role="robot", id="r1")
    pki.init_ca(tmp_path, force=True)
    with pytest.raises(CertificateError, match="was not issued by the CA"):
        pki.check_certificate(tmp_path, identity.certificate)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"days": 0}, "days must be a positive integer"),
        ({"days": True}, "days must be a positive integer"),
        ({"name": " "}, "the CA's name must be a non-empty string"),
        ({"not_before": dt.datetime(2020, 1, 1)}, "not_before must be timezone-aware"),
    ],
)
def test_init_ca_rejects_bad_arguments(
    tmp_path: Path, kwargs: dict[str, Any], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        pki.init_ca(tmp_path, **kwargs)
    assert not (tmp_path / "ca.key").exists()


# --- issuing ----------------------------------------------------------------------------


@pytest.fixture
def ca(tmp_path: Path) -> Path:
    """A fresh PKI directory with its CA."""
    directory = tmp_path / "pki"
    pki.init_ca(directory)
    return directory


@pytest.mark.parametrize("role", pki.ROLES)
def test_issue_writes_the_pair_and_reads_back_its_id_and_role(ca: Path, role: str) -> None:
    identity = pki.issue(ca, role=role, id="unit-7.a_b", days=30)
    assert identity.key == ca / f"{role}-unit-7.a_b.key"
    assert identity.certificate == ca / f"{role}-unit-7.a_b.pem"
    assert identity.ca == ca / "ca.pem"
    assert _mode(identity.key) == 0o600
    assert _mode(identity.certificate) == 0o644
    info = pki.read_identity(identity.certificate)
    assert (info.id, info.role) == ("unit-7.a_b", role)
    assert info.not_after == identity.not_after
    lifetime = info.not_after - dt.datetime.now(dt.UTC)
    assert dt.timedelta(days=29) < lifetime <= dt.timedelta(days=30)
    assert pki.check_certificate(ca, identity.certificate) == info
    assert pki.load_identity(ca, role=role, id="unit-7.a_b") == identity


def test_the_certificate_records_cn_role_names_and_usages(ca: Path) -> None:
    robot = _load(pki.issue(ca, role="robot", id="r1").certificate)
    broker = _load(pki.issue(ca, role="broker", id="b1", sans=("broker.lab", "::1")).certificate)
    assert robot.subject.rfc4514_string() == "OU=robot,CN=robot:r1"
    assert robot.issuer == _load(ca / "ca.pem").subject
    names = robot.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert names.get_values_for_type(x509.DNSName) == ["localhost"]
    assert [str(a) for a in names.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    names = broker.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert names.get_values_for_type(x509.DNSName) == ["broker.lab"]
    assert [str(a) for a in names.get_values_for_type(x509.IPAddress)] == ["::1"]
    # Only a broker's certificate may serve TLS: a robot's cannot pose as the router.
    usages = robot.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert list(usages) == [ExtendedKeyUsageOID.CLIENT_AUTH]
    usages = broker.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert set(usages) == {ExtendedKeyUsageOID.CLIENT_AUTH, ExtendedKeyUsageOID.SERVER_AUTH}
    assert robot.extensions.get_extension_for_class(x509.BasicConstraints).value.ca is False


def test_no_key_material_in_an_identity_or_an_error(ca: Path) -> None:
    identity = pki.issue(ca, role="robot", id="r1")
    assert "PRIVATE" not in repr(identity)
    secret = identity.key.read_bytes()
    identity.key.write_bytes(secret[:-40] + b"\n")
    with pytest.raises(CertificateError) as caught:
        pki.load_identity(ca, role="robot", id="r1")
    assert "is not an unencrypted PEM private key" in str(caught.value)
    body = b"".join(secret.splitlines()[1:-1]).decode()
    assert body[:16] not in str(caught.value)


def test_issue_rejects_a_bad_role_naming_the_valid_ones(ca: Path) -> None:
    with pytest.raises(
        ConfigError,
        match="role 'admin' is not valid: use one of robot, coordinator, reader, host, broker",
    ):
        pki.issue(ca, role="admin", id="r1")
    assert sorted(p.name for p in ca.iterdir()) == ["ca.key", "ca.pem"]


@pytest.mark.parametrize("bad", ["", "r/1", "*", "r*", "@admin", "-r1", "a" * 65, "r 1", "r$"])
def test_issue_rejects_a_bad_id_with_the_robot_id_rule(ca: Path, bad: str) -> None:
    with pytest.raises(ConfigError, match=r"id .* is not valid: use 1 to 64 characters of A-Z"):
        pki.issue(ca, role="robot", id=bad)
    assert sorted(p.name for p in ca.iterdir()) == ["ca.key", "ca.pem"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"days": -1}, "days must be a positive integer"),
        ({"sans": "localhost"}, "sans must be a sequence"),
        ({"sans": ("local host",)}, "subject alternative name 'local host' is not valid"),
        ({"sans": ("",)}, "subject alternative name '' is not valid"),
        ({"role": "broker", "sans": ()}, "a broker's certificate needs at least one"),
    ],
)
def test_issue_rejects_bad_arguments(ca: Path, kwargs: dict[str, Any], message: str) -> None:
    arguments: dict[str, Any] = {"role": "robot", "id": "r1"} | kwargs
    with pytest.raises(ConfigError, match=message):
        pki.issue(ca, **arguments)


def test_issue_refuses_to_overwrite_an_identity(ca: Path) -> None:
    first = pki.issue(ca, role="robot", id="r1")
    key = first.key.read_bytes()
    with pytest.raises(ConfigError, match=r"robot-r1\.key exists: pass --force"):
        pki.issue(ca, role="robot", id="r1")
    assert first.key.read_bytes() == key
    again = pki.issue(ca, role="robot", id="r1", force=True)
    assert again.key.read_bytes() != key
    assert pki.load_identity(ca, role="robot", id="r1") == again


def test_issue_refuses_an_id_already_issued_to_another_role(ca: Path) -> None:
    pki.issue(ca, role="robot", id="r1")
    with pytest.raises(ConfigError, match="id 'r1' is already issued as a robot"):
        pki.issue(ca, role="reader", id="r1")


def test_issue_without_a_ca_names_the_missing_file(tmp_path: Path) -> None:
    with pytest.raises(CertificateError, match=r"cannot read the key .*ca\.key"):
        pki.issue(tmp_path, role="robot", id="r1")


def test_issue_refuses_a_ca_key_others_can_read(ca: Path) -> None:
    (ca / "ca.key").chmod(0o644)
    with pytest.raises(CertificateError, match=r"readable by other users \(mode 0644\): chmod 600"):
        pki.issue(ca, role="robot", id="r1")


# --- checking ---------------------------------------------------------------------------


def test_an_expired_certificate_is_detected(tmp_path: Path) -> None:
    now = dt.datetime.now(dt.UTC)
    ca = tmp_path / "pki"
    pki.init_ca(ca, not_before=now - 2 * AGO)
    identity = pki.issue(ca, role="robot", id="r1", days=1, not_before=now - AGO)
    assert identity.not_after < now
    assert pki.read_identity(identity.certificate).not_after == identity.not_after
    with pytest.raises(CertificateError, match=r"robot-r1\.pem expired on .* UTC: issue a new one"):
        pki.check_certificate(ca, identity.certificate)
    with pytest.raises(CertificateError, match="expired"):
        pki.load_identity(ca, role="robot", id="r1")
    # ... and it was valid during its day.
    assert pki.check_certificate(ca, identity.certificate, now=now - AGO + dt.timedelta(hours=1))


def test_a_valid_certificate_expires_later(ca: Path) -> None:
    identity = pki.issue(ca, role="robot", id="r1", days=2)
    pki.check_certificate(ca, identity.certificate)
    with pytest.raises(CertificateError, match="expired"):
        pki.check_certificate(ca, identity.certificate, now=identity.not_after + AGO)


def test_a_certificate_not_yet_valid_is_detected(ca: Path) -> None:
    later = dt.datetime.now(dt.UTC) + AGO
    identity = pki.issue(ca, role="robot", id="r1", not_before=later)
    with pytest.raises(CertificateError, match="is not valid before"):
        pki.check_certificate(ca, identity.certificate)


def test_an_expired_ca_is_detected(tmp_path: Path) -> None:
    pki.init_ca(tmp_path, days=1, not_before=dt.datetime.now(dt.UTC) - AGO)
    identity = pki.issue(tmp_path, role="robot", id="r1")
    with pytest.raises(CertificateError, match=r"ca\.pem expired on"):
        pki.check_certificate(tmp_path, identity.certificate)


def test_a_certificate_of_another_ca_with_the_same_cn_is_refused(tmp_path: Path) -> None:
    ours, theirs = tmp_path / "ours", tmp_path / "theirs"
    pki.init_ca(ours)
    pki.init_ca(theirs)  # same CA name too
    foreign = pki.issue(theirs, role="robot", id="r1")
    assert pki.read_identity(foreign.certificate)[:2] == ("r1", "robot")
    with pytest.raises(CertificateError, match=r"\(id 'r1'\) was not issued by the CA"):
        pki.check_certificate(ours, foreign.certificate)


def test_read_identity_refuses_what_is_not_a_participant_certificate(ca: Path) -> None:
    with pytest.raises(CertificateError, match="0 organizational unit"):
        pki.read_identity(ca / "ca.pem")
    with pytest.raises(CertificateError, match="is not a PEM certificate"):
        pki.read_identity(ca / "ca.key")
    with pytest.raises(CertificateError, match="cannot read the certificate"):
        pki.read_identity(ca / "missing.pem")


def test_load_identity_refuses_a_key_of_another_identity(ca: Path) -> None:
    one = pki.issue(ca, role="robot", id="r1")
    two = pki.issue(ca, role="robot", id="r2")
    one.key.write_bytes(two.key.read_bytes())
    with pytest.raises(CertificateError, match=r"robot-r1\.key is not the key of .*robot-r1\.pem"):
        pki.load_identity(ca, role="robot", id="r1")


def test_load_identity_refuses_a_renamed_certificate(ca: Path) -> None:
    one = pki.issue(ca, role="robot", id="r1")
    (ca / "robot-r9.pem").write_bytes(one.certificate.read_bytes())
    with pytest.raises(
        CertificateError, match="is the certificate of robot 'r1', not of robot 'r9'"
    ):
        pki.load_identity(ca, role="robot", id="r9")


def test_load_identity_refuses_a_key_others_can_read(ca: Path) -> None:
    identity = pki.issue(ca, role="coordinator", id="c1")
    identity.key.chmod(0o640)
    with pytest.raises(CertificateError, match="readable by other users"):
        pki.load_identity(ca, role="coordinator", id="c1")


# --- Zenoh settings ---------------------------------------------------------------------


def test_secure_settings_are_accepted_by_zenoh_with_absolute_paths(
    ca: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(ca.parent)
    broker = pki.issue(Path(ca.name), role="broker", id="b1")
    robot = pki.issue(Path(ca.name), role="robot", id="r1")
    router = secure.router_settings(broker, ["tls/127.0.0.1:0"])
    client = secure.client_settings(robot, ["tls/127.0.0.1:7447"])
    assert router["mode"] == "router"
    assert router["listen"]["endpoints"] == ["tls/127.0.0.1:0"]
    assert router["scouting"]["multicast"]["enabled"] is False
    assert client["connect"]["endpoints"] == ["tls/127.0.0.1:7447"]
    tls = router["transport"]["link"]["tls"]
    assert tls == {
        "root_ca_certificate": str(ca / "ca.pem"),
        "listen_private_key": str(ca / "broker-b1.key"),
        "listen_certificate": str(ca / "broker-b1.pem"),
        "connect_private_key": str(ca / "broker-b1.key"),
        "connect_certificate": str(ca / "broker-b1.pem"),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
    }
    assert client["transport"]["link"]["tls"]["connect_certificate"] == str(ca / "robot-r1.pem")
    assert "listen_certificate" not in client["transport"]["link"]["tls"]
    assert router["transport"]["link"]["protocols"] == ["tls"]
    # Zenoh validates every key: a misspelt one would raise ConfigError here.
    for settings in (router, client):
        built = config.to_config(settings)
        assert built.get_json("transport/link/tls/enable_mtls") == "true"
    # The common settings of broker.config are kept under the TLS fragment.
    assert router["transport"]["link"]["tx"]["lease"] == config.DEFAULT_LEASE_MS


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "quic/127.0.0.1:7447"])
def test_secure_settings_refuse_an_endpoint_that_is_not_tls(ca: Path, endpoint: str) -> None:
    broker = pki.issue(ca, role="broker", id="b1")
    with pytest.raises(ConfigError, match="is not a TLS endpoint"):
        secure.router_settings(broker, [endpoint])
    with pytest.raises(ConfigError, match="is not a TLS endpoint"):
        secure.client_settings(broker, [endpoint])


def test_only_a_broker_identity_may_listen(ca: Path) -> None:
    robot = pki.issue(ca, role="robot", id="r1")
    with pytest.raises(ConfigError, match="only a broker's certificate can listen"):
        secure.router_settings(robot, ["tls/127.0.0.1:0"])


# --- mutual TLS with a real router ------------------------------------------------------


@dataclass(frozen=True)
class Lab:
    """The identities of the integration tests."""

    ours: Path
    theirs: Path
    broker: Identity
    clients: dict[str, Identity]
    foreign: Identity
    """A robot 'r1' of another CA: a legitimate CN, the wrong issuer."""
    expired: Identity


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Lab:
    ours, theirs = tmp_path_factory.mktemp("ours"), tmp_path_factory.mktemp("theirs")
    pki.init_ca(ours, force=True)
    pki.init_ca(theirs, force=True)
    long_ago = dt.datetime.now(dt.UTC) - AGO
    return Lab(
        ours=ours,
        theirs=theirs,
        broker=pki.issue(ours, role="broker", id="b1"),
        clients={
            "robot": pki.issue(ours, role="robot", id="r1"),
            "coordinator": pki.issue(ours, role="coordinator", id="c1"),
            "reader": pki.issue(ours, role="reader", id="op"),
        },
        foreign=pki.issue(theirs, role="robot", id="r1"),
        expired=pki.issue(ours, role="robot", id="r2", days=1, not_before=long_ago),
    )


def _answer(query: zenoh.Query) -> None:
    with query:
        query.reply(query.key_expr, REPLY)


@pytest.fixture(scope="module")
def endpoint(lab: Lab) -> Iterator[str]:
    """A secure router with a queryable on ``KEY``, listening on a free TLS port."""
    listen = f"tls/127.0.0.1:{free_port()}"
    with zenoh.open(config.to_config(secure.router_settings(lab.broker, [listen]))) as router:
        queryable = router.declare_queryable(KEY, _answer)
        yield listen
        del queryable  # closing the session undeclares it


def _bounded(settings: dict[str, Any]) -> dict[str, Any]:
    return config.merge(settings, {"transport": {"unicast": {"open_timeout": OPEN_TIMEOUT_MS}}})


def _exchange(settings: dict[str, Any]) -> list[bytes] | None:
    """Connect with ``settings`` and get ``KEY`` until answered (bounded).

    Returns the replies, or None if Zenoh refused the session.
    """
    try:
        session = zenoh.open(config.to_config(_bounded(settings)))
    except zenoh.ZError:
        return None
    replies: list[bytes] = []

    def ask() -> bool:
        got = session.get(KEY, timeout=GET_TIMEOUT_S)
        replies[:] = [reply.ok.payload.to_bytes() for reply in got if reply.ok]
        return bool(replies)

    with session:
        wait_until(ask, timeout=CONNECT_BOUND_S)
    return replies


@pytest.mark.integration
@pytest.mark.parametrize("role", ["robot", "coordinator", "reader"])
def test_a_client_with_a_valid_certificate_is_answered(lab: Lab, endpoint: str, role: str) -> None:
    identity = lab.clients[role]
    pki.load_identity(lab.ours, role=role, id=identity.id)
    assert _exchange(secure.client_settings(identity, [endpoint])) == [REPLY]


@pytest.mark.integration
def test_a_client_dialling_localhost_is_answered(lab: Lab, endpoint: str) -> None:
    """The broker's certificate names localhost as well as 127.0.0.1."""
    localhost = endpoint.replace("127.0.0.1", "localhost")
    assert _exchange(secure.client_settings(lab.clients["robot"], [localhost])) == [REPLY]


def _no_certificate(lab: Lab, endpoint: str) -> dict[str, Any]:
    settings = secure.client_settings(lab.clients["robot"], [endpoint])
    tls = settings["transport"]["link"]["tls"]
    del tls["connect_private_key"], tls["connect_certificate"]
    tls["enable_mtls"] = False
    return settings


def _another_ca(lab: Lab, endpoint: str) -> dict[str, Any]:
    """A robot 'r1' whose certificate another CA signed; it trusts the real CA."""
    settings = secure.client_settings(lab.foreign, [endpoint])
    settings["transport"]["link"]["tls"]["root_ca_certificate"] = str(lab.broker.ca)
    return settings


def _trusting_another_ca(lab: Lab, endpoint: str) -> dict[str, Any]:
    """A valid robot that trusts another CA: the broker cannot prove itself to it."""
    settings = secure.client_settings(lab.clients["robot"], [endpoint])
    settings["transport"]["link"]["tls"]["root_ca_certificate"] = str(lab.foreign.ca)
    return settings


def _expired(lab: Lab, endpoint: str) -> dict[str, Any]:
    return secure.client_settings(lab.expired, [endpoint])


@pytest.mark.integration
@pytest.mark.parametrize(
    "client",
    [_no_certificate, _another_ca, _trusting_another_ca, _expired],
    ids=lambda f: f.__name__,
)
def test_a_client_without_a_valid_certificate_gets_no_reply(
    lab: Lab, endpoint: str, client: Any
) -> None:
    # The positive control first: the same router answers a valid client.
    assert _exchange(secure.client_settings(lab.clients["robot"], [endpoint])) == [REPLY]
    # Measured with Zenoh 1.10: zenoh.open raises ZError ("Unable to connect") at once.
    assert not _exchange(client(lab, endpoint))


@pytest.mark.integration
def test_a_broker_certificate_for_another_host_is_refused(tmp_path: Path, lab: Lab) -> None:
    """``verify_name_on_connect``: the broker's certificate must name the host dialled."""
    pki.init_ca(tmp_path)
    elsewhere = pki.issue(tmp_path, role="broker", id="b2", sans=("broker.lab",))
    robot = pki.issue(tmp_path, role="robot", id="r1")
    listen = f"tls/127.0.0.1:{free_port()}"
    with zenoh.open(config.to_config(secure.router_settings(elsewhere, [listen]))) as router:
        queryable = router.declare_queryable(KEY, _answer)
        assert queryable is not None
        assert not _exchange(secure.client_settings(robot, [listen]))
        # The control: without the name check the same client is answered.
        unchecked = secure.client_settings(robot, [listen])
        unchecked["transport"]["link"]["tls"]["verify_name_on_connect"] = False
        assert _exchange(unchecked) == [REPLY]


def test_the_cli_issues_identities_and_refuses_with_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    def cli(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "swarmtree", "pki", *args],
            capture_output=True,
            text=True,
            timeout=120,
        )

    ca = tmp_path / "ca"
    assert cli("init", str(ca)).returncode == 0
    done = cli("issue", str(ca), "--role", "robot", "--id", "r1")
    assert done.returncode == 0, done.stderr
    assert "PRIVATE KEY" not in done.stdout + done.stderr  # keys are never printed
    assert (ca / "robot-r1.key").stat().st_mode & 0o777 == 0o600
    for args, needle in (
        (("issue", str(ca), "--role", "robot", "--id", "r1"), "--force"),
        (("issue", str(ca), "--role", "robot", "--id", "bad id"), "not valid"),
        (("issue", str(ca), "--role", "king", "--id", "r2"), "invalid choice"),
        (("init", str(ca)), "a CA exists"),
    ):
        bad = cli(*args)
        assert bad.returncode == 2, args
        assert needle in bad.stderr and "Traceback" not in bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1


def test_the_ledger_refuses_a_second_role_for_an_id_after_its_files_moved(ca: Path) -> None:
    """Issue 26 item 5: the files of r1 moved to its host, a reader certificate for r1
    was issued all the same.  The ledger remembers every id's role."""
    pki.issue(ca, role="robot", id="r1")
    for moved in ca.glob("robot-r1.*"):
        moved.unlink()
    with pytest.raises(ConfigError, match="'r1' was issued as a robot before"):
        pki.issue(ca, role="reader", id="r1")
    pki.issue(ca, role="robot", id="r1")  # the same role again: a renewal
    assert [(e["id"], e["role"]) for e in pki.issued(ca)] == [("r1", "robot")] * 2


def test_a_certificate_whose_cn_names_no_role_is_refused(ca: Path) -> None:
    """A certificate of before issue 26 (CN = the id alone) is refused, naming the fix."""
    from cryptography.hazmat.primitives import hashes, serialization

    identity = pki.issue(ca, role="robot", id="r1")
    ca_key = serialization.load_pem_private_key((ca / pki.CA_KEY).read_bytes(), None)
    old = x509.load_pem_x509_certificate(identity.certificate.read_bytes())
    subject = x509.Name(
        [
            x509.NameAttribute(NameOID.COMMON_NAME, "r1"),
            x509.NameAttribute(NameOID.ORGANIZATIONAL_UNIT_NAME, "robot"),
        ]
    )
    builder = x509.CertificateBuilder(
        subject_name=subject,
        issuer_name=old.issuer,
        public_key=old.public_key(),
        serial_number=old.serial_number,
        not_valid_before=old.not_valid_before_utc,
        not_valid_after=old.not_valid_after_utc,
        extensions=list(old.extensions),
    )
    legacy = builder.sign(ca_key, hashes.SHA256())  # type: ignore[arg-type]
    identity.certificate.write_bytes(legacy.public_bytes(serialization.Encoding.PEM))
    with pytest.raises(CertificateError, match=r"names no role .*issue it again"):
        pki.read_identity(identity.certificate)
