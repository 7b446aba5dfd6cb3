"""The secure service's credentials: ``pki init`` and ``pki issue`` (a certificate
authority and the identities it signs, ``broker.pki``) and ``users add`` (passwords for
a broker run with ``--users``, ``broker.usrpwd``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from swarmtree.cli.flags import path, positive_int, sub

if TYPE_CHECKING:
    from swarmtree.cli.flags import Commands

PKI_HELP = """\
Certificates for the secure service (mutual TLS): 'pki init DIR' creates a
certificate authority in DIR (ca.key, readable by you only, and ca.pem);
'pki issue DIR --role robot|coordinator|reader|host|broker --id ID' issues a
key and a certificate signed by it (DIR/ROLE-ID.key and .pem; CN = the id, the
role in the certificate's OU).  Keys are never printed.  Give every robot,
the coordinator, each operator (reader), a hosted game's host and each broker
its own identity.
"""

USERS_HELP = """\
Passwords for a lab broker run with --users FILE --roster FILE (the simpler
alternative to --secure): 'users add FILE --user NAME' draws a random password
(32 characters), adds the line NAME:PASSWORD to FILE and writes the password
alone to NAME.password beside it, both readable by you only.  The password is
never printed: hand the password file to the robot, coordinator or operator
NAME, who gives --user NAME --password-file FILE.
"""


def add_pki(commands: Commands) -> None:
    """``swarmtree pki init DIR`` and ``swarmtree pki issue DIR --role ROLE --id ID``."""
    from broker.acl import ROLES

    pki = sub(commands, "pki", "certificates for the secure service", PKI_HELP)
    actions = pki.add_subparsers(dest="pki_command", metavar="ACTION", required=True)
    init = sub(actions, "init", "create a certificate authority", PKI_HELP, init_ca)
    init.add_argument("dir", type=path, help="the folder of the CA (created 0700)")
    init.add_argument("--days", type=positive_int, default=3650, help="validity; default 3650")
    init.add_argument("--force", action="store_true", help="replace an existing CA")
    iss = sub(actions, "issue", "issue a key and certificate", PKI_HELP, issue)
    iss.add_argument("dir", type=path, help="the folder of the CA")
    iss.add_argument("--role", choices=ROLES, required=True, help="what it is to the service")
    iss.add_argument(
        "--id", required=True, help="the robot's, coordinator's, operator's or game host's id"
    )
    iss.add_argument("--days", type=positive_int, default=365, help="validity; default 365")
    iss.add_argument(
        "--san",
        action="append",
        default=None,
        help="a host name or IP address the certificate is valid for (repeatable); "
        "default localhost and 127.0.0.1",
    )
    iss.add_argument("--force", action="store_true", help="replace an existing identity")


def add_users(commands: Commands) -> None:
    """``swarmtree users add FILE --user NAME``."""
    users = sub(commands, "users", "passwords for a broker run with --users", USERS_HELP)
    actions = users.add_subparsers(dest="users_command", metavar="ACTION", required=True)
    add = sub(actions, "add", "give a user a random password", USERS_HELP, add_user)
    add.add_argument("file", type=path, help="the broker's users file (made 0600 if missing)")
    add.add_argument("--user", required=True, help="the user: a participant id of the roster")
    add.add_argument(
        "--password-file",
        type=path,
        default=None,
        metavar="OUT",
        help="where the password goes (mode 0600); default USER.password beside FILE",
    )
    add.add_argument("--force", action="store_true", help="give an existing user a new password")


ADD: dict[str, Callable[[Commands], None]] = {"pki": add_pki, "users": add_users}
"""The commands this group owns, each with the function that adds its parser."""
COMMANDS = tuple(ADD)


def init_ca(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree pki init``: a certificate authority in DIR."""
    from broker import pki

    path_ = pki.init_ca(args.dir, days=args.days, force=args.force)
    print(f"certificate authority written to {path_} (its key is readable by you only)")
    return 0


def issue(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree pki issue``: a key and a certificate signed by DIR's authority."""
    from broker import pki

    sans = tuple(args.san) if args.san else pki.DEFAULT_SANS
    who = pki.issue(
        args.dir, role=args.role, id=args.id, days=args.days, sans=sans, force=args.force
    )
    print(
        f"{who.role} {who.id}: {who.certificate} and {who.key} (valid until "
        f"{who.not_after:%Y-%m-%d})"
    )
    return 0


def add_user(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree users add``: a random password for the user, in a file of its own."""
    from broker import usrpwd

    written = usrpwd.add_user(args.file, args.user, args.password_file, force=args.force)
    print(f"user {args.user} added to {args.file}; its password is in {written} (yours only)")
    return 0
