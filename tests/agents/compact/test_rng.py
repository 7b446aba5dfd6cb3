"""The 16-bit xorshift generator: known values, full period, the bounded draw."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import chisquare

from agents.compact.rng import PERIOD, Xorshift16, mask_for, seed_state, step
from swarmtree.errors import ConfigError


def reference_step(x: int) -> int:
    """The (7, 9, 8) xorshift in numpy uint16 arithmetic (wraps like C's uint16_t)."""
    v = np.uint16(x)
    v ^= np.uint16(v << np.uint16(7))
    v ^= v >> np.uint16(9)
    v ^= np.uint16(v << np.uint16(8))
    return int(v)


def test_first_values_from_seed_0() -> None:
    g = Xorshift16(0)
    assert g.state == 1
    first = [g.next() for _ in range(6)]
    # Worked by hand from 1: 1 ^ 1<<7 = 129; 129 ^ 129>>9 = 129; 129 ^ (129<<8 & 0xffff) = 33153.
    assert first[0] == 33153
    assert first == [33153, 24609, 59801, 11787, 46494, 55715]
    x = 1
    for value in first:
        x = reference_step(x)
        assert value == x


def test_full_period_visits_every_nonzero_state_once() -> None:
    seen = np.zeros(1 << 16, dtype=np.int64)
    x = 1
    for _ in range(PERIOD):
        x = step(x)
        seen[x] += 1
    assert x == 1  # back at the start after exactly 65535 steps
    assert seen[0] == 0 and (seen[1:] == 1).all()


def test_seed_mapping_and_state_checks() -> None:
    seeds = (0, 1, 65534, 65535, 2**40)
    assert [seed_state(s) for s in seeds] == [1, 2, 65535, 1, 2**40 % 65535 + 1]
    g = Xorshift16(0)
    g.state = 65535
    assert g.state == 65535
    for bad in (0, 65536, -1):
        with pytest.raises(ConfigError, match="state"):
            g.state = bad
    with pytest.raises(ConfigError, match="seed"):
        Xorshift16(1.5)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="below"):
        g.below(0)


def test_mask_is_the_least_all_ones_cover() -> None:
    for n in range(1, 5000):
        m = mask_for(n)
        assert m >= n - 1 and (m & (m + 1)) == 0 and (m == 0 or m >> 1 < n - 1)


@given(st.integers(1, 65535), st.integers(0, 10**6))
def test_below_matches_the_documented_procedure(n: int, seed: int) -> None:
    g = Xorshift16(seed)
    x = g.state
    mask = (1 << (n - 1).bit_length()) - 1
    while True:  # the procedure of the docstring, written out independently
        x = reference_step(x)
        if (x & mask) < n:
            break
    assert g.below(n) == (x & mask) + 1
    assert g.state == x


@pytest.mark.parametrize("n", [1, 2, 3, 7, 64, 723])
def test_below_is_uniform(n: int) -> None:
    """Chi-square at alpha = 0.001 with a fixed seed; the control (a biased
    modulo of a too small range) is rejected by the same test."""
    g = Xorshift16(12345)
    draws = 200 * n
    counts = np.bincount([g.below(n) for _ in range(draws)], minlength=n + 1)[1:]
    assert counts.sum() == draws and counts.min() > 0
    if n > 1:
        assert chisquare(counts).pvalue > 0.001
    if n == 723:  # control: folding 0..1023 onto 723 values by modulo over-weights 1..301
        h = Xorshift16(12345)
        biased = np.bincount([(h.next() & 1023) % n + 1 for _ in range(draws)], minlength=n + 1)
        assert chisquare(biased[1:]).pvalue < 0.001
