"""A robot's tree queries answered in Zenoh's callback when their bytes are ready.

``Inbox`` hands every query to the robot's loop, except a tree query whose bytes are
encoded already for the learner as the loop last saw it (``TreeGate.ready``): that one
is answered in the callback.  Checked here in process with a stand-in for
``zenoh.Query`` (the real path, robot processes answering ``swarmtree tree get``, is
in ``test_cli.py`` and ``test_attacks.py``).
"""

from __future__ import annotations

from broker.agent import Inbox, TreeGate

KEY = "swarmtree/t1/robots/r1/tree"


class FakeQuery:
    """What the callback uses of a ``zenoh.Query``: its parameters and its replies."""

    def __init__(self, parameters: str = "samples=0") -> None:
        self.parameters = parameters
        self.replies: list[tuple[str, bytes]] = []
        self.errors: list[str] = []

    def __enter__(self) -> FakeQuery:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def reply(self, key: str, payload: bytes, encoding: object = None) -> None:
        self.replies.append((key, payload))

    def reply_err(self, text: str) -> None:
        self.errors.append(text)


def _gate(stamp: tuple[int, ...]) -> TreeGate:
    """A gate holding an encoded snapshot (without samples) of the learner at ``stamp``;
    the snapshot itself is a stand-in: only its identity is read."""
    gate = TreeGate()
    snap = object()
    gate.latest[False] = (stamp, snap)  # type: ignore[assignment]
    gate.encoded[False] = (id(snap), b"tree bytes")
    return gate


def test_a_tree_query_whose_bytes_are_ready_is_answered_in_the_callback() -> None:
    gate = _gate((3, 1, 40))
    gate.current = (3, 1, 40)
    inbox = Inbox(trees=gate, tree_key=KEY)
    query = FakeQuery()
    inbox.handler("tree")(query)  # type: ignore[arg-type]
    assert query.replies == [(KEY, b"tree bytes")]
    assert inbox.queue.empty()  # the loop never saw it
    assert gate.in_hand == 0  # admitted and released


def test_control_stale_or_missing_bytes_go_to_the_loop() -> None:
    """The learner moved on since the bytes were made, samples are asked for (none are
    encoded), the parameter is malformed, or the inbox has no tree key: each query is
    queued for the loop, which makes (or refuses) the answer."""
    cases = [
        ((3, 1, 41), "samples=0", KEY),  # an episode later
        ((3, 1, 40), "samples=1", KEY),  # with samples: not encoded
        ((3, 1, 40), "samples=x", KEY),  # the loop refuses it, naming the parameter
        ((3, 1, 40), "samples=0", ""),  # no tree key: every query through the loop
    ]
    for current, parameters, key in cases:
        gate = _gate((3, 1, 40))
        gate.current = current
        inbox = Inbox(trees=gate, tree_key=key)
        query = FakeQuery(parameters)
        inbox.handler("tree")(query)  # type: ignore[arg-type]
        assert query.replies == [] and query.errors == [], (current, parameters, key)
        assert inbox.queue.get_nowait() == ("tree", query)
        assert gate.in_hand == 1  # still in hand until the loop answers


def test_the_ready_bytes_are_the_encoding_of_the_latest_snapshot_only() -> None:
    """A newer snapshot offered after the encoding makes the old bytes unready until the
    outbox encodes it."""
    gate = _gate((1, 0, 5))
    gate.current = (1, 0, 5)
    assert gate.ready(False) == b"tree bytes"
    gate.latest[False] = ((1, 0, 5), object())  # type: ignore[assignment]
    assert gate.ready(False) is None
