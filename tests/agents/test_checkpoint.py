"""The checkpoint codec: round trips, and refusal of everything that is not one."""

from __future__ import annotations

import hashlib

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from agents.checkpoint import decode, encode, rng_from_state, rng_state
from agents.learners import restore
from agents.loop import run_episode
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.learner import UTree, UTreeConfig
from env.football.game import FootballConfig, SingleLearnerTask
from swarmtree.errors import CheckpointError

arrays = st.one_of(
    hnp.arrays(
        np.float64,
        hnp.array_shapes(min_dims=0, max_dims=3, max_side=5),
        elements=st.floats(allow_nan=False, allow_infinity=False),
    ),
    hnp.arrays(np.int64, hnp.array_shapes(min_dims=1, max_dims=2, max_side=6)),
    hnp.arrays(np.int32, hnp.array_shapes(min_dims=1, max_dims=2, max_side=6)),
    hnp.arrays(np.bool_, hnp.array_shapes(min_dims=1, max_dims=2, max_side=6)),
)
leaves = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=20),
    arrays,
)
states = st.recursive(
    leaves,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)


def same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return isinstance(b, list) and len(a) == len(b) and all(map(same, a, b))
    return a == b and type(a) is type(b)


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(state=st.dictionaries(st.text(max_size=8), states, max_size=5))
def test_round_trip(state) -> None:
    assert same(state, decode(encode(state)))


def envelope(payload: bytes, **changes) -> bytes:
    fields = {
        "format": "swarmtree.checkpoint",
        "version": 1,
        "compression": "zlib",
        "sha256": hashlib.sha256(payload).hexdigest(),
        "payload": payload,
    }
    fields.update(changes)
    return msgpack.packb(fields, use_bin_type=True)


def zpack(obj) -> bytes:
    import zlib

    return zlib.compress(msgpack.packb(obj, use_bin_type=True))


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "not a valid msgpack"),
        (b"\x00\x01garbage", "not a valid msgpack|not a swarmtree checkpoint"),
        (msgpack.packb({"format": "pickle"}), "not a swarmtree checkpoint"),
        (msgpack.packb([1, 2, 3]), "not a swarmtree checkpoint"),
        (envelope(zpack({"a": 1}), version=2), "version 2 is not supported"),
        (envelope(zpack({"a": 1}), sha256="0" * 64), "damaged"),
        (envelope(b"not zlib"), "does not inflate"),
        (envelope(zpack({"x": float("nan")})), "non-finite"),
        (envelope(zpack({"x": msgpack.ExtType(7, b"boom")})), "extension type 7"),
        (envelope(zpack({"x": {"__array__": ["<f8", [2], b"\x00" * 8]}})), "cannot hold 8 bytes"),
        (envelope(zpack({"x": {"__array__": ["O", [1], b"\x00"]}})), "dtype 'O'"),
        (envelope(zpack({"x": {"__array__": ["<f8", [1], np.array([np.nan]).tobytes()]}})), "NaN"),
        (envelope(zpack([1])), "payload must be a map"),
    ],
)
def test_refused(data: bytes, message: str) -> None:
    with pytest.raises(CheckpointError, match=message):
        decode(data)


def test_deep_nesting_is_refused_not_a_crash() -> None:
    deep: dict = {}
    node = deep
    for _ in range(40):
        node["a"] = {}
        node = node["a"]
    with pytest.raises(CheckpointError, match="deeper"):
        decode(envelope(zpack(deep)))
    with pytest.raises(CheckpointError, match="deeper"):
        encode(deep)


def test_every_flipped_byte_is_caught() -> None:
    data = bytearray(encode({"values": np.arange(50.0), "name": "x"}))
    rng = np.random.default_rng(0)
    for position in rng.choice(len(data), size=60, replace=False):
        damaged = bytearray(data)
        damaged[position] ^= 0xFF
        with pytest.raises(CheckpointError):
            decode(bytes(damaged))


def test_generator_round_trip_continues_the_stream() -> None:
    rng = np.random.default_rng(12)
    rng.random(7)
    copy = rng_from_state(decode(encode({"rng": rng_state(rng)}))["rng"])
    np.testing.assert_array_equal(rng.random(100), copy.random(100))
    with pytest.raises(CheckpointError, match="invalid generator"):
        rng_from_state({"bit_generator": "MT19937"})


@pytest.mark.parametrize("kind", ["sarsa", "utree-sands", "utree-ks"])
def test_restored_learner_continues_identically(kind: str) -> None:
    config = FootballConfig(opponents=("offender", "offender"), max_cycles=200)

    def make():
        rng = np.random.default_rng(3)
        if kind == "sarsa":
            return Sarsa(6, SarsaConfig(), rng)
        criterion = kind.split("-")[1]
        return UTree(
            9,
            6,
            UTreeConfig(criterion=criterion, threshold=0.001 if criterion == "sands" else 1.0),
            rng,
        )

    learner, task = make(), SingleLearnerTask(config, seed=4)
    for _ in range(60):
        run_episode(learner, task)
    copy = restore(decode(encode(learner.state())))
    task_copy = SingleLearnerTask(config, seed=0)
    task_copy.np_random = rng_from_state(rng_state(task.np_random))
    for _ in range(40):
        assert run_episode(learner, task) == run_episode(copy, task_copy)
    assert same(learner.state(), copy.state())


def test_tampered_tree_is_refused() -> None:
    learner = UTree(9, 6, UTreeConfig(criterion="var", threshold=-1.0), np.random.default_rng(0))
    task = SingleLearnerTask(FootballConfig(max_cycles=100), seed=1)
    for _ in range(30):
        run_episode(learner, task)
    assert learner.size > 1
    state = decode(encode(learner.state()))
    state["tree"]["left"][0] = 0  # a cycle
    with pytest.raises(CheckpointError, match="invalid U-Tree arrays"):
        restore(state)
    state = decode(encode(learner.state()))
    state["block_of"][0] = 5  # an internal node with samples
    with pytest.raises(CheckpointError, match="sample-block map"):
        restore(state)
    with pytest.raises(CheckpointError, match="unknown learner kind"):
        restore({"kind": "dqn"})
