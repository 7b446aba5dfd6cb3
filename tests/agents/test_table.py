"""The visited-states table."""

from __future__ import annotations

import numpy as np
import pytest

from agents.table import StateTable


def test_rows_grow_past_the_initial_capacity() -> None:
    table = StateTable(n_actions=3, capacity=4)
    rows = [table.row((i, i + 1)) for i in range(100)]
    assert rows == list(range(100))
    table.q[57, 2] = 1.5
    table.row((999,))
    assert table.q[57, 2] == 1.5
    assert len(table) == 101 and table.values().shape == (101, 3)


def test_find_never_inserts() -> None:
    table = StateTable(n_actions=2)
    assert table.find((1,)) is None
    assert len(table) == 0


def test_load_round_trip() -> None:
    table = StateTable(n_actions=2)
    for i in range(10):
        table.q[table.row((i,))] = [i, -i]
    copy = StateTable(n_actions=2)
    copy.load(table.keys(), table.values().copy())
    assert copy.keys() == table.keys()
    np.testing.assert_array_equal(copy.values(), table.values())


def test_load_rejects_mismatched_arrays() -> None:
    table = StateTable(n_actions=2)
    with pytest.raises(ValueError, match="do not match"):
        table.load([(1,), (2,)], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="duplicate"):
        table.load([(1,), (1,)], np.zeros((2, 2)))
