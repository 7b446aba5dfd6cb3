"""Collective-choice statistics on hand-made count tables (thesis sec. 2.5.2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from lab import society_stats as ss


@pytest.mark.parametrize(
    ("k", "n", "expected"),
    [
        (5, 10, (0.5, 0.2366, 0.7634)),
        (0, 10, (0.0, 0.0, 0.2775)),
        (10, 10, (1.0, 0.7225, 1.0)),
        (81, 263, (0.3080, 0.2553, 0.3662)),  # Wilson's worked example
    ],
)
def test_wilson_matches_known_intervals(
    k: int, n: int, expected: tuple[float, float, float]
) -> None:
    assert ss.wilson(k, n) == pytest.approx(expected, abs=1e-4)


def test_wilson_degenerate_and_bad_input() -> None:
    assert all(math.isnan(v) for v in ss.wilson(0, 0))
    with pytest.raises(ss.SocietyDataError):
        ss.wilson(3, 2)


# (counts under shelters 0 and 1, group of 16) -> winner by rule_half, by rule_75
RULE_TABLE = [
    ((9, 0), 0, 0),  # strict majority, all sheltered under 0
    ((8, 0), -1, 0),  # exactly half is no majority; 100% of the sheltered
    ((8, 8), -1, -1),  # tie
    ((0, 0), -1, -1),  # nobody sheltered
    ((0, 16), 1, 1),
    ((3, 0), -1, -1),  # few sheltered: 3 < 25% of 16
    ((4, 0), -1, 0),  # exactly 25% of the group sheltered, all under 0
    ((6, 2), -1, 0),  # exactly 75% of the sheltered
    ((7, 3), -1, -1),  # 70% of the sheltered
    ((10, 4), 0, -1),  # majority of the group but only 71% of the sheltered
    ((2, 12), 1, 1),
]


def test_rules_on_a_hand_made_table() -> None:
    counts = np.array([row[0] for row in RULE_TABLE])
    assert ss.rule_half(counts, 16).tolist() == [row[1] for row in RULE_TABLE]
    assert ss.rule_75(counts, 16).tolist() == [row[2] for row in RULE_TABLE]
    assert ss.get_rule("half", 16)(counts).tolist() == [row[1] for row in RULE_TABLE]


def test_rule_75_minimum_sheltered_is_a_parameter() -> None:
    assert ss.rule_75([[1, 0]], 16, min_sheltered=0.0).tolist() == [0]
    assert ss.rule_75([[0, 0]], 16, min_sheltered=0.0).tolist() == [-1]


def test_unknown_rule_and_bad_counts_raise() -> None:
    with pytest.raises(ValueError, match="valid: half, 75"):
        ss.get_rule("majority", 16)
    with pytest.raises(ss.SocietyDataError):
        ss.rule_half([[-1, 2]], 16)
    with pytest.raises(ss.SocietyDataError):
        ss.rule_half([1, 2], 16)


def test_final_counts_average_the_window_and_add_robots() -> None:
    roaches = np.array([[[10, 0]] * 28 + [[9, 1], [11, 0]] + [[12, 0]] * 30])
    robots = np.zeros_like(roaches)
    robots[0, -30:, 1] = 1
    assert ss.final_counts(roaches, robots).tolist() == [[12, 1]]
    assert ss.final_counts(roaches, None, window=31).tolist() == [[12, 0]]  # 371/31 = 11.97
    assert ss.final_counts(roaches, None, window=1000).tolist() == [[11, 0]]  # all 60
    with pytest.raises(ss.SocietyDataError):
        ss.final_counts(roaches, robots[:, :3])


def test_outcomes_for_different_and_identical_shelters() -> None:
    hetero = ss.outcomes([0, 0, 0, 1, -1], ["dark", "bright"])
    assert (hetero["dark"]["k"], hetero["bright"]["k"], hetero["none"]["k"]) == (3, 1, 1)
    assert hetero["one"]["k"] == 4 and hetero["n"] == 5
    assert (hetero["dark"]["lo"], hetero["dark"]["hi"]) == pytest.approx(ss.wilson(3, 5)[1:])
    same = ss.outcomes([0, 1, 1, -1], ["identical", "identical"])
    assert set(same) == {"n", "one", "none"}
    assert same["one"]["p"] == 0.75


def test_histogram_bin_edges() -> None:
    """16 individuals: 3 (18.75%) in 0-19, 4 (25%) in 20-39, 12 (75%) in 60-79; with
    20 individuals exactly 20% goes to 20-39 and exactly 80% to 80-100."""
    fr = ss.winner_share_histogram([[3, 0], [4, 4], [16, 0], [12, 4]], 16)
    assert fr.tolist() == [0.25, 0.25, 0.0, 0.25, 0.25]
    fr = ss.winner_share_histogram([[4, 0], [16, 0], [15, 1], [0, 0]], 20)
    assert fr.tolist() == [0.25, 0.25, 0.0, 0.25, 0.25]
    assert all(math.isnan(v) for v in ss.winner_share_histogram(np.zeros((0, 2)), 16))
    with pytest.raises(ss.SocietyDataError):
        ss.winner_share_histogram([[10, 10]], 16)


def test_time_to_decision_on_a_hand_sequence() -> None:
    t = np.arange(6) * 60.0
    # trial 0: decides for 0 at 120 s after a switch; trial 1: always 1; trial 2: ends
    # undecided; trial 3: decided at 240 s after an undecided snapshot.
    seq = [
        [(9, 0), (0, 9), (9, 0), (10, 0), (12, 0), (16, 0)],
        [(0, 16)] * 6,
        [(9, 0)] * 5 + [(8, 8)],
        [(9, 0), (9, 0), (9, 0), (7, 7), (9, 0), (9, 0)],
    ]
    roaches = np.array(seq)
    robots = np.zeros_like(roaches)
    out = ss.time_to_decision(roaches, robots, t, ss.get_rule("half", 16))
    np.testing.assert_array_equal(out, [120.0, 0.0, np.nan, 240.0])
    # robots count towards the group: with 8 + 1 the tie of trial 2 becomes a choice
    robots[2, 5, 0] = 1
    out = ss.time_to_decision(roaches, robots, t, ss.get_rule("half", 17))
    assert out[2] == 0.0


def test_who_follows_whom_when_robots_always_follow() -> None:
    rng = np.random.default_rng(1)
    trials, snaps = 200, 30
    side = rng.integers(0, 2, size=(trials, snaps))
    big = rng.integers(7, 12, size=(trials, snaps))
    roaches = np.zeros((trials, snaps, 2), dtype=np.int64)
    np.put_along_axis(roaches, side[..., None], big[..., None], axis=2)
    np.put_along_axis(roaches, 1 - side[..., None], (12 - big)[..., None] // 3, axis=2)
    robots = np.zeros_like(roaches)
    np.put_along_axis(robots, side[..., None], 4, axis=2)
    out = ss.who_follows_whom(roaches, robots, permutations=50, rng=np.random.default_rng(2))
    assert out["agree"]["observed"] == 1.0
    assert out["robots_follow"]["observed"] == 1.0
    assert out["cockroaches_follow"]["observed"] > 0.7
    for key in ("agree", "robots_follow"):
        assert out[key]["chance"] == pytest.approx(0.5, abs=0.05)
        assert out[key]["p_value"] == pytest.approx(1 / 51)


def test_who_follows_whom_on_independent_groups_is_near_chance() -> None:
    rng = np.random.default_rng(3)
    trials, snaps = 300, 20
    roaches = rng.multinomial(12, [0.6, 0.3, 0.1], size=(trials, snaps))[..., :2]
    robots = rng.multinomial(4, [0.5, 0.3, 0.2], size=(trials, snaps))[..., :2]
    out = ss.who_follows_whom(roaches, robots, permutations=100, rng=np.random.default_rng(4))
    for key in ("agree", "robots_follow", "cockroaches_follow"):
        row = out[key]
        assert row["chance_lo"] <= row["observed"] <= row["chance_hi"]
        assert row["observed"] == pytest.approx(row["chance"], abs=0.03)
    assert out["agree"]["chance"] > 0.5  # shared preference for shelter 0 raises chance


def test_residence_fit_on_a_hand_example() -> None:
    """Bouts 10, 20, 30 s ended and one of 40 s cut by the trial end: 3 events in
    100 s, rate 0.03, interval chi2(0.025, 6)/200 .. chi2(0.975, 8)/200."""
    fit = ss.residence_fit([10.0, 20.0, 30.0, 40.0], [False, False, False, True])
    assert fit["rate"] == pytest.approx(0.03)
    assert fit["lo"] == pytest.approx(stats.chi2.ppf(0.025, 6) / 200)
    assert fit["hi"] == pytest.approx(stats.chi2.ppf(0.975, 8) / 200)
    assert (fit["n"], fit["n_censored"], fit["events"]) == (4, 1, 3)
    assert fit["mean_s"] == pytest.approx(100 / 3)
    assert 0 <= fit["ks_p"] <= 1
    none = ss.residence_fit([50.0], [True])
    assert none["rate"] == 0.0 and none["lo"] == 0.0 and none["hi"] > 0
    assert math.isnan(none["ks_p"])


def test_residence_fit_covers_the_true_rate_under_censoring() -> None:
    """Exponential bouts of rate 0.006 / s cut at a 3-hour horizon: the 95% interval
    covers the true rate in at least 90% of 200 seeded samples of 40 bouts."""
    rng = np.random.default_rng(5)
    rate, hits = 0.006, 0
    fits = []
    for _ in range(200):
        bouts = rng.exponential(1 / rate, size=40)
        left = rng.uniform(0, 3 * 3600.0, size=40)  # time left in the trial at bout start
        fit = ss.residence_fit(np.minimum(bouts, left), bouts > left)
        hits += fit["lo"] <= rate <= fit["hi"]
        fits.append(fit["rate"])
    assert hits >= 180
    assert np.median(fits) == pytest.approx(rate, rel=0.1)


def test_residence_table_groups_by_kind_and_shelter() -> None:
    table: dict[str, list[object]] = {
        "kind": ["cockroach", "cockroach", "insbot"],
        "shelter": ["dark", "dark", "bright"],
        "trial": [0, 1, 0],
        "duration_s": [100.0, 300.0, 50.0],
        "censored": [False, False, False],
    }
    out = ss.residence_table(table)
    assert set(out) == {("cockroach", "dark"), ("insbot", "bright")}
    assert out[("cockroach", "dark")]["rate"] == pytest.approx(2 / 400)
    with pytest.raises(ss.SocietyDataError, match="censored"):
        ss.residence_table({"kind": [], "shelter": [], "duration_s": []})


def test_summarise_condition_is_json_and_consistent() -> None:
    rng = np.random.default_rng(6)
    trials, snaps = 40, 181
    t = np.arange(snaps) * 60.0
    side = rng.integers(0, 2, size=trials)
    roaches = np.zeros((trials, snaps, 2), dtype=np.int64)
    robots = np.zeros_like(roaches)
    roaches[np.arange(trials), 60:, side] = 11
    robots[np.arange(trials), 90:, side] = 3
    meta = {
        "name": "o2-mixed",
        "n_cockroaches": 12,
        "n_robots": 4,
        "shelters": ["identical", "identical"],
        "trials": trials,
        "duration_s": 10800.0,
        "dt_s": 0.1,
        "seed": 7,
        "robot_prefer": None,
    }
    out = ss.summarise_condition(meta, t, roaches, robots)
    json.dumps(out)
    for rule in ss.RULES:
        assert out["rules"][rule]["outcomes"]["one"]["p"] == 1.0
        ttd = out["rules"][rule]["time_to_decision"]
        assert ttd["decided"] == trials
    assert out["rules"]["half"]["time_to_decision"]["median_s"] == 60 * 60.0  # 11 of 16
    assert out["rules"]["75"]["time_to_decision"]["median_s"] == 60 * 60.0
    assert out["histogram"]["fractions"] == [0, 0, 0, 0, 1.0]  # 14 of 16 = 87.5%
    assert out["who_follows_whom"]["robots_follow"]["observed"] == 1.0
    occ = np.array(out["occupancy"]["group"])
    assert occ.shape == (2, snaps)
    assert occ[:, -1].sum() == pytest.approx(14 / 16)
    pure = dict(meta, n_robots=0, name="o2-pure", n_cockroaches=16)
    assert ss.summarise_condition(pure, t, roaches, None)["who_follows_whom"] is None
    with pytest.raises(ss.SocietyDataError):
        ss.summarise_condition(dict(meta, n_cockroaches=10), t, roaches, robots)


def test_rounded_means_may_exceed_the_group_by_rounding_only() -> None:
    """8.5 + 7.5 under two shelters rounds to 9 + 8 of a group of 16: accepted (the
    committed reproduction met it); 10 + 9 is more than rounding and refused."""
    from lab.society_stats import SocietyDataError, winner_share_histogram

    assert winner_share_histogram([[9, 8]], 16).tolist() == [0.0, 0.0, 1.0, 0.0, 0.0]
    with pytest.raises(SocietyDataError):
        winner_share_histogram([[10, 9]], 16)
