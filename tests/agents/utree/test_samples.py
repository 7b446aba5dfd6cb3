"""Both sample stores: capacity, replacement, splitting, round trips."""

from __future__ import annotations

import collections

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.utree.samples import SampleStore, block_rows, reverse_index


def fill(store: SampleStore, block: int, n: int, actions, rng, start: int = 0) -> None:
    for i in range(start, start + n):
        a = int(actions[i % len(actions)])
        store.add(block, (i, -i), a, float(i), (i + 1, 0), False, 0, rng)


def test_biased_store_keeps_360_and_replaces_uniformly() -> None:
    store = SampleStore(2, 6, capacity=360, unbiased=False)
    block = store.allocate()
    rng = np.random.default_rng(0)
    fill(store, block, 360, [0], rng)
    assert store.size(block) == 360
    replaced = collections.Counter()
    for i in range(36_000):
        before = store.obs[store.rows(block), 1].copy()
        store.add(block, (-1.0, 1000.0 + i), 5, 0.0, (0, 0), False, 0, rng)
        after = store.obs[store.rows(block), 1]
        changed = np.flatnonzero(before != after)
        assert len(changed) == 1
        replaced.update(changed.tolist())
    assert store.size(block) == 360
    counts = np.array([replaced[i] for i in range(360)])
    assert counts.min() > 50 and counts.max() < 160  # ~100 each


def test_unbiased_store_replaces_within_the_same_action() -> None:
    store = SampleStore(2, 6, capacity=360, unbiased=True)
    block = store.allocate()
    rng = np.random.default_rng(1)
    fill(store, block, 600, list(range(6)), rng)  # 100 per action: 60 kept each
    rows = store.rows(block)
    assert len(rows) == 360
    assert collections.Counter(store.action[rows].tolist()) == {a: 60 for a in range(6)}
    kept_other = store.obs[rows][store.action[rows] != 2].copy()
    fill(store, block, 500, [2], rng, start=10_000)
    rows = store.rows(block)
    assert collections.Counter(store.action[rows].tolist()) == {a: 60 for a in range(6)}
    np.testing.assert_array_equal(store.obs[rows][store.action[rows] != 2], kept_other)


def test_unbiased_store_needs_an_even_split_over_actions() -> None:
    with pytest.raises(ValueError, match="evenly"):
        SampleStore(2, 7, capacity=360, unbiased=True)


@pytest.mark.parametrize("unbiased", [False, True])
def test_split_partitions_every_sample_in_order(unbiased: bool) -> None:
    store = SampleStore(2, 3, capacity=30, unbiased=unbiased)
    block = store.allocate()
    rng = np.random.default_rng(2)
    fill(store, block, 24, [0, 1, 2], rng)
    rows = store.rows(block)
    obs = store.obs[rows].copy()
    go_left = obs[:, 0] % 3 == 0
    left, right = store.split(block, go_left)
    assert block in store.free
    for child, mask in ((left, go_left), (right, ~go_left)):
        got = store.obs[store.rows(child)]
        np.testing.assert_array_equal(got, obs[mask])  # same samples, same order
    assert store.size(left) + store.size(right) == 24


@pytest.mark.parametrize("unbiased", [False, True])
def test_array_round_trip_continues_identically(unbiased: bool) -> None:
    def build() -> tuple[SampleStore, list[int]]:
        store = SampleStore(2, 3, capacity=30, unbiased=unbiased)
        blocks = [store.allocate() for _ in range(3)]
        rng = np.random.default_rng(3)
        for b in blocks:
            fill(store, b, 40, [0, 1, 2], rng)
        store.split(blocks[1], store.obs[store.rows(blocks[1]), 0] < 20)
        return store, blocks

    store, blocks = build()
    copy = SampleStore(2, 3, capacity=30, unbiased=unbiased)
    copy.load(store.arrays())
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    for s, rng in ((store, rng_a), (copy, rng_b)):
        new = s.allocate()
        fill(s, blocks[0], 30, [2, 0], rng, start=500)
        fill(s, new, 5, [1], rng)
    for name, array in store.arrays().items():
        np.testing.assert_array_equal(copy.arrays()[name], array)


def test_load_refuses_inconsistent_arrays() -> None:
    store = SampleStore(2, 3, capacity=30, unbiased=True)
    fill(store, store.allocate(), 10, [0, 1], np.random.default_rng(0))
    arrays = store.arrays()
    arrays["obs"] = arrays["obs"][:-1]
    with pytest.raises(ValueError, match="holds 9 rows, not 10"):
        SampleStore(2, 3, capacity=30, unbiased=True).load(arrays)
    arrays = store.arrays()
    arrays["fill"][0, 0] = 11
    with pytest.raises(ValueError, match="fill counts"):
        SampleStore(2, 3, capacity=30, unbiased=True).load(arrays)


# ---------------------------------------------------------------- many blocks at once


def _rows_one_by_one(store: SampleStore, blocks: list[int]) -> np.ndarray:
    """The brute-force reference of ``rows_of``: ``rows`` of each block, joined."""
    parts = [store.rows(b) for b in blocks]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def _refs_one_by_one(store: SampleStore) -> dict[int, dict[int, int]]:
    """The brute-force reference of ``refs_from_rows``: one block at a time."""
    out: dict[int, dict[int, int]] = {}
    for block in range(store.n_blocks):
        rows = store.rows(block)
        for node in store.next_leaf[rows[~store.done[rows]]].tolist():
            entry = out.setdefault(node, {})
            entry[block] = entry.get(block, 0) + 1
    return out


@st.composite
def stores(draw: st.DrawFn) -> SampleStore:
    """A store of random blocks, fills, terminal flags and next leaves (some released)."""
    a = draw(st.integers(1, 4))
    unbiased = draw(st.booleans())
    store = SampleStore(2, a, capacity=a * draw(st.integers(1, 4)), unbiased=unbiased)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    blocks = [store.allocate() for _ in range(draw(st.integers(0, 9)))]
    for block in blocks:
        for i in range(draw(st.integers(0, 2 * store.capacity))):
            action = int(rng.integers(a))
            done = bool(rng.random() < 0.3)
            next_leaf = int(rng.choice([0, 1, 5, 2**40, -3]))
            store.add(block, (i, 0), action, 0.0, (i, 1), done, next_leaf, rng)
    for block in blocks[::3]:
        store.release(block)
    return store


@settings(max_examples=80, deadline=None)
@given(store=stores(), data=st.data())
def test_rows_of_and_the_reverse_index_equal_their_block_by_block_references(
    store: SampleStore, data: st.DataObject
) -> None:
    everything = list(range(store.n_blocks))
    np.testing.assert_array_equal(
        store.rows_of(np.arange(store.n_blocks)), _rows_one_by_one(store, everything)
    )
    some = data.draw(st.lists(st.sampled_from(everything), max_size=12)) if everything else []
    got = store.rows_of(np.array(some, dtype=np.int64))
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, _rows_one_by_one(store, some))
    assert store.refs_from_rows() == _refs_one_by_one(store)


def test_reverse_index_of_nodes_too_far_apart_for_one_key() -> None:
    nodes = np.array([2**62, -(2**62), 2**62, 7], dtype=np.int64)
    blocks = np.array([3, 1, 3, 0], dtype=np.int64)
    assert reverse_index(nodes, blocks) == {-(2**62): {1: 1}, 7: {0: 1}, 2**62: {3: 2}}
    assert block_rows(np.zeros(0, np.int64), np.zeros((0, 2), np.int64), 4, 2).shape == (0,)
