"""Compact Q-learning (thesis eqs 3.7, 3.8, 3.10) and its float baseline (sec. 3.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import chisquare

from agents.compact.learner import (
    Q_MAX,
    CompactQ,
    FloatQ,
    discount,
    probabilities,
    roulette,
    saturate,
)
from swarmtree.errors import CheckpointError, ConfigError

ALPHA = 0.001
"""Significance level of the chi-square tests (fixed seeds, so no flakes)."""


@pytest.mark.parametrize(
    ("value", "v"), [(0, 0), (1, 0), (31, 0), (32, 1), (33, 1), (63, 1), (64, 2), (240, 2)]
)
def test_discount_every_branch(value: int, v: int) -> None:
    assert discount(value) == v


def learner_with(rows: list[list[int]]) -> CompactQ:
    q = CompactQ(len(rows), len(rows[0]))
    q.table[:] = np.array(rows, dtype=np.uint8)
    return q


# (Q(x, a) before, reward, the next state's row, Q(x, a) after): eq. 3.8 by hand.
UPDATES = [
    (10, 1, [0, 0, 0], 11),  # V(y) = 0, v = 0
    (10, 1, [31, 5, 0], 11),  # V(y) = 31, v = 0
    (10, 1, [32, 5, 0], 12),  # V(y) = 32, v = 1
    (10, 0, [0, 63, 0], 11),  # V(y) = 63, v = 1 with a zero reward
    (10, -1, [0, 0, 64], 11),  # V(y) = 64, v = 2 outweighs a punishment
    (10, 1, [240, 0, 0], 13),  # V(y) = 240, v = 2
    (0, -1, [0, 0, 0], 0),  # saturation at 0
    (2, -3, [0, 0, 0], 0),  # light-search's 2 r_sw + r_la = -3, below 0
    (1, -3, [40, 0, 0], 0),  # 1 - 3 + 1 = -1 -> 0
    (239, 1, [0, 0, 0], 240),  # reaches the top exactly
    (239, 1, [100, 0, 0], 240),  # 239 + 1 + 2 = 242 -> 240
    (240, 3, [240, 240, 240], 240),  # stays at the top
    (240, -1, [0, 0, 0], 239),  # leaves the top
]


@pytest.mark.parametrize(("before", "reward", "next_row", "after"), UPDATES)
def test_update_by_hand(before: int, reward: int, next_row: list[int], after: int) -> None:
    q = learner_with([[7, before, 9], next_row])
    q.update(0, 1, reward, 1)
    assert q.table.tolist() == [[7, after, 9], next_row]


def test_update_reads_v_before_changing_the_cell() -> None:
    q = learner_with([[5, 63, 0]])
    q.update(0, 1, 1, 0)  # V(y) = 63 (the old value), v = 1: 63 + 1 + 1 = 65
    assert q.table.tolist() == [[5, 65, 0]]
    q.update(0, 1, 0, 0)  # now V(y) = 65, v = 2
    assert q.table.tolist() == [[5, 67, 0]]


def test_update_refuses_a_reward_outside_a_signed_byte() -> None:
    q = CompactQ(1, 2)
    for bad in (128, -129):
        with pytest.raises(ConfigError, match="reward"):
            q.update(0, 0, bad, 0)
    assert q.table.tolist() == [[0, 0]]


def test_saturate() -> None:
    assert [saturate(v) for v in (-500, -1, 0, 120, 240, 241, 500)] == [0, 0, 0, 120, 240, 240, 240]


def test_roulette_by_hand() -> None:
    # Row [0, 2, 0]: wheel total 3 + 2 = 5; r = 1 -> a0, r = 2..4 -> a1, r = 5 -> a2.
    assert [roulette([0, 2, 0], r) for r in range(1, 6)] == [0, 1, 1, 1, 2]
    assert probabilities(np.array([0, 2, 0], dtype=np.uint8)).tolist() == [0.2, 0.6, 0.2]
    # Light-attraction after learning: Q = (240, 0, 0) gives the best action 241 / 243.
    p = probabilities(np.array([240, 0, 0], dtype=np.uint8))
    assert p[0] == pytest.approx(241 / 243)
    with pytest.raises(ConfigError, match="exceeds"):
        roulette([0, 2, 0], 6)


@given(st.lists(st.integers(0, Q_MAX), min_size=1, max_size=8))
def test_roulette_gives_each_action_exactly_q_plus_one_draws(row: list[int]) -> None:
    """Eq. 3.7 exactly: of the |A| + sum Q equally likely draws, action i takes Q_i + 1."""
    total = len(row) + sum(row)
    counts = np.bincount([roulette(row, r) for r in range(1, total + 1)], minlength=len(row))
    assert counts.tolist() == [q + 1 for q in row]


@pytest.mark.parametrize("row", [[0, 0, 0], [10, 0, 50], [240, 3, 0], [1, 2, 3, 4, 5]])
def test_selection_frequencies_match_eq_3_7(row: list[int]) -> None:
    """Chi-square of 30,000 selections against eq. 3.7 at ALPHA; the control (the
    same counts against Boltzmann at T = 0.5 or uniform) is rejected."""
    q = learner_with([row, [0] * len(row)])
    draws = 30_000
    counts = np.bincount([q.select(0) for _ in range(draws)], minlength=len(row))
    expected = probabilities(q.table[0]) * draws
    assert chisquare(counts, expected).pvalue > ALPHA
    if row != [0, 0, 0]:
        wrong = np.exp(np.array(row) / 50.0)
        wrong = wrong / wrong.sum() * draws
        assert chisquare(counts, wrong).pvalue < ALPHA
        uniform = np.full(len(row), draws / len(row))
        assert chisquare(counts, uniform).pvalue < ALPHA


def test_greedy_ties_and_greedy_mode() -> None:
    q = learner_with([[3, 9, 9], [0, 0, 0]])
    assert q.greedy(0) == 1 and q.greedy(1) == 0
    q.greedy_mode = True
    state = q.rng.state
    assert [q.select(0) for _ in range(20)] == [1] * 20
    assert q.rng.state == state  # no draws while stopped
    q.update(0, 0, 1, 0)
    assert q.table.tolist() == [[3, 9, 9], [0, 0, 0]]  # learning paused
    q.greedy_mode = False
    q.update(0, 0, 1, 0)
    assert q.table[0, 0] == 3 + 1 + 0


def run(q: CompactQ | FloatQ, steps: int, seed: int) -> list[int]:
    g = np.random.default_rng(seed)
    actions = []
    for s, r, y in zip(
        g.integers(0, q.n_states, steps),
        g.integers(-1, 2, steps),
        g.integers(0, q.n_states, steps),
        strict=True,
    ):
        a = q.select(int(s))
        actions.append(a)
        q.update(int(s), a, int(r), int(y))
    return actions


def test_same_seed_same_run_bit_for_bit() -> None:
    a, b, c = CompactQ(15, 3, seed=4), CompactQ(15, 3, seed=4), CompactQ(15, 3, seed=5)
    run_a, run_b, run_c = run(a, 5000, 0), run(b, 5000, 0), run(c, 5000, 0)
    assert run_a == run_b and a.table.tobytes() == b.table.tobytes()
    assert run_a != run_c  # the control: another seed draws another stream
    assert int(a.table.max()) > 0


def test_initial_tables() -> None:
    assert (CompactQ(4, 3, initial="fixed", init_value=17).table == 17).all()
    r1 = CompactQ(60, 3, seed=9, initial="random", init_value=20)
    r2 = CompactQ(60, 3, seed=9, initial="random", init_value=20)
    assert r1.table.dtype == np.uint8 and r1.table.shape == (60, 3)
    assert r1.table.tobytes() == r2.table.tobytes()
    assert int(r1.table.min()) == 0 and int(r1.table.max()) == 20
    assert len(np.unique(r1.table)) == 21  # all of 0..20 drawn among 180 cells
    assert r1.rng.state != CompactQ(60, 3, seed=9).rng.state  # the draws used the generator
    with pytest.raises(ConfigError, match="init_value >= 1"):
        CompactQ(4, 3, initial="random")
    with pytest.raises(ConfigError, match="valid: fixed, random"):
        CompactQ(4, 3, initial="zeros")
    for bad in (-1, 241):
        with pytest.raises(ConfigError, match="init_value"):
            CompactQ(4, 3, init_value=bad)
    with pytest.raises(ConfigError, match="n_states"):
        CompactQ(0, 3)
    with pytest.raises(ConfigError, match="n_actions"):
        CompactQ(4, 300)


def test_save_load_round_trip_and_refusals() -> None:
    q = CompactQ(15, 3, seed=1)
    run(q, 3000, 1)
    data = q.save()
    assert len(data) == 8 + 45  # the 45 bytes of the thesis's safe-wandering table
    other = CompactQ(15, 3, seed=2)
    other.load(data)
    assert other.table.tobytes() == q.table.tobytes() and other.table.dtype == np.uint8
    before = other.table.copy()
    bad_cell = bytearray(data)
    bad_cell[-1] = 241
    for bad, match in (
        (b"nope" + data[4:], "not a compact"),
        (CompactQ(4, 3).save(), "4 x 3"),
        (data[:-1], "cells"),
        (bytes(bad_cell), "above 240"),
        (b"", "not a compact"),
    ):
        with pytest.raises(CheckpointError, match=match):
            other.load(bad)
        assert (other.table == before).all()


def test_float_update_by_hand() -> None:
    q = FloatQ(2, 2, alpha=0.2, gamma=0.9)
    q.table[1] = [1.0, -2.0]
    q.update(0, 1, 1, 1)  # 0 + 0.2 (1 + 0.9 * 1 - 0) = 0.38
    assert q.table[0].tolist() == [0.0, pytest.approx(0.38)]
    q.update(0, 1, -1, 1)  # 0.38 + 0.2 (-1 + 0.9 - 0.38) = 0.284
    assert q.table[0, 1] == pytest.approx(0.284)
    q.update(1, 0, 0, 0)  # 1 + 0.2 (0 + 0.9 * 0.284 - 1) = 0.85112
    assert q.table[1, 0] == pytest.approx(0.85112)
    q.greedy_mode = True
    q.update(1, 0, 5, 0)
    assert q.table[1, 0] == pytest.approx(0.85112)
    assert q.greedy(0) == 1 and q.select(0) == 1


def test_float_boltzmann_frequencies() -> None:
    q = FloatQ(1, 3, alpha=0.1, temperature=0.5, seed=3)
    q.table[0] = [0.0, 1.0, -0.5]
    e = [math.exp(v / 0.5) for v in (0.0, 1.0, -0.5)]
    assert q.probabilities(0).tolist() == pytest.approx([v / sum(e) for v in e])
    draws = 30_000
    counts = np.bincount([q.select(0) for _ in range(draws)], minlength=3)
    assert chisquare(counts, q.probabilities(0) * draws).pvalue > ALPHA
    # Control: the roulette wheel's probabilities are a different distribution.
    assert chisquare(counts, np.array([1 / 3] * 3) * draws).pvalue < ALPHA


def test_float_seed_and_checks() -> None:
    a, b = FloatQ(15, 3, alpha=0.3, seed=8), FloatQ(15, 3, alpha=0.3, seed=8)
    assert run(a, 2000, 0) == run(b, 2000, 0)
    assert a.table.tobytes() == b.table.tobytes() and a.table.dtype == np.float64
    for kwargs, match in (
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": 1.5}, "alpha"),
        ({"alpha": 0.1, "temperature": 0.0}, "temperature"),
        ({"alpha": 0.1, "gamma": 1.1}, "gamma"),
    ):
        with pytest.raises(ConfigError, match=match):
            FloatQ(2, 2, **kwargs)  # type: ignore[arg-type]
