"""Snapshots decoded into views of the received bytes (issue 25) against the decoder before.

``decode_snapshot`` and ``decode_tree`` used to copy every array out of the message
and to build each restored tree's reverse index (``SampleStore.refs``) at once; they
now read arrays as read-only views of the message and leave the index to be built
when first needed.  The decoder as it was (``reference``: arrays copied, the index
read at once) must give exactly what today's gives, and refuse what it refuses with
the same message, on valid snapshots and on the fuzz corpus of ``test_wire``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from agents import codec
from broker import wire
from broker.wire import learners, snapshots
from swarmtree.errors import WireError
from tests.broker.test_wire import corpus, fuzz_bases, same

Outcome = tuple[str, Any]


def copied_document(data: Any, fmt: Any, max_bytes: int, copy: bool = True) -> dict[str, Any]:
    return learners._document(data, fmt, max_bytes, copy=True)


def outcome(decode: Callable[[], Any]) -> Outcome:
    """``("refused", message)`` or ``("decoded", what decode returned)``."""
    try:
        return "decoded", decode()
    except WireError as error:
        return "refused", str(error)


def with_index(snap: wire.Snapshot) -> wire.Snapshot:
    """``snap`` with every restored tree's reverse index read (built, if deferred)."""
    if snap.restored is not None:
        for member in snap.restored.members:
            _ = member.store.refs
    return snap


def reference_snapshot(data: bytes) -> Outcome:
    """``decode_snapshot`` as it was: arrays copied, the reverse index built at once."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(snapshots, "_document", copied_document)
        return outcome(lambda: with_index(wire.decode_snapshot(data)))


def reference_tree(data: bytes) -> Outcome:
    """``decode_tree`` as it was: arrays copied."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(snapshots, "_document", copied_document)
        return outcome(lambda: wire.decode_tree(data))


def same_snapshot(a: wire.Snapshot, b: wire.Snapshot) -> bool:
    """Equal fields, states equal bit for bit, restored learners with the same state and
    the same reverse indexes."""
    if a != b or not same(a.state, b.state) or not same(a.run, b.run):
        return False
    if (a.restored is None) != (b.restored is None):
        return False
    if a.restored is None or b.restored is None:
        return True
    return same(a.restored.state(), b.restored.state()) and all(
        x.store.refs == y.store.refs
        for x, y in zip(a.restored.members, b.restored.members, strict=True)
    )


def disagreement(name: str, data: bytes) -> Iterator[str]:
    """How today's decoders differ from the reference ones on ``data``."""
    got, want = outcome(lambda: wire.decode_snapshot(data)), reference_snapshot(data)
    if got[0] != want[0] or (got[0] == "refused" and got[1] != want[1]):
        yield f"{name}: decode_snapshot {got[0]} {got[1]!r}, the reference {want[0]} {want[1]!r}"
    elif got[0] == "decoded" and not same_snapshot(with_index(got[1]), want[1]):
        yield f"{name}: decode_snapshot decoded another snapshot than the reference"
    tree, ref = outcome(lambda: wire.decode_tree(data)), reference_tree(data)
    if tree[0] != ref[0] or (tree[0] == "refused" and tree[1] != ref[1]):
        yield f"{name}: decode_tree {tree[0]} {tree[1]!r}, the reference {ref[0]} {ref[1]!r}"
    elif tree[0] == "decoded":
        (snap, trees), (ref_snap, ref_trees) = tree[1], ref[1]
        if not same_snapshot(snap, ref_snap) or not same(
            [t.arrays() for t in trees], [t.arrays() for t in ref_trees]
        ):
            yield f"{name}: decode_tree decoded another snapshot or other trees"


@pytest.fixture(scope="module")
def bases() -> list[bytes]:
    return fuzz_bases()


def test_valid_snapshots_decode_as_the_reference_decodes_them(bases: list[bytes]) -> None:
    failures = [f for k, data in enumerate(bases) for f in disagreement(f"base {k}", data)]
    assert not failures, "\n".join(failures)


@pytest.mark.slow
def test_fuzzed_payloads_are_decoded_or_refused_as_the_reference_does(bases: list[bytes]) -> None:
    failures: list[str] = []
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # overflow in mutated values
        for n, (name, data) in enumerate(corpus(bases, 3000, seed=25)):
            failures += disagreement(f"{n} {name}", data)
    assert not failures, "\n".join(failures[:20])


def test_a_decoded_snapshot_holds_read_only_views_and_a_learner_of_its_own(
    bases: list[bytes],
) -> None:
    """Arrays sent as they are come back as read-only views (writing raises, so no reader
    changes the message under another); those sent compact are new arrays; the restored
    learner shares no array with the state."""
    snap = wire.decode_snapshot(bases[2])  # a U-Tree with its samples
    assert snap.restored is not None
    tree = snap.state["tree"]
    assert not tree["visits"].flags.writeable and tree["visits"].base is not None
    with pytest.raises(ValueError, match="read-only"):
        tree["visits"][0, 0] = 1
    obs = snap.state["store"]["obs"]
    assert obs.flags.writeable and obs.dtype == np.float64  # sent compact, converted
    state = snap.restored.state()
    for part in ("tree", "store"):
        for name, array in snap.state[part].items():
            assert not np.shares_memory(array, state[part][name]), (part, name)
    member = snap.restored.members[0]
    assert not any(np.shares_memory(member.tree.visits, a) for a in snap.state["tree"].values())


def test_the_codec_without_copies_gives_what_it_gives_with_them() -> None:
    arrays = {
        "f": np.arange(6.0).reshape(2, 3) / 3,
        "compact": np.arange(4.0),
        "i": np.arange(5, dtype=np.int32),
        "b": np.array([True, False]),
        "empty": np.zeros((0, 4)),
    }
    blob = codec.encode({"a": arrays, "n": [1, "x"]}, format="demo", version=1, compact=True)
    copied = codec.decode(blob, format="demo", version=1)
    viewed = codec.decode(blob, format="demo", version=1, copy=False)
    assert same(copied, viewed)
    assert all(a.flags.writeable for a in copied["a"].values())
    assert [a.flags.writeable for a in viewed["a"].values()] == [False, True, False, False, False]
