"""Flags that several commands share, defined once: value parsers, the one-line-error
parser, and the service's connection, security and login flags with their reading.

Imports only the standard library at module level: the defaults that name the
service (``broker.config``, ``broker.secure``) are read where a flag is added, so a
command that takes none of these flags loads nothing of the service.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

if TYPE_CHECKING:
    from typing import TypeAlias

    Commands: TypeAlias = argparse._SubParsersAction[argparse.ArgumentParser]
    """What ``add_subparsers`` returns: the commands (or actions) of one parser."""

Handler = Callable[[argparse.Namespace, Sequence[str]], int]
"""A command's body: the parsed flags and the command line (argv) in, an exit code out."""

DEFAULT_READER = "reader"
"""An operator's id in a PKI directory unless told otherwise (``--as``): its certificate
is ``reader-reader.pem``."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def sub(
    commands: Commands, name: str, help: str, description: str, handler: Handler | None = None
) -> argparse.ArgumentParser:
    """Add command ``name`` to ``commands``: a one-line ``help``, a ``description`` shown
    as written, and the ``handler`` that runs it (none for a command with actions)."""
    parser = commands.add_parser(
        name,
        help=help,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    if handler is not None:
        parser.set_defaults(handler=handler)
    return parser


# ---------------------------------------------------------------- value parsers


def number(
    kind: type[int] | type[float],
    low: float,
    high: float,
    label: str,
    *,
    open_low: bool = False,
) -> Callable[[str], Any]:
    """An argparse type accepting a finite ``kind`` number in ``[low, high]``
    (``(low, high]`` with ``open_low``)."""

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {label}, got {text!r}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected {label}, got {text!r}")
        if not (low < value if open_low else low <= value) or not value <= high:
            raise argparse.ArgumentTypeError(f"expected {label}, got {text}")
        return value

    return parse


positive_int = number(int, 1, 10**9, "a positive integer")
seed = number(int, 0, 2**63 - 1, "an integer in 0..2**63-1")
fraction = number(float, 0.0, 1.0, "a number in [0, 1]")
open_fraction = number(float, 0.0, 1.0, "a number in (0, 1]", open_low=True)
nonnegative_float = number(float, 0.0, math.inf, "a number >= 0")
positive_float = number(float, 0.0, math.inf, "a number > 0", open_low=True)


# The two parsers bounded by MAX_EPISODES read it when they parse, not at import: the
# run configuration loads the learners and the environments, which the broker never does.


def episodes(text: str) -> int:
    """An argparse type: a number of episodes, 1 to ``swarmtree.run.config.MAX_EPISODES``."""
    from swarmtree.run.config import MAX_EPISODES

    value: int = number(int, 1, MAX_EPISODES, f"an integer in 1..{MAX_EPISODES:,}")(text)
    return value


def nonnegative_int(text: str) -> int:
    """An argparse type: an integer from 0 to ``swarmtree.run.config.MAX_EPISODES``."""
    from swarmtree.run.config import MAX_EPISODES

    value: int = number(int, 0, MAX_EPISODES, "an integer >= 0")(text)
    return value


def names(text: str) -> tuple[str, ...]:
    """An argparse type: a comma-separated list of names (at least one)."""
    found = tuple(n.strip() for n in text.split(",") if n.strip())
    if not found:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return found


def path(text: str) -> Path:
    """An argparse type: a path that is not empty."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return Path(text)


def path_text(text: str) -> str:
    """An argparse type: a path that is not empty, kept as written (a trailing ``/``)."""
    path(text)
    return text


def field_defaults(conf: Any) -> dict[str, Any]:
    """A configuration dataclass's field defaults by field name: what help texts show."""
    return {f.name: f.default for f in dataclasses.fields(conf)}


def flag(name: str) -> str:
    """The flag of a configuration field: ``min_side`` -> ``--min-side``."""
    return "--" + name.replace("_", "-")


def shown(value: Any) -> str:
    """A default as help texts show it: tuples comma-separated, large integers with commas.

    Examples
    --------
    >>> shown(100000), shown(("sands", "smgr")), shown(0.5)
    ('100,000', 'sands,smgr', '0.5')
    """
    if isinstance(value, tuple):
        return ",".join(map(str, value))
    if isinstance(value, int) and not isinstance(value, bool) and value >= 10_000:
        return f"{value:_}".replace("_", ",")
    return str(value)


# ---------------------------------------------------------------- the service's flags


def add_connect(parser: argparse.ArgumentParser) -> None:
    """``--connect ENDPOINT`` (repeatable) and ``--config FILE``: how a client reaches the
    broker."""
    from broker.config import DEFAULT_CONNECT

    parser.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"the broker's endpoint (repeatable); default {DEFAULT_CONNECT[0]}",
    )
    parser.add_argument(
        "--config",
        type=path,
        default=None,
        metavar="FILE",
        help="a Zenoh JSON5 file laid over the built client configuration (deploy/robot.json5)",
    )


def add_secure(parser: argparse.ArgumentParser, role: str, whose: str) -> None:
    """``--secure DIR``: connect to a secure broker with ``role``'s identity in DIR."""
    from broker.secure import DEFAULT_CONNECT

    parser.add_argument(
        "--secure",
        type=path,
        default=None,
        metavar="DIR",
        help=f"PKI directory ('swarmtree pki') holding ca.pem and {whose}: connect to a"
        f" secure broker over mutual TLS as a {role} (tls/ endpoints only; default"
        f" {DEFAULT_CONNECT[0]})",
    )


def add_login(parser: argparse.ArgumentParser, who: str) -> None:
    """``--user NAME --password-file FILE``: log in to a broker run with ``--users``."""
    parser.add_argument(
        "--user",
        default=None,
        metavar="NAME",
        help=f"the {who}'s user name at a broker run with --users (its id in the roster);"
        " needs --password-file",
    )
    parser.add_argument(
        "--password-file",
        type=path,
        default=None,
        metavar="FILE",
        help="the file holding the password alone (mode 0600; 'swarmtree users add');"
        " a password is never given on the command line",
    )


def add_reader(parser: argparse.ArgumentParser) -> None:
    """An operator's ``--secure DIR --as ID`` or ``--user NAME --password-file FILE``."""
    add_secure(parser, "reader", "your key and certificate reader-ID.key and .pem")
    add_login(parser, "reader")
    parser.add_argument(
        "--as",
        dest="as_id",
        default=None,
        metavar="ID",
        help=f"with --secure: your id as a reader in DIR; default {DEFAULT_READER}",
    )


def connect(args: argparse.Namespace) -> tuple[str, ...]:
    """The endpoints of ``--connect``, or the default one (TLS with ``--secure``)."""
    from broker import config, secure

    if args.connect:
        return tuple(args.connect)
    return secure.DEFAULT_CONNECT if getattr(args, "secure", None) else config.DEFAULT_CONNECT


def reader(args: argparse.Namespace) -> Any:
    """The reader's identity of ``--secure DIR --as ID`` (checked), or None without it."""
    from swarmtree.errors import ConfigError

    if args.secure is None:
        if args.as_id is not None:
            raise ConfigError("--as names your certificate in --secure DIR: give --secure too")
        return None
    from broker import pki

    return pki.load_identity(args.secure, role="reader", id=args.as_id or DEFAULT_READER)


def login(args: argparse.Namespace, own_id: str | None = None) -> Any:
    """The ``broker.usrpwd.Login`` of ``--user NAME --password-file FILE``, or None.

    ``own_id``: the id the user name must be (a robot's: the roster grants its keys
    to the user of that name)."""
    from swarmtree.errors import ConfigError

    user, password_file = getattr(args, "user", None), getattr(args, "password_file", None)
    if user is None and password_file is None:
        return None
    if user is None or password_file is None:
        raise ConfigError("--user NAME and --password-file FILE go together: give both")
    if getattr(args, "secure", None) is not None:
        raise ConfigError(
            "give --secure DIR (mutual TLS) or --user NAME --password-file FILE"
            " (user/password), not both"
        )
    if own_id is not None and user != own_id:
        raise ConfigError(
            f"--user {user} is not the robot's --id {own_id}: the broker's roster grants a"
            " robot its keys by its user name, so log in as the robot's id"
        )
    from broker.usrpwd import Login

    return Login(user, password_file)
