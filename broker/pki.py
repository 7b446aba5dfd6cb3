"""The service's certificate authority: a CA, and a key and certificate per participant.

Robots, the coordinator, readers (an operator's CLI) and brokers prove who
they are with certificates of one CA that the lab runs itself; the broker
accepts a TLS link only from a holder of such a certificate (mutual TLS,
``broker.secure``), and its access control names subjects by their common
name.  Everything lives in one directory:

    DIR/ca.key                 the CA's private key (0600): stays on the operator's host
    DIR/ca.pem                 the CA's certificate (0644): every participant needs it
    DIR/<role>-<id>.key        a participant's private key (0600)
    DIR/<role>-<id>.pem        its certificate (0644), signed by the CA
    DIR/issued.jsonl           the issuance ledger: one line per certificate issued

A participant's host needs only ``ca.pem`` and its own pair.

What a certificate says
-----------------------
common name (CN)
    ``<role>:<id>`` (``common_name``): the participant's role and its id, valid as
    a robot id of the service (``broker.keys.check_name``).  The router's access
    control matches the whole CN (``cert_common_names``), so that a certificate
    grants the rights of its role only: a reader's certificate made for a robot's
    id (``reader:r1``) matches none of the robot ``r1``'s rights.  A certificate
    whose CN is the id alone (made before issue 26) is refused: issue it again.
organizational unit (OU)
    Its role again: ``robot``, ``coordinator``, ``reader``, ``host`` (a hosted
    game's) or ``broker``.  One OU, which must agree with the CN; read back by
    ``read_identity``.
subject alternative names
    The DNS names and IP addresses in ``sans`` (loopback by default), which
    TLS checks against the host a client connects to.
extended key usage
    ``clientAuth`` for every role, and ``serverAuth`` only for a broker: a
    robot's certificate cannot serve as a router's.
validity
    From an hour before issue (so a host whose clock lags a little accepts
    it) for ``days`` days; a Zenoh link closes when its peer's certificate
    expires (``close_link_on_expiration``, ``broker.secure``).

The issuance ledger
-------------------
``issue`` appends every certificate it makes to ``DIR/issued.jsonl`` (id, role,
serial number, end of validity, when) and refuses an id the ledger has seen with
another role, also after the first one's files have moved to its host (as the
deployment instructions tell operators to do): ids are unique across roles for
the life of the CA, not only while the files sit in the directory.

Keys are EC P-256 (Zenoh's rustls accepts them, as the tests show), written
unencrypted in PKCS #8 PEM, since Zenoh reads them without a passphrase:
their file mode is what protects them.  No function prints or returns a
key's bytes.

Errors: a bad argument (role, id, days, an existing CA or identity without
``force``) raises ``ConfigError``; a file that is not a valid identity of this
CA (unreadable, foreign, expired, a key readable by others) raises
``CertificateError``, also a ``ConfigError``.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, NamedTuple

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from cryptography.x509.verification import PolicyBuilder, Store, VerificationError

from broker.keys import check_name
from swarmtree.errors import ConfigError
from swarmtree.files import write_atomic

Role = Literal["robot", "coordinator", "reader", "host", "broker"]
"""What a participant is to the service; the broker's access control grants by role."""

ROLES: tuple[Role, ...] = ("robot", "coordinator", "reader", "host", "broker")
"""Every role a certificate may carry, in the order they are documented."""

CA_KEY = "ca.key"
"""File name of the CA's private key in a PKI directory."""

CA_CERTIFICATE = "ca.pem"
"""File name of the CA's certificate in a PKI directory."""

DEFAULT_SANS: tuple[str, ...] = ("localhost", "127.0.0.1")
"""Subject alternative names of a certificate unless told otherwise: loopback."""

BACKDATE = dt.timedelta(hours=1)
"""How long before its issue a certificate becomes valid (clock skew between hosts)."""

LEDGER = "issued.jsonl"
"""File name of the issuance ledger in a PKI directory (module docstring)."""

_KEY_MODE = 0o600
_CERTIFICATE_MODE = 0o644


class CertificateError(ConfigError):
    """A key or certificate file that is not a valid identity of the CA.

    Unreadable, not PEM, issued by another CA, expired or not yet valid,
    without a valid id or role, or a key that does not match its certificate
    or that other users can read.  A ``ConfigError``, as a ``--secure DIR``
    holding such a file is a bad configuration.
    """


class CertificateInfo(NamedTuple):
    """What ``read_identity`` reads from a certificate."""

    id: str
    """The participant's id (the certificate's common name)."""
    role: Role
    """Its role (the certificate's organizational unit)."""
    not_after: dt.datetime
    """The end of its validity, in UTC."""


@dataclass(frozen=True)
class Identity:
    """A participant's key and certificate in a PKI directory, as ``issue`` wrote them."""

    id: str
    """The participant's id (the certificate's common name)."""
    role: Role
    """Its role (the certificate's organizational unit)."""
    directory: Path
    """The PKI directory: holds ``ca.pem`` beside the key and certificate."""
    not_after: dt.datetime
    """The end of the certificate's validity, in UTC."""

    @property
    def key(self) -> Path:
        """The private key file, ``<role>-<id>.key``."""
        return self.directory / f"{self.role}-{self.id}.key"

    @property
    def certificate(self) -> Path:
        """The certificate file, ``<role>-<id>.pem``."""
        return self.directory / f"{self.role}-{self.id}.pem"

    @property
    def ca(self) -> Path:
        """The CA's certificate, which the participant trusts."""
        return self.directory / CA_CERTIFICATE


def check_role(role: str) -> Role:
    """Return ``role`` if it is one of ``ROLES``, else raise ``ConfigError``.

    Examples
    --------
    >>> check_role("robot")
    'robot'
    >>> check_role("admin")
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: role 'admin' is not valid: use one of robot, coordinator, \
reader, host, broker
    """
    if role not in ROLES:
        raise ConfigError(f"role {role!r} is not valid: use one of {', '.join(ROLES)}")
    return role


def _check_days(days: int) -> int:
    if isinstance(days, bool) or not isinstance(days, int) or days <= 0:
        raise ConfigError(f"days must be a positive integer, not {days!r}")
    return days


def _start(not_before: dt.datetime | None) -> dt.datetime:
    if not_before is None:
        return dt.datetime.now(dt.UTC) - BACKDATE
    if not_before.tzinfo is None:
        raise ConfigError(f"not_before must be timezone-aware (e.g. in UTC), not {not_before!r}")
    return not_before.astimezone(dt.UTC)


def _general_names(sans: Sequence[str]) -> list[x509.GeneralName]:
    if isinstance(sans, str):
        raise ConfigError(f"sans must be a sequence of names or addresses, not the string {sans!r}")
    names: list[x509.GeneralName] = []
    for san in sans:
        if not isinstance(san, str) or not san or any(c in san for c in " /*\\"):
            raise ConfigError(
                f"subject alternative name {san!r} is not valid: use a DNS name"
                " (e.g. localhost, robot1.lab) or an IP address (e.g. 127.0.0.1, ::1)"
            )
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(san)))
        except ValueError:
            names.append(x509.DNSName(san))
    return names


def _write(path: Path, data: bytes, mode: int, *, force: bool) -> None:
    """Write ``data`` to ``path`` with ``mode`` whatever the umask, atomically.

    The temporary file has ``mode`` before any byte is written, so a key is
    never readable by others, even for a moment.
    """
    if path.exists() and not force:
        raise ConfigError(f"{path} exists: pass --force (force=True) to replace it")
    write_atomic(path, data, mode)


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def _certificate_pem(certificate: x509.Certificate) -> bytes:
    return certificate.public_bytes(serialization.Encoding.PEM)


def init_ca(
    directory: Path,
    *,
    days: int = 3650,
    name: str = "swarmtree CA",
    force: bool = False,
    not_before: dt.datetime | None = None,
) -> Path:
    """Create a CA (a key and a self-signed certificate) in ``directory``.

    The directory is created (mode 0700) if it does not exist.  The CA may
    sign participants' certificates only (``pathlen`` 0, ``keyCertSign`` and
    ``cRLSign``).

    Parameters
    ----------
    directory
        The PKI directory; ``ca.key`` (0600) and ``ca.pem`` (0644) are written in it.
    days
        How many days the CA's certificate is valid.
    name
        The CA's common name.
    force
        Replace an existing CA.  Every certificate the old CA issued then stops
        being accepted.
    not_before
        Start of validity (timezone-aware); default an hour ago.  For tests.

    Returns
    -------
    Path
        The CA's certificate, ``directory/ca.pem``.

    Raises
    ------
    ConfigError
        If a CA exists there and ``force`` is false, or on a bad argument.
    """
    directory = Path(directory)
    _check_days(days)
    start = _start(not_before)
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"the CA's name must be a non-empty string, not {name!r}")
    existing = [p for p in (directory / CA_KEY, directory / CA_CERTIFICATE) if p.exists()]
    if existing and not force:
        raise ConfigError(
            f"a CA exists in {directory} ({', '.join(p.name for p in existing)}): pass"
            " --force (force=True) to replace it (the certificates it issued will no longer"
            " be accepted)"
        )
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    public = key.public_key()
    certificate = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(start + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=False,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .sign(key, hashes.SHA256())
    )
    # The key first: a ca.pem without its key would look like a usable CA.
    _write(directory / CA_KEY, _key_pem(key), _KEY_MODE, force=True)
    _write(directory / CA_CERTIFICATE, _certificate_pem(certificate), _CERTIFICATE_MODE, force=True)
    return directory / CA_CERTIFICATE


def _read_certificate(path: Path) -> x509.Certificate:
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise CertificateError(f"cannot read the certificate {path}: {error}") from None
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError:
        raise CertificateError(f"{path} is not a PEM certificate") from None


def _read_key(path: Path) -> ec.EllipticCurvePrivateKey:
    """Load a private key, refusing one that other users can read (as ssh does)."""
    try:
        mode = Path(path).stat().st_mode & 0o777
        data = Path(path).read_bytes()
    except OSError as error:
        raise CertificateError(f"cannot read the key {path}: {error}") from None
    if mode & 0o077:
        raise CertificateError(
            f"the key {path} is readable by other users (mode {mode:04o}): chmod 600 {path}"
        )
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError):
        # The message of cryptography's error is not shown: it may quote the file.
        raise CertificateError(f"{path} is not an unencrypted PEM private key") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise CertificateError(f"{path} is not an EC private key")
    return key


def _same_key(key: ec.EllipticCurvePrivateKey, certificate: x509.Certificate) -> bool:
    raw = serialization.PublicFormat.SubjectPublicKeyInfo
    ours = key.public_key().public_bytes(serialization.Encoding.DER, raw)
    return ours == certificate.public_key().public_bytes(serialization.Encoding.DER, raw)


def _one(certificate: x509.Certificate, oid: x509.ObjectIdentifier, what: str, path: Path) -> str:
    values = certificate.subject.get_attributes_for_oid(oid)
    if len(values) != 1 or not isinstance(values[0].value, str):
        raise CertificateError(f"{path} has {len(values)} {what}s: a swarmtree certificate has one")
    return values[0].value


def common_name(role: str, id: str) -> str:
    """The CN of the certificate of ``role`` and ``id``: what access control matches.

    Examples
    --------
    >>> common_name("robot", "r1")
    'robot:r1'
    """
    return f"{check_role(role)}:{check_name(id, 'id')}"


def _info(certificate: x509.Certificate, path: Path) -> CertificateInfo:
    name = _one(certificate, NameOID.COMMON_NAME, "common name", path)
    role = _one(certificate, NameOID.ORGANIZATIONAL_UNIT_NAME, "organizational unit (role)", path)
    named, colon, ident = name.partition(":")
    if not colon:
        raise CertificateError(
            f"{path}: its common name {name!r} names no role (a certificate made before"
            f" issue 26): issue it again (swarmtree pki issue --role {role} --id {name} --force)"
        )
    if named != role:
        raise CertificateError(
            f"{path}: its common name says role {named!r}, its organizational unit {role!r}"
        )
    try:
        return CertificateInfo(
            check_name(ident, "id"), check_role(role), certificate.not_valid_after_utc
        )
    except ConfigError as error:
        raise CertificateError(f"{path}: {error}") from None


def issued(directory: Path) -> list[dict[str, object]]:
    """The issuance ledger of ``directory`` (module docstring), oldest first; empty if
    there is none yet.

    Raises
    ------
    CertificateError
        If the ledger cannot be read or a line of it is not a ledger entry.
    """
    path = Path(directory) / LEDGER
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    except (OSError, UnicodeDecodeError) as error:
        raise CertificateError(f"cannot read the issuance ledger {path}: {error}") from None
    entries = []
    for number, row in enumerate(text.splitlines(), start=1):
        try:
            entry = json.loads(row)
        except ValueError:
            entry = None
        if not (isinstance(entry, dict) and {"id", "role"} <= set(entry)):
            raise CertificateError(f"{path}: line {number} is not a ledger entry: {row[:80]!r}")
        entries.append(entry)
    return entries


def read_identity(path: Path) -> CertificateInfo:
    """Read a certificate's id, role and end of validity (without checking it).

    Parameters
    ----------
    path
        A certificate (``<role>-<id>.pem``).

    Raises
    ------
    CertificateError
        If the file cannot be read, is not a PEM certificate, or lacks a valid
        id (CN) or role (OU).
    """
    return _info(_read_certificate(path), Path(path))


SIGNATURE_PREFIX = 4
"""Bytes of the certificate's length at the start of a signature blob (``sign``)."""


def sign(identity: Identity, data: bytes) -> bytes:
    """A signature of ``data`` by ``identity``'s key, with its certificate: the blob a
    receiver holding only ``ca.pem`` checks with ``verify``.

    A command travels with one (the coordinator's, as the query's attachment), so that
    a robot obeys the coordinator's identity only, whatever the broker let through: a
    broker's identity is allowed every message of the trial (issue 26 item 9).
    """
    key = _read_key(identity.key)
    pem = identity.certificate.read_bytes()
    signature = key.sign(bytes(data), ec.ECDSA(hashes.SHA256()))
    return len(pem).to_bytes(SIGNATURE_PREFIX, "big") + pem + signature


def verify(
    directory: Path, blob: bytes, data: bytes, *, role: str, now: dt.datetime | None = None
) -> CertificateInfo:
    """Check that ``blob`` (``sign``) signs ``data`` with a valid certificate of the CA of
    ``directory`` of ``role``; what the certificate says.

    Raises
    ------
    CertificateError
        If the blob is malformed, its certificate not a valid one of the CA or not of
        ``role``, or the signature does not match ``data``.
    """
    wanted = check_role(role)
    size = int.from_bytes(blob[:SIGNATURE_PREFIX], "big") if len(blob) > SIGNATURE_PREFIX else 0
    pem, signature = (
        blob[SIGNATURE_PREFIX : SIGNATURE_PREFIX + size],
        blob[SIGNATURE_PREFIX + size :],
    )
    if not size or len(pem) != size or not signature:
        raise CertificateError("no signature (or a malformed one)")
    try:
        leaf = x509.load_pem_x509_certificate(pem)
    except ValueError:
        raise CertificateError("the signature's certificate is not a PEM certificate") from None
    info = _check_leaf(Path(directory), leaf, "the signature's certificate", now)
    if info.role != wanted:
        raise CertificateError(f"signed by the {info.role} {info.id!r}, not by a {wanted}")
    public = leaf.public_key()
    if not isinstance(public, ec.EllipticCurvePublicKey):
        raise CertificateError("the signature's certificate holds no EC key")
    try:
        public.verify(signature, bytes(data), ec.ECDSA(hashes.SHA256()))
    except InvalidSignature:
        raise CertificateError(f"the signature of {info.role} {info.id!r} does not match") from None
    return info


def check_certificate(
    directory: Path, certificate: Path, *, now: dt.datetime | None = None
) -> CertificateInfo:
    """Check that ``certificate`` is a valid identity issued by the CA of ``directory``.

    Checked: it is signed by the CA (the CA itself must be valid), it is
    valid ``now``, it has a valid id and role, and it passes the RFC 5280
    path validation of a TLS client certificate (``cryptography``'s
    verifier: constraints, key usages, ``clientAuth``).

    Parameters
    ----------
    directory
        The PKI directory holding ``ca.pem``.
    certificate
        The certificate to check.
    now
        The time to check validity at (timezone-aware); default now.

    Returns
    -------
    CertificateInfo
        What the certificate says.

    Raises
    ------
    CertificateError
        Naming what is wrong: unreadable, issued by another CA, expired, not
        yet valid, without a valid id or role, or failing path validation.
    """
    return _check_leaf(Path(directory), _read_certificate(certificate), certificate, now)


def _check_leaf(
    directory: Path, leaf: x509.Certificate, certificate: Path | str, now: dt.datetime | None
) -> CertificateInfo:
    """``check_certificate`` of a certificate already read (``certificate`` names it)."""
    at = dt.datetime.now(dt.UTC) if now is None else _start(now)
    ca_path = Path(directory) / CA_CERTIFICATE
    ca = _read_certificate(ca_path)
    info = _info(leaf, Path(certificate))
    try:
        leaf.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise CertificateError(
            f"{certificate} (id {info.id!r}) was not issued by the CA {ca_path}"
        ) from None
    for path, cert in ((ca_path, ca), (Path(certificate), leaf)):
        if at < cert.not_valid_before_utc:
            raise CertificateError(
                f"{path} is not valid before {cert.not_valid_before_utc:%Y-%m-%d %H:%M:%S} UTC"
            )
        if at > cert.not_valid_after_utc:
            raise CertificateError(
                f"{path} expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M:%S} UTC:"
                " issue a new one"
            )
    verifier = PolicyBuilder().store(Store([ca])).time(at).build_client_verifier()
    try:
        verifier.verify(leaf, [])
    except VerificationError as error:
        raise CertificateError(
            f"{certificate} fails validation against {ca_path}: {error}"
        ) from None
    return info


def issue(
    directory: Path,
    *,
    role: str,
    id: str,
    days: int = 365,
    sans: Sequence[str] = DEFAULT_SANS,
    force: bool = False,
    not_before: dt.datetime | None = None,
) -> Identity:
    """Issue a key and a certificate for a participant, signed by the CA of ``directory``.

    Parameters
    ----------
    directory
        A PKI directory made by ``init_ca``.
    role
        One of ``ROLES``; written as the certificate's OU.
    id
        The participant's id, the certificate's CN: 1 to 64 characters of
        ``A-Z a-z 0-9 _ . -`` starting with a letter or digit (a robot id).
    days
        How many days the certificate is valid.
    sans
        DNS names and IP addresses the certificate is valid for (what a
        client checks a broker's certificate against).
    force
        Replace an existing key and certificate of this role and id.
    not_before
        Start of validity (timezone-aware); default an hour ago.  For tests
        (an expired certificate).

    Returns
    -------
    Identity
        Where the key (``<role>-<id>.key``, 0600) and certificate
        (``<role>-<id>.pem``, 0644) were written.

    Raises
    ------
    ConfigError
        On a bad role, id, days or name; if this identity exists and
        ``force`` is false; if the id is already issued to another role (the
        broker's access control knows a subject by its id alone).
    CertificateError
        If the CA's key or certificate is missing or invalid.
    """
    directory = Path(directory)
    checked_role = check_role(role)
    check_name(id, "id")
    _check_days(days)
    start = _start(not_before)
    names = _general_names(sans)
    if checked_role == "broker" and not names:
        raise ConfigError("a broker's certificate needs at least one subject alternative name")
    ca_key = _read_key(directory / CA_KEY)
    ca = _read_certificate(directory / CA_CERTIFICATE)
    if not _same_key(ca_key, ca):
        raise CertificateError(
            f"{directory / CA_KEY} is not the key of {directory / CA_CERTIFICATE}"
        )
    for other in ROLES:
        if other != checked_role and (directory / f"{other}-{id}.pem").exists():
            raise ConfigError(
                f"id {id!r} is already issued as a {other} ({directory / f'{other}-{id}.pem'}):"
                " ids must be unique across roles, as access control knows a subject by its id"
            )
    for entry in issued(directory):
        # The files of an identity move to its host: the ledger remembers it.
        if entry["id"] == id and entry["role"] != checked_role:
            raise ConfigError(
                f"id {id!r} was issued as a {entry['role']} before ({directory / LEDGER}):"
                " an id keeps its role for the life of the CA; give this one another id"
            )
    identity = Identity(id, checked_role, directory, start + dt.timedelta(days=days))
    if not force:
        for path in (identity.key, identity.certificate):
            if path.exists():
                raise ConfigError(f"{path} exists: pass --force (force=True) to replace it")
    key = ec.generate_private_key(ec.SECP256R1())
    public = key.public_key()
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH]
    if checked_role == "broker":
        usages.append(ExtendedKeyUsageOID.SERVER_AUTH)
    builder = (
        x509.CertificateBuilder()
        .subject_name(
            x509.Name(
                [
                    x509.NameAttribute(NameOID.COMMON_NAME, common_name(checked_role, id)),
                    x509.NameAttribute(NameOID.ORGANIZATIONAL_UNIT_NAME, checked_role),
                ]
            )
        )
        .issuer_name(ca.subject)
        .public_key(public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(identity.not_after)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=False,
                crl_sign=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
            critical=False,
        )
    )
    if names:
        builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
    certificate = builder.sign(ca_key, hashes.SHA256())
    _write(identity.key, _key_pem(key), _KEY_MODE, force=True)
    _write(identity.certificate, _certificate_pem(certificate), _CERTIFICATE_MODE, force=True)
    entry = {
        "id": id,
        "role": checked_role,
        "serial": format(certificate.serial_number, "x"),
        "not_after": f"{certificate.not_valid_after_utc:%Y-%m-%dT%H:%M:%SZ}",
        "issued": f"{dt.datetime.now(dt.UTC):%Y-%m-%dT%H:%M:%SZ}",
    }
    with (directory / LEDGER).open("a", encoding="utf-8") as ledger:
        ledger.write(json.dumps(entry) + "\n")
    # The certificate keeps whole seconds.
    return Identity(id, checked_role, directory, certificate.not_valid_after_utc)


def load_identity(
    directory: Path, *, role: str, id: str, now: dt.datetime | None = None
) -> Identity:
    """The identity ``<role>-<id>`` of ``directory``, checked before it is used.

    Checked: ``check_certificate``, that the certificate says this role and
    id, and that the key matches it and is readable by its owner only.

    Raises
    ------
    ConfigError
        On a bad role or id.
    CertificateError
        If the files are missing or do not form a valid identity of the CA.
    """
    directory = Path(directory)
    wanted = Identity(check_name(id, "id"), check_role(role), directory, dt.datetime.now(dt.UTC))
    info = check_certificate(directory, wanted.certificate, now=now)
    if (info.id, info.role) != (wanted.id, wanted.role):
        raise CertificateError(
            f"{wanted.certificate} is the certificate of {info.role} {info.id!r},"
            f" not of {wanted.role} {wanted.id!r}"
        )
    if not _same_key(_read_key(wanted.key), _read_certificate(wanted.certificate)):
        raise CertificateError(f"{wanted.key} is not the key of {wanted.certificate}")
    return Identity(info.id, info.role, directory, info.not_after)
