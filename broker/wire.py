"""The service's messages on the wire: tree snapshots, commands, acks and heartbeats.

Every message is one document of the codec (``agents.codec``): a versioned,
checksummed msgpack envelope around a msgpack map whose numpy arrays travel
as raw little-endian bytes.  Each kind of message is a codec *format* with
its own version and its own Zenoh encoding (``FORMATS``):

    Snapshot  swarmtree.tree     v1  a robot's learner and what it learned since the last round
    Command   swarmtree.command  v1  coordinator -> robot: pause, resume, adopt, stop
    Ack       swarmtree.ack      v1  robot -> coordinator: the reply to a command
    Status    swarmtree.status   v2  a robot's heartbeat (v2: the team it plays for)
    Turn      swarmtree.turn     v1  game host -> players: one step's observations
                                     (integers, or finite numbers: a sensor vector)
    Move      swarmtree.move     v1  player -> game host: its action for that step
                                     (an action's index, or a vector: wheel speeds)
    GameInfo  swarmtree.game     v1  game host -> anyone: the players, features, actions

docs/wire.md describes the bytes field by field for clients in other
languages (docs/wire_client.py is one that needs only zenoh, msgpack and
numpy).

Decoding trusts nothing.  A payload is refused with ``WireError`` (naming what
was wrong) unless its size is within the limit, its envelope, format, version
and checksum are right, it holds exactly the fields of its version with the
right types and ranges, its sender is the one expected (the key a reply came
on names the robot and the trial), and a learner state in it restores
(``agents.learners.restore``) to a learner of the announced kind, criterion,
features and actions within the leaf and sample limits.  Nothing else
escapes: not a ``KeyError``, not a ``TypeError``, not a ``MemoryError``.

Encoding refuses a message larger than the limit (``check_size``): Zenoh drops
a message over the receiver's ``max_message_size`` silently, so the sender
must know before it sends.

Snapshots are sent uncompressed, with compact arrays (``SNAPSHOT_COMPRESSION``;
decoders accept zlib too).  Measured on a 10,000-leaf U-Tree with full sample
blocks (3.6 million samples of 9 small-integer features; best of 3 on a busy
2-core machine):

    compression  compact   message   encode   decode (codec only)
    none         no        612 MB    3.5 s    2.2 s
    none         yes       159 MB    1.5 s    0.5 s   <- the wire
    zlib (1)     no         84 MB    6.0 s    3.2 s
    zlib (1)     yes        45 MB    1.9 s    1.1 s

and on a real 4,025-leaf tree (300 football episodes, 59,361 samples) 4.1 MB
in 10 ms / 6 ms uncompressed, 1.0 MB in 36 ms / 15 ms with zlib.  Without
zlib, encoding is 1.3 to 3.6 times faster and decoding 2.3 to 2.7 times, and
the payload the receiver holds is no larger than the message (its limit
bounds both).  The price is size: a tree with full sample blocks fits in
256 MiB up to about 16,000 leaves (beyond, the encoder refuses it; send
``samples=False`` or raise ``max_message_size``).  Restoring the learner
dominates decoding anyway (``decode_snapshot`` of the tree above: 5.5 s).
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import msgpack
import numpy as np
import zenoh
from numpy.typing import NDArray

from agents import codec
from agents.checkpoint import require, rng_from_state
from agents.ensemble import Ensemble
from agents.learners import KINDS, restore
from agents.loop import Learner
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.criteria import CRITERIA
from agents.utree.learner import UTree, UTreeConfig, check_block_map
from agents.utree.samples import check_arrays
from agents.utree.tree import Tree
from broker import keys
from broker.config import DEFAULT_MAX_MESSAGE_SIZE
from swarmtree.errors import CheckpointError, ConfigError, TreeError, WireError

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

SNAPSHOT_COMPRESSION = "none"
"""Snapshots travel uncompressed: faster to encode and decode (module docstring)."""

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

COMMAND_KINDS = ("pause", "resume", "adopt", "stop")
"""What a command tells a robot to do."""
ADOPT_MODES = ("class", "wss")
"""How an adopted learner was combined: CLASS merging or weighted strategy sharing."""
ROBOT_STATES = ("learning", "paused", "waiting", "adopting", "leaving")
"""What a robot is doing, as its heartbeat says."""
RECENT_EPISODES = 100
"""Episodes a heartbeat's ``recent`` figures are taken over."""

_HEX64 = re.compile(r"[0-9a-f]{64}")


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


def _criterion(kind: str, criterion: Any) -> str | None:
    """Check that ``criterion`` suits a learner of ``kind`` (None for a flat table)."""
    if kind == "sarsa":
        if criterion is not None:
            raise WireError(f"a sarsa learner has no criterion, not {_show(criterion)}")
        return None
    if not isinstance(criterion, str):
        raise WireError(f"a {kind} learner names its criterion, not {_show(criterion)}")
    parts = criterion.split("+")
    if (kind == "utree" and len(parts) != 1) or len(parts) > MAX_MEMBERS:
        raise WireError(f"criterion {_show(criterion)} does not suit a {kind} learner")
    for part in parts:
        if part not in CRITERIA:
            raise WireError(f"unknown criterion {_show(part)}; valid: {', '.join(CRITERIA)}")
    return criterion


def _kind(value: Any, what: str = "learner kind") -> str:
    if not isinstance(value, str) or value not in KINDS:
        raise WireError(f"{what} {_show(value)} is not one of {', '.join(KINDS)}")
    return value


def _fields(doc: Mapping[str, Any], names: Sequence[str], what: str) -> None:
    """Check that ``doc`` has exactly the fields ``names``."""
    missing = [name for name in names if name not in doc]
    if missing:
        raise WireError(f"{what} lacks {', '.join(missing)}")
    unknown = sorted(set(doc) - set(names))
    if unknown:
        raise WireError(f"{what} has unknown fields {_show(unknown)} (valid: {', '.join(names)})")


def _document(data: Any, fmt: Format, max_bytes: int) -> dict[str, Any]:
    if not isinstance(data, bytes | bytearray | memoryview):
        raise WireError(f"a message is bytes, not {type(data).__name__}")
    check_size(data, max_bytes, fmt.name)
    return codec.decode(
        bytes(data), format=fmt.name, version=fmt.version, error=WireError, max_payload=max_bytes
    )


def _encode(doc: dict[str, Any], fmt: Format, max_bytes: int, compression: str = "none") -> bytes:
    data = codec.encode(
        doc,
        format=fmt.name,
        version=fmt.version,
        compression=compression,
        compact=True,
        error=WireError,
    )
    check_size(data, max_bytes, fmt.name)
    return data


# ---------------------------------------------------------------- learner states


@dataclass(frozen=True)
class Limits:
    """How large a learner received over the wire may be."""

    leaves: int = MAX_LEAVES
    """Most leaves (states of a flat table), all trees together."""
    samples: int = MAX_SAMPLES
    """Most stored samples, all trees together."""


def _rows(value: Any) -> int:
    return int(value.shape[0]) if isinstance(value, np.ndarray) and value.ndim else 0


def _bound_tree(state: Mapping[str, Any]) -> tuple[int, int]:
    """Check what a tree state makes a restore allocate; return its (nodes, samples)."""
    for key, most in (("n_features", MAX_FEATURES), ("n_actions", MAX_ACTIONS)):
        if isinstance(state.get(key), int) and state[key] > most:
            raise WireError(f"a tree of {state[key]:,} {key[2:]} is larger than {most:,}")
    config = state.get("config")
    capacity = config.get("capacity") if isinstance(config, dict) else None
    if isinstance(capacity, int) and capacity > MAX_CAPACITY:
        raise WireError(f"sample capacity {capacity:,} per leaf is larger than {MAX_CAPACITY:,}")
    tree, store = state.get("tree"), state.get("store")
    nodes = _rows(tree.get("feature")) if isinstance(tree, dict) else 0
    if not isinstance(store, dict):
        return nodes, 0
    if nodes and _rows(store.get("fill")) > (nodes + 1) // 2 + 1:
        raise WireError("a tree has more sample blocks than leaves")
    return nodes, _rows(store.get("obs"))


def _bound(state: Mapping[str, Any], limits: Limits) -> None:
    """Refuse, before restoring it, a state whose sizes exceed ``limits``: restoring
    allocates by the sizes a state declares."""
    kind = state.get("kind")
    if kind == "sarsa":
        n_actions = state.get("n_actions")
        if isinstance(n_actions, int) and n_actions > MAX_ACTIONS:
            raise WireError(f"a table of {n_actions:,} actions is larger than {MAX_ACTIONS:,}")
        if _rows(state.get("keys")) > limits.leaves:
            raise WireError(f"a table of more than {limits.leaves:,} states")
        return
    members = state.get("members") if kind == "ensemble" else [state]
    if not isinstance(members, list) or len(members) > MAX_MEMBERS:
        raise WireError(f"an ensemble has a list of at most {MAX_MEMBERS} members")
    nodes = samples = 0
    for member in members:
        if isinstance(member, dict):
            more_nodes, more_samples = _bound_tree(member)
            nodes, samples = nodes + more_nodes, samples + more_samples
    if (nodes + len(members)) // 2 > limits.leaves:
        raise WireError(f"trees of more than {limits.leaves:,} leaves")
    if samples > limits.samples:
        raise WireError(f"trees holding {samples:,} samples, more than {limits.samples:,}")


def state_size(state: Mapping[str, Any]) -> int:
    """The size of the learner ``state`` holds (as ``Learner.size``), read off its arrays.

    Examples
    --------
    >>> from agents.learners import build
    >>> state_size(build("utree", 2, 3, np.random.default_rng(0)).state())
    1
    """
    if state.get("kind") == "sarsa":
        return _rows(state.get("keys"))
    members = state.get("members") if state.get("kind") == "ensemble" else [state]
    trees = [m.get("tree") for m in members or [] if isinstance(m, dict)]
    return sum((_rows(t.get("feature")) + 1) // 2 for t in trees if isinstance(t, dict))


def samples_held(learner: Learner) -> int:
    """Samples stored in all the learner's trees (0 for a flat table)."""
    return sum(int(t.store.fill[: t.store.n_blocks].sum()) for t in learner.members)


def criterion_of(learner: Learner) -> str | None:
    """The learner's criterion: None for a flat table, the members' joined by ``+``.

    Examples
    --------
    >>> from agents.learners import build
    >>> from agents.utree.learner import UTreeConfig
    >>> rng = np.random.default_rng(0)
    >>> members = [UTreeConfig(criterion="sands"), UTreeConfig(criterion="smgr")]
    >>> criterion_of(build("ensemble", 2, 3, rng, members=members))
    'sands+smgr'
    """
    return "+".join(t.config.criterion for t in learner.members) or None


def learner_shape(learner: Learner) -> tuple[int | None, int]:
    """``(features, actions)`` of a learner; features None for a table with no states."""
    if isinstance(learner, UTree | Ensemble):
        tree = learner.members[0]
        return tree.n_features, tree.n_actions
    if isinstance(learner, Sarsa):
        keys_ = learner.table.keys()
        return (len(keys_[0]) if keys_ else None), learner.n_actions  # type: ignore[arg-type]
    raise WireError(f"a learner of class {type(learner).__name__} is not one of the service's")


def tree_depth(parent: NDArray[np.integer[Any]]) -> int:
    """The longest root-to-leaf path of a valid tree (root 0) from its parent links.

    By pointer doubling: each pass adds the distance to a node's current ancestor and
    jumps to that ancestor's, so ``log2(depth) + 1`` passes over the nodes suffice
    (``Tree.depth`` walks the nodes one by one).

    Examples
    --------
    >>> tree_depth(np.array([-1])), tree_depth(np.array([-1, 0, 0, 1, 1, 3, 3]))
    (0, 3)
    """
    up = np.asarray(parent, dtype=np.int64).copy()
    dist = (up >= 0).astype(np.int64)
    climbing = np.flatnonzero(up > 0)
    while climbing.size:
        above = up[climbing]
        dist[climbing] += dist[above]
        up[climbing] = up[above]
        climbing = climbing[up[climbing] > 0]
    return int(dist.max())


def check_trees(trees: Sequence[Tree]) -> None:
    """Refuse trees deeper than ``MAX_TREE_DEPTH`` or with a visit count over
    ``MAX_VISITS`` (``WireError``): valid trees, but hostile ones."""
    for tree in trees:
        n = tree.n_nodes
        most = int(tree.visits[:n].max(initial=0))
        if most > MAX_VISITS:
            raise WireError(f"a visit count of {most:,} is larger than {MAX_VISITS:,}")
        depth = tree_depth(tree.parent[:n])
        if depth > MAX_TREE_DEPTH:
            raise WireError(f"a tree {depth:,} levels deep is deeper than {MAX_TREE_DEPTH:,}")


def restore_state(state: Any, limits: Limits = Limits()) -> Learner:
    """The learner of a state received over the wire; ``WireError`` for anything invalid.

    Sizes are checked against ``limits`` before restoring (which allocates by
    them) and again after it.
    """
    if not isinstance(state, dict):
        raise WireError("a learner state must be a map")
    _kind(state.get("kind"))
    _bound(state, limits)
    try:
        learner = restore(state)
    except CheckpointError as error:
        raise WireError(f"invalid learner state: {error}") from None
    except MemoryError:
        # Sizes within the limits can still ask more than this host has (a deep ensemble).
        raise WireError("restoring the learner needs more memory than this process has") from None
    if learner.size > limits.leaves:
        raise WireError(f"a learner of {learner.size:,} {learner.size_name}, more than allowed")
    if samples_held(learner) > limits.samples:
        raise WireError(f"a learner holding more than {limits.samples:,} samples")
    check_trees([member.tree for member in learner.members])
    return learner


def _empty_store(store: Mapping[str, Any]) -> dict[str, Any]:
    """A sample store's arrays holding no sample: empty rows, zero counts, the same blocks."""
    emptied = {name: array[:0].copy() for name, array in store.items()}
    emptied["fill"] = np.zeros_like(store["fill"])
    emptied["added"] = np.zeros_like(store["added"])
    emptied["free"] = store["free"].copy()
    return emptied


def without_samples(state: Mapping[str, Any]) -> dict[str, Any]:
    """A learner state with its trees' sample stores emptied (the blocks kept, empty).

    What remains restores (``agents.learners.restore``) to the same trees with
    no samples: enough to act and to show, not to split or to be merged by
    CLASS (which pools the samples).  The input is not changed.

    Examples
    --------
    >>> from agents.learners import build
    >>> tree = build("utree", 2, 3, np.random.default_rng(0))
    >>> tree.store.add(0, (1.0, 2.0), 0, 0.5, (1.0, 3.0), False, 0, np.random.default_rng(1))
    >>> empty = without_samples(tree.state())
    >>> empty["store"]["obs"].shape, int(empty["store"]["fill"].sum()), restore(empty).size
    ((0, 2), 0, 1)
    """
    kind = state.get("kind")
    if kind == "utree":
        return {**state, "store": _empty_store(state["store"])}
    if kind == "ensemble":
        return {**state, "members": [without_samples(m) for m in state["members"]]}
    return dict(state)


def digest_of(state: Mapping[str, Any]) -> str:
    """The hex sha256 of a learner state: of its msgpack as the codec packs it (plain
    arrays, no compression); the ``digest`` of an adopt command.

    Examples
    --------
    >>> digest_of({"kind": "demo", "q": np.zeros(2)})[:12]
    '8fa31fb622c4'
    """
    packed: bytes = msgpack.packb(codec.pack_value(dict(state), WireError), use_bin_type=True)
    return hashlib.sha256(packed).hexdigest()


# ---------------------------------------------------------------- snapshots

SNAPSHOT_FIELDS = (
    "robot",
    "trial",
    "learner",
    "criterion",
    "episode",
    "version",
    "round",
    "sent",
    "feature_names",
    "action_names",
    "expertness",
    "run",
    "state",
)
"""The fields of a snapshot's payload map, all required."""
MAX_RUN_FIELDS = 64
"""Most entries in a snapshot's ``run`` map."""


@dataclass(frozen=True)
class Snapshot:
    """A robot's learner as it serves it on its tree key, with what it learned since the
    last round.  Construction checks every field but ``state``; ``decode_snapshot``
    checks that too.  Equality compares the fields other than ``state``."""

    robot: str
    """The robot's id (``broker.keys`` rules)."""
    trial: str
    """The trial's name (``broker.keys`` rules)."""
    learner: str
    """The learner's kind, a key of ``agents.learners.KINDS``."""
    criterion: str | None
    """The splitting criterion (``criterion_of``): None for sarsa, an ensemble's members'
    joined by ``+``."""
    episode: int
    """Learning episodes the robot has finished."""
    version: int
    """Increases with every change of the robot's learner (an episode, an adoption)."""
    round: int
    """The round this snapshot answers (0 outside rounds)."""
    sent: float
    """Unix time the snapshot was made."""
    feature_names: tuple[str, ...]
    """The task's observation features, in order."""
    action_names: tuple[str, ...]
    """The task's actions, in order."""
    expertness: tuple[float, ...]
    """Sums of the rewards since the last round: normal, absolute, positive, negative
    (``agents.sharing.HISTORY_COLUMNS``); the last three are >= 0."""
    state: dict[str, Any] = field(repr=False, compare=False)
    """The learner's ``state()``."""
    restored: Learner | None = field(default=None, repr=False, compare=False)
    """The learner rebuilt from ``state`` by ``decode_snapshot`` (None on one built to send);
    it shares no array with ``state``."""
    run: dict[str, Any] = field(default_factory=dict, compare=False)
    """The robot's run configuration (``lab.config.RunConfig.to_dict``: task, opponents,
    learner settings, seed), so a fetched tree can be saved as a run checkpoint; a map
    of at most ``MAX_RUN_FIELDS`` plain values, ``{}`` when the robot does not say."""

    def __post_init__(self) -> None:
        _name(self.robot, "robot id")
        _name(self.trial, "trial name")
        _criterion(_kind(self.learner), self.criterion)
        if not isinstance(self.run, dict) or len(self.run) > MAX_RUN_FIELDS:
            raise WireError(f"run must be a map of at most {MAX_RUN_FIELDS} settings")
        _plain(self.run, "run")
        for name in ("episode", "version", "round"):
            _int(getattr(self, name), name)
        _float(self.sent, "sent")
        object.__setattr__(
            self, "feature_names", _names(self.feature_names, "feature names", MAX_FEATURES)
        )
        object.__setattr__(
            self, "action_names", _names(self.action_names, "action names", MAX_ACTIONS)
        )
        object.__setattr__(self, "expertness", _expertness(self.expertness))
        if not isinstance(self.state, dict) or self.state.get("kind") != self.learner:
            raise WireError(f"the state is not that of a {self.learner} learner")

    @property
    def state_size(self) -> int:
        """The learner's size: leaves of all its trees, or states of a flat table."""
        if self.restored is not None:
            return self.restored.size
        return state_size(self.state)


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


def _expertness(value: Any) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != 4:
        raise WireError("expertness must be 4 numbers: normal, absolute, positive, negative")
    return (
        _float(value[0], "normal expertness", -math.inf),
        _float(value[1], "absolute expertness"),
        _float(value[2], "positive expertness"),
        _float(value[3], "negative expertness"),
    )


def snapshot_of(
    learner: Learner,
    *,
    robot: str,
    trial: str,
    episode: int,
    version: int,
    round: int,
    sent: float,
    feature_names: Sequence[str],
    action_names: Sequence[str],
    expertness: Sequence[float],
    run: dict[str, Any] | None = None,
    samples: bool = True,
) -> Snapshot:
    """The snapshot of ``learner`` (its kind and criterion read from it); without
    ``samples`` the trees' stores are left empty, as ``without_samples`` would leave
    them, without copying the samples first."""
    state = learner.state(samples)
    return Snapshot(
        robot=robot,
        trial=trial,
        learner=str(state["kind"]),
        criterion=criterion_of(learner),
        episode=episode,
        version=version,
        round=round,
        sent=sent,
        feature_names=tuple(feature_names),
        action_names=tuple(action_names),
        expertness=tuple(expertness),
        state=state,
        run=dict(run or {}),
    )


def encode_snapshot(
    snapshot: Snapshot, *, samples: bool = True, max_bytes: int = MAX_MESSAGE
) -> bytes:
    """The bytes of ``snapshot``; ``WireError`` naming the size if they exceed ``max_bytes``.

    Parameters
    ----------
    snapshot
        What to send.
    samples
        Send the trees' stored samples (a coordinator merging trees needs them);
        False empties the stores (``without_samples``): a user's ``tree get``.
    max_bytes
        The receiver's ``max_message_size``: a larger message would be dropped
        silently, so it is refused here, before anything is sent.
    """
    doc = {name: getattr(snapshot, name) for name in SNAPSHOT_FIELDS}
    doc["feature_names"] = list(snapshot.feature_names)
    doc["action_names"] = list(snapshot.action_names)
    doc["expertness"] = list(snapshot.expertness)
    if not samples:
        doc["state"] = without_samples(snapshot.state)
    return _encode(doc, SNAPSHOT, max_bytes, SNAPSHOT_COMPRESSION)


def decode_snapshot(
    data: bytes,
    *,
    robot: str | None = None,
    trial: str | None = None,
    max_bytes: int = MAX_MESSAGE,
    max_leaves: int = MAX_LEAVES,
    max_samples: int = MAX_SAMPLES,
) -> Snapshot:
    """The snapshot in ``data``, every field checked and its learner restored.

    Parameters
    ----------
    data
        The payload as received.
    robot, trial
        Whom the snapshot must come from (the robot and trial of the key the
        reply came on); None accepts any.
    max_bytes, max_leaves, max_samples
        Limits on the payload's size and on the learner's leaves and samples.

    Raises
    ------
    WireError
        For anything that is not a valid snapshot, naming what was wrong.
    """
    snapshot = _snapshot_fields(data, robot, trial, max_bytes)
    learner = restore_state(snapshot.state, Limits(max_leaves, max_samples))
    _check_learner(learner, snapshot)
    return replace(snapshot, restored=learner)


def _snapshot_fields(data: bytes, robot: str | None, trial: str | None, max_bytes: int) -> Snapshot:
    """The snapshot in ``data`` with every field but ``state`` checked, and its sender."""
    doc = _document(data, SNAPSHOT, max_bytes)
    _fields(doc, SNAPSHOT_FIELDS, "a snapshot")
    snapshot = Snapshot(**doc)
    for name, expected in (("robot", robot), ("trial", trial)):
        if expected is not None and getattr(snapshot, name) != expected:
            raise WireError(
                f"snapshot of {name} {getattr(snapshot, name)!r} came where {name} {expected!r}"
                " was asked"
            )
    return snapshot


def decode_tree(
    data: bytes,
    *,
    robot: str | None = None,
    trial: str | None = None,
    max_bytes: int = MAX_MESSAGE,
    max_leaves: int = MAX_LEAVES,
) -> tuple[Snapshot, list[Tree]]:
    """The snapshot in ``data`` and its learner's trees, checked as ``decode_snapshot``
    checks them, without restoring the learner: what ``swarmtree tree get`` needs.

    A snapshot sent without samples (``samples=0``, ``encode_snapshot(samples=False)``)
    carries empty sample stores; rebuilding the learner would still allocate
    ``capacity`` rows for every leaf's block and index them.  Here every codec,
    field, sender and size check of ``decode_snapshot`` runs, and every check of
    the learner state that ``agents.learners.restore`` makes (configuration,
    generator, ``Tree.from_arrays`` on each tree's arrays, the store's arrays with
    ``agents.utree.samples.check_arrays``, the leaf-to-block map, the marked
    leaves, the counters), in the same order and with the same messages; but no
    sample store is built.  A state that holds samples is refused: decode it with
    ``decode_snapshot``.

    Parameters
    ----------
    data
        The payload as received.
    robot, trial
        Whom the snapshot must come from; None accepts any.
    max_bytes, max_leaves
        Limits on the payload's size and on the learner's leaves.

    Returns
    -------
    snapshot, trees
        The snapshot (``restored`` is None, except for a flat SARSA table, which is
        restored: it has no tree) and its trees, one per member (none for a table).

    Raises
    ------
    WireError
        For anything ``decode_snapshot`` would refuse, and for a state holding samples.
    """
    snapshot = _snapshot_fields(data, robot, trial, max_bytes)
    state = snapshot.state
    if state.get("kind") == "sarsa":
        table = restore_state(state, Limits(max_leaves, MAX_SAMPLES))
        _check_learner(table, snapshot)
        return replace(snapshot, restored=table), []
    _kind(state.get("kind"))
    _bound(state, Limits(max_leaves, MAX_SAMPLES))
    try:
        members = _trees_of_state(state)
    except CheckpointError as error:
        raise WireError(f"invalid learner state: {error}") from None
    trees = [tree for tree, _, _ in members]
    leaves = sum(t.n_leaves for t in trees)
    if leaves > max_leaves:
        raise WireError(f"a learner of {leaves:,} leaves, more than allowed")
    check_trees(trees)
    criterion = "+".join(config.criterion for _, config, _ in members)
    _check_shape(criterion, (trees[0].n_features, trees[0].n_actions), snapshot)
    # Last, so that a state decode_snapshot refuses is refused here for the same reason
    # (but for its samples' next leaves, which are not looked at).
    held = sum(n for _, _, n in members)
    if held:
        raise WireError(
            f"the learner holds {held:,} samples: decode_tree reads snapshots sent without "
            "samples (samples=0); decode this one with decode_snapshot"
        )
    return snapshot, trees


Member = tuple[Tree, UTreeConfig, int]
"""A tree checked by ``_tree_of_state``, its configuration and the samples its store holds."""


def _trees_of_state(state: dict[str, Any]) -> list[Member]:
    """The trees of a U-Tree or ensemble state, checked in the order of
    ``UTree.from_state`` and ``Ensemble.from_state``; ``CheckpointError``."""
    if state.get("kind") == "utree":
        return [_tree_of_state(state)]
    members = require(state, "members", list)
    if not members or not all(isinstance(m, dict) for m in members):
        raise CheckpointError("an ensemble checkpoint needs a list of member states")
    checked = [_tree_of_state(m) for m in members]
    if len({(t.n_features, t.n_actions) for t, _, _ in checked}) != 1:
        raise CheckpointError("ensemble members disagree on features or actions")
    rng_from_state(require(state, "rng", dict))
    return checked


def _tree_of_state(state: dict[str, Any]) -> Member:
    """One U-Tree state's tree, with every check of ``UTree.from_state`` (same order,
    same messages) but the range of the samples' next leaves; its sample store's
    arrays are checked (``check_arrays``), the store is not built."""
    try:
        config = UTreeConfig.from_dict(require(state, "config", dict))
        SarsaConfig(**require(state, "sarsa", dict))
    except (TypeError, ConfigError) as error:
        raise CheckpointError(f"invalid U-Tree configuration ({error})") from None
    n_features = require(state, "n_features", int)
    n_actions = require(state, "n_actions", int)
    if n_features < 1 or n_actions < 1:
        raise CheckpointError("a U-Tree needs at least one feature and one action")
    rng_from_state(require(state, "rng", dict))
    unbiased = config.spec.unbiased
    if config.capacity % n_actions and unbiased:  # what UTree's constructor refuses
        raise CheckpointError(
            f"invalid U-Tree configuration (capacity {config.capacity} must divide evenly over "
            f"{n_actions} actions for the unbiased store of {config.spec.name})"
        )
    arrays = (require(state, "tree", dict), require(state, "store", dict))
    if not all(isinstance(a, np.ndarray) for part in arrays for a in part.values()):
        raise CheckpointError("tree and sample fields must be arrays")
    per_segment = config.capacity // (n_actions if unbiased else 1)
    try:
        tree = Tree.from_arrays(n_features, n_actions, arrays[0])
        fill = check_arrays(arrays[1], n_features, n_actions, unbiased, per_segment)
    except (TreeError, ValueError, KeyError) as error:
        raise CheckpointError(f"invalid U-Tree arrays ({error})") from None
    free = set(np.asarray(arrays[1]["free"], dtype=np.int64).tolist())
    check_block_map(state, tree, len(fill), free)
    if "vmax" in state:
        vmax = require(state, "vmax", np.ndarray)
        if vmax.shape != (tree.n_nodes,) or vmax.dtype.kind != "f":
            raise CheckpointError("examined values must be one number per node")
    require(state, "epsilon", (float, int))
    require(state, "episodes", int)
    require(state, "splits", int)
    return tree, config, int(fill.sum())


def _check_learner(learner: Learner, snapshot: Snapshot) -> None:
    _check_shape(criterion_of(learner), learner_shape(learner), snapshot)


def _check_shape(criterion: str | None, shape: tuple[int | None, int], snapshot: Snapshot) -> None:
    """Refuse a learner whose criterion, features or actions are not the snapshot's."""
    if criterion != snapshot.criterion:
        raise WireError(
            f"the snapshot names criterion {snapshot.criterion!r}, its learner has {criterion!r}"
        )
    features, actions = shape
    if features not in (None, len(snapshot.feature_names)):
        raise WireError(
            f"the learner has {features} features, the snapshot names {len(snapshot.feature_names)}"
        )
    if actions != len(snapshot.action_names):
        raise WireError(
            f"the learner has {actions} actions, the snapshot names {len(snapshot.action_names)}"
        )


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
MAX_RECENT = 32
"""Most entries in a status's ``recent`` map."""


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


# ---------------------------------------------------------------- hosted games

MAX_PLAYERS = 64
"""Most players a turn or a game description may hold."""
MAX_VALUE = 1e9
"""Largest magnitude of a number of a float observation or of a move's vector (the
society's readings lie in [-1, 3], its wheel speeds in [-40, 40] mm/s)."""
MAX_VECTOR = 64
"""Most entries of a move's vector (the society's: 2 wheel speeds)."""
ENDS = ("", "terminated", "truncated")
"""How a player's turn ends its episode: not at all, by the game's end, by its limit."""


@dataclass(frozen=True)
class PlayerTurn:
    """One player's part of a turn: what its last action led to."""

    obs: tuple[int, ...] | tuple[float, ...]
    """Its observation now: integers (football's features) or finite numbers within
    ``MAX_VALUE`` (the society's sensor readings), all of one kind."""
    reward: float
    """Its reward since its last move was applied (0 on an episode's first turn)."""
    end: str
    """``""`` (the episode goes on: reply with a move), ``"terminated"`` or ``"truncated"``
    (the episode is over; the reply is only an acknowledgement)."""

    def __post_init__(self) -> None:
        obs = self.obs
        if not isinstance(obs, list | tuple) or not 1 <= len(obs) <= MAX_FEATURES:
            raise WireError(f"an observation must be a list of 1 to {MAX_FEATURES} values")
        if type(obs[0]) is float:
            for value in obs:
                if type(value) is not float or not abs(value) <= MAX_VALUE:
                    raise WireError(
                        "an observation holds integers or finite numbers within "
                        f"{MAX_VALUE:g}, all of one kind, not {_show(value)}"
                    )
        else:
            for value in obs:
                if type(value) is not int or not -MAX_INT <= value <= MAX_INT:
                    raise WireError(
                        f"an observation holds integers or finite numbers, all of one kind, "
                        f"not {_show(value)}"
                    )
        object.__setattr__(self, "obs", tuple(obs))
        _float(self.reward, "reward", -math.inf)
        _text(self.end, "end", 16, ENDS)


TURN_FIELDS = ("trial", "episode", "step", "over", "goal", "players", "obs", "reward", "end")
"""The fields of a turn's payload map."""
READINGS_FIELDS = tuple("readings" if name == "obs" else name for name in TURN_FIELDS)
"""The fields of a turn whose observations are numbers: ``readings`` (float64) in
place of ``obs`` (int64), so that a decoder of integer turns refuses it by name."""


@dataclass(frozen=True)
class Turn:
    """The game host's query of one step: every learning player's observation."""

    trial: str
    """The trial (the game) it belongs to."""
    episode: int
    """The host's episode, from 1."""
    step: int
    """The step within the episode, from 0 (the first observation)."""
    over: bool
    """The host has played its last episode: there will be no further turn."""
    goal: str
    """For whom the step's goal counted (a team's name), ``""`` for none."""
    players: dict[str, PlayerTurn]
    """The learning players' turns by player name."""

    def __post_init__(self) -> None:
        _name(self.trial, "trial name")
        _int(self.episode, "episode")
        _int(self.step, "step")
        _bool(self.over, "over")
        if self.goal:
            _name(self.goal, "goal")
        if not isinstance(self.players, dict) or len(self.players) > MAX_PLAYERS:
            raise WireError(f"players must be a map of at most {MAX_PLAYERS} players")
        for name in self.players:
            _name(name, "player")


def encode_turn(turn: Turn, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``turn``: the players' observations as one int64 array (a row per
    player, so every player's observation must have the same length), their rewards as
    one float64 array; ten times fewer values to check on decoding than nested lists.
    Observations of numbers (``float``) travel as one float64 array, ``readings``, in
    place of ``obs``."""
    parts = list(turn.players.values())
    lengths = {len(p.obs) for p in parts}
    if len(lengths) > 1:
        raise WireError(f"a turn's observations must have one length, not {sorted(lengths)}")
    width = lengths.pop() if lengths else 0
    kinds = {type(p.obs[0]) for p in parts}
    if len(kinds) > 1:
        raise WireError("a turn's observations must all be integers or all be numbers")
    readings = kinds == {float}
    doc = {
        "trial": turn.trial,
        "episode": turn.episode,
        "step": turn.step,
        "over": turn.over,
        "goal": turn.goal,
        "players": list(turn.players),
        "readings" if readings else "obs": np.array(
            [p.obs for p in parts], dtype=np.float64 if readings else np.int64
        ).reshape(len(parts), width),
        "reward": np.array([p.reward for p in parts], dtype=np.float64),
        "end": [p.end for p in parts],
    }
    return _encode(doc, TURN, max_bytes)


def decode_turn(
    data: bytes, *, trial: str | None = None, max_bytes: int = MAX_SMALL_MESSAGE
) -> Turn:
    """The turn in ``data``, every field checked; ``trial``: whose it must be."""
    doc = _document(data, TURN, max_bytes)
    field_ = "readings" if "readings" in doc else "obs"
    _fields(doc, READINGS_FIELDS if field_ == "readings" else TURN_FIELDS, "a turn")
    names, obs, reward, end = doc["players"], doc[field_], doc["reward"], doc["end"]
    if not isinstance(names, list) or len(names) > MAX_PLAYERS:
        raise WireError(f"players must be a list of at most {MAX_PLAYERS} names")
    n = len(names)
    dtype = np.float64 if field_ == "readings" else np.int64
    if (
        not isinstance(obs, np.ndarray)
        or obs.dtype != dtype
        or obs.ndim != 2
        or obs.shape[0] != n
        or not (obs.shape[1] >= 1 or n == 0)
        or obs.shape[1] > MAX_FEATURES
    ):
        raise WireError(
            f"{field_} must be an {np.dtype(dtype).name} array of one row of 1 to "
            f"{MAX_FEATURES} values per player"
        )
    if field_ == "readings" and not bool(np.all(np.abs(obs) <= MAX_VALUE)):
        raise WireError(f"readings must be finite numbers within {MAX_VALUE:g}")
    if not isinstance(reward, np.ndarray) or reward.dtype != np.float64 or reward.shape != (n,):
        raise WireError("reward must be a float64 array of one value per player")
    if not isinstance(end, list) or len(end) != n:
        raise WireError("end must be a list of one entry per player")
    if len(set(names)) != n:
        raise WireError("players must be distinct")
    rows = obs.tolist()
    players = {
        name: PlayerTurn(obs=tuple(row), reward=float(r), end=e)
        for name, row, r, e in zip(names, rows, reward.tolist(), end, strict=True)
    }
    turn = Turn(
        **{k: doc[k] for k in ("trial", "episode", "step", "over", "goal")}, players=players
    )
    if trial is not None and turn.trial != trial:
        raise WireError(f"turn of trial {turn.trial!r} came where trial {trial!r} was asked")
    return turn


MOVE_FIELDS = ("robot", "player", "episode", "step", "action", "hold")
"""The fields of a move's payload map (and ``vector``, when the move has one)."""


@dataclass(frozen=True)
class Move:
    """A playing robot's reply to a turn."""

    robot: str
    """The robot's id."""
    player: str
    """The player it plays."""
    episode: int
    """The turn's episode."""
    step: int
    """The turn's step."""
    action: int
    """Its action, or -1 for none (an acknowledgement of a last turn, or a hold, or a
    move whose action is its ``vector``)."""
    hold: bool
    """The robot is in a round (waiting for its result): hold the game for it."""
    vector: tuple[float, ...] = ()
    """A continuous action (the society's left and right wheel speeds in mm/s): 1 to
    ``MAX_VECTOR`` finite numbers within ``MAX_VALUE``, with ``action`` -1 and no hold;
    ``()`` for none (the field is then absent on the wire: a move without a vector has
    the bytes it had before vectors existed).  Its length and range are the game's to
    check (``GameInfo.settings``)."""

    def __post_init__(self) -> None:
        _name(self.robot, "robot id")
        _name(self.player, "player")
        _int(self.episode, "episode")
        _int(self.step, "step")
        _int(self.action, "action", -1, MAX_ACTIONS - 1)
        _bool(self.hold, "hold")
        vector = self.vector
        if not isinstance(vector, list | tuple) or len(vector) > MAX_VECTOR:
            raise WireError(f"vector must be a list of at most {MAX_VECTOR} numbers")
        for value in vector:
            if type(value) not in (int, float) or not abs(value) <= MAX_VALUE:
                raise WireError(
                    f"vector must hold finite numbers within {MAX_VALUE:g}, not {_show(value)}"
                )
        if vector and (self.action != -1 or self.hold):
            raise WireError("a move with a vector has action -1 and no hold")
        object.__setattr__(self, "vector", tuple(float(v) for v in vector))


def encode_move(move: Move, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``move`` (its vector, if any, as a float64 array)."""
    doc: dict[str, Any] = {name: getattr(move, name) for name in MOVE_FIELDS}
    if move.vector:
        doc["vector"] = np.array(move.vector, dtype=np.float64)
    return _encode(doc, MOVE, max_bytes)


def decode_move(
    data: bytes, *, robot: str | None = None, max_bytes: int = MAX_SMALL_MESSAGE
) -> Move:
    """The move in ``data``, every field checked; ``robot``: who must have sent it."""
    doc = _document(data, MOVE, max_bytes)
    _fields(doc, (*MOVE_FIELDS, "vector") if "vector" in doc else MOVE_FIELDS, "a move")
    vector = doc.pop("vector", None)
    if vector is not None:
        if (
            not isinstance(vector, np.ndarray)
            or vector.dtype != np.float64
            or vector.ndim != 1
            or not 1 <= vector.size <= MAX_VECTOR
        ):
            raise WireError(f"vector must be a float64 array of 1 to {MAX_VECTOR} numbers")
        doc["vector"] = tuple(vector.tolist())
    move = Move(**doc)
    if robot is not None and move.robot != robot:
        raise WireError(f"move of robot {move.robot!r} came where robot {robot!r} was asked")
    return move


GAME_FIELDS = ("trial", "env", "players", "teams", "features", "actions", "settings")
"""The fields of a game description's payload map."""


@dataclass(frozen=True)
class GameInfo:
    """What a game host hosts: the learning players, their features, the actions."""

    trial: str
    """The trial (the game)."""
    env: str
    """The environment's id (``swarmtree/football-v1``)."""
    players: tuple[str, ...]
    """The learning players, in the env's order."""
    teams: dict[str, str]
    """Each learning player's team."""
    features: dict[str, tuple[str, ...]]
    """Each learning player's observation feature names."""
    actions: tuple[str, ...]
    """The action names (the same for every player)."""
    settings: dict[str, Any]
    """The env's arguments, as plain values (for the record)."""

    def __post_init__(self) -> None:
        _name(self.trial, "trial name")
        _text(self.env, "env", MAX_NAME)
        players = _names(self.players, "players", MAX_PLAYERS)
        for name in players:
            _name(name, "player")
        object.__setattr__(self, "players", players)
        for what, mapping in (("teams", self.teams), ("features", self.features)):
            if not isinstance(mapping, dict) or set(mapping) != set(players):
                raise WireError(f"{what} must map every player")
        for team in self.teams.values():
            _name(team, "team")
        object.__setattr__(
            self,
            "features",
            {p: _names(f, f"features of {p}", MAX_FEATURES) for p, f in self.features.items()},
        )
        object.__setattr__(self, "actions", _names(self.actions, "actions", MAX_ACTIONS))
        _plain(self.settings, "settings")


def encode_game(info: GameInfo, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``info``."""
    doc = {name: getattr(info, name) for name in GAME_FIELDS}
    doc["players"] = list(info.players)
    doc["actions"] = list(info.actions)
    doc["features"] = {p: list(f) for p, f in info.features.items()}
    return _encode(doc, GAME, max_bytes)


def decode_game(
    data: bytes, *, trial: str | None = None, max_bytes: int = MAX_SMALL_MESSAGE
) -> GameInfo:
    """The game description in ``data``, every field checked."""
    doc = _document(data, GAME, max_bytes)
    _fields(doc, GAME_FIELDS, "a game description")
    info = GameInfo(**doc)
    if trial is not None and info.trial != trial:
        raise WireError(f"game of trial {info.trial!r} came where trial {trial!r} was asked")
    return info
