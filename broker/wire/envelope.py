"""The envelope of every message: formats and encodings, limits, and the checks of one field.

Each kind of message is a ``Format``: the name and version its document's
envelope carries and the Zenoh encoding it is sent with (``FORMATS``).  Here
are also every size and field limit of the service's messages (``MAX_*``),
the checks of a payload's size and of a sample's encoding (``check_size``,
``check_encoding``), and the checks of one field that the message modules
build theirs from (``_int``, ``_float``, ``_text``, ``_name``, ``_names``,
``_fields``, ``_plain``, ...): each raises ``WireError`` naming the field, the
value and what is valid.

Nothing here imports ``agents``: packing a document into its envelope is the
codec's (``agents.codec``), reached through ``broker.wire.learners``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import zenoh

from broker import keys
from broker.config import DEFAULT_MAX_MESSAGE_SIZE
from swarmtree.errors import ConfigError, WireError

# ---------------------------------------------------------------- formats


@dataclass(frozen=True)
class Format:
    """One kind of message: its codec format name and version, and its Zenoh encoding."""

    name: str
    """The envelope's ``format``."""
    version: int
    """The envelope's ``version``: incremented by any change of the fields or their meaning."""

    @property
    def encoding(self) -> zenoh.Encoding:
        """The Zenoh encoding a message of this format is sent with.

        Examples
        --------
        >>> str(SNAPSHOT.encoding)
        'application/x-swarmtree+msgpack;swarmtree.tree/1'
        """
        return zenoh.Encoding(f"{MIME_TYPE};{self.name}/{self.version}")


MIME_TYPE = "application/x-swarmtree+msgpack"
"""The Zenoh encoding of every message before its schema (``;<format>/<version>``)."""

SNAPSHOT = Format("swarmtree.tree", 1)
COMMAND = Format("swarmtree.command", 1)
ACK = Format("swarmtree.ack", 1)
STATUS = Format("swarmtree.status", 2)
TURN = Format("swarmtree.turn", 1)
MOVE = Format("swarmtree.move", 1)
GAME = Format("swarmtree.game", 1)
FORMATS = (SNAPSHOT, COMMAND, ACK, STATUS, TURN, MOVE, GAME)
"""Every message format of the service."""
SNAPSHOT_ENCODING = SNAPSHOT.encoding
"""``application/x-swarmtree+msgpack;swarmtree.tree/1``."""
COMMAND_ENCODING = COMMAND.encoding
"""``application/x-swarmtree+msgpack;swarmtree.command/1``."""
ACK_ENCODING = ACK.encoding
"""``application/x-swarmtree+msgpack;swarmtree.ack/1``."""
STATUS_ENCODING = STATUS.encoding
"""``application/x-swarmtree+msgpack;swarmtree.status/2``."""


# ---------------------------------------------------------------- limits

MAX_MESSAGE = DEFAULT_MAX_MESSAGE_SIZE
"""Largest snapshot or command in bytes: the sessions' ``max_message_size``, 256 MiB
(``broker.config``); a larger one would be dropped silently by the receiver."""
MAX_SMALL_MESSAGE = 64 * 1024
"""Largest ack or status in bytes (they are a few hundred)."""
MAX_LEAVES = 1_000_000
"""Most leaves a learner on the wire may have, all trees of an ensemble together
(states of a flat SARSA table); restoring takes time in proportion."""
MAX_SAMPLES = 50_000_000
"""Most stored samples a learner on the wire may hold, all trees together."""
MAX_FEATURES = 1024
"""Most observation features a learner on the wire may have (football: 9)."""
MAX_ACTIONS = 1024
"""Most actions a learner on the wire may have (football: 6)."""
MAX_CAPACITY = 1 << 16
"""Largest per-leaf sample capacity a tree on the wire may have (thesis: 360): restoring
reserves room for ``capacity`` samples per leaf."""
MAX_MEMBERS = 64
"""Most trees an ensemble on the wire may have."""
MAX_TREE_DEPTH = 1000
"""Longest root-to-leaf path of a tree on the wire.  Every step of a robot walks one
node per level (in Python), so a deep chain slows every robot that adopts it; a tree
over football's 9 small-integer features cannot usefully be deeper than about 60
(each split on a path narrows one feature's range), and 1,000 levels cost about
0.1 ms a step."""
MAX_VISITS = 1 << 48
"""Largest visit count of one action at one node of a tree on the wire (2.8e14: a
million steps an hour for 32 years); CLASS adds the counts of the trees it merges,
which then stay exact in int64 and float64 for up to 1,024 trees."""
MAX_NAME = 128
"""Longest feature or action name, or name of a heartbeat's figure, in characters."""
MAX_REASON = 1000
"""Longest reason of an ack, in characters."""
MAX_INT = 2**63 - 1
"""Largest integer of any field (msgpack and the learners' counters are 64-bit)."""
MAX_RUN_FIELDS = 64
"""Most entries in a snapshot's ``run`` map."""
MAX_RECENT = 32
"""Most entries in a status's ``recent`` map."""
MAX_PLAYERS = 64
"""Most players a turn or a game description may hold."""
MAX_VALUE = 1e9
"""Largest magnitude of a number of a float observation or of a move's vector (the
society's readings lie in [-1, 3], its wheel speeds in [-40, 40] mm/s)."""
MAX_VECTOR = 64
"""Most entries of a move's vector (the society's: 2 wheel speeds)."""


def check_size(payload: bytes | bytearray | memoryview, limit: int, what: str = "message") -> None:
    """Refuse a payload larger than ``limit`` bytes with ``WireError`` (naming both).

    Parameters
    ----------
    payload
        The encoded message (or one received).
    limit
        The largest size allowed, in bytes (``MAX_MESSAGE``, ``MAX_SMALL_MESSAGE``).
    what
        What the payload is, for the message.

    Examples
    --------
    >>> check_size(bytes(10), 16)
    >>> check_size(bytes(20), 16, "snapshot")
    Traceback (most recent call last):
    ...
    swarmtree.errors.WireError: snapshot of 20 bytes exceeds the limit of 16 bytes
    """
    if len(payload) > limit:
        raise WireError(f"{what} of {len(payload):,} bytes exceeds the limit of {limit:,} bytes")


def check_encoding(encoding: zenoh.Encoding | str, expected: Format) -> None:
    """Refuse a sample or reply whose Zenoh encoding is not ``expected``'s.

    Examples
    --------
    >>> check_encoding(SNAPSHOT.encoding, SNAPSHOT)
    >>> check_encoding("zenoh/bytes", SNAPSHOT)
    Traceback (most recent call last):
    ...
    swarmtree.errors.WireError: encoding 'zenoh/bytes' is not that of swarmtree.tree v1 \
('application/x-swarmtree+msgpack;swarmtree.tree/1')
    """
    if str(encoding) != str(expected.encoding):
        raise WireError(
            f"encoding {str(encoding)!r} is not that of {expected.name} v{expected.version}"
            f" ({str(expected.encoding)!r})"
        )


# ---------------------------------------------------------------- field checks


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _int(value: Any, what: str, low: int = 0, high: int = MAX_INT) -> int:
    if type(value) is not int or not low <= value <= high:
        raise WireError(f"{what} must be an integer in {low}..{high:,}, not {_show(value)}")
    return value


def _float(value: Any, what: str, low: float = 0.0) -> float:
    if type(value) not in (int, float) or not (math.isfinite(value) and value >= low):
        raise WireError(f"{what} must be a finite number >= {low}, not {_show(value)}")
    return float(value)


def _bool(value: Any, what: str) -> bool:
    if type(value) is not bool:
        raise WireError(f"{what} must be true or false, not {_show(value)}")
    return value


def _text(value: Any, what: str, max_chars: int, choices: Sequence[str] = ()) -> str:
    if not isinstance(value, str) or len(value) > max_chars:
        raise WireError(f"{what} must be a string of at most {max_chars} characters")
    if choices and value not in choices:
        raise WireError(f"{what} {_show(value)} is not one of {', '.join(choices)}")
    return value


def _name(value: Any, what: str) -> str:
    try:
        return keys.check_name(value, what)
    except ConfigError as error:
        raise WireError(str(error)) from None


def _names(value: Any, what: str, most: int) -> tuple[str, ...]:
    if not isinstance(value, list | tuple) or not 1 <= len(value) <= most:
        raise WireError(f"{what} must be a list of 1 to {most} names")
    for name in value:
        if not isinstance(name, str) or not 1 <= len(name) <= MAX_NAME:
            raise WireError(f"{what} must be strings of 1 to {MAX_NAME} characters")
    if len(set(value)) != len(value):
        raise WireError(f"{what} must be distinct")
    return tuple(value)


def _fields(doc: Mapping[str, Any], names: Sequence[str], what: str) -> None:
    """Check that ``doc`` has exactly the fields ``names``."""
    missing = [name for name in names if name not in doc]
    if missing:
        raise WireError(f"{what} lacks {', '.join(missing)}")
    unknown = sorted(set(doc) - set(names))
    if unknown:
        raise WireError(f"{what} has unknown fields {_show(unknown)} (valid: {', '.join(names)})")


def _plain(value: Any, what: str, depth: int = 0) -> None:
    """Check that ``value`` is made of maps (string keys), lists, strings, booleans,
    numbers and None only, nested at most 4 deep (no arrays: settings, not data)."""
    if depth > 4:
        raise WireError(f"{what} nests too deep")
    if isinstance(value, dict):
        if len(value) > MAX_RUN_FIELDS or not all(isinstance(k, str) for k in value):
            raise WireError(f"{what} must be a map of at most {MAX_RUN_FIELDS} named settings")
        for k, v in value.items():
            _plain(v, f"{what}.{k}", depth + 1)
    elif isinstance(value, list):
        if len(value) > MAX_RUN_FIELDS:
            raise WireError(f"{what} is too long")
        for v in value:
            _plain(v, what, depth + 1)
    elif not (value is None or isinstance(value, bool | int | float | str)):
        raise WireError(f"{what} holds a {type(value).__name__}, not a plain setting")
    elif isinstance(value, str) and len(value) > MAX_NAME:
        raise WireError(f"{what} is longer than {MAX_NAME} characters")
