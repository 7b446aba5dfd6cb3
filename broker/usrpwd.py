"""User/password authentication for a lab broker: the users file, password files, Zenoh settings.

The simpler alternative to mutual TLS (``broker.pki``, ``broker.secure``) for a
lab: ``swarmtree broker --users FILE --roster FILE`` accepts a client only if
it proves a password of the users file, and grants it what the roster's role
of its user name allows (``broker.acl``, subjects matched by ``usernames``).
Clients give ``--user NAME --password-file FILE``; a password is never given
on a command line nor printed.

Files
-----
users file (the broker's)
    One ``user:password`` per line, blank lines ignored; Zenoh reads it itself
    (``transport/auth/usrpwd/dictionary_file``).  Users are valid robot ids
    (``broker.keys.check_name``, so no ``:``), each once; a password is the
    rest of the line, not empty, without surrounding blanks (Zenoh trims them).
    It holds every password in the clear, so it must not be readable by other
    users (mode 0600), as a private key of ``broker.pki``.
password file (a client's)
    The password alone on one line (a final newline is allowed), mode 0600.

``add_user`` (``swarmtree users add FILE --user NAME``) makes both: a random
password (32 URL-safe characters, 192 bits) in a new 0600 password file and its
line in the users file.

What crosses the wire (Zenoh 1.10's ``ext/auth/usrpwd.rs``)
-----------------------------------------------------------
A challenge/response during the link's handshake: the router sends a random
64-bit nonce, the client answers with its user name *in the clear* and
HMAC-SHA3-256(key = nonce, message = password).  The password itself never
crosses the link, but an eavesdropper who records the nonce and the answer can
test guesses offline (hence random passwords), the router is not
authenticated to the client (a fake router collects answers the same way), and
everything after the handshake travels as the link carries it: over plain
``tcp/`` anyone on the path reads every message and can take over the
session.  User/password is for a lab network one trusts; across networks use
``--secure`` (mutual TLS).  ``RUST_LOG=debug`` on a client does not print its
password (checked).

What a refused client sees (measured, Zenoh 1.10)
-------------------------------------------------
``zenoh.open`` raises ``ZError`` "Unable to connect to any of [...]" at once,
for a wrong password, an unknown user and no credentials alike, exactly as
when no router listens; Zenoh does not tell the client which.  The router
knows: with ``RUST_LOG=zenoh_transport::unicast::establishment::accept=debug``
it logs "UsrPwd extension - Recv OpenSyn. Invalid password." (or "Invalid
user.", or "Recv InitSyn. Expected extension." for a client without
credentials).  ``broker.session.open_client`` turns the client's side into one
line: it tries a TCP connection to tell a refusal from an absent broker.
A client with credentials is also refused by a broker without ``--users``.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from broker import keys
from swarmtree.errors import ConfigError
from swarmtree.files import write_atomic

PASSWORD_BYTES = 24
"""Random bytes of a password ``add_user`` makes (32 URL-safe characters)."""

_MODE = 0o600


@dataclass(frozen=True)
class Login:
    """A client's user name and the file holding its password (never the password)."""

    user: str
    """The user name: a line ``user:...`` of the broker's users file, and the id of a
    participant of its roster."""
    password_file: Path
    """The file holding the password alone (mode 0600), read when the session opens."""

    def __post_init__(self) -> None:
        keys.check_name(self.user, "user name")
        object.__setattr__(self, "password_file", Path(self.password_file))


def _read_private(path: Path, what: str) -> str:
    """The text of a file only its owner may read; ``ConfigError`` otherwise (as ssh)."""
    try:
        mode = Path(path).stat().st_mode & 0o777
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"cannot read the {what} {path}: {error}") from None
    if mode & 0o077:
        raise ConfigError(
            f"the {what} {path} is readable by other users (mode {mode:04o}): chmod 600 {path}"
        )
    return text


def _check_password(password: str, where: str) -> str:
    if not password:
        raise ConfigError(f"{where}: the password is empty")
    if password != password.strip():
        raise ConfigError(f"{where}: the password begins or ends with blanks (Zenoh trims them)")
    if any(c in password for c in "\r\n"):
        raise ConfigError(f"{where}: the password must be one line")
    return password


def read_password(path: Path) -> str:
    """The password in a client's password file.

    Raises
    ------
    ConfigError
        If the file cannot be read, other users can read it, or it does not
        hold one non-empty line without surrounding blanks; the message never
        quotes the file.
    """
    text = _read_private(path, "password file")
    if text.endswith("\n"):
        text = text[:-1].removesuffix("\r")
    return _check_password(text, f"the password file {path}")


def parse_users(text: str, source: str = "the users file") -> dict[str, str]:
    """The ``{user: password}`` of a users file's text (see the module docstring).

    Raises
    ------
    ConfigError
        On a line without ``:``, a bad user name, an empty or padded password,
        a user named twice, or no user at all; the message names the line,
        never a password.

    Examples
    --------
    >>> parse_users("r1:secret\\n\\nc1:x:y\\n")
    {'r1': 'secret', 'c1': 'x:y'}
    >>> parse_users("r1 secret")
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: the users file, line 1: not user:password
    """
    users: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        where = f"{source}, line {number}"
        if not line.strip():
            continue
        user, colon, password = line.partition(":")
        if not colon:
            raise ConfigError(f"{where}: not user:password")
        try:
            keys.check_name(user, "user name")
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None
        if user in users:
            raise ConfigError(f"{where}: user {user!r} appears twice")
        users[user] = _check_password(password, where)
    if not users:
        raise ConfigError(f"{source} names no user: add lines user:password")
    return users


def read_users(path: Path) -> dict[str, str]:
    """Read and check a users file (mode 0600; see the module docstring).

    Raises
    ------
    ConfigError
        If it cannot be read, other users can read it, or as ``parse_users``.
    """
    return parse_users(_read_private(path, "users file"), source=f"the users file {path}")


def router_settings(users_file: Path) -> dict[str, Any]:
    """The router's ``transport/auth`` fragment: accept only the users of ``users_file``.

    The file is read and checked first (``read_users``); Zenoh gets its absolute
    path (it would read a relative one from its working directory).

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> users = folder / "users"
    >>> _ = users.write_text("r1:pw\\n")
    >>> users.chmod(0o600)
    >>> router_settings(users)["transport"]["auth"]["usrpwd"]["dictionary_file"] == str(users)
    True
    """
    read_users(users_file)
    path = str(Path(users_file).absolute())
    return {"transport": {"auth": {"usrpwd": {"dictionary_file": path}}}}


def client_settings(login: Login) -> dict[str, Any]:
    """A client's ``transport/auth`` fragment: present ``login``'s user and password.

    Raises
    ------
    ConfigError
        As ``read_password``.
    """
    password = read_password(login.password_file)
    return {"transport": {"auth": {"usrpwd": {"user": login.user, "password": password}}}}


def _write_private(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` with mode 0600 whatever the umask, atomically."""
    write_atomic(path, text.encode("utf-8"), _MODE)


def add_user(
    users_file: Path, user: str, password_file: Path | None = None, *, force: bool = False
) -> Path:
    """Give ``user`` a random password: its line in ``users_file``, the password alone in
    ``password_file`` (default ``<user>.password`` beside the users file); both 0600.

    The users file is made if missing.  Returns the password file's path; the
    password is neither returned nor printed.

    Raises
    ------
    ConfigError
        On a bad user name, a user already in the file or an existing password
        file (without ``force``: then both are replaced), or as ``read_users``.
    """
    keys.check_name(user, "user name")
    users_file = Path(users_file)
    target = users_file.parent / f"{user}.password" if password_file is None else password_file
    target = Path(target)
    users = read_users(users_file) if users_file.exists() else {}
    if not force:
        if user in users:
            raise ConfigError(
                f"user {user!r} is already in {users_file}: pass --force to give a new password"
            )
        if target.exists():
            raise ConfigError(f"{target} exists: pass --force to replace it")
    users[user] = secrets.token_urlsafe(PASSWORD_BYTES)
    target.parent.mkdir(parents=True, exist_ok=True)
    users_file.parent.mkdir(parents=True, exist_ok=True)
    _write_private(target, users[user] + "\n")
    _write_private(users_file, "".join(f"{name}:{word}\n" for name, word in users.items()))
    return target
