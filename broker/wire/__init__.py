"""The service's messages on the wire: tree snapshots, commands, acks, heartbeats and games.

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

The package holds one module per concern; callers import the package
(``from broker import wire``), which re-exports every public name:

    envelope   Format and the formats' encodings, every size and field limit,
               the checks of a payload's size, a sample's encoding, one field
    learners   learner states: kinds, criteria, limits, restoring, digests; and
               the codec every message's document goes through (the only
               module here that imports ``agents``)
    snapshots  Snapshot: a robot's learner on its tree key (and why it travels
               uncompressed)
    control    Command, Ack, Status: the coordinator's control of robots
    game       Turn (PlayerTurn), Move, GameInfo: a hosted game

Each imports only the ones above it (envelope <- learners <- snapshots,
control, game).
"""

from broker.wire.control import (
    ACK_FIELDS,
    ADOPT_FIELDS,
    ADOPT_MODES,
    COMMAND_FIELDS,
    COMMAND_KINDS,
    RECENT_EPISODES,
    ROBOT_STATES,
    STATUS_FIELDS,
    Ack,
    Command,
    Status,
    decode_ack,
    decode_command,
    decode_status,
    encode_ack,
    encode_command,
    encode_status,
)
from broker.wire.envelope import (
    ACK,
    ACK_ENCODING,
    COMMAND,
    COMMAND_ENCODING,
    FORMATS,
    GAME,
    MAX_ACTIONS,
    MAX_CAPACITY,
    MAX_FEATURES,
    MAX_INT,
    MAX_LEAVES,
    MAX_MEMBERS,
    MAX_MESSAGE,
    MAX_NAME,
    MAX_PLAYERS,
    MAX_REASON,
    MAX_RECENT,
    MAX_RUN_FIELDS,
    MAX_SAMPLES,
    MAX_SMALL_MESSAGE,
    MAX_TREE_DEPTH,
    MAX_VALUE,
    MAX_VECTOR,
    MAX_VISITS,
    MIME_TYPE,
    MOVE,
    SNAPSHOT,
    SNAPSHOT_ENCODING,
    STATUS,
    STATUS_ENCODING,
    TURN,
    Format,
    check_encoding,
    check_size,
)
from broker.wire.game import (
    ENDS,
    GAME_FIELDS,
    MOVE_FIELDS,
    READINGS_FIELDS,
    TURN_FIELDS,
    GameInfo,
    Move,
    PlayerTurn,
    Turn,
    decode_game,
    decode_move,
    decode_turn,
    encode_game,
    encode_move,
    encode_turn,
)
from broker.wire.learners import (
    Limits,
    Member,
    check_trees,
    criterion_of,
    digest_of,
    learner_shape,
    restore_state,
    samples_held,
    state_size,
    tree_depth,
    without_samples,
)
from broker.wire.snapshots import (
    SNAPSHOT_COMPRESSION,
    SNAPSHOT_FIELDS,
    Snapshot,
    decode_snapshot,
    decode_tree,
    encode_snapshot,
    snapshot_of,
)

__all__ = [
    "ACK",
    "ACK_ENCODING",
    "ACK_FIELDS",
    "ADOPT_FIELDS",
    "ADOPT_MODES",
    "COMMAND",
    "COMMAND_ENCODING",
    "COMMAND_FIELDS",
    "COMMAND_KINDS",
    "ENDS",
    "FORMATS",
    "GAME",
    "GAME_FIELDS",
    "MAX_ACTIONS",
    "MAX_CAPACITY",
    "MAX_FEATURES",
    "MAX_INT",
    "MAX_LEAVES",
    "MAX_MEMBERS",
    "MAX_MESSAGE",
    "MAX_NAME",
    "MAX_PLAYERS",
    "MAX_REASON",
    "MAX_RECENT",
    "MAX_RUN_FIELDS",
    "MAX_SAMPLES",
    "MAX_SMALL_MESSAGE",
    "MAX_TREE_DEPTH",
    "MAX_VALUE",
    "MAX_VECTOR",
    "MAX_VISITS",
    "MIME_TYPE",
    "MOVE",
    "MOVE_FIELDS",
    "READINGS_FIELDS",
    "RECENT_EPISODES",
    "ROBOT_STATES",
    "SNAPSHOT",
    "SNAPSHOT_COMPRESSION",
    "SNAPSHOT_ENCODING",
    "SNAPSHOT_FIELDS",
    "STATUS",
    "STATUS_ENCODING",
    "STATUS_FIELDS",
    "TURN",
    "TURN_FIELDS",
    "Ack",
    "Command",
    "Format",
    "GameInfo",
    "Limits",
    "Member",
    "Move",
    "PlayerTurn",
    "Snapshot",
    "Status",
    "Turn",
    "check_encoding",
    "check_size",
    "check_trees",
    "criterion_of",
    "decode_ack",
    "decode_command",
    "decode_game",
    "decode_move",
    "decode_snapshot",
    "decode_status",
    "decode_tree",
    "decode_turn",
    "digest_of",
    "encode_ack",
    "encode_command",
    "encode_game",
    "encode_move",
    "encode_snapshot",
    "encode_status",
    "encode_turn",
    "learner_shape",
    "restore_state",
    "samples_held",
    "snapshot_of",
    "state_size",
    "tree_depth",
    "without_samples",
]
