"""The coordinator's control of robots: commands, their acks, and the robots' heartbeats.

``Command`` (coordinator -> robot: pause, resume, adopt a learner, stop),
``Ack`` (the robot's reply) and ``Status`` (a robot's heartbeat, published on
its status key), each with its encoder and its decoder, which checks every
field (and restores an adopted learner).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from typing import Any

from broker.wire.envelope import (
    ACK,
    COMMAND,
    MAX_LEAVES,
    MAX_MESSAGE,
    MAX_NAME,
    MAX_REASON,
    MAX_RECENT,
    MAX_SAMPLES,
    MAX_SMALL_MESSAGE,
    STATUS,
    _bool,
    _fields,
    _float,
    _int,
    _name,
    _text,
)
from broker.wire.learners import (
    Learner,
    Limits,
    _criterion,
    _document,
    _encode,
    _kind,
    restore_state,
)
from swarmtree.errors import WireError

COMMAND_KINDS = ("pause", "resume", "adopt", "stop")
"""What a command tells a robot to do."""
ADOPT_MODES = ("class", "wss")
"""How an adopted learner was combined: CLASS merging or weighted strategy sharing."""
ROBOT_STATES = ("learning", "paused", "waiting", "adopting", "leaving")
"""What a robot is doing, as its heartbeat says."""
RECENT_EPISODES = 100
"""Episodes a heartbeat's ``recent`` figures are taken over."""

_HEX64 = re.compile(r"[0-9a-f]{64}")


# ---------------------------------------------------------------- commands

COMMAND_FIELDS = ("kind", "round", "trial", "sent")
"""The fields of every command's payload map."""
ADOPT_FIELDS = (*COMMAND_FIELDS, "state", "mode", "digest")
"""The fields of an adopt command's payload map."""


@dataclass(frozen=True)
class Command:
    """What the coordinator tells a robot on its command key; the robot answers with an
    ``Ack``.  Construction checks every field but ``state``; ``decode_command`` checks
    that too.  Equality compares the fields other than ``state``."""

    kind: str
    """One of ``COMMAND_KINDS``."""
    round: int
    """The round the command belongs to (0 outside rounds)."""
    trial: str
    """The trial's name."""
    sent: float
    """Unix time the command was made."""
    state: dict[str, Any] | None = field(default=None, repr=False, compare=False)
    """adopt: the learner state to adopt (a combined learner); None otherwise."""
    mode: str | None = None
    """adopt: how the learner was combined, one of ``ADOPT_MODES``; None otherwise."""
    digest: str | None = None
    """adopt: ``digest_of(state)``, for the logs of both sides; None otherwise."""
    restored: Learner | None = field(default=None, repr=False, compare=False)
    """adopt: the learner rebuilt from ``state`` by ``decode_command``."""

    def __post_init__(self) -> None:
        _text(self.kind, "command kind", 16, COMMAND_KINDS)
        _int(self.round, "round")
        _name(self.trial, "trial name")
        _float(self.sent, "sent")
        if self.kind != "adopt":
            if (self.state, self.mode, self.digest) != (None, None, None):
                raise WireError(f"a {self.kind} command carries no state, mode or digest")
            return
        if not isinstance(self.state, dict):
            raise WireError("an adopt command carries a learner state")
        _text(self.mode, "adopt mode", 16, ADOPT_MODES)
        if not isinstance(self.digest, str) or _HEX64.fullmatch(self.digest) is None:
            raise WireError("an adopt command's digest is 64 lowercase hex digits (sha256)")


def encode_command(command: Command, *, max_bytes: int = MAX_MESSAGE) -> bytes:
    """The bytes of ``command``; ``WireError`` if they exceed ``max_bytes``."""
    names = ADOPT_FIELDS if command.kind == "adopt" else COMMAND_FIELDS
    return _encode({name: getattr(command, name) for name in names}, COMMAND, max_bytes)


def decode_command(
    data: bytes,
    *,
    trial: str | None = None,
    max_bytes: int = MAX_MESSAGE,
    max_leaves: int = MAX_LEAVES,
    max_samples: int = MAX_SAMPLES,
) -> Command:
    """The command in ``data``, every field checked (an adopted state restored);
    ``WireError`` otherwise.  ``trial``: the trial it must belong to."""
    doc = _document(data, COMMAND, max_bytes)
    _fields(doc, ADOPT_FIELDS if doc.get("kind") == "adopt" else COMMAND_FIELDS, "a command")
    command = Command(**doc)
    if trial is not None and command.trial != trial:
        raise WireError(f"command of trial {command.trial!r} came where trial {trial!r} was asked")
    if command.state is None:
        return command
    learner = restore_state(command.state, Limits(max_leaves, max_samples))
    return replace(command, restored=learner)


# ---------------------------------------------------------------- acks

ACK_FIELDS = ("robot", "round", "ok", "reason", "episode", "version")
"""The fields of an ack's payload map."""


@dataclass(frozen=True)
class Ack:
    """A robot's reply to a command."""

    robot: str
    """The robot's id."""
    round: int
    """The round of the command answered."""
    ok: bool
    """Whether the robot did what it was told."""
    reason: str
    """Why not (or a note when it did; ``""`` for none)."""
    episode: int
    """Learning episodes the robot has finished."""
    version: int
    """The robot's learner version after the command (``Snapshot.version``)."""

    def __post_init__(self) -> None:
        _name(self.robot, "robot id")
        _int(self.round, "round")
        _bool(self.ok, "ok")
        _text(self.reason, "reason", MAX_REASON)
        _int(self.episode, "episode")
        _int(self.version, "version")


def encode_ack(ack: Ack, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``ack``."""
    return _encode({name: getattr(ack, name) for name in ACK_FIELDS}, ACK, max_bytes)


def decode_ack(data: bytes, *, robot: str | None = None, max_bytes: int = MAX_SMALL_MESSAGE) -> Ack:
    """The ack in ``data``, every field checked; ``robot``: who must have sent it."""
    doc = _document(data, ACK, max_bytes)
    _fields(doc, ACK_FIELDS, "an ack")
    ack = Ack(**doc)
    if robot is not None and ack.robot != robot:
        raise WireError(f"ack of robot {ack.robot!r} came where robot {robot!r} was asked")
    return ack


# ---------------------------------------------------------------- heartbeats

STATUS_FIELDS = (
    "robot",
    "trial",
    "learner",
    "criterion",
    "pid",
    "episode",
    "steps",
    "leaves",
    "round",
    "state",
    "version",
    "seq",
    "sent",
    "progress_at",
    "recent",
    "team",
)
"""The fields of a status's payload map."""


def _recent(value: Any) -> dict[str, float]:
    if not isinstance(value, dict) or not 1 <= len(value) <= MAX_RECENT:
        raise WireError(f"recent must be a map of 1 to {MAX_RECENT} figures")
    for name, figure in value.items():
        _text(name, "a recent figure's name", MAX_NAME)
        _float(figure, f"recent {name}", -math.inf)
    episodes = value.get("episodes")
    if episodes is None or not 0 <= episodes <= RECENT_EPISODES:
        raise WireError(f"recent episodes must be a number in 0..{RECENT_EPISODES}")
    return {name: float(figure) for name, figure in value.items()}


@dataclass(frozen=True)
class Status:
    """A robot's heartbeat, published on its status key."""

    robot: str
    """The robot's id."""
    trial: str
    """The trial's name."""
    learner: str
    """The learner's kind (``Snapshot.learner``)."""
    criterion: str | None
    """The learner's criterion (``Snapshot.criterion``)."""
    pid: int
    """The robot's process id."""
    episode: int
    """Learning episodes finished."""
    steps: int
    """Learning steps taken (actions), all episodes together."""
    leaves: int
    """The learner's size: leaves of all trees (states of a flat table)."""
    round: int
    """The round the robot is in or last answered (0 before any)."""
    state: str
    """What the robot is doing, one of ``ROBOT_STATES``."""
    version: int
    """The learner's version (``Snapshot.version``)."""
    seq: int
    """Heartbeat counter: 0, 1, 2, ... from the robot's start (a gap is a lost heartbeat)."""
    sent: float
    """Unix time the heartbeat was made."""
    progress_at: float | None
    """Unix time the last learning episode finished (None before the first)."""
    recent: dict[str, float]
    """Figures of the last ``RECENT_EPISODES`` episodes: ``episodes`` (how many there were,
    required) and, as the robot has them, means such as ``actions`` and ``reward``."""
    team: str | None = None
    """The team of the player the robot plays in a hosted game (None outside games): a
    coordinator restricted to a team (``--team``) takes only its robots into rounds."""

    def __post_init__(self) -> None:
        if self.team is not None:
            _name(self.team, "team")
        _name(self.robot, "robot id")
        _name(self.trial, "trial name")
        _criterion(_kind(self.learner), self.criterion)
        _int(self.pid, "pid", 1)
        for name in ("episode", "steps", "leaves", "round", "version", "seq"):
            _int(getattr(self, name), name)
        _text(self.state, "robot state", 16, ROBOT_STATES)
        _float(self.sent, "sent")
        if self.progress_at is not None:
            _float(self.progress_at, "progress_at")
        object.__setattr__(self, "recent", _recent(self.recent))


def encode_status(status: Status, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``status``."""
    doc = {name: getattr(status, name) for name in STATUS_FIELDS}
    return _encode(doc, STATUS, max_bytes)


def decode_status(
    data: bytes,
    *,
    robot: str | None = None,
    trial: str | None = None,
    max_bytes: int = MAX_SMALL_MESSAGE,
) -> Status:
    """The status in ``data``, every field checked; ``robot``, ``trial``: whose it must be."""
    doc = _document(data, STATUS, max_bytes)
    _fields(doc, STATUS_FIELDS, "a status")
    status = Status(**doc)
    for name, expected in (("robot", robot), ("trial", trial)):
        if expected is not None and getattr(status, name) != expected:
            raise WireError(
                f"status of {name} {getattr(status, name)!r} came where {name} {expected!r}"
                " was asked"
            )
    return status
