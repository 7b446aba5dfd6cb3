"""A 16-bit xorshift generator small enough for an 8-bit micro-controller.

Python, the exported C (``agents/compact/export.py``) and the AVR build draw the
same stream from the same seed, so a learner's run can be replayed on each.

The generator is Marsaglia's xorshift on a 16-bit word with the shift triple
(7, 9, 8)::

    x ^= x << 7     (kept to 16 bits)
    x ^= x >> 9
    x ^= x << 8     (kept to 16 bits)

Its state is a nonzero ``uint16``; the triple gives the full period 65535 (every
nonzero value once, checked in ``tests/agents/compact/test_rng.py``).

Serial correlation: the bounded draw ``below`` keeps the low bits of the state,
and xorshift's low bits of consecutive states are linearly related (the low
three bits of the next state are those of this one xor its bits 2-4 and 9-11).
Counted over the whole period (``period_draws``), each value of ``below(n)`` is
equally likely (up to the missing zero state), but a draw repeats the previous
one more often than ``1/n`` where rejection thins the stream: 0.2184 at
``n = 5`` (1/5 expected), 0.2000 at ``n = 6`` (1/6), 0.1607 at ``n = 7`` (1/7),
exactly ``1/n`` at ``n = 2, 3, 4, 8, 16``.  The thesis specifies no generator
("a uniform random number", sec. 3.3.3); what this does to the roulette is
measured in the chapter-3 report (``lab.chapter3.roulette_exactness``).

References
----------
G. Marsaglia, "Xorshift RNGs", Journal of Statistical Software 8(14), 2003;
the (7, 9, 8) triple for 16 bits is from J. Metcalf's notes on 16-bit xorshift.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from swarmtree.errors import ConfigError

PERIOD = 65535
"""Length of the cycle through the nonzero 16-bit states."""


def seed_state(seed: int) -> int:
    """The generator state (1..65535) of an integer seed: ``seed % 65535 + 1``.

    Examples
    --------
    >>> seed_state(0), seed_state(1), seed_state(65534), seed_state(65535)
    (1, 2, 65535, 1)
    """
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(f"seed must be an integer, got {seed!r}")
    return seed % PERIOD + 1


def step(x: int) -> int:
    """One xorshift step of a nonzero 16-bit state (pure).

    Examples
    --------
    >>> step(1), step(step(1))
    (33153, 24609)
    """
    x ^= (x << 7) & 0xFFFF
    x ^= x >> 9
    x ^= (x << 8) & 0xFFFF
    return x


def mask_for(n: int) -> int:
    """The smallest all-ones mask ``2**k - 1`` with ``mask >= n - 1`` (no division).

    Examples
    --------
    >>> mask_for(1), mask_for(2), mask_for(3), mask_for(4), mask_for(5), mask_for(723)
    (0, 1, 3, 3, 7, 1023)
    """
    mask = 0
    while mask < n - 1:
        mask = (mask << 1) | 1
    return mask


class Xorshift16:
    """The 16-bit xorshift (7, 9, 8) generator with a division-free bounded draw.

    Parameters
    ----------
    seed
        Any integer; the state is ``seed % 65535 + 1`` (``seed_state``), so
        seed 0 starts from state 1.

    Examples
    --------
    >>> g = Xorshift16(0)
    >>> g.state, g.next(), g.next(), g.state
    (1, 33153, 24609, 24609)
    >>> Xorshift16(7).below(3)
    3
    """

    def __init__(self, seed: int) -> None:
        self._x = seed_state(seed)

    @property
    def state(self) -> int:
        """The current state, 1..65535 (the last value drawn)."""
        return self._x

    @state.setter
    def state(self, value: int) -> None:
        if not isinstance(value, int) or not 1 <= value <= 0xFFFF:
            raise ConfigError(f"xorshift state must be an integer in [1, 65535], got {value!r}")
        self._x = value

    def next(self) -> int:
        """Advance and return the new state, an integer in [1, 65535]."""
        x = self._x
        x ^= (x << 7) & 0xFFFF
        x ^= x >> 9
        x ^= (x << 8) & 0xFFFF
        self._x = x
        return x

    def below(self, n: int) -> int:
        """An integer in [1, n] (n in 1..65535) by rejection on a masked draw.

        The exact procedure, which the C and AVR code repeat: ``mask`` is the
        smallest ``2**k - 1`` with ``mask >= n - 1`` (``mask_for``); draw
        ``v = next() & mask`` until ``v < n``; return ``v + 1``.  At least one
        value is always drawn (also for ``n == 1``), and each attempt is accepted
        with probability above 1/2.  Only shifts, ands and comparisons are used.

        Uniformity: over one full period the low ``k`` bits take every value
        ``2**(16-k)`` times except 0, which the missing zero state leaves
        ``2**(16-k) - 1`` times; so 1 is drawn with a relative deficit of
        ``2**(k-16)`` (1/64 of its probability at ``k = 10``, ``n <= 1024``).
        """
        if n < 1 or n > 0xFFFF:
            raise ConfigError(f"below(n) needs n in [1, 65535], got {n!r}")
        mask = mask_for(n)
        x = self._x
        while True:
            x ^= (x << 7) & 0xFFFF
            x ^= x >> 9
            x ^= (x << 8) & 0xFFFF
            v = x & mask
            if v < n:
                self._x = x
                return v + 1


@lru_cache(maxsize=1)
def _period_states() -> NDArray[np.int64]:
    """The 65535 states from state 1 on, in order (read-only)."""
    states = np.empty(PERIOD, dtype=np.int64)
    x = 1
    for i in range(PERIOD):
        x = step(x)
        states[i] = x
    states.flags.writeable = False
    return states


def period_draws(n: int) -> NDArray[np.int64]:
    """Every value ``below(n)`` returns over one full period, in stream order.

    The generator runs through all 65535 nonzero states in one cycle, so the
    draws of ``below(n)`` from any seed are a stretch of this cyclic sequence
    (from seed 0, its start): the exact ground truth for frequencies and
    serial statistics, with no sampling error.

    Examples
    --------
    >>> g = Xorshift16(0)
    >>> period_draws(3)[:6].tolist() == [g.below(3) for _ in range(6)]
    True
    >>> d = period_draws(6)
    >>> len(d), round(float(np.mean(d == np.roll(d, -1))), 4)
    (49151, 0.2)
    """
    if n < 1 or n > 0xFFFF:
        raise ConfigError(f"period_draws(n) needs n in [1, 65535], got {n!r}")
    values = _period_states() & mask_for(n)
    out: NDArray[np.int64] = values[values < n] + 1
    return out
