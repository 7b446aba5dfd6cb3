"""The cooperation study's report over trials, and one tiny study end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lab import cooperation


def fake_summary(coop: float, solo: float) -> dict[str, object]:
    def arm(value: float) -> dict[str, object]:
        means = {
            key: {"mean": value, "ci95": [value, value], "n": 4}
            for key, _, _ in cooperation.FIGURES
        }
        return {"robots": {}, "rounds": [], "means": means}

    return {"arms": {"coop": arm(coop), "solo": arm(solo)}}


def test_the_report_pairs_seeds_and_says_which_arm_is_better(tmp_path: Path) -> None:
    """Greedy actions 20/21/19 cooperative against 40/45/38 solo: the paired difference
    -21.00 has an interval below zero (lower is better for actions), so coop wins; on
    reward (higher is better) the same numbers make solo the better arm."""
    plan = cooperation.StudyPlan(out=tmp_path, seeds=3, cells=("offender-class-hetero",))
    for seed, (c, s) in enumerate([(20.0, 40.0), (21.0, 45.0), (19.0, 38.0)]):
        folder = tmp_path / "offender-class-hetero" / f"s{seed}"
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(json.dumps(fake_summary(c, s)))
    text = cooperation.write_report(plan).read_text()
    rows = {
        line.split(" | ")[0].strip("| "): line
        for line in text.splitlines()
        if line.startswith("| ")
    }
    assert "-21.00 [" in rows["greedy actions"] and rows["greedy actions"].endswith("| coop |")
    assert rows["greedy reward"].endswith("| solo |")
    assert "3 of 3 seeds finished" in text


def test_one_seed_is_no_verdict(tmp_path: Path) -> None:
    plan = cooperation.StudyPlan(out=tmp_path, seeds=2, cells=("offender-wss-sarsa",))
    folder = tmp_path / "offender-wss-sarsa" / "s0"
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps(fake_summary(1.0, 2.0)))
    text = cooperation.write_report(plan).read_text()
    assert "1 of 2 seeds finished" in text and "| - |" in text


@pytest.mark.integration
@pytest.mark.slow
def test_a_tiny_study_runs_its_trials_and_reports(tmp_path: Path) -> None:
    plan = cooperation.StudyPlan(
        out=tmp_path,
        seeds=1,
        robots=2,
        rounds=2,
        round_episodes=20,
        greedy_episodes=5,
        cells=("offender-wss-sarsa",),
    )
    report = cooperation.run(plan).read_text()
    summary = json.loads((tmp_path / "offender-wss-sarsa" / "s0" / "summary.json").read_text())
    assert set(summary["arms"]) == {"coop", "solo"}
    assert "## offender-wss-sarsa" in report and "1 of 1 seeds finished" in report
    rounds = summary["arms"]["coop"]["rounds"]
    assert [r["status"] for r in rounds] == ["merged", "merged"]


def test_report_only_takes_the_scale_of_the_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A study run at 3 robots x 8 rounds of 400 episodes: ``--report-only`` without the
    flags must describe that scale (it described the defaults), and contradicting flags
    are refused in one line."""
    from swarmtree.cli import main

    plan = cooperation.StudyPlan(
        out=tmp_path, seeds=1, robots=3, rounds=8, round_episodes=400, greedy_episodes=100
    )
    (tmp_path / "plan.json").write_text(
        json.dumps({k: str(v) if isinstance(v, Path) else v for k, v in plan.__dict__.items()})
    )
    assert main(["reproduce", "cooperation", "--out", str(tmp_path), "--report-only"]) == 0
    text = (tmp_path / "report.md").read_text()
    assert "--seeds 1 --robots 3 --rounds 8 --round-episodes 400" in text
    assert "3 robot processes" in text and "8 rounds of 400 episodes" in text
    capsys.readouterr()
    args = ["reproduce", "cooperation", "--out", str(tmp_path), "--report-only", "--robots", "4"]
    with pytest.raises(SystemExit) as refused:
        main(args)
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert "--robots 3 there, 4 here" in err and "Traceback" not in err
