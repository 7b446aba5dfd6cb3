"""The chapter-4 harness at a tiny scale: sweep, thresholds, runs, report, restart."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest

from lab import chapter4 as reproduce
from lab import jobs, report4
from lab.chapter4 import best_range, range_thresholds
from lab.jobs import Job
from lab.plans import Chapter4Plan, Chapter5Plan
from swarmtree.errors import ConfigError


def test_best_range_spans_the_points_near_the_best() -> None:
    points = [(1.0, 20.0), (2.0, 12.1), (4.0, 12.0), (8.0, 12.2), (16.0, 13.0)]
    assert best_range(points, 0.02) == (2.0, 8.0, 4.0)
    assert best_range(points, 0.0) == (4.0, 4.0, 4.0)
    assert range_thresholds(2.0, 8.0, 4.0, 3, [1.0, 2.0, 4.0, 8.0, 16.0]) == [2.52, 4.0, 6.35]


@pytest.mark.slow
def test_tiny_chapter4(tmp_path: Path) -> None:
    plan = Chapter4Plan(
        out=tmp_path,
        episodes=120,
        seeds=2,
        thresholds=2,
        opponents=("static",),
        methods=("sarsa", "var", "ks"),
        workers=1,
        sweep_points=2,
        greedy_episodes=20,
    )
    report = reproduce.run_chapter4(plan)
    text = report.read_text()
    for heading in (
        "Threshold sweep",
        "Table 4.3",
        "Table 4.4",
        "Tables A.1/A.3",
        "Greedy evaluation beside the exact optimum",
        "Computation time",
        "Targets",
    ):
        assert heading in text
    assert "(11.17 ± 0.02)" in text  # the thesis's VAR figure beside ours
    with (tmp_path / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == (1 + 2 * 2) * 2  # sarsa, then 2 criteria x 2 thresholds, x 2 seeds
    thresholds = json.loads((tmp_path / "thresholds.json").read_text())
    assert set(thresholds["static"]) == {"var", "ks"} and len(thresholds["static"]["var"]) == 2
    assert (tmp_path / "figures" / "A1_actions.png").exists()
    # A second call finds every run done and repeats none.
    summary = Path(rows[0]["folder"]) / "summary.json"
    before = summary.stat().st_mtime_ns
    reproduce.run_chapter4(plan)
    assert summary.stat().st_mtime_ns == before
    # --report-only: an unfinished run is reported as not run, and not started; with
    # compare_with, the runs both hold are set beside an earlier reproduction's.
    earlier = tmp_path / "earlier.csv"
    changed = [dict(r) for r in rows[1:]]  # the earlier one lacks rows[0]
    changed[0]["test_actions_mean"] = str(float(changed[0]["test_actions_mean"]) * 2)
    with earlier.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(changed)
    summary.unlink()
    text = reproduce.run_chapter4(replace(plan, report_only=True, compare_with=earlier)).read_text()
    assert "## Before and after" in text
    # rows[0] is not in the earlier one, and not finished here
    assert "9 of this report's 9 finished runs are in both (1 not finished, left out)" in text
    assert "fewer in 1, more in 0, within 1% in 8." in text  # the doubled row, the rest equal
    assert "**9 of the 10 planned main runs finished**" in text
    assert "not run (report written with --report-only)" in text
    assert not summary.exists()
    check_report_only_from_the_command_line(tmp_path, rows)


def folders(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_dir()}


def check_report_only_from_the_command_line(out: Path, rows: list[dict[str, str]]) -> None:
    """Issue 9: '--report-only' without the scale flags started a full-scale sweep.
    Now the scale comes from plan.json; without it the command refuses, naming the
    flags; flags that contradict the plan are refused; no run starts either way."""
    from swarmtree.cli import main

    before = folders(out)
    assert (
        main(["reproduce", "chapter4", "--out", str(out), "--report-only", "--workers", "1"]) == 0
    )
    assert folders(out) == before  # nothing new was run
    plan_file = out / "plan.json"
    assert json.loads(plan_file.read_text())["episodes"] == 120
    with pytest.raises(SystemExit) as refused:  # another scale into the same folder
        main(["reproduce", "chapter4", "--out", str(out), "--episodes", "500"])
    assert refused.value.code == 2 and folders(out) == before
    plan_file.unlink()  # a folder from before plan.json existed
    with pytest.raises(SystemExit) as refused:
        main(["reproduce", "chapter4", "--out", str(out), "--report-only"])
    assert refused.value.code == 2 and folders(out) == before
    # The full-scale defaults name sweep runs that do not exist: refused, not started.
    with pytest.raises(SystemExit) as refused:
        main(
            [
                "reproduce",
                "chapter4",
                "--out",
                str(out),
                "--report-only",
                "--episodes",
                "120",
                "--seeds",
                "2",
            ]
        )
    assert refused.value.code == 2 and folders(out) == before


def test_flat_sarsa_main_runs_never_give_up(tmp_path: Path) -> None:
    plan = Chapter4Plan(out=tmp_path, opponents=("midfielder",), methods=("sarsa", "var"))
    jobs = reproduce.main_jobs(plan, {"midfielder": {"var": [0.01]}})
    assert {j.method: j.give_up for j in jobs} == {"sarsa": None, "var": reproduce.MAIN_GIVE_UP}


def test_more_seeds_add_runs_and_leave_the_others_as_they_are(tmp_path: Path) -> None:
    """A chapter-4 folder at 1 seed continues at 3: the scale grows, seed 0's runs keep
    their folders and configurations; fewer seeds, --report-only and the fields that
    are not counts of independent runs are still refused."""
    defaults = {"episodes": 100, "seeds": 3, "thresholds": 1}
    reproduce.write_scale(tmp_path, {"episodes": 100, "seeds": 1, "thresholds": 1})
    grow = reproduce.GROWABLE_SCALE
    assert reproduce.resolve_scale(tmp_path, {"seeds": 3}, False, defaults, growable=grow) == {
        "episodes": 100, "seeds": 3, "thresholds": 1
    }  # fmt: skip
    for given, report_only, growable in [
        ({"seeds": 3}, False, ()),  # chapter 5: its pairs depend on every seed
        ({"seeds": 3}, True, grow),  # --report-only starts nothing
        ({"thresholds": 2}, False, grow),  # other thresholds, not more of the same
    ]:
        with pytest.raises(ConfigError, match="another scale"):
            reproduce.resolve_scale(tmp_path, given, report_only, defaults, growable=growable)
    reproduce.write_scale(tmp_path, {"episodes": 100, "seeds": 3, "thresholds": 1})
    with pytest.raises(ConfigError, match="--seeds 3 there, 1 here"):
        reproduce.resolve_scale(tmp_path, {"seeds": 1}, False, defaults, growable=grow)
    plan = Chapter4Plan(out=tmp_path, episodes=100, seeds=1, opponents=("static",),
                        methods=("sarsa", "sands"))  # fmt: skip
    thresholds = {"static": {"sands": [0.003]}}
    one = {(j.out, j.config) for j in reproduce.main_jobs(plan, thresholds)}
    three = {(j.out, j.config) for j in reproduce.main_jobs(replace(plan, seeds=3), thresholds)}
    assert one < three and len(three) == 3 * len(one)


def test_presets_are_validated(tmp_path: Path) -> None:
    plan = Chapter4Plan(out=tmp_path)
    bad = tmp_path / "t.json"
    bad.write_text('{"static": {"gini": [1.0]}}')
    with pytest.raises(ConfigError, match="unknown criteria gini"):
        reproduce.with_presets(plan, bad)
    bad.write_text('{"static": {"sands": []}}')
    with pytest.raises(ConfigError, match="expected"):
        reproduce.with_presets(plan, bad)
    good = tmp_path / "g.json"
    good.write_text('{"static": {"sands": [0.01]}}')
    assert reproduce.with_presets(plan, good).preset_thresholds == {"static": {"sands": [0.01]}}


def test_bad_plans_name_the_valid_choices(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="valid: sarsa, ks"):
        Chapter4Plan(out=tmp_path, methods=("dqn",))
    with pytest.raises(ConfigError, match="valid: static, offender, midfielder"):
        Chapter4Plan(out=tmp_path, opponents=("goalie",))


def test_a_crashing_run_is_recorded_and_the_others_finish(tmp_path: Path) -> None:
    good = jobs.Job(
        "main",
        "sarsa",
        "static",
        None,
        0,
        reproduce.run_config("sarsa", "static", None, 0, 30, 5),
        tmp_path / "good",
    )
    blocker = tmp_path / "bad"
    blocker.write_text("a file where the run folder should be")
    bad = jobs.Job(
        "main",
        "sarsa",
        "static",
        None,
        1,
        reproduce.run_config("sarsa", "static", None, 1, 30, 5),
        blocker,
    )
    results = jobs.run_jobs([good, bad], workers=2, label="test")
    assert results[0][1]["episodes"] == 30 and not results[0][1].get("failed")
    assert results[1][1]["failed"] and "not a folder" in results[1][1]["error"]


@pytest.mark.slow
def test_tiny_chapter5(tmp_path: Path) -> None:
    from lab import chapter5 as reproduce5

    plan = Chapter5Plan(
        out=tmp_path,
        episodes=150,
        seeds=1,
        workers=2,
        class_episodes=40,
        criteria=("sands", "var"),
        greedy_episodes=10,
        preset_thresholds={"sands": [0.002, 0.01], "var": [0.001, 0.004]},
    )
    text = reproduce5.run_chapter5(plan).read_text()
    for heading in ("Table 5.1", "Table 5.2", "Figures 5.5 to 5.8", "Targets"):
        assert heading in text
    assert "(1723)" in text and "(4551)" in text  # the thesis's SANDS figures beside ours
    with (tmp_path / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    stages = sorted(r["stage"] for r in rows)
    # 2 criteria x 2 thresholds individually; 2 homogeneous + 1 heterogeneous pair, each
    # as an ensemble and as CLASS
    assert stages == ["class"] * 3 + ["ensemble"] * 3 + ["main"] * 4
    assert all(r["merged"] for r in rows if r["stage"] == "class")
    # --report-only: an unfinished run is reported as not run, and not started; with
    # compare_with, the runs both hold are set beside an earlier reproduction's.
    earlier = tmp_path / "earlier.csv"
    changed = [dict(r) for r in rows]
    lowered = next(r for r in changed if r["stage"] == "ensemble")
    lowered["test_reward"] = str(float(lowered["test_reward"]) - 0.5)
    with earlier.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(changed)
    summary = Path(next(r["folder"] for r in rows if r["stage"] == "class")) / "summary.json"
    summary.unlink()
    again = replace(plan, report_only=True, compare_with=earlier)
    text = reproduce5.run_chapter5(again).read_text()
    assert "## Before and after" in text
    assert "9 of this report's 9 finished runs are in both (1 not finished, left out)" in text
    assert "higher in 1, lower in 0, within 1% in 8." in text  # the lowered row, the rest equal
    assert "**9 of the 10 planned runs finished**" in text
    assert "not run (report written with --report-only)" in text
    assert not summary.exists()


def _fake(method: str, actions: float) -> tuple[Job, dict[str, object]]:
    config = reproduce.run_config(method, "midfielder", 0.01, 0, 10, 1, "ch4", 0.2)
    job = Job("main", method, "midfielder", 0.01, 0, config, Path("unused"))
    return job, {"test_actions_mean": actions, "leaves": 100}


def test_target_2_compares_new_and_old_criteria_or_says_the_old_never_finished(
    tmp_path: Path,
) -> None:
    plan = Chapter4Plan(out=tmp_path, opponents=("midfielder",), methods=("ks", "igr", "sands"))
    both = {
        ("midfielder", "sands"): [_fake("sands", 20.0)],
        ("midfielder", "ks"): [_fake("ks", 15.0)],
    }
    text = report4._targets(plan, both, {}, {}, {"midfielder": 12.0})
    assert "worst of the new 20.00 vs best of the old 15.00: **MISSED**" in text
    only_new = {("midfielder", "sands"): [_fake("sands", 20.0)]}
    text = report4._targets(plan, only_new, {}, {}, {"midfielder": 12.0})
    assert "KS and IGR finished no midfielder run" in text and "**met**" in text


def test_runs_that_never_learned_are_counted_and_listed(tmp_path: Path) -> None:
    plan = Chapter4Plan(out=tmp_path, opponents=("midfielder",), methods=("sarsa", "ks"))
    items = []
    for seed, (scored, actions) in enumerate([(900, 20.0), (800, 30.0), (0, 1000.0)]):
        job, summary = _fake("ks", actions)
        summary.update(test_episodes=1000, test_outcomes={"learner_left": scored})
        items.append((replace(job, seed=seed), summary))
    text = "\n".join(report4._never_learned_section(plan, {("midfielder", "ks"): items}))
    assert "| midfielder | 1 of 3; others 25.00 ± " in text
    assert "- midfielder KS threshold 0.01 seed 2: scored in 0 of 1,000 test episodes" in text
    assert report4.never_learned({"test_episodes": 100, "test_outcomes": {"learner_left": 9}})
    assert not report4.never_learned({"test_episodes": 100, "test_outcomes": {"learner_left": 10}})


def test_chapter5_sweeps_for_reward_not_for_short_episodes() -> None:
    # Against the intelligent opponent a learner that never learns has the shortest
    # episodes (the opponent scores fast); the reward tells the learners apart.
    learned = {"test_actions_mean": 33.8, "test_reward_mean": 0.805}
    idle = {"test_actions_mean": 32.2, "test_reward_mean": -0.103}
    assert reproduce.sweep_score(idle) < reproduce.sweep_score(learned)
    assert reproduce.sweep_score(learned, "reward") < reproduce.sweep_score(idle, "reward")
    # The best range works on negative scores too (minus a positive reward).
    assert best_range([(1.0, -0.80), (2.0, -0.79), (4.0, 0.1)], 0.02) == (1.0, 2.0, 1.0)

    assert Chapter5Plan(out=Path("unused")).sweep_plan().sweep_metric == "reward"


def test_reproductions_use_the_thesis_settings_where_our_defaults_differ() -> None:
    """Our defaults break ties within 0.005 and ignore value differences under 0.01; the
    reproductions must run the thesis's exact ties and full resolution."""
    from agents.utree.learner import UTreeConfig
    from lab import chapter5 as reproduce5

    assert UTreeConfig().tie_tolerance > 0 and UTreeConfig().value_resolution > 0
    config = reproduce.run_config("ks", "static", 0.1, 0, 10, 1)
    assert (config.utree.tie_tolerance, config.utree.value_resolution) == (0.0, 0.0)
    assert config.utree.examine == "all"  # the thesis: every leaf, every processing phase
    plan = Chapter5Plan(out=Path("unused"))
    pair = reproduce5._pair_config(plan, (("sands", 0.01), ("var", 0.01)), 0)
    assert all(m.tie_tolerance == 0.0 for m in pair.member_configs())


def test_the_examine_rule_reaches_every_run_of_both_reproductions() -> None:
    """``--examine changed`` (the cheaper rule) must reach the sweep, main, ensemble runs."""
    from lab import chapter5 as reproduce5

    plan4 = Chapter4Plan(out=Path("unused"), examine="changed", methods=("sands",))
    jobs4 = reproduce.main_jobs(plan4, {o: {"sands": [0.1]} for o in plan4.opponents})
    jobs4 += reproduce.sweep_jobs(plan4)
    assert jobs4 and {j.config.utree.examine for j in jobs4} == {"changed"}
    plan5 = Chapter5Plan(out=Path("unused"), examine="changed")
    pair = reproduce5._pair_config(plan5, (("sands", 0.01), ("var", 0.01)), 0)
    assert {m.examine for m in pair.member_configs()} == {"changed"}
    assert plan5.sweep_plan().examine == "changed"
    assert "examine" in reproduce.SCALE and "examine" in reproduce5.SCALE5  # plan.json holds it


def test_configurations_saved_before_a_setting_existed_keep_their_behaviour() -> None:
    from agents.utree.learner import UTreeConfig
    from swarmtree.run.config import RunConfig

    old = UTreeConfig.from_dict({"criterion": "ks", "threshold": 0.1})
    assert (old.tie_tolerance, old.value_resolution, old.examine) == (0.0, 0.0, "changed")
    saved = RunConfig(learner="utree").to_dict()
    assert RunConfig.from_dict(saved) == RunConfig(learner="utree")
