"""Action selection over one state's action values, with ties broken at random.

The values come as a Python list (``ndarray.tolist()`` of a row): on six
values, list operations are several times faster than numpy calls.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def greedy(values: Sequence[float], rng: np.random.Generator) -> int:
    """An action of largest value, uniformly among ties.

    Draws from ``rng`` only when there is a tie.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> greedy([0.0, 2.0, 1.0], rng)
    1
    >>> sorted({greedy([1.0, 0.0, 1.0], rng) for _ in range(50)})
    [0, 2]
    """
    best = max(values)
    if values.count(best) == 1:
        return values.index(best)
    ties = [i for i, v in enumerate(values) if v == best]
    return ties[int(rng.random() * len(ties))]


def epsilon_greedy(values: Sequence[float], epsilon: float, rng: np.random.Generator) -> int:
    """With probability ``epsilon`` a uniformly random action, else ``greedy``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> epsilon_greedy([0.0, 5.0], 0.0, rng)
    1
    >>> sorted({epsilon_greedy([0.0, 5.0], 1.0, rng) for _ in range(50)})
    [0, 1]
    """
    if rng.random() < epsilon:
        return int(rng.random() * len(values))
    return greedy(values, rng)
