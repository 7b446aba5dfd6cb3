"""The chapter-3 runner: learning happens (with a no-learning control), replicates are
independent and reproducible, a tiny run through the CLI writes the report."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.compact.learner import CompactQ
from env.alice.params import AliceParams, RobotParams
from lab import chapter3
from swarmtree.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


class Frozen(CompactQ):
    """A compact learner that never updates: the control of a learning test."""

    def update(self, state: int, action: int, reward: int, next_state: int) -> None:
        return


def _light_attraction(learners: list[CompactQ], seed: int = 3) -> np.ndarray:
    run, _ = chapter3.simulate(
        "light-attraction",
        "rectangle",
        900,
        75,
        list(learners),
        AliceParams(),
        np.random.default_rng(seed),
    )
    return run.rewards


def test_light_attraction_is_learned_within_three_minutes_and_not_without_updates() -> None:
    seeds = range(4)
    learned = _light_attraction([CompactQ(4, 3, seed=s) for s in seeds])
    frozen = _light_attraction([Frozen(4, 3, seed=s) for s in seeds])
    # the second minute against the first 15 s, per 15 s (at most 75)
    assert learned[:, -4:].mean() > 40 > learned[:, 0].mean()
    assert frozen[:, -4:].mean() < 0  # uniform random: faced toward the lamp rarely


def test_a_seed_reproduces_a_run_and_another_seed_does_not() -> None:
    def once(seed: int) -> np.ndarray:
        learners = chapter3.make_learners("compact", 15, [seed, seed + 1])
        run, _ = chapter3.simulate(
            "safe-wandering", "h", 600, 300, learners, AliceParams(), np.random.default_rng(seed)
        )
        return run.rewards

    assert np.array_equal(once(1), once(1))
    assert not np.array_equal(once(1), once(2))


def test_replicates_stepped_together_do_not_interact() -> None:
    """Without wheel noise (the only random stream replicates share, besides the
    lamp's start) a replicate learns alone exactly as beside others; with it, not."""

    def run(seeds: list[int], params: AliceParams) -> np.ndarray:
        learners = chapter3.make_learners("float-0.2", 15, seeds)
        r, _ = chapter3.simulate(
            "safe-wandering", "h", 600, 300, learners, params, np.random.default_rng(0)
        )
        return r.rewards

    quiet = AliceParams(robot=RobotParams(wheel_noise=0.0))
    assert np.array_equal(run([5], quiet)[0], run([4, 5, 6], quiet)[1])
    assert not np.array_equal(run([5], AliceParams())[0], run([4, 5, 6], AliceParams())[1])


def test_curve_summary_and_settle_time() -> None:
    rewards = np.array([[0.0, 50.0, 100.0, 100.0], [0.0, 30.0, 80.0, 100.0]])
    s = chapter3.curve_summary(rewards, 60.0)
    assert s["mean"] == [0.0, 40.0, 90.0, 100.0]
    assert s["first"] == 0.0 and s["final"] == 100.0 and s["peak_min"] == 4.0
    assert s["settle_min"] == 3.0  # 90 >= 0 + 0.9 * 100
    assert chapter3.settle_time(np.array([5.0, 1.0, 0.0, 0.0]), 60.0) is None


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"seeds": 0}, "seeds must be an integer >= 1"),
        ({"scale": 0.0}, "scale must be in (0, 10]"),
        ({"figures": ("3.5",)}, "unknown figure(s) 3.5; valid: 3.4, 3.6"),
    ],
)
def test_bad_plans_are_one_line_config_errors(kwargs: dict[str, object], needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        chapter3.Chapter3Plan(out=Path("x"), **kwargs)  # type: ignore[arg-type]
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_a_tiny_run_through_the_cli_writes_the_report(tmp_path: Path) -> None:
    out = tmp_path / "ch3"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "swarmtree",
            "reproduce",
            "chapter3",
            "--out",
            str(out),
            "--seeds",
            "2",
            "--scale",
            "0.01",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    report = (out / "report.md").read_text()
    for needle in (
        *("-213", "160", "1,800", "Fig. 3.9", "seeds 0..1", "float-0.3"),
        *("## Why the curves fall", "without cap", "compact-without-cap (ablation)"),
        "## The generator and the roulette",
    ):
        assert needle in report, needle
    results = json.loads((out / "results.json").read_text())
    for ablation in chapter3.ABLATIONS:
        assert set(results["ablations"][ablation]) == set(chapter3.CURVE_FIGURES)
    assert set(results["figures"]["3.6"]["roulette"]) >= {"z", "repeat_z"}
    assert set(results["figures"]) == set(chapter3.FIGURES)
    for fig in ("3_4", "3_6", "3_8", "3_10", "3_9"):
        assert (out / f"fig{fig}.png").read_bytes()[:4] == b"\x89PNG"
        assert (out / f"fig{fig}.csv").exists()
    assert (out / "fig3_7_h_trail.png").exists()
    rows = (out / "fig3_8.csv").read_text().splitlines()
    assert rows[0] == "time_min,mean,replicate_0,replicate_1" and len(rows) == 3  # 2 minutes
    assert "bad" not in done.stdout
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "swarmtree",
            "reproduce",
            "chapter3",
            "--out",
            str(out),
            "--figures",
            "3.5",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert bad.returncode != 0 and "unknown figure(s) 3.5" in bad.stderr


def test_the_cap_verdict_follows_both_runs() -> None:
    assert "no fall to explain" in chapter3._cap_verdict([], ["3.6"])
    assert "the cap is what makes them fall" in chapter3._cap_verdict(["3.6", "3.10"], [])
    assert "3.10 still fall" in chapter3._cap_verdict(["3.6", "3.10"], ["3.10"])


def test_without_cap_keeps_v_and_the_floor_and_drops_only_the_cap() -> None:
    plain, ablated = CompactQ(2, 3, seed=4), chapter3.WithoutCap(2, 3, seed=4)
    for q in (plain, ablated):
        q.table[0, 0], q.table[0, 1] = 239, 0
        q.table[1] = 100  # v(y) = 2
        q.update(0, 0, 1, 1)  # 239 + 1 + 2
        q.update(0, 1, -3, 0)  # v(0) = 2 now: 0 - 3 + 2 < 0, floored at 0
    assert plain.table[0].tolist() == [240, 0, 0]
    assert ablated.table[0].tolist() == [242, 0, 0]
    # the same roulette while the wheel fits 16 bits: the same choices from one seed
    a, b = CompactQ(1, 3, seed=9), chapter3.WithoutCap(1, 3, seed=9)
    a.table[0] = b.table[0] = (30, 5, 200)
    assert [a.select(0) for _ in range(300)] == [b.select(0) for _ in range(300)]


def test_without_cap_draws_past_the_16_bit_range_with_eq_3_7s_probabilities() -> None:
    q = chapter3.WithoutCap(1, 3, seed=1)
    q.table[0] = (60_000, 30_000, 10_000)  # total 100,003 > 65,535
    counts = np.bincount([q.select(0) for _ in range(6000)], minlength=3)
    expected = 6000 * np.array([0.6, 0.3, 0.1])
    assert np.all(np.abs(counts - expected) < 4 * np.sqrt(expected))


def test_bad_ablations_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="unknown ablation"):
        chapter3.Chapter3Plan(out=Path("x"), ablations=("without-noise",))
    assert chapter3.parse_ablations(["none"]) == ()


@pytest.mark.parametrize("row", chapter3.ROULETTE_ROWS)
def test_the_roulette_follows_eq_3_7_over_the_whole_period(row: tuple[int, ...]) -> None:
    """Exact (every draw of the period): each action's count within one draw of
    eq. 3.7's share; the serial excess of repeated choices stays below 0.016."""
    r = chapter3.roulette_exactness(row)
    assert r["draws"] > 40_000 and r["worst_count_error"] <= 1.0
    assert -0.001 < r["repeat"] - r["repeat_independent"] < 0.016


def test_no_row_with_small_values_is_biased_beyond_the_reports_bound() -> None:
    """Every row with entries 0..9 (1,000 rows of the report's 19,721)."""
    scan = chapter3.roulette_scan(itertools.product(range(10), repeat=3))
    assert scan["rows"] == 1000 and scan["worst_count_error"] <= 1.0
    assert abs(scan["worst_excess"]) < 0.016


def test_the_roulette_audit_passes_compact_q_and_catches_a_biased_selector() -> None:
    """Control: a selector that takes forward a little more often than eq. 3.7 says
    is far outside; CompactQ's own roulette is not."""

    class Biased(CompactQ):
        def select(self, state: int) -> int:
            a = super().select(state)
            return 0 if a == 1 and self.rng.next() & 3 == 0 else a  # a quarter of rights

    def audit(cls: type[CompactQ]) -> dict[str, object]:
        learners: list[chapter3.Learner] = [cls(15, 3, seed=s) for s in range(8)]
        run, _ = chapter3.simulate(
            "safe-wandering", "cross", 1500, 300, learners, AliceParams(),
            np.random.default_rng(0), audit=True,
        )  # fmt: skip
        assert run.roulette is not None
        return run.roulette

    fair, biased = audit(CompactQ), audit(Biased)
    assert max(abs(z) for z in fair["z"]) < 3.5  # type: ignore[attr-defined]
    assert biased["z"][0] > 5 and biased["z"][1] < -5  # type: ignore[index]


def test_without_v_adds_the_reward_only() -> None:
    """The ablated learner differs from CompactQ exactly by v(y)."""
    plain, ablated = CompactQ(2, 3, seed=4), chapter3.WithoutV(2, 3, seed=4)
    for q in (plain, ablated):
        q.table[1] = 100  # v(y) = 2
        q.update(0, 2, 1, 1)
    assert plain.table[0].tolist() == [0, 0, 3]
    assert ablated.table[0].tolist() == [0, 0, 1]
