"""The chapter-2 report on small synthetic summaries."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lab import meanfield as mf
from lab import society_stats as ss
from lab.report2 import FIGURES, write_report

PNG = b"\x89PNG\r\n\x1a\n"


def fake_condition(
    name: str, n_robots: int, shelters: list[str], p_first: float, seed: int
) -> dict[str, Any]:
    """20 trials of 3 hours: each settles at minute 30 under shelter 0 with probability
    ``p_first``, under shelter 1 otherwise, or (every fifth trial) splits evenly."""
    rng = np.random.default_rng(seed)
    trials, snaps, n_roaches = 20, 181, 16 - n_robots
    side = (rng.random(trials) >= p_first).astype(int)
    roaches = np.zeros((trials, snaps, 2), dtype=np.int64)
    robots = np.zeros_like(roaches)
    for b in range(trials):
        if b % 5 == 4:
            roaches[b, 30:] = [n_roaches // 2, n_roaches // 2]
            robots[b, 30:] = [n_robots // 2, n_robots - n_robots // 2]
        else:
            roaches[b, 30:, side[b]] = n_roaches - 1
            robots[b, 30:, side[b]] = n_robots
    meta = {
        "name": name,
        "n_cockroaches": n_roaches,
        "n_robots": n_robots,
        "shelters": shelters,
        "trials": trials,
        "duration_s": 10800.0,
        "dt_s": 0.1,
        "seed": seed,
        "robot_prefer": "bright" if name == "o4-mixed" else None,
    }
    return ss.summarise_condition(meta, np.arange(snaps) * 60.0, roaches, robots)


@pytest.fixture(scope="module")
def inputs() -> tuple[dict[str, Any], dict[Any, Any], dict[str, Any], dict[str, Any]]:
    same, hetero = ["identical", "identical"], ["dark", "bright"]
    summaries = {
        "o2-pure": fake_condition("o2-pure", 0, same, 0.5, 1),
        "o2-mixed": fake_condition("o2-mixed", 4, same, 0.5, 2),
        "o3-pure": fake_condition("o3-pure", 0, hetero, 0.7, 3),
        "o3-mixed": fake_condition("o3-mixed", 4, hetero, 0.7, 4),
        "o4-mixed": fake_condition("o4-mixed", 4, hetero, 0.4, 5),
    }
    rng = np.random.default_rng(6)
    bouts: dict[str, list[Any]] = {"kind": [], "shelter": [], "duration_s": [], "censored": []}
    for (kind, shelter), rate in {
        ("cockroach", "bright"): 0.031,
        ("cockroach", "dark"): 0.006,
        ("insbot", "bright"): 0.02,
        ("insbot", "dark"): 0.012,
    }.items():
        durations = rng.exponential(1 / rate, size=50)
        bouts["kind"] += [kind] * 50
        bouts["shelter"] += [shelter] * 50
        bouts["duration_s"] += np.minimum(durations, 600.0).tolist()
        bouts["censored"] += (durations > 600.0).tolist()
    o1 = ss.residence_table(bouts)
    params = mf.MeanFieldParams((0.01, 0.01), (20, 20), (0.006, 0.03), 100.0, 2.0, 16)
    t = np.arange(0, 601, 60.0)
    meanfield = {
        f"Z={z}": mf.cross_check(params.scaled(z), 20, t, 1.0, np.random.default_rng(z))
        for z in (16, 160)
    }
    run = {
        "trials": 20,
        "duration_s": 10800.0,
        "dt_s": 0.1,
        "seeds": "1-5",
        "wall_time_s": 12.5,
        "command": "swarmtree reproduce chapter2 --trials 20",
        "held_out": "Robot tables swapped, nothing refitted (test text).",
    }
    return summaries, o1, meanfield, run


def test_the_report_has_the_thesis_numbers_and_figures(
    tmp_path: Path, inputs: tuple[dict[str, Any], dict[Any, Any], dict[str, Any], dict[str, Any]]
) -> None:
    summaries, o1, meanfield, run = inputs
    (tmp_path / "top_view.png").write_bytes(PNG)
    path = write_report(tmp_path, summaries, o1, meanfield, run)
    text = path.read_text()
    for number in ("0.030", "0.006", "0.021", "0.008", "> 85%", "dark 60%", "bright 25%"):
        assert number in text
    for number in ("none 15%", "bright 59%", "dark 32%", "38%", "n=13", "n=21"):
        assert number in text
    assert run["held_out"] in text and run["command"] in text
    assert "![top view of the arena](top_view.png)" in text
    for name in FIGURES:
        assert (tmp_path / name).read_bytes().startswith(PNG)
        assert f"({name})" in text
    rows = [line for line in text.splitlines() if line.startswith("| cockroach | bright")]
    assert len(rows) == 1 and "| 50 (" in rows[0] and "| 0.030 |" in rows[0]
    # 4 of 20 trials split, the others choose: 80% one shelter, below the 85% target
    o2 = [line for line in text.splitlines() if line.startswith("| o2-pure | half")]
    assert "80.0%" in o2[0] and o2[0].endswith("| outside |")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["conditions"]) == set(summaries)
    assert "cockroach/bright" in summary["o1"]


def test_o1_ratio_and_verdict(
    tmp_path: Path, inputs: tuple[dict[str, Any], dict[Any, Any], dict[str, Any], dict[str, Any]]
) -> None:
    summaries, _, meanfield, run = inputs
    o1 = {
        ("cockroach", "bright"): ss.residence_fit([100.0] * 10, [False] * 10),  # 0.010
        ("insbot", "dark"): ss.residence_fit([120.0] * 10, [False] * 10),  # 0.00833
    }
    text = write_report(tmp_path, summaries, o1, meanfield, run).read_text()
    lines = {
        "".join(line.split(" | ")[:2]): line
        for line in text.splitlines()
        if line.startswith("| ") and " | " in line
    }
    assert "| 0.33 | outside |" in lines["| cockroachbright"]
    assert "| 1.04 | within |" in lines["| InsBotdark"]
    assert "not run" in lines["| cockroachdark"]


def test_missing_conditions_are_reported_not_run(
    tmp_path: Path, inputs: tuple[dict[str, Any], dict[Any, Any], dict[str, Any], dict[str, Any]]
) -> None:
    summaries, o1, _, run = inputs
    text = write_report(tmp_path, {"o2-pure": summaries["o2-pure"]}, o1, {}, run).read_text()
    assert "`o4-mixed`: 12 cockroaches + 4 InsBots preferring the bright shelter (**not run**)" in (
        text
    )
    assert "No mixed condition was run." in text and "No cross-check was run." in text
    assert "top_view" not in text
    for name in FIGURES:
        assert (tmp_path / name).exists()
