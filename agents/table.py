"""Action values of the visited states only: a key index and a growing array.

A state is stored the first time it is seen, so a task with millions of
possible states (football against midfielders: about 3 million) costs memory
for the states actually visited.  The values are one ``(capacity, n_actions)``
float64 array; the keys are kept in insertion order, so the whole table is two
arrays (``keys()``, ``values()``) for checkpoints and transport.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np
from numpy.typing import NDArray


class StateTable:
    """Visited-states-only action-value table.

    Examples
    --------
    >>> t = StateTable(n_actions=2)
    >>> t.row((3, 4)), t.row((5, 6)), t.row((3, 4))
    (0, 1, 0)
    >>> t.find((9, 9)) is None, len(t)
    (True, 2)
    """

    def __init__(self, n_actions: int, capacity: int = 1024) -> None:
        self.n_actions = n_actions
        self.index: dict[Hashable, int] = {}
        self.q: NDArray[np.float64] = np.zeros((capacity, n_actions))

    def __len__(self) -> int:
        return len(self.index)

    def row(self, key: Hashable) -> int:
        """The row of ``key``, added (with zero values) if it is new."""
        i = self.index.get(key)
        if i is None:
            i = len(self.index)
            if i == len(self.q):
                grown = np.zeros((2 * len(self.q), self.n_actions))
                grown[:i] = self.q
                self.q = grown
            self.index[key] = i
        return i

    def find(self, key: Hashable) -> int | None:
        """The row of ``key``, or None if it was never visited."""
        return self.index.get(key)

    def keys(self) -> list[Hashable]:
        """Keys in row order."""
        return list(self.index)

    def values(self) -> NDArray[np.float64]:
        """The ``(len(self), n_actions)`` values (a view)."""
        return self.q[: len(self.index)]

    def load(self, keys: Sequence[Hashable], values: NDArray[np.float64]) -> None:
        """Replace the contents by ``keys`` with their ``values`` rows."""
        if len(keys) != len(values) or values.shape[1:] != (self.n_actions,):
            raise ValueError(
                f"{len(keys)} keys and values of shape {values.shape} do not match "
                f"(expected ({len(keys)}, {self.n_actions}))"
            )
        self.index = {k: i for i, k in enumerate(keys)}
        if len(self.index) != len(keys):
            raise ValueError("duplicate keys")
        self.q = np.zeros((max(1024, 2 * len(keys)), self.n_actions))
        self.q[: len(keys)] = values
