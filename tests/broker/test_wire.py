"""The service's wire format: round trips of real learners, identity, sizes, fuzzing,
the tree-only decoder beside the full one, commands, acks and heartbeats, and the
documentation's client."""

from __future__ import annotations

import copy
import hashlib
import importlib.util
import math
import random
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from types import ModuleType
from typing import Any

import msgpack
import numpy as np
import pytest
import zenoh
from hypothesis import given, settings
from hypothesis import strategies as st

from agents import codec
from agents.learners import restore
from agents.loop import Learner, Task, run_episode
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.learner import UTree, UTreeConfig
from agents.utree.tree import Tree
from broker import keys, wire
from swarmtree.errors import WireError
from swarmtree.run.config import RunConfig
from tests.broker.service import client_session, router, wait_until

TRIAL, ROBOT = "t1", "a"
ROOT = Path(__file__).resolve().parents[2]
KINDS = ("sarsa", "utree", "ensemble")


def run_config(kind: str, max_cycles: int = 200, **fields: Any) -> RunConfig:
    if kind == "ensemble":
        fields.setdefault("members", (("sands", 0.01), ("var", -1.0)))
    if kind == "utree":
        fields.setdefault("utree", UTreeConfig(criterion="sands", threshold=0.001))
    return RunConfig(opponents="offender", max_cycles=max_cycles, learner=kind, **fields)


def trained(kind: str, episodes: int, max_cycles: int = 200, **fields: Any) -> tuple[Learner, Task]:
    config = run_config(kind, max_cycles, **fields)
    task = config.make_task(1)
    learner = config.make_learner(task, np.random.default_rng(2))
    for _ in range(episodes):
        run_episode(learner, task)
    return learner, task


def snapshot(learner: Learner, task: Any, **meta: Any) -> wire.Snapshot:
    """``learner``'s snapshot with the names of ``task`` (anything with the two names)."""
    fields: dict[str, Any] = {
        "robot": ROBOT,
        "trial": TRIAL,
        "episode": learner.episodes,
        "version": 7,
        "round": 2,
        "sent": 1_700_000_000.5,
        "feature_names": task.feature_names,
        "action_names": task.action_names,
        "expertness": (-1.5, 4.5, 1.5, 3.0),
    }
    fields.update(meta)
    return wire.snapshot_of(learner, **fields)


def same(a: Any, b: Any) -> bool:
    """Equal values, arrays equal bit for bit with equal dtypes."""
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and a.tobytes() == b.tobytes()
        )
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return isinstance(b, list | tuple) and len(a) == len(b) and all(map(same, a, b))
    return bool(a == b) and type(a) is type(b)


@pytest.fixture(scope="module")
def learners() -> dict[str, tuple[Learner, Task]]:
    """Each kind trained 300 episodes on football against two offenders."""
    return {kind: trained(kind, 300) for kind in KINDS}


# ---------------------------------------------------------------- round trips


@pytest.mark.slow
@pytest.mark.parametrize("samples", [True, False], ids=["samples", "no-samples"])
@pytest.mark.parametrize("kind", KINDS)
def test_round_trip(kind: str, samples: bool, learners: dict[str, tuple[Learner, Task]]) -> None:
    learner, task = learners[kind]
    sent = snapshot(learner, task)
    data = wire.encode_snapshot(sent, samples=samples)
    got = wire.decode_snapshot(data, robot=ROBOT, trial=TRIAL)
    assert got == sent  # every field but the state
    expected = sent.state if samples else wire.without_samples(sent.state)
    assert same(got.state, expected)
    assert got.restored is not None
    assert same(got.restored.state(), expected)
    assert got.state_size == learner.size == got.restored.size
    held = wire.samples_held(learner)
    assert wire.samples_held(got.restored) == (held if samples else 0)
    if kind != "sarsa":
        assert learner.size > 5 and held > 1000  # the trees grew and hold samples
    assert got.criterion == {"sarsa": None, "utree": "sands", "ensemble": "sands+var"}[kind]


@pytest.mark.parametrize("kind", KINDS)
def test_the_restored_learner_continues_identically(
    kind: str, learners: dict[str, tuple[Learner, Task]]
) -> None:
    learner, task = copy.deepcopy(learners[kind])
    restored = wire.decode_snapshot(wire.encode_snapshot(snapshot(learner, task))).restored
    assert restored is not None
    twin = copy.deepcopy(task)  # the same task in the same state, generator included
    for _ in range(15):
        assert run_episode(learner, task) == run_episode(restored, twin)
    assert same(learner.state(), restored.state())


def test_without_samples_leaves_the_input_alone(learners: dict[str, tuple[Learner, Task]]) -> None:
    state = learners["ensemble"][0].state()
    before = copy.deepcopy(state)
    emptied = wire.without_samples(state)
    assert same(state, before)
    assert all(len(m["store"]["obs"]) == 0 for m in emptied["members"])
    assert all(len(m["store"]["obs"]) > 0 for m in state["members"])


def test_compact_arrays_shrink_the_samples(learners: dict[str, tuple[Learner, Task]]) -> None:
    learner, task = learners["utree"]
    plain = codec.encode(
        {"state": learner.state()}, format="x", version=1, compression="none", compact=False
    )
    assert len(wire.encode_snapshot(snapshot(learner, task))) < len(plain) / 2


# ---------------------------------------------------------------- identity and limits


def test_a_snapshot_from_another_robot_or_trial_is_refused(
    learners: dict[str, tuple[Learner, Task]],
) -> None:
    data = wire.encode_snapshot(snapshot(*learners["utree"]))
    with pytest.raises(WireError, match="snapshot of robot 'a' came where robot 'b' was asked"):
        wire.decode_snapshot(data, robot="b", trial=TRIAL)
    with pytest.raises(WireError, match="snapshot of trial 't1' came where trial 't2'"):
        wire.decode_snapshot(data, robot=ROBOT, trial="t2")
    assert wire.decode_snapshot(data, robot=ROBOT, trial=TRIAL).robot == ROBOT


def test_a_snapshot_over_the_limit_is_refused_before_sending(
    learners: dict[str, tuple[Learner, Task]],
) -> None:
    snap = snapshot(*learners["utree"])
    size = len(wire.encode_snapshot(snap))
    message = f"swarmtree.tree of {size:,} bytes exceeds the limit of {size - 1:,} bytes"
    with pytest.raises(WireError, match=message):
        wire.encode_snapshot(snap, max_bytes=size - 1)
    assert len(wire.encode_snapshot(snap, max_bytes=size)) == size
    data = wire.encode_snapshot(snap)
    with pytest.raises(WireError, match="exceeds the limit"):
        wire.decode_snapshot(data, max_bytes=size - 1)


@pytest.mark.parametrize("kind", KINDS)
def test_leaf_and_sample_limits(kind: str, learners: dict[str, tuple[Learner, Task]]) -> None:
    learner, task = learners[kind]
    data = wire.encode_snapshot(snapshot(learner, task))
    wire.decode_snapshot(data, max_leaves=learner.size, max_samples=wire.samples_held(learner))
    with pytest.raises(WireError, match=r"leaves|states"):
        wire.decode_snapshot(data, max_leaves=learner.size - 1)
    if kind != "sarsa":
        with pytest.raises(WireError, match="samples"):
            wire.decode_snapshot(data, max_samples=wire.samples_held(learner) - 1)


def test_the_limits_are_the_documented_ones() -> None:
    assert wire.MAX_MESSAGE == 256 * 2**20
    assert (wire.MAX_LEAVES, wire.MAX_SAMPLES) == (1_000_000, 50_000_000)
    text = (ROOT / "docs" / "wire.md").read_text()
    for figure in ("256 MiB", "1,000,000", "50,000,000", "64 KiB"):
        assert figure in text


# ---------------------------------------------------------------- refused fields


def payload(snap: wire.Snapshot) -> dict[str, Any]:
    doc = {name: getattr(snap, name) for name in wire.SNAPSHOT_FIELDS}
    doc.update(
        feature_names=list(snap.feature_names),
        action_names=list(snap.action_names),
        expertness=list(snap.expertness),
    )
    return doc


def rewrapped(doc: dict[str, Any], fmt: wire.Format = wire.SNAPSHOT) -> bytes:
    """``doc`` in a valid envelope (the codec encodes anything it can represent)."""
    return codec.encode(doc, format=fmt.name, version=fmt.version, compression="none")


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def change(doc: dict[str, Any]) -> None:
        *inner, last = path.split(".")
        target: Any = doc
        for part in inner:
            target = target[int(part)] if isinstance(target, list) else target[part]
        if value is KeyError:
            del target[last]
        else:
            target[last] = value

    return change


REFUSED_SNAPSHOTS = [
    ("robot", "r/1", "robot id 'r/1' is not valid"),
    ("trial", "*", "trial name '\\*' is not valid"),
    ("robot", 7, "robot id 7 is not valid"),
    ("learner", "dqn", "learner kind 'dqn' is not one of"),
    ("learner", "sarsa", "a sarsa learner has no criterion"),
    ("criterion", "var", "names criterion 'var', its learner has 'sands'"),
    ("criterion", "sands+var", "does not suit a utree"),
    ("criterion", "nonsense", "unknown criterion"),
    ("criterion", None, "names its criterion"),
    ("episode", -1, "episode must be an integer"),
    ("episode", 1.5, "episode must be an integer"),
    ("episode", True, "episode must be an integer"),
    ("version", "3", "version must be an integer"),
    ("round", 2**63, "round must be an integer"),
    ("sent", -1.0, "sent must be a finite number"),
    ("sent", "now", "sent must be a finite number"),
    ("feature_names", ["x"] * 9, "feature names must be distinct"),
    ("feature_names", [f"f{i}" for i in range(8)], "the learner has 9 features"),
    ("feature_names", [], "feature names must be a list of 1"),
    ("feature_names", [1, 2], "must be strings"),
    ("action_names", ["a", "b"], "the learner has 6 actions"),
    ("expertness", [1.0, 2.0, 3.0], "expertness must be 4 numbers"),
    ("expertness", [1.0, -2.0, 3.0, 0.0], "absolute expertness"),
    ("expertness", [1.0, 2.0, "x", 0.0], "positive expertness"),
    ("state", [], "not that of a utree learner"),
    ("state.kind", "sarsa", "not that of a utree learner"),
    ("state.n_actions", 5, "invalid learner state"),
    ("state.n_features", 10**9, "features is larger than"),
    ("state.config.capacity", 2**40, "sample capacity"),
    ("state.config.criterion", "var", "names criterion 'sands', its learner has 'var'"),
    ("state.rng.state", str(2**200), "invalid generator state"),
    ("state.tree", KeyError, "lacks 'tree'"),
    ("unknown", 1, "unknown fields \\['unknown'\\]"),
    ("round", KeyError, "lacks round"),
]


@pytest.mark.parametrize(("path", "value", "message"), REFUSED_SNAPSHOTS)
def test_a_bad_field_is_refused(
    path: str, value: Any, message: str, learners: dict[str, tuple[Learner, Task]]
) -> None:
    doc = payload(snapshot(*learners["utree"]))
    doc["state"] = copy.deepcopy(doc["state"])
    _set(path, value)(doc)
    with pytest.raises(WireError, match=message):
        wire.decode_snapshot(rewrapped(doc))


def learner_trees(learner: Learner) -> list[Tree]:
    return [member.tree for member in learner.members]


def same_trees(got: list[Tree], expected: list[Tree]) -> bool:
    return len(got) == len(expected) and all(
        same(a.arrays(), b.arrays()) for a, b in zip(got, expected, strict=True)
    )


@pytest.mark.parametrize("kind", KINDS)
def test_a_snapshot_taken_without_samples_is_the_snapshot_with_its_samples_removed(
    kind: str, learners: dict[str, tuple[Learner, Task]]
) -> None:
    """A robot answering ``tree get`` skips copying its samples; the bytes it sends must be
    those of the full snapshot sent without samples."""
    learner, task = learners[kind]
    full, light = snapshot(learner, task), snapshot(learner, task, samples=False)
    assert same(light.state, wire.without_samples(full.state))
    if kind != "sarsa":
        assert not same(light.state, full.state)  # the learner does hold samples
    assert wire.encode_snapshot(light, samples=False) == wire.encode_snapshot(full, samples=False)


@pytest.mark.parametrize("kind", KINDS)
def test_decode_tree_reads_a_snapshot_sent_without_samples(
    kind: str, learners: dict[str, tuple[Learner, Task]]
) -> None:
    learner, task = learners[kind]
    sent = snapshot(learner, task)
    data = wire.encode_snapshot(sent, samples=False)
    got, trees = wire.decode_tree(data, robot=ROBOT, trial=TRIAL)
    full = wire.decode_snapshot(data, robot=ROBOT, trial=TRIAL)
    assert got == sent == full
    assert same(got.state, wire.without_samples(sent.state))
    assert full.restored is not None
    assert same_trees(trees, learner_trees(full.restored))
    assert same_trees(trees, learner_trees(learner))
    assert got.state_size == learner.size
    if kind == "sarsa":  # a table has no tree: it is restored, as small as it is
        assert trees == [] and got.restored is not None and got.restored.size == learner.size
    else:
        assert got.restored is None and sum(t.n_leaves for t in trees) == learner.size
    with pytest.raises(WireError, match="snapshot of robot 'a' came where robot 'b' was asked"):
        wire.decode_tree(data, robot="b")
    with pytest.raises(WireError, match="exceeds the limit"):
        wire.decode_tree(data, max_bytes=len(data) - 1)
    if kind != "sarsa":
        with pytest.raises(WireError, match="leaves"):
            wire.decode_tree(data, max_leaves=learner.size - 1)
        with pytest.raises(WireError, match="decode this one with decode_snapshot"):
            wire.decode_tree(wire.encode_snapshot(sent))  # with its samples


@pytest.mark.parametrize(("path", "value", "message"), REFUSED_SNAPSHOTS)
def test_decode_tree_refuses_a_bad_field_as_decode_snapshot_does(
    path: str, value: Any, message: str, learners: dict[str, tuple[Learner, Task]]
) -> None:
    sent = snapshot(*learners["utree"])
    doc = payload(replace(sent, state=wire.without_samples(sent.state)))
    doc["state"] = copy.deepcopy(doc["state"])
    _set(path, value)(doc)
    data = rewrapped(doc)
    with pytest.raises(WireError, match=message) as refused:
        wire.decode_snapshot(data)
    with pytest.raises(WireError) as also:
        wire.decode_tree(data)
    assert str(also.value) == str(refused.value)


def _table_state(states: int) -> dict[str, Any]:
    table = Sarsa(6, SarsaConfig(), np.random.default_rng(0))
    for i in range(states):
        table.table.row((i,) * 9)
    return table.state()


def _small_tree() -> dict[str, Any]:
    tree = UTree(2, 3, UTreeConfig(), np.random.default_rng(0))
    tree.store.add(0, (1.0, 2.0), 0, 0.5, (1.0, 3.0), False, 0, np.random.default_rng(1))
    return tree.state()


# Each of these once escaped agents.learners.restore as another exception than
# CheckpointError, or was accepted and crashed the learner later.
MALFORMED_STATES: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    ("kind a list", lambda s: s.update(kind=[]), "learner kind"),
    ("0-d feature array", lambda s: s["tree"].update(feature=np.array(5)), "one-dimensional"),
    ("0-d obs array", lambda s: s["store"].update(obs=np.array(5.0)), "holds no rows"),
    ("obs of the wrong shape", lambda s: s["store"].update(obs=np.array([4.0])), "shape"),
    ("2-D free list", lambda s: s["store"].update(free=np.zeros((1, 2), np.int64)), "lists"),
    ("2-D block map", lambda s: s.update(block_of=np.zeros((1, 1), np.int64)), "lists"),
    ("action out of range", lambda s: s["store"].update(action=np.array([7])), "actions"),
    ("action in another segment", lambda s: s["store"].update(action=np.array([1])), "segment"),
    ("capacity not per action", lambda s: s["config"].update(capacity=361), "divide evenly"),
    ("generator out of range", lambda s: s["rng"].update(state=str(2**200)), "generator"),
    ("generator negative", lambda s: s["rng"].update(uinteger=-1), "generator"),
]


@pytest.mark.parametrize(
    ("change", "message"),
    [(c, m) for _, c, m in MALFORMED_STATES],
    ids=[name for name, _, _ in MALFORMED_STATES],
)
def test_malformed_learner_states_are_refused(
    change: Callable[[dict[str, Any]], None], message: str
) -> None:
    state = _small_tree()
    change(state)
    with pytest.raises(WireError, match=message):
        wire.restore_state(state)


def test_absurd_sizes_are_refused_before_restoring() -> None:
    for change, message in [
        (lambda s: s.update(n_features=2**40), "features is larger than 1,024"),
        (lambda s: s.update(n_actions=5000), "actions is larger than 1,024"),
        (lambda s: s["config"].update(capacity=3 * 2**60), "sample capacity"),
        (lambda s: s["store"].update(fill=np.zeros((9, 3), np.int64)), "more sample blocks"),
    ]:
        state = _small_tree()
        change(state)
        with pytest.raises(WireError, match=message):
            wire.restore_state(state)
    with pytest.raises(WireError, match="at most 64 members"):
        wire.restore_state({"kind": "ensemble", "members": [_small_tree()] * 65})
    with pytest.raises(WireError, match="a table of more than 2 states"):
        wire.restore_state(_table_state(3), wire.Limits(leaves=2))


def test_a_message_of_another_format_or_encoding_is_refused(
    learners: dict[str, tuple[Learner, Task]],
) -> None:
    data = wire.encode_snapshot(snapshot(*learners["sarsa"]))
    with pytest.raises(WireError, match=r"not a swarmtree\.command"):
        wire.decode_command(data)
    with pytest.raises(WireError, match="a message is bytes"):
        wire.decode_snapshot("text")  # type: ignore[arg-type]
    wire.check_encoding(wire.SNAPSHOT_ENCODING, wire.SNAPSHOT)
    with pytest.raises(WireError, match=r"is not that of swarmtree\.tree v1"):
        wire.check_encoding(wire.STATUS_ENCODING, wire.SNAPSHOT)


def test_encodings_name_format_and_version() -> None:
    assert [str(f.encoding) for f in wire.FORMATS] == [
        "application/x-swarmtree+msgpack;swarmtree.tree/1",
        "application/x-swarmtree+msgpack;swarmtree.command/1",
        "application/x-swarmtree+msgpack;swarmtree.ack/1",
        "application/x-swarmtree+msgpack;swarmtree.status/2",
        "application/x-swarmtree+msgpack;swarmtree.turn/1",
        "application/x-swarmtree+msgpack;swarmtree.move/1",
        "application/x-swarmtree+msgpack;swarmtree.game/1",
    ]
    assert zenoh.Encoding(str(wire.SNAPSHOT_ENCODING)) == wire.SNAPSHOT_ENCODING


# ---------------------------------------------------------------- commands, acks, statuses


def adopt(learner: Learner, **changes: Any) -> wire.Command:
    state = learner.state()
    fields: dict[str, Any] = {
        "kind": "adopt",
        "round": 3,
        "trial": TRIAL,
        "sent": 1_700_000_001.0,
        "state": state,
        "mode": "class",
        "digest": wire.digest_of(state),
    }
    fields.update(changes)
    return wire.Command(**fields)


@pytest.mark.parametrize("kind", ["pause", "resume", "stop"])
def test_plain_commands_round_trip(kind: str) -> None:
    command = wire.Command(kind=kind, round=4, trial=TRIAL, sent=12.5)
    data = wire.encode_command(command)
    assert len(data) < 200
    assert wire.decode_command(data, trial=TRIAL) == command


@pytest.mark.parametrize("kind", KINDS)
def test_adopt_commands_round_trip(kind: str, learners: dict[str, tuple[Learner, Task]]) -> None:
    learner = learners[kind][0]
    command = adopt(learner, mode="wss")
    got = wire.decode_command(wire.encode_command(command), trial=TRIAL)
    assert got == command and got.restored is not None
    assert same(got.state, command.state) and same(got.restored.state(), command.state)
    assert got.digest == wire.digest_of(got.state)  # the digest is reproducible
    with pytest.raises(WireError, match="command of trial 't1' came where trial 't2'"):
        wire.decode_command(wire.encode_command(command), trial="t2")


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"kind": "jump"}, "command kind 'jump' is not one of"),
        ({"round": -1}, "round must be an integer"),
        ({"trial": "a b"}, "trial name 'a b' is not valid"),
        ({"sent": -5.0}, "sent must be a finite number >= 0"),
        ({"state": {"kind": "sarsa"}}, "a pause command carries no state"),
        ({"mode": "class"}, "carries no state, mode or digest"),
    ],
)
def test_bad_plain_commands_are_refused(fields: dict[str, Any], message: str) -> None:
    doc: dict[str, Any] = {"kind": "pause", "round": 1, "trial": TRIAL, "sent": 1.0}
    doc.update(fields)
    with pytest.raises(WireError, match=message):
        wire.Command(**doc)
    with pytest.raises(WireError):  # extra fields are refused before construction
        wire.decode_command(codec.encode(doc, format="swarmtree.command", version=1))


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"mode": "average"}, "adopt mode 'average' is not one of class, wss"),
        ({"mode": None}, "adopt mode must be a string"),
        ({"digest": ""}, "digest is 64 lowercase hex"),
        ({"digest": "A" * 64}, "digest is 64 lowercase hex"),
        ({"state": None}, "carries a learner state"),
        ({"state": {"kind": "utree"}}, "invalid learner state"),
        ({"state": {"kind": "dqn"}}, "learner kind 'dqn'"),
    ],
)
def test_bad_adopt_commands_are_refused(
    fields: dict[str, Any], message: str, learners: dict[str, tuple[Learner, Task]]
) -> None:
    good = adopt(learners["sarsa"][0])
    doc = {name: getattr(good, name) for name in wire.ADOPT_FIELDS}
    doc.update(fields)
    with pytest.raises(WireError, match=message):
        wire.decode_command(codec.encode(doc, format="swarmtree.command", version=1))


def test_acks_round_trip_and_refuse_bad_fields() -> None:
    ack = wire.Ack(robot=ROBOT, round=3, ok=False, reason="round 3 is old", episode=9, version=4)
    data = wire.encode_ack(ack)
    assert len(data) < 200
    assert wire.decode_ack(data, robot=ROBOT) == ack
    with pytest.raises(WireError, match="ack of robot 'a' came where robot 'b'"):
        wire.decode_ack(data, robot="b")
    doc = {name: getattr(ack, name) for name in wire.ACK_FIELDS}
    for name, value, message in [
        ("ok", 1, "ok must be true or false"),
        ("reason", "x" * 1001, "reason must be a string of at most 1000"),
        ("reason", None, "reason must be a string"),
        ("episode", -3, "episode must be an integer"),
        ("robot", "", "robot id '' is not valid"),
    ]:
        bad = {**doc, name: value}
        with pytest.raises(WireError, match=message):
            wire.decode_ack(codec.encode(bad, format="swarmtree.ack", version=1))


def status(**changes: Any) -> wire.Status:
    fields: dict[str, Any] = {
        "robot": ROBOT,
        "trial": TRIAL,
        "learner": "ensemble",
        "criterion": "sands+var",
        "pid": 4242,
        "episode": 1200,
        "steps": 51234,
        "leaves": 88,
        "round": 3,
        "state": "learning",
        "version": 1201,
        "seq": 17,
        "sent": 1_700_000_002.25,
        "progress_at": 1_700_000_001.75,
        "recent": {"episodes": 100.0, "actions": 41.5, "reward": -0.31, "scored": 0.2},
        "team": None,
    }
    fields.update(changes)
    return wire.Status(**fields)


def test_statuses_round_trip() -> None:
    for heartbeat in (
        status(),
        status(progress_at=None, recent={"episodes": 0.0}),
        status(team="blue"),
    ):
        data = wire.encode_status(heartbeat)
        assert len(data) < 600
        assert wire.decode_status(data, robot=ROBOT, trial=TRIAL) == heartbeat
    with pytest.raises(WireError, match="status of trial 't1' came where trial 'x'"):
        wire.decode_status(wire.encode_status(status()), trial="x")


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"state": "dancing"}, "robot state 'dancing' is not one of learning, paused"),
        ({"pid": 0}, "pid must be an integer in 1.."),
        ({"seq": -1}, "seq must be an integer"),
        ({"learner": "sarsa"}, "a sarsa learner has no criterion"),
        ({"learner": "utree"}, "does not suit a utree learner"),
        ({"progress_at": "soon"}, "progress_at must be a finite number"),
        ({"recent": {}}, "recent must be a map of 1 to 32"),
        ({"recent": {"actions": 3.0}}, "recent episodes must be a number in 0..100"),
        ({"recent": {"episodes": 101.0}}, "recent episodes must be a number in 0..100"),
        ({"recent": {"episodes": 1.0, "x": "y"}}, "recent x must be a finite number"),
        ({"recent": [1.0]}, "recent must be a map"),
        ({"team": "blue/x"}, "team 'blue/x' is not valid"),
    ],
)
def test_bad_statuses_are_refused(fields: dict[str, Any], message: str) -> None:
    with pytest.raises(WireError, match=message):
        status(**fields)
    doc = {name: getattr(status(), name) for name in wire.STATUS_FIELDS}
    doc.update(fields)
    with pytest.raises(WireError, match=message):
        wire.decode_status(codec.encode(doc, format="swarmtree.status", version=2))
    doc = {name: getattr(status(), name) for name in wire.STATUS_FIELDS if name != "seq"}
    with pytest.raises(WireError, match="a status lacks seq"):
        wire.decode_status(codec.encode(doc, format="swarmtree.status", version=2))


# ---------------------------------------------------------------- Hypothesis trees


class Names:
    """The feature and action names of a task of ``d`` features and ``a`` actions."""

    def __init__(self, d: int, a: int) -> None:
        self.feature_names = tuple(f"f{i}" for i in range(d))
        self.action_names = tuple(f"a{i}" for i in range(a))


@st.composite
def tree_states(draw: st.DrawFn) -> dict[str, Any]:
    """A U-Tree state with random valid splits, values and samples."""
    d, a = draw(st.integers(1, 4)), draw(st.integers(1, 4))
    capacity = a * draw(st.integers(2, 3))
    floats = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
    numbers = st.one_of(floats, st.integers(-300, 300).map(float), st.just(-0.0))
    learner = UTree(d, a, UTreeConfig(capacity=capacity, min_side=1), np.random.default_rng(0))
    tree = Tree(d, a)
    for _ in range(draw(st.integers(0, 12))):
        leaves = tree.leaves()
        leaf = int(leaves[draw(st.integers(0, len(leaves) - 1))])
        tree.split(leaf, draw(st.integers(0, d - 1)), draw(numbers))
    n = tree.n_nodes
    tree.q[:n] = draw(st.lists(floats, min_size=n * a, max_size=n * a).map(np.array)).reshape(n, a)
    tree.visits[:n] = np.array(
        draw(st.lists(st.integers(0, 10**6), min_size=n * a, max_size=n * a))
    ).reshape(n, a)
    leaves = tree.leaves()
    per = capacity // a
    fill = np.array(
        draw(st.lists(st.integers(0, per), min_size=len(leaves) * a, max_size=len(leaves) * a)),
        dtype=np.int64,
    ).reshape(len(leaves), a)
    rows = int(fill.sum())

    def column(width: int) -> np.ndarray:
        return np.array(
            draw(st.lists(numbers, min_size=rows * width, max_size=rows * width)), dtype=np.float64
        ).reshape(rows, width)

    block_of = np.full(n, -1, dtype=np.int64)
    block_of[leaves] = np.arange(len(leaves))
    store = {
        "obs": column(d),
        "next_obs": column(d),
        "action": np.repeat(np.tile(np.arange(a), len(leaves)), fill.ravel()).astype(np.int64),
        "reward": column(1).ravel(),
        "done": np.array(draw(st.lists(st.booleans(), min_size=rows, max_size=rows)), dtype=bool),
        "next_leaf": np.array(
            draw(st.lists(st.sampled_from(leaves.tolist()), min_size=rows, max_size=rows)),
            dtype=np.int64,
        ),
        "fill": fill,
        "added": np.zeros(len(leaves), dtype=np.int64),
        "free": np.zeros(0, dtype=np.int64),
    }
    state = learner.state()
    state.update(tree=tree.arrays(), store=store, block_of=block_of, vmax=np.zeros(n))
    state["dirty"] = np.zeros(0, dtype=np.int64)
    return state


@settings(max_examples=60, deadline=None)
@given(state=tree_states())
def test_random_trees_round_trip(state: dict[str, Any]) -> None:
    learner = restore(state)  # the strategy makes valid trees
    d, a = state["n_features"], state["n_actions"]
    snap = snapshot(learner, Names(d, a), episode=0)
    got = wire.decode_snapshot(wire.encode_snapshot(snap))
    assert same(got.state, state)
    empty = wire.decode_snapshot(wire.encode_snapshot(snap, samples=False))
    assert same(empty.state["tree"], state["tree"])


# ---------------------------------------------------------------- the documentation's client


def load_client() -> ModuleType:
    spec = importlib.util.spec_from_file_location("wire_client", ROOT / "docs" / "wire_client.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_documented_client_decodes_what_the_service_encodes(
    learners: dict[str, tuple[Learner, Task]],
) -> None:
    client = load_client()
    source = (ROOT / "docs" / "wire_client.py").read_text()
    assert "swarmtree" not in "".join(
        line for line in source.splitlines() if line.startswith(("import", "from"))
    )
    assert str(wire.SNAPSHOT_ENCODING) == client.ENCODING
    for kind in KINDS:
        learner, task = learners[kind]
        snap = snapshot(learner, task)
        for samples in (True, False):
            got = client.decode_tree(wire.encode_snapshot(snap, samples=samples))
            expected = snap.state if samples else wire.without_samples(snap.state)
            assert same(got["state"], expected)
            assert got["robot"] == ROBOT and tuple(got["feature_names"]) == task.feature_names
        text = client.describe(got)
        if kind == "sarsa":
            assert f"a table of {learner.size} states" in text
        else:
            for tree in learner.members:
                root = tree.tree.feature[0]
                split = f"splits on {task.feature_names[root]} <= {tree.tree.threshold[0]:g}"
                assert f"{tree.size} leaves; the root {split if root >= 0 else 'is a leaf'}" in text
    data = bytearray(wire.encode_snapshot(snapshot(*learners["utree"])))
    data[-5] ^= 0xFF
    with pytest.raises(ValueError, match="checksum"):
        client.decode_tree(bytes(data))


# ---------------------------------------------------------------- through Zenoh


@pytest.mark.integration
def test_snapshots_and_statuses_travel_through_a_router_with_their_encodings(
    learners: dict[str, tuple[Learner, Task]], capsys: pytest.CaptureFixture[str]
) -> None:
    snap = snapshot(*learners["utree"])
    with (
        router() as (_, endpoint),
        client_session(endpoint) as robot,
        client_session(endpoint) as coordinator,
    ):
        statuses: list[zenoh.Sample] = []
        coordinator.declare_subscriber(keys.all_statuses(TRIAL), statuses.append)

        asked: list[str] = []

        def answer(query: zenoh.Query) -> None:
            with query:
                asked.append(str(query.key_expr))
                samples = query.parameters.get("samples") != "0"
                data = wire.encode_snapshot(snap, samples=samples)
                # Its own key: a wildcard get's query.key_expr is the wildcard.
                tree = keys.tree_key(TRIAL, ROBOT)
                query.reply(tree, data, encoding=wire.SNAPSHOT_ENCODING)

        robot.declare_queryable(keys.tree_key(TRIAL, ROBOT), answer)
        got: list[zenoh.Sample] = []

        def ask() -> bool:
            replies = coordinator.get(f"{keys.all_trees(TRIAL)}?round=2;samples=0", timeout=2.0)
            got[:] = [reply.ok for reply in replies if reply.ok is not None]
            return bool(got)

        assert wait_until(ask, timeout=10.0)
        (reply,) = got
        assert asked[-1] == keys.all_trees(TRIAL)  # the wildcard, not the robot's key
        assert reply.encoding == wire.SNAPSHOT_ENCODING
        wire.check_encoding(reply.encoding, wire.SNAPSHOT)
        parts = keys.parse_key(str(reply.key_expr))
        assert parts.robot is not None
        decoded = wire.decode_snapshot(
            reply.payload.to_bytes(), robot=parts.robot, trial=parts.trial
        )
        assert decoded == snap and wire.samples_held(decoded.restored) == 0  # type: ignore[arg-type]

        capsys.readouterr()
        assert load_client().main(endpoint, TRIAL, ROBOT) == 0  # the documented client
        tree = learners["utree"][0].members[0].tree
        name = learners["utree"][1].feature_names[tree.feature[0]]
        assert capsys.readouterr().out == (
            f"robot {ROBOT} (utree), episode {snap.episode}\n"
            f"{tree.n_leaves} leaves; the root splits on {name} <= {tree.threshold[0]:g}\n"
        )

        heartbeat = status(learner="utree", criterion="sands")
        key = keys.status_key(TRIAL, ROBOT)

        def heard() -> bool:
            robot.put(key, wire.encode_status(heartbeat), encoding=wire.STATUS_ENCODING)
            return wait_until(lambda: bool(statuses), timeout=0.5)

        assert wait_until(heard, timeout=10.0)
        time.sleep(0.5)  # let any heartbeat still under way arrive
        assert str(statuses[0].encoding) == "application/x-swarmtree+msgpack;swarmtree.status/2"
        assert wire.decode_status(statuses[0].payload.to_bytes(), robot=ROBOT) == heartbeat
        count = len(statuses)
        with pytest.raises(WireError, match="exceeds the limit"):
            robot.put(key, wire.encode_status(heartbeat, max_bytes=10))
        time.sleep(0.5)
        assert len(statuses) == count  # nothing was sent


# ---------------------------------------------------------------- fuzzing

DEEP = b"\x81\xa1a" * 2000 + b"\xc0"  # maps nested 2,000 deep
MARKER = b"\xfe\xedDEEP\xfe\xed"
HOSTILE_VALUES: list[Any] = [
    math.nan,
    math.inf,
    -math.inf,
    2**64 - 1,
    -(2**63),
    -1,
    0,
    10**18,
    1.5,
    -0.0,
    "x",
    "",
    "1",
    None,
    True,
    [],
    {},
    [1, "a"],
    {"__array__": ["<f8", [1], b"\x00" * 8], "x": 1},
    b"bytes",
    msgpack.ExtType(5, b"boom"),
    msgpack.Timestamp(0),
    MARKER,
]
BAD_DTYPES = ["<f4", "O", ">f8", "<u8", "|u1", "<c16", "|S1", "<f8", "<i8", "|b1", "<i4", 7, None]
BAD_SHAPES: list[Any] = [[2**40, 2**40], [-1], [], [0], [1, 2, 3], [2**62], "3", [1.5], [True]]


def envelope(inner: bytes) -> bytes:
    """A valid envelope with a correct checksum around any payload bytes."""
    return msgpack.packb(
        {
            "format": wire.SNAPSHOT.name,
            "version": wire.SNAPSHOT.version,
            "compression": "none",
            "sha256": hashlib.sha256(inner).hexdigest(),
            "payload": inner,
        },
        use_bin_type=True,
    )


def packed(doc: Any) -> bytes:
    """``doc`` as payload bytes, the marker replaced by a 2,000-deep nest."""
    data: bytes = msgpack.packb(doc, use_bin_type=True)
    marker = msgpack.packb(MARKER, use_bin_type=True)
    return data.replace(marker, DEEP)


def inner_of(data: bytes) -> bytes:
    inner: bytes = msgpack.unpackb(data, raw=False)["payload"]
    return inner


def mutate_bytes(data: bytes, rng: random.Random, others: list[bytes]) -> bytes:
    """Bit flips, byte changes, truncation, extension, insertion or splicing."""
    out = bytearray(data)
    how = rng.randrange(6)
    if how == 0:
        for _ in range(rng.choice([1, 1, 2, 3, 8])):
            out[rng.randrange(len(out))] ^= 1 << rng.randrange(8)
    elif how == 1:
        for _ in range(rng.choice([1, 2, 4])):
            out[rng.randrange(len(out))] = rng.randrange(256)
    elif how == 2:
        del out[rng.randrange(len(out)) :]
    elif how == 3:
        out += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    elif how == 4:
        at = rng.randrange(len(out))
        out[at:at] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 16)))
    else:
        other = rng.choice(others)
        out = out[: rng.randrange(len(out))] + other[rng.randrange(len(other)) :]
    return bytes(out)


def paths(value: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every place in a decoded payload (maps, lists and array entries)."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from paths(item, (*prefix, key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from paths(item, (*prefix, i))


def put(doc: Any, path: tuple[Any, ...], value: Any) -> None:
    for step in path[:-1]:
        doc = doc[step]
    doc[path[-1]] = value


def get(doc: Any, path: tuple[Any, ...]) -> Any:
    for step in path:
        doc = doc[step]
    return doc


def array_entries(doc: Any) -> list[tuple[Any, ...]]:
    return [p for p in paths(doc) if isinstance(get(doc, p), dict) and "__array__" in get(doc, p)]


def as_array(entry: list[Any]) -> np.ndarray:
    target = entry[3] if len(entry) == 4 else entry[0]
    return np.frombuffer(entry[2], dtype=entry[0]).reshape(entry[1]).astype(target)


def as_entry(array: np.ndarray) -> dict[str, Any]:
    return {"__array__": [array.dtype.str, list(array.shape), array.tobytes()]}


def trees_of(doc: dict[str, Any]) -> list[dict[str, Any]]:
    state = doc["state"]
    return state["members"] if state["kind"] == "ensemble" else [state] if "tree" in state else []


def semantic(doc: dict[str, Any], rng: random.Random) -> None:
    """A change that keeps the msgpack well formed but breaks (or bends) the learner."""
    trees = trees_of(doc)
    if not trees:  # a SARSA table
        name = rng.choice(["keys", "values"])
        array = as_array(doc["state"][name]["__array__"]).copy()
        how = rng.randrange(3)
        if how == 0 and array.size:
            bad = [-1, 2**40, 99] if name == "keys" else [0.5, 1e300, -1e300]
            array.flat[rng.randrange(array.size)] = rng.choice(bad)
        elif how == 1:
            array = array[: max(0, len(array) - rng.randrange(1, 4))]
        else:
            array = array.reshape(-1)
        doc["state"][name] = as_entry(array)
        return
    state = rng.choice(trees)
    tree, store = state["tree"], state["store"]
    structure = {k: as_array(v["__array__"]).copy() for k, v in tree.items()}
    n = len(structure["feature"])
    inner = np.flatnonzero(structure["feature"] >= 0)
    how = rng.randrange(12)
    node = int(rng.choice(inner)) if len(inner) else 0
    if how == 0:  # a cycle: a child pointing at an ancestor
        child = int(structure["left"][node]) if len(inner) else 0
        structure["left" if rng.random() < 0.5 else "right"][max(child, 0)] = node
        structure["feature"][max(child, 0)] = 0
    elif how == 1:  # children out of range
        structure[rng.choice(["left", "right"])][node] = rng.choice([n, n + 7, -5, 2**30])
    elif how == 2:  # features out of range
        structure["feature"][node] = rng.choice([state["n_features"], 99, -2])
    elif how == 3:
        structure["parent"][rng.randrange(n)] = rng.randrange(-3, n + 3)
    elif how == 4:  # negative visits
        structure["visits"].flat[rng.randrange(structure["visits"].size)] = -rng.randrange(1, 9)
    elif how == 5:
        structure["threshold"][node] = rng.choice([1e308, -1e308, 0.5])
    elif how == 6:  # wrong shapes
        name = rng.choice(list(structure))
        structure[name] = structure[name][: rng.randrange(n)]
    elif how == 7:  # wrong dtypes
        name = rng.choice(list(structure))
        structure[name] = structure[name].astype(rng.choice([np.float64, np.bool_, np.int8]))
    elif how in (8, 9):  # the sample store
        name = rng.choice(["fill", "next_leaf", "action", "added", "free", "done", "obs"])
        array = as_array(store[name]["__array__"]).copy()
        if array.size:
            array.flat[rng.randrange(array.size)] = rng.choice([-1, 10**6, 99, 2**31, 7])
        else:
            array = np.array([rng.choice([-1, 0, 5])], dtype=array.dtype)
        store[name] = as_entry(array)
    elif how == 10:  # the leaf-to-block map and the marked leaves
        name = rng.choice(["block_of", "dirty", "vmax"])
        array = as_array(state[name]["__array__"]).copy()
        if array.size:
            array.flat[rng.randrange(array.size)] = rng.choice([-1, 0, n, 10**9])
        state[name] = as_entry(array.reshape(rng.choice([(-1,), (-1, 1)])))
    else:  # counts and settings
        key = rng.choice(["n_features", "n_actions", "episodes", "splits", "epsilon"])
        state[key] = rng.choice([-1, 0, 10**9, 2**62, "3", 1.5, None])
    for name, array in structure.items():
        tree[name] = as_entry(array)


def hostile_array_entry(doc: dict[str, Any], rng: random.Random) -> None:
    path = rng.choice(array_entries(doc))
    entry = list(get(doc, path)["__array__"])
    how = rng.randrange(6)
    if how == 0:
        entry[0] = rng.choice(BAD_DTYPES)
    elif how == 1:
        entry[1] = rng.choice(BAD_SHAPES)
    elif how == 2 and entry[0] == "<f8":
        entry[2] = np.full(len(entry[2]) // 8, rng.choice([np.nan, np.inf, -np.inf])).tobytes()
    elif how == 3:
        entry = [*entry[:3], rng.choice(["<f8", "<f4", "|i1", None, 8])]
    elif how == 4:
        entry[2] = entry[2][: rng.randrange(len(entry[2]) + 1)] + b"\x00" * rng.randrange(3)
    else:
        entry = entry[: rng.randrange(len(entry))]
    put(doc, path, {"__array__": entry})


def meta(doc: dict[str, Any], rng: random.Random) -> None:
    key = rng.choice(wire.SNAPSHOT_FIELDS[:-1])
    how = rng.randrange(4)
    if how == 0:
        del doc[key]
    elif how == 1:
        doc[rng.choice(["extra", "robot ", "__array__"])] = 1
    elif how == 2:
        doc[key] = rng.choice(HOSTILE_VALUES)
    else:
        doc[key] = {
            "robot": "a/b",
            "trial": "@admin",
            "learner": "dqn",
            "criterion": "sands+sands",
            "episode": -1,
            "version": 2**63,
            "round": "1",
            "sent": -1e9,
            "feature_names": ["x"] * 9,
            "action_names": ["Left"],
            "expertness": [math.nan, 0.0, 0.0, 0.0],
            "run": {str(k): k for k in range(100)},
        }[key]


def hostile(doc: dict[str, Any], rng: random.Random) -> None:
    """Replace a random place with a hostile value (NaN, ExtType, deep nest, strings...)."""
    places = [p for p in paths(doc) if p]
    put(doc, rng.choice(places), copy.deepcopy(rng.choice(HOSTILE_VALUES)))


def corpus(bases: list[bytes], count: int, seed: int = 0) -> Iterator[tuple[str, bytes]]:
    """``count`` payloads: raw mutations, re-wrapped payload mutations, hostile content."""
    rng = random.Random(seed)
    inners = [inner_of(b) for b in bases]
    docs = [msgpack.unpackb(i, raw=False) for i in inners]
    edits = {"semantic": semantic, "array": hostile_array_entry, "meta": meta, "hostile": hostile}
    for i in range(count):
        which = rng.randrange(len(bases))
        share = i % 20
        if share < 6:
            yield "raw", mutate_bytes(bases[which], rng, bases)
        elif share < 11:
            yield "payload", envelope(mutate_bytes(inners[which], rng, inners))
        else:
            name = rng.choice(list(edits))
            doc = copy.deepcopy(docs[which])
            edits[name](doc, rng)
            yield name, envelope(packed(doc))


def fuzz_bases() -> list[bytes]:
    """Snapshots of small learners of every kind, with and without samples."""
    out = []
    for kind, episodes in (("sarsa", 30), ("utree", 80), ("ensemble", 60)):
        fields = {"utree": UTreeConfig(criterion="var", threshold=-1.0)} if kind == "utree" else {}
        learner, task = trained(kind, episodes, max_cycles=60, **fields)
        snap = snapshot(learner, task)
        out += [wire.encode_snapshot(snap), wire.encode_snapshot(snap, samples=False)]
    return out


def check_valid(snap: wire.Snapshot) -> None:
    """A decoded snapshot is a working learner that encodes and decodes again."""
    learner = snap.restored
    assert learner is not None
    again = wire.decode_snapshot(wire.encode_snapshot(snap))
    assert again == snap and same(again.state, snap.state)
    if wire.learner_shape(learner) in ((9, 6), (None, 6)):
        task = run_config(snap.learner, max_cycles=30).make_task(3)
        for _ in range(2):
            run_episode(learner, task)


NEXT_LEAVES = "invalid learner state: samples refer to nodes outside the tree"
"""The one check of ``decode_snapshot`` that ``decode_tree`` does not make (it refuses
every state holding samples instead)."""


def tree_disagreement(
    n: int, name: str, data: bytes, snap: wire.Snapshot | None, refusal: str
) -> list[str]:
    """How ``decode_tree`` disagrees with ``decode_snapshot`` on ``data`` (which decoded to
    ``snap``, or was refused with ``refusal``): nothing, or the failure to report.

    It must refuse what ``decode_snapshot`` refuses, with the same message (unless that
    names the samples' next leaves, which it does not look at), and a snapshot holding
    samples; and it must decode the others to the same snapshot and the same trees.
    """
    where = f"{n} {name}: decode_tree"
    try:
        got, trees = wire.decode_tree(data)
    except WireError as error:
        message = str(error)
        if snap is None:
            # A refusal for the next leaves stopped decode_snapshot before checks that
            # decode_tree makes: it reports the next fault (or the samples) instead.
            if message != refusal and refusal != NEXT_LEAVES:
                return [f"{where} refused with {message!r}, decode_snapshot with {refusal!r}"]
            return []
        assert snap.restored is not None
        if wire.samples_held(snap.restored) and "decode this one with decode_snapshot" in message:
            return []
        return [f"{where} refused a valid snapshot without samples: {message}"]
    except Exception as error:  # the failure this test is for
        return [f"{where}: {type(error).__name__}: {error}"]
    if snap is None:
        return [f"{where} accepted what decode_snapshot refused ({refusal})"]
    assert snap.restored is not None
    if wire.samples_held(snap.restored):
        return [f"{where} accepted a snapshot holding samples"]
    if got != snap or not same_trees(trees, learner_trees(snap.restored)):
        return [f"{where} decoded another snapshot or other trees"]
    return []


@pytest.mark.slow
def test_fuzzed_payloads_decode_to_valid_snapshots_or_raise_wire_error() -> None:
    """... and ``decode_tree`` refuses the same payloads, and those holding samples."""
    bases = fuzz_bases()
    for data in bases:
        check_valid(wire.decode_snapshot(data))
    outcomes: Counter[tuple[str, str]] = Counter()
    failures: list[str] = []
    slowest = 0.0
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # overflow in mutated values
        for n, (name, data) in enumerate(corpus(bases, 10_500)):
            # CPU time of this thread, not wall time: a loaded machine stretches the
            # latter (1.26 s seen), while a payload that makes the decoder work (a huge
            # allocation, a deep walk) costs CPU whatever the load.  Wall times of these
            # decodes: benchmarks/wire_decode.py.
            started = time.thread_time()
            snap: wire.Snapshot | None = None
            refusal = ""
            try:
                snap = wire.decode_snapshot(data)
            except WireError as error:
                refusal = str(error)
            except Exception as error:  # the failure this test is for
                failures.append(f"{n} {name}: {type(error).__name__}: {error}")
                continue
            finally:
                slowest = max(slowest, time.thread_time() - started)
            failures += tree_disagreement(n, name, data, snap, refusal)
            if snap is None:
                outcomes[name, "refused"] += 1
                continue
            outcomes[name, "decoded"] += 1
            try:
                check_valid(snap)
            except Exception as error:
                failures.append(f"{n} {name} decoded but is not valid: {error!r}")
    decoded = sum(v for (_, how), v in outcomes.items() if how == "decoded")
    print(f"\nfuzz: {sum(outcomes.values())} payloads, {decoded} decoded (all valid),")
    print(f"slowest decode {slowest * 1000:.0f} ms of CPU;", dict(sorted(outcomes.items())))
    assert not failures, "\n".join(failures[:20])
    assert sum(outcomes.values()) >= 10_000
    assert slowest < 1.0, f"a decode took {slowest:.2f} s of CPU"
    assert all(outcomes[name, "refused"] > 100 for name in ("raw", "payload", "semantic"))


def test_hostile_content_is_refused_with_a_reason() -> None:
    learner, task = trained("utree", 40, max_cycles=60, utree=UTreeConfig("var", -1.0))
    assert learner.size > 2
    doc = msgpack.unpackb(inner_of(wire.encode_snapshot(snapshot(learner, task))), raw=False)
    cases: list[tuple[Callable[[dict[str, Any]], None], str]] = [
        (lambda d: put(d, ("sent",), math.nan), "non-finite"),
        (lambda d: put(d, ("episode",), msgpack.ExtType(3, b"x")), "extension type 3"),
        (lambda d: put(d, ("episode",), msgpack.Timestamp(5)), "value of type Timestamp"),
        (lambda d: put(d, ("state", "episodes"), MARKER), "msgpack"),
        (
            lambda d: put(d, ("state", "tree", "left"), as_entry(np.zeros(1, np.int32))),
            "tree array 'left' has shape",
        ),
        (
            lambda d: put(d, ("state", "tree", "q", "__array__", 1), [2**40, 2**40]),
            "cannot hold",
        ),
    ]
    for change, message in cases:
        bad = copy.deepcopy(doc)
        change(bad)
        with pytest.raises(WireError, match=message):
            wire.decode_snapshot(envelope(packed(bad)))
    cyclic = copy.deepcopy(doc)
    left = as_array(cyclic["state"]["tree"]["left"]["__array__"]).copy()
    assert left[0] > 0
    left[left[0]] = 0  # the root's left child points back at the root
    cyclic["state"]["tree"]["left"] = as_entry(left)
    with pytest.raises(WireError, match="invalid U-Tree arrays"):
        wire.decode_snapshot(envelope(packed(cyclic)))


def test_replace_keeps_a_snapshot_valid(learners: dict[str, tuple[Learner, Task]]) -> None:
    snap = snapshot(*learners["sarsa"])
    assert replace(snap, round=5).round == 5
    with pytest.raises(WireError, match="round must be an integer"):
        replace(snap, round=-5)
