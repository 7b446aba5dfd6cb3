"""The aggregation model of thesis eqs 2.1-2.4 and its no-motion individual chain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab import meanfield as mf

# Identical shelters with strong inter-attraction: bistable (one shelter chosen).
IDENTICAL = mf.MeanFieldParams((0.01, 0.01), (20, 20), (0.006, 0.006), 100.0, 2.0, 16)
# Dark and bright shelters, Table 2.1's cockroach leaving rates.
DARK_BRIGHT = mf.MeanFieldParams((0.01, 0.01), (20, 20), (0.006, 0.030), 100.0, 2.0, 16)


def test_rates_follow_eqs_2_3_and_2_4() -> None:
    z = np.array([[0.0, 10.0], [20.0, 30.0]])
    np.testing.assert_allclose(mf.joining_rate(IDENTICAL, z), [[0.01, 0.005], [0.0, 0.0]])
    expected = 0.006 / (1 + 100 * (z / 20) ** 2)
    np.testing.assert_allclose(mf.leaving_rate(IDENTICAL, z), expected)
    d = mf.derivative(IDENTICAL, [4.0, 2.0])
    outside = 16 - 6
    i = 0.01 * (1 - np.array([4.0, 2.0]) / 20)
    o = 0.006 / (1 + 100 * (np.array([4.0, 2.0]) / 20) ** 2)
    np.testing.assert_allclose(d, i * outside - o * np.array([4.0, 2.0]))


def test_bad_parameters_raise() -> None:
    with pytest.raises(mf.MeanFieldError, match="one value per shelter"):
        mf.MeanFieldParams((0.1, 0.1), (10,), (0.01, 0.01), 1.0, 2.0, 16)
    with pytest.raises(mf.MeanFieldError):
        mf.MeanFieldParams((0.1,), (0,), (0.01,), 1.0, 2.0, 16)
    with pytest.raises(mf.MeanFieldError, match="integer Z"):
        mf.simulate_no_motion(IDENTICAL.scaled(16.5), 1, [0.0], 1.0, np.random.default_rng(0))


@pytest.mark.parametrize(("K", "C", "theta", "Z"), [(0.01, 32, 0.03, 16), (0.02, 10, 0.006, 16)])
def test_one_shelter_without_attraction_matches_the_quadratic(
    K: float, C: float, theta: float, Z: float
) -> None:
    """lam = 0: K (1 - z/C)(Z - z) = theta z, i.e. (K/C) z^2 - (K + K Z/C + theta) z + K Z = 0;
    the root in [0, min(C, Z)] is the single stable state."""
    q = mf.MeanFieldParams((K,), (C,), (theta,), 0.0, 1.0, Z)
    a, b, c = K / C, -(K + K * Z / C + theta), K * Z
    root = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    states = mf.steady_states(q)
    assert len(states) == 1 and states[0].stable
    assert states[0].z[0] == pytest.approx(root, rel=1e-7)


def test_one_shelter_with_attraction_matches_the_cubic() -> None:
    """f = 1: K (1 - z/C)(Z - z)(1 + lam z/C) = theta z, a cubic solved by np.roots."""
    K, C, theta, lam, Z = 0.01, 20.0, 0.03, 5.0, 16.0
    q = mf.MeanFieldParams((K,), (C,), (theta,), lam, 1.0, Z)
    poly = K * np.polymul(np.polymul([-1 / C, 1], [-1, Z]), [lam / C, 1]) - np.array(
        [0, 0, theta, 0]
    )
    roots = sorted(r.real for r in np.roots(poly) if abs(r.imag) < 1e-9 and 0 <= r.real <= Z)
    assert [s.z[0] for s in mf.steady_states(q)] == pytest.approx(roots, rel=1e-6)


def test_identical_shelters_are_bistable_with_an_unstable_symmetric_state() -> None:
    states = mf.steady_states(IDENTICAL)
    assert len(states) == 3
    low, mid, high = states
    assert not mid.stable and mid.z[0] == pytest.approx(mid.z[1], rel=1e-6)
    assert low.stable and high.stable
    assert low.z == pytest.approx(high.z[::-1], rel=1e-6)
    assert high.z[0] > 0.85 * 16 and high.z[0] > 10 * high.z[1]  # one shelter holds most


def test_dark_bright_has_one_stable_state_under_the_dark_shelter() -> None:
    stable = [s for s in mf.steady_states(DARK_BRIGHT) if s.stable]
    assert len(stable) == 1 and stable[0].z[0] > 10 * stable[0].z[1]


def test_integration_reaches_a_stable_state_and_keeps_symmetry() -> None:
    t = np.linspace(0, 5e5, 11)
    end = mf.integrate(IDENTICAL, [3.0, 1.0], t)[-1]
    high = max(mf.steady_states(IDENTICAL), key=lambda s: s.z[0])
    np.testing.assert_allclose(end, high.z, rtol=1e-4)
    symmetric = mf.integrate(IDENTICAL, [0.0, 0.0], t)
    np.testing.assert_allclose(symmetric[:, 0], symmetric[:, 1], rtol=1e-9)


def _brute_force(
    params: mf.MeanFieldParams, trials: int, steps: int, dt: float, rng: np.random.Generator
) -> np.ndarray:
    """One individual at a time, the rules of `simulate_no_motion` as its docstring says."""
    group = round(params.Z)
    out = np.zeros((trials, params.p))
    for trial in range(trials):
        where = np.full(group, -1)
        for _ in range(steps):
            z = np.bincount(where[where >= 0], minlength=params.p)
            join = mf.joining_rate(params, z)
            new = where.copy()
            for k in range(group):
                if where[k] < 0:
                    total = join.sum()
                    if total > 0 and rng.random() < 1 - math.exp(-total * dt):
                        new[k] = rng.choice(params.p, p=join / total)
                else:
                    i = where[k]
                    others = z.copy()
                    others[i] -= 1
                    if rng.random() < 1 - math.exp(-mf.leaving_rate(params, others)[i] * dt):
                        new[k] = -1
            where = new
        out[trial] = np.bincount(where[where >= 0], minlength=params.p)
    return out


def test_the_count_chain_matches_a_per_individual_reference() -> None:
    """Z = 6, 100 s: the mean counts of both agree within 4 standard errors."""
    q = mf.MeanFieldParams((0.02, 0.02), (8, 8), (0.01, 0.05), 10.0, 2.0, 6)
    fast = mf.simulate_no_motion(q, 4000, [100.0], 2.0, np.random.default_rng(1))[:, 0, :]
    slow = _brute_force(q, 600, 50, 2.0, np.random.default_rng(2))
    se = np.sqrt(fast.var(axis=0) / len(fast) + slow.var(axis=0) / len(slow))
    assert np.all(np.abs(fast.mean(axis=0) - slow.mean(axis=0)) < 4 * se)


def test_the_chain_keeps_the_group_and_is_seeded() -> None:
    t = np.arange(0, 601, 60.0)
    a = mf.simulate_no_motion(DARK_BRIGHT, 50, t, 1.0, np.random.default_rng(3), z0=[2, 5])
    b = mf.simulate_no_motion(DARK_BRIGHT, 50, t, 1.0, np.random.default_rng(3), z0=[2, 5])
    np.testing.assert_array_equal(a, b)
    assert a.shape == (50, t.size, 2)
    assert np.all(a[:, 0] == [2, 5])
    assert np.all(a >= 0) and np.all(a.sum(axis=2) <= 16)


@pytest.mark.slow
def test_the_chain_converges_to_the_ode_as_the_group_grows() -> None:
    """Capacities scaled with Z: the largest gap between the chain's mean fraction under a
    shelter and the ODE's falls from Z = 16 to Z = 1600, where it is below 0.005 (200
    trials, dt 0.5 s, 30 minutes). Identical shelters use an asymmetric start (a quarter
    and an eighth of the group sheltered): from the symmetric start the ODE stays on the
    unstable symmetric line while each run leaves it for one shelter at random."""
    t = np.arange(0, 1801, 60.0)
    for base in (DARK_BRIGHT, IDENTICAL):
        gaps, sums = {}, {}
        for Z in (16, 1600):
            q = base.scaled(Z)
            z0 = None if base is DARK_BRIGHT else [Z // 4, Z // 8]
            check = mf.cross_check(q, 200, t, 0.5, np.random.default_rng(Z), z0)
            gaps[Z] = max(check["max_abs_diff"])
            sums[Z] = check["max_abs_diff_sum"]
        assert gaps[1600] < gaps[16] and sums[1600] < sums[16]
        assert gaps[1600] < 0.005 and sums[1600] < 0.005
