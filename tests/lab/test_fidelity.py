"""The reports' opening tables: every thesis figure beside ours, inside or outside."""

from __future__ import annotations

import json
from pathlib import Path

from lab import fidelity, thesis

ROOT = Path(__file__).resolve().parents[2]


def _row4(opponent: str, method: str, actions: float, size: float) -> dict[str, str]:
    return {
        "stage": "main",
        "opponent": opponent,
        "method": method,
        "test_actions_mean": str(actions),
        "size": str(size),
    }


def test_chapter4_rows_judge_against_the_thesis_interval_and_name_the_cause() -> None:
    mean, half = thesis.ACTIONS["offender"]["smgr"]
    leaves = thesis.LEAVES["offender"]["smgr"][0]
    rows = fidelity.chapter4_rows(
        [
            _row4("offender", "smgr", mean + 0.9 * half, leaves),
            _row4("offender", "ks", 386.89, 43_698),
        ]
    )
    by = {r[0]: r for r in rows}
    assert by["Table 4.3 test actions, offender, SMGR"][3] == "inside"
    assert by["Table 4.4 leaves, offender, SMGR"][3] == "inside"
    ks = by["Table 4.1/4.3 test actions, offender, KS"]
    assert ks[3] == "outside" and "did not learn to score" in ks[4]
    assert "big trees" in by["Table 4.2/4.4 leaves, offender, KS"][4]


def test_chapter5_rows_set_the_thesis_value_against_our_interval() -> None:
    base = {"stage": "main", "method": "smgr", "failed": "False"}
    runs = [
        {**base, "leaves_per_tree": "1600", "test_actions": "36", "test_reward": "0.93",
         "test_score_ratio": "6"},
        {**base, "leaves_per_tree": "1700", "test_actions": "38", "test_reward": "0.94",
         "test_score_ratio": "7"},
    ]  # fmt: skip
    by = {r[0]: r for r in fidelity.chapter5_rows(runs)}
    assert by["Table 5.1 test actions, SMGR"][3] == "inside"  # 36.9 in [36 +- t * 1]
    ratio = by["Table 5.1 test score ratio, SMGR"]
    assert ratio[3] == "outside" and "100,000 episodes" in ratio[4]


def test_chapter2_rows_use_the_binomial_interval_of_the_experiments() -> None:
    outcome = {"n": 1000, "p": 0.563}
    summary = {
        "thesis": {"o2_one_chosen_min": 0.85},
        "conditions": {"o2-mixed": {"rules": {"half": {"outcomes": {"one": outcome}}}}},
    }
    (row,) = fidelity.chapter2_rows(summary)
    assert row[1] == "> 85% of n = 21 [65, 95]"  # Wilson 95% of 18 of 21
    assert row[3] == "outside" and "coin flips" in row[4]


def test_the_stored_reports_data_give_every_table() -> None:
    runs4 = fidelity.read_runs(ROOT / "docs/results/chapter4/runs.csv")
    assert len(fidelity.chapter4_rows(runs4)) == 45  # 3 x (8 actions + 7 leaves)
    runs5 = fidelity.read_runs(ROOT / "docs/results/chapter5/runs.csv")
    assert len(fidelity.chapter5_rows(runs5)) == 4 * (3 + 6 + 6)
    summary = json.loads((ROOT / "docs/results/chapter2/summary.json").read_text())
    assert len(fidelity.chapter2_rows(summary)) == 4 + 2 + 6 + 2
    for n in (2, 4, 5):
        report = (ROOT / f"docs/results/chapter{n}/report.md").read_text()
        head = report[: report.index("\n## ", report.index(fidelity.TITLE) + 1)]
        assert fidelity.TITLE in head and report.index(fidelity.TITLE) < report.index("## Protocol")
