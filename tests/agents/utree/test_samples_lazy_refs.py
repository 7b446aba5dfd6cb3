"""The reverse index ``SampleStore.refs`` built when first needed after ``load`` (issue 25).

A store loaded from arrays used to build ``refs`` at once; it now builds it when it is
first read or before its rows first change.  Nothing may tell the two apart: the same
index after any operations, and a restored learner that learns on exactly as one whose
index was built at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.learners import restore
from agents.loop import run_episode
from agents.utree import samples
from agents.utree.learner import UTree, UTreeConfig
from agents.utree.samples import SampleStore
from agents.utree.samples_reference import SampleStore as ReferenceStore
from swarmtree.run.config import RunConfig
from tests.agents.utree.test_samples_grow import assert_same_arrays, contents

operations = st.lists(
    st.tuples(
        st.sampled_from(["add"] * 6 + ["split", "load", "retarget", "round trip"] * 2),
        st.integers(0, 10**6),
    ),
    max_size=80,
)


def apply(
    store: SampleStore | ReferenceStore, op: str, value: int, block: int, rng: Any
) -> list[int]:
    """One operation on ``store``; the blocks it made."""
    obs = np.random.default_rng(value).integers(0, 9, 3).astype(float)
    if op == "add":
        store.add(block, obs, value % 2, float(value % 7), obs + 1, value % 5 == 0, value % 11, rng)
    elif op == "split":
        go_left = np.random.default_rng(value).random(store.size(block)) < 0.5
        return list(store.split(block, go_left))
    elif op == "load" and store.size(block) == 0:
        m = value % 30
        data = np.random.default_rng(value)
        store.load_block(
            block,
            data.integers(0, 9, (m, 3)).astype(float),
            data.integers(0, 9, (m, 3)).astype(float),
            data.integers(0, 2, m),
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
    return []


@settings(max_examples=150, deadline=None)
@given(ops=operations, unbiased=st.booleans())
def test_a_deferred_index_is_the_index_built_at_once(
    ops: list[tuple[str, int]], unbiased: bool
) -> None:
    """The same operations on today's store (``refs`` deferred by every round trip
    through ``load``, read only at the end) and on the reference store (built at once):
    the same index and the same samples."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(samples, "MIN_ROWS", 1)
        stores = [
            cls(3, 2, capacity=12, unbiased=unbiased, track_refs=True)
            for cls in (SampleStore, ReferenceStore)
        ]
        rngs = [np.random.default_rng(0), np.random.default_rng(0)]
        live = [[s.allocate() for s in stores]]
        for op, value in ops:
            k = int(np.random.default_rng(value).integers(len(live)))
            made = [
                apply(store, op, value, block, rng)
                for store, rng, block in zip(stores, rngs, live[k], strict=True)
            ]
            if op == "split":
                del live[k]
            live += [list(pair) for pair in zip(*made, strict=True)]
        assert contents(stores[0]) == contents(stores[1])  # reads refs: builds it if deferred
        assert stores[0].refs == stores[0].refs_from_rows()
        assert_same_arrays(stores[0].arrays(), stores[1].arrays())


def test_load_defers_the_index_and_a_store_without_one_has_none() -> None:
    store = SampleStore(2, 2, capacity=4, track_refs=True)
    block = store.allocate()
    store.add(block, (0.0, 1.0), 1, 0.5, (1.0, 1.0), False, 3, np.random.default_rng(0))
    store.load(store.arrays())
    assert store._refs is None  # deferred, not built
    assert store.refs == {3: {0: 1}}
    plain = SampleStore(2, 2, capacity=4)
    plain.load(store.arrays())
    assert plain._refs == {} and plain.refs == {}


@pytest.mark.parametrize("eager", [False, True])
def test_a_restored_learner_learns_on_as_one_whose_index_was_built_at_once(eager: bool) -> None:
    """A U-Tree that examines every leaf (it keeps ``refs``), learned, then restored twice
    from its state: with the index read at once and without, 30 more episodes each give
    the same state, bit for bit, and the same index."""
    config = RunConfig(
        opponents="offender",
        max_cycles=60,
        learner="utree",
        utree=UTreeConfig(criterion="var", threshold=-1.0, examine="all"),
    )
    task = config.make_task(1)
    learner = config.make_learner(task, np.random.default_rng(2))
    for _ in range(40):
        run_episode(learner, task)
    state = learner.state()
    runs = []
    for read_first in (eager, True):
        again = restore(state)
        assert isinstance(again, UTree) and again.store.track_refs
        if read_first:
            _ = again.store.refs
        task = config.make_task(5)
        for _ in range(30):
            run_episode(again, task)
        runs.append(again)
    a, b = (r.state() for r in runs)
    assert a.keys() == b.keys()
    for name in ("tree", "store"):
        assert_same_arrays(a[name], b[name])
    assert a["rng"] == b["rng"] and a["episodes"] == b["episodes"]
    assert runs[0].store.refs == runs[1].store.refs == runs[0].store.refs_from_rows()
