"""The cooperation study's report over trials, and one tiny study end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lab import cooperation, trial_report


def fake_replicate(out: Path, seed: int, coop: float, solo: float) -> None:
    """A finished replicate of a trial: every figure ``coop`` in one arm, ``solo`` in the
    other (means over its robots)."""

    def arm(value: float) -> dict[str, object]:
        means = {key: {"mean": value, "n": 4} for key, *_ in trial_report.FIGURES}
        return {"robots": {"r0": {"episodes": 100}}, "rounds": [], "means": means}

    folder = out / f"s{seed}"
    folder.mkdir(parents=True)
    summary = {"arms": {"coop": arm(coop), "solo": arm(solo)}, "timing": {}}
    (folder / "summary.json").write_text(json.dumps(summary))


def cell_trial(out: Path, pairs: list[tuple[float, float]]) -> None:
    """A cell's trial over seeds 0, 1000, ... from fake replicates."""
    for k, (c, s) in enumerate(pairs):
        fake_replicate(out, 1000 * k, c, s)
    conf = {"opponents": "intelligent", "robots": 4, "members": ["sands"], "mode": "class"}
    seeds = [1000 * k for k in range(len(pairs))]
    trial_report.write_seeds(out, conf, seeds, ["coop", "solo"], seconds=1.0)


def test_the_report_pairs_seeds_and_says_which_arm_is_better(tmp_path: Path) -> None:
    """Greedy actions 20/21/19 cooperative against 40/45/38 solo: the paired difference
    -21.00 has an interval below zero (lower is better for actions), so coop is better;
    on reward (higher is better) the same numbers make it worse."""
    plan = cooperation.StudyPlan(out=tmp_path, seeds=3, cells=("offender-class-hetero",))
    cell_trial(tmp_path / "offender-class-hetero", [(20.0, 40.0), (21.0, 45.0), (19.0, 38.0)])
    text = cooperation.write_report(plan).read_text()
    rows = {
        line.split(" | ")[0].strip("| "): line
        for line in text.splitlines()
        if line.startswith("| ")
    }
    assert "-21.00 [" in rows["greedy actions"] and rows["greedy actions"].endswith("| better |")
    assert rows["greedy reward"].endswith("| worse |")
    assert "3 of 3 seeds finished" in text
    trial = (tmp_path / "offender-class-hetero" / "report.md").read_text()
    assert "greedy actions: coop - solo = -21.00 [" in trial and "cooperation better" in trial


def test_one_seed_is_no_verdict(tmp_path: Path) -> None:
    plan = cooperation.StudyPlan(out=tmp_path, seeds=2, cells=("offender-wss-sarsa",))
    cell_trial(tmp_path / "offender-wss-sarsa", [(1.0, 2.0)])
    text = cooperation.write_report(plan).read_text()
    assert "1 of 2 seeds finished" in text and "| too few seeds |" in text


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
    cell = json.loads((tmp_path / "offender-wss-sarsa" / "summary.json").read_text())
    assert cell["seeds"] == ["s0"]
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
    assert "3 robot processes" in text and "8 synchronous rounds of 400 episodes" in text
    capsys.readouterr()
    args = ["reproduce", "cooperation", "--out", str(tmp_path), "--report-only", "--robots", "4"]
    with pytest.raises(SystemExit) as refused:
        main(args)
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert "--robots 3 there, 4 here" in err and "Traceback" not in err
