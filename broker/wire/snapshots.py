"""A robot's learner on the wire: the snapshot it serves on its tree key.

``snapshot_of`` makes a ``Snapshot`` of a learner, ``encode_snapshot`` sends
it (with or without the trees' samples), ``decode_snapshot`` checks every
field of one received and restores its learner, and ``decode_tree`` checks
it as thoroughly but returns only its trees (``swarmtree tree get``).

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

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from broker.wire.envelope import (
    MAX_ACTIONS,
    MAX_FEATURES,
    MAX_LEAVES,
    MAX_MESSAGE,
    MAX_RUN_FIELDS,
    MAX_SAMPLES,
    SNAPSHOT,
    _fields,
    _float,
    _int,
    _name,
    _names,
    _plain,
)
from broker.wire.learners import (
    Learner,
    Limits,
    Tree,
    _bound,
    _criterion,
    _document,
    _encode,
    _kind,
    _trees_of_state,
    check_trees,
    criterion_of,
    learner_shape,
    restore_state,
    state_size,
    without_samples,
)
from swarmtree.errors import CheckpointError, WireError

SNAPSHOT_COMPRESSION = "none"
"""Snapshots travel uncompressed: faster to encode and decode (module docstring)."""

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
    """The learner's ``state()``; in a decoded snapshot its arrays are read-only (views of
    the received bytes, or new where they were sent compact)."""
    restored: Learner | None = field(default=None, repr=False, compare=False)
    """The learner rebuilt from ``state`` by ``decode_snapshot`` (None on one built to send);
    it shares no array with ``state``."""
    run: dict[str, Any] = field(default_factory=dict, compare=False)
    """The robot's run configuration (``swarmtree.run.config.RunConfig.to_dict``: task, opponents,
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
    # Views, not copies: restoring the learner or its trees copies what it keeps, and a
    # snapshot's arrays are read, never written (they are read-only: writing raises).
    doc = _document(data, SNAPSHOT, max_bytes, copy=False)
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
