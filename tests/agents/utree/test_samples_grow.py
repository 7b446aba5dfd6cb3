"""The store that grows with its samples (issue 25) against the one reserved at capacity.

``agents.utree.samples_reference`` is the store as it stood before: every block
``capacity`` rows.  Today's must hold the same samples in the same order, replace
the same ones when a block is full, encode the same arrays, and make a learner
learn the same episodes; while its memory follows the samples it holds, not the
capacity of its blocks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import agents.utree.learner as learner_module
from agents.utree import samples
from agents.utree.learner import UTreeConfig
from agents.utree.samples import SampleStore
from agents.utree.samples_reference import SampleStore as ReferenceStore
from lab.runner import train
from swarmtree.run.config import RunConfig

ROW_BYTES = 2 * 9 * 8 + 8 + 8 + 1 + 8 + 8  # obs, next_obs, action, reward, done, next_leaf, owner


def reference_nbytes(store: ReferenceStore) -> int:
    names = ("obs", "next_obs", "action", "reward", "done", "next_leaf", "fill", "added")
    return sum(getattr(store, name).nbytes for name in names)


def contents(store: SampleStore | ReferenceStore) -> dict[str, Any]:
    """What a store holds, wherever its rows lie: each block's samples in order."""
    blocks = {}
    for block in range(store.n_blocks):
        rows = store.rows(block)
        blocks[block] = (
            store.fill[block].tolist(),
            int(store.added[block]),
            store.obs[rows].tolist(),
            store.next_obs[rows].tolist(),
            store.action[rows].tolist(),
            store.reward[rows].tolist(),
            store.done[rows].tolist(),
            store.next_leaf[rows].tolist(),
        )
    return {"blocks": blocks, "free": list(store.free), "refs": store.refs}


def assert_same_arrays(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert list(a) == list(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name, strict=True)


operations = st.lists(
    st.tuples(
        st.sampled_from(["add"] * 8 + ["split", "allocate", "load", "retarget", "round trip"]),
        st.integers(0, 10**6),
    ),
    max_size=120,
)


@settings(max_examples=150, deadline=None)
@given(
    ops=operations,
    unbiased=st.booleans(),
    capacity=st.sampled_from([4, 12]),
    refs=st.booleans(),
)
def test_the_growing_store_holds_what_the_reference_holds(
    ops: list[tuple[str, int]], unbiased: bool, capacity: int, refs: bool
) -> None:
    """The same operations, with the same random streams, on both stores: the same
    samples in every block, the same replacements, the same arrays.  The growing
    store starts from one row, so that runs move, arrays grow and compact often."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(samples, "MIN_ROWS", 1)
        run_operations(ops, unbiased, capacity, refs)


def run_operations(ops: list[tuple[str, int]], unbiased: bool, capacity: int, refs: bool) -> None:
    n_actions = 2
    stores = [
        cls(3, n_actions, capacity=capacity, unbiased=unbiased, track_refs=refs)
        for cls in (SampleStore, ReferenceStore)
    ]
    rngs = [np.random.default_rng(0), np.random.default_rng(0)]
    live = [[s.allocate() for s in stores]]  # each live block: its id in both stores
    for op, value in ops:
        pick = np.random.default_rng(value)
        k = int(pick.integers(len(live)))
        obs = pick.integers(0, 9, 3).astype(float)
        made: list[list[int]] = []
        for store, rng, block in zip(stores, rngs, live[k], strict=True):
            if op == "add":
                action, reward, done = value % n_actions, float(value % 7), value % 5 == 0
                store.add(block, obs, action, reward, obs + 1, done, value % 11, rng)
            elif op == "split":
                go_left = np.random.default_rng(value).random(store.size(block)) < 0.5
                made.append(list(store.split(block, go_left)))
            elif op == "allocate":
                made.append([store.allocate()])
            elif op == "load" and store.size(block) == 0:
                m = value % (3 * capacity)
                data = np.random.default_rng(value)
                store.load_block(
                    block,
                    data.integers(0, 9, (m, 3)).astype(float),
                    data.integers(0, 9, (m, 3)).astype(float),
                    data.integers(0, n_actions, m),
                    data.normal(size=m),
                    data.random(m) < 0.2,
                    data.integers(0, 20, m),
                    rng,
                )
            elif op == "retarget":
                rows = store.rows(block)[::2]
                store.retarget(rows, np.full(len(rows), value % 13))
            elif op == "round trip":
                store.load(store.arrays())
        if op == "split":
            del live[k]
        live += [list(pair) for pair in zip(*made, strict=True)]
        assert contents(stores[0]) == contents(stores[1])
    assert_same_arrays(stores[0].arrays(), stores[1].arrays())
    assert_same_arrays(stores[0].arrays(samples=False), stores[1].arrays(samples=False))
    if refs:
        assert stores[0].refs == stores[0].refs_from_rows()


def test_runs_move_grow_and_compact_and_hold_the_same_samples(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A long life of adds and splits: the growing store compacts and grows its arrays
    many times and still holds what the reference holds."""
    compactions = []
    real = SampleStore._compact

    def counted(self: SampleStore, rows: int) -> None:
        compactions.append(rows)
        real(self, rows)

    monkeypatch.setattr(SampleStore, "_compact", counted)
    monkeypatch.setattr(samples, "MIN_ROWS", 1)
    ops = [("add", i) for i in range(3000)]
    ops[::40] = [("split", i) for i in range(0, 3000, 40)]
    run_operations(ops, unbiased=True, capacity=12, refs=True)
    assert len(compactions) >= 5


def test_memory_follows_the_samples_held_not_the_capacity() -> None:
    """2,000 blocks: the store's bytes after N samples are O(N) and the same for a
    capacity of 360 or 3,600; the reference's are 2,000 x capacity rows from the start."""
    blocks, rng = 2000, np.random.default_rng(1)
    picks = rng.integers(0, blocks, 60_000)
    actions = rng.integers(0, 6, 60_000)
    sizes: dict[int, list[int]] = {}
    for capacity in (360, 3600):
        store = SampleStore(9, 6, capacity=capacity, track_refs=True)
        for _ in range(blocks):
            store.allocate()
        sizes[capacity] = [store.nbytes()]
        held = 0
        for n in (1_000, 10_000, 60_000):
            for i in range(held, n):
                obs = np.full(9, i % 7, dtype=float)
                store.add(int(picks[i]), obs, int(actions[i]), 1.0, obs, False, 0, rng)
            held = n
            sizes[capacity].append(store.nbytes())
    per_block = store.fill.nbytes + store.added.nbytes + store.start.nbytes + store.room.nbytes
    for n, got in zip((1_000, 10_000, 60_000), sizes[360][1:], strict=True):
        # each segment's room at most doubles what it holds; runs left behind and
        # the arrays' doubling add at most as much again, twice
        assert got <= per_block + 8 * ROW_BYTES * n, (n, got)
    assert sizes[360] == sizes[3600]  # no block reached 60 per action: capacity is not read
    reference = ReferenceStore(9, 6, capacity=360)
    for _ in range(blocks):
        reference.allocate()
    assert reference_nbytes(reference) > 20 * sizes[360][1]  # the control: at capacity


def test_a_loaded_store_holds_its_samples_exactly() -> None:
    """Restored from its arrays (a checkpoint, a snapshot), a store reserves one row a
    sample: a 2,000-block store of 75,000 samples, 12 MiB, not 116 MiB."""
    rng = np.random.default_rng(2)
    store = SampleStore(9, 6, capacity=360)
    for _ in range(2000):
        store.allocate()
    for _ in range(75_000):
        obs = rng.integers(0, 8, 9).astype(float)
        store.add(int(rng.integers(2000)), obs, int(rng.integers(6)), 0.0, obs, False, 0, rng)
    again = SampleStore(9, 6, capacity=360)
    again.load(store.arrays())
    assert_same_arrays(again.arrays(), store.arrays())
    rows = len(again.owner)
    assert rows == 75_000
    assert again.nbytes() < 75_000 * ROW_BYTES + 2000 * 4 * 6 * 8 + (1 << 16)


@pytest.mark.slow
def test_learning_with_either_store_writes_the_same_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """1,500 SMGR episodes against offenders: the same episodes.csv and the same
    checkpoint bytes with today's store and with the one reserved at capacity."""
    config = RunConfig(
        opponents="offender",
        learner="utree",
        utree=UTreeConfig(criterion="smgr", threshold=0.05),
        episodes=1500,
        greedy_episodes=20,
    )
    new = train(config, tmp_path / "new", progress=False)
    monkeypatch.setattr(learner_module, "SampleStore", ReferenceStore)
    old = train(config, tmp_path / "old", progress=False)
    for name in ("episodes.csv", "learner.ckpt"):
        assert (tmp_path / "new" / name).read_bytes() == (tmp_path / "old" / name).read_bytes()
    timing = {"train_seconds", "steps_per_second"}
    assert {k: v for k, v in new.items() if k not in timing} == {
        k: v for k, v in old.items() if k not in timing
    }
    assert new["leaves"] >= 50  # the tree grew: splits moved samples between blocks
