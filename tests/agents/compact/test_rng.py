"""The 16-bit xorshift generator: known values, full period, the bounded draw."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import chisquare

from agents.compact.rng import PERIOD, Xorshift16, mask_for, period_draws, seed_state, step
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


# ---------------------------------------------------------------- serial correlation
# Exact, not statistical: the generator has one cycle through the 65535 nonzero
# states, so the draws of below(n) from any seed are a stretch of period_draws(n).


def _repeats(draws: np.ndarray) -> int:
    """Draws equal to the one before, around the cycle."""
    return int(np.sum(draws == np.roll(draws, 1)))


def test_period_draws_are_the_stream_of_below_from_every_seed() -> None:
    for n in (3, 6, 243):
        cycle = period_draws(n)
        g = Xorshift16(0)
        assert [g.below(n) for _ in range(500)] == cycle[:500].tolist()
        # another seed starts elsewhere on the same cycle
        h = Xorshift16(777)
        drawn = np.array([h.below(n) for _ in range(200)])
        starts = [i for i in range(len(cycle)) if cycle[i] == drawn[0]]
        assert any(np.array_equal(np.roll(cycle, -i)[:200], drawn) for i in starts)


@pytest.mark.parametrize(
    ("n", "repeats", "draws"),
    [
        (2, 32767, 65535),  # no rejection: exactly 1/n (up to the missing zero state)
        (3, 16381, 49151),
        (4, 16383, 65535),
        (5, 8946, 40959),  # 0.2184 where 1/5 is expected
        (6, 9829, 49151),  # 0.2000 where 1/6 is expected (issue 27)
        (7, 9215, 57343),  # 0.1607 where 1/7 is expected
        (8, 8191, 65535),
        (16, 4095, 65535),
    ],
)
def test_below_repeats_its_previous_draw_too_often_where_rejection_thins_the_stream(
    n: int, repeats: int, draws: int
) -> None:
    """The known serial correlation of the low bits, pinned exactly (see the module
    docstring); every value is still equally likely over the period."""
    cycle = period_draws(n)
    assert (len(cycle), _repeats(cycle)) == (draws, repeats)
    counts = np.bincount(cycle, minlength=n + 1)[1:]
    assert counts.max() - counts.min() <= 1  # the missing zero state costs value 1 one draw


def test_the_repeat_statistic_sees_a_generator_without_the_correlation() -> None:
    """Control: the same count on a uniform stream gives 1/6 within 3 standard errors."""
    draws = np.random.default_rng(0).integers(1, 7, 49151)
    se = math.sqrt((1 / 6) * (5 / 6) / len(draws))
    assert abs(_repeats(draws) / len(draws) - 1 / 6) < 3 * se
    assert abs(9829 / 49151 - 1 / 6) > 19 * se  # Xorshift16's 0.2000: 19.8 standard errors off
