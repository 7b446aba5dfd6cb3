"""The ``swarmtree`` command: runs, their files, errors, the optimum."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from broker.cli import main


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "broker.cli", *args], capture_output=True, text=True, check=False
    )


def test_run_writes_every_file(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "run",
            "--episodes",
            "400",
            "--greedy-episodes",
            "50",
            "--seed",
            "3",
            "--out",
            str(run_dir),
            "--no-progress",
        ]
    )
    assert code == 0
    assert {p.name for p in run_dir.iterdir()} == {
        "config.json",
        "episodes.csv",
        "summary.json",
        "learning_curve.png",
        "learner.ckpt",
    }
    config = json.loads((run_dir / "config.json").read_text())
    assert config["config"]["episodes"] == 400 and config["config"]["seed"] == 3
    assert config["config"]["sarsa"]["alpha"] == 0.1
    with (run_dir / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 400
    assert set(rows[0]) == {
        "episode",
        "actions",
        "reward",
        "outcome",
        "truncated",
        "states",
        "epsilon",
    }
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["test_episodes"] == 40
    lo, hi = summary["test_actions_ci95"]
    assert lo <= summary["test_actions_mean"] <= hi
    actions = [int(r["actions"]) for r in rows[-40:]]
    assert summary["test_actions_mean"] == pytest.approx(sum(actions) / 40)
    assert summary["greedy_episodes"] == 50
    assert summary["states"] == int(rows[-1]["states"])
    assert summary["optimum"]["expected_actions"] == pytest.approx(10.4053, abs=1e-4)
    assert (run_dir / "learning_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert "greedy" in capsys.readouterr().out


def test_same_seed_same_episodes(tmp_path: Path) -> None:
    for name in ("a", "b"):
        main(
            [
                "run",
                "--episodes",
                "200",
                "--greedy-episodes",
                "0",
                "--opponents",
                "offender",
                "--out",
                str(tmp_path / name),
                "--no-progress",
            ]
        )
    assert (tmp_path / "a" / "episodes.csv").read_text() == (
        tmp_path / "b" / "episodes.csv"
    ).read_text()


def test_existing_run_is_not_overwritten(run_dir: Path) -> None:
    args = [
        "run",
        "--episodes",
        "20",
        "--greedy-episodes",
        "0",
        "--out",
        str(run_dir),
        "--no-progress",
    ]
    assert main(args) == 0
    before = (run_dir / "episodes.csv").read_text()
    result = run_cli(*args)
    assert result.returncode == 2
    assert "already holds a run" in result.stderr and "--force" in result.stderr
    assert (run_dir / "episodes.csv").read_text() == before
    assert main([*args, "--force"]) == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["run", "--opponents", "goalie"],
            "choose from 'static', 'offender', 'midfielder', 'intelligent'",
        ),
        (["run", "--learner", "dqn"], "choose from 'ensemble', 'sarsa', 'utree'"),
        (["run", "--criterion", "gini"], "choose from 'ks', 'igr', 'uks', 'uigr', 'sands'"),
        (
            ["run", "--criterion", "sands"],
            "--criterion: not for --learner sarsa (see --learner utree)",
        ),
        (["tree", "show", "/nonexistent"], "no such checkpoint"),
        (["run", "--episodes", "0"], "expected a positive integer"),
        (["run", "--alpha", "2"], r"expected a number in [0, 1]"),
        (
            ["run", "--learner", "utree", "--tie-tolerance", "-1"],
            "--tie-tolerance: expected a number >= 0, got -1.0",
        ),
        (
            ["run", "--learner", "utree", "--tie-tolerance", "inf"],
            "tie_tolerance must be a number >= 0, got inf",
        ),
        (
            ["run", "--learner", "utree", "--value-resolution", "-0.5"],
            "--value-resolution: expected a number >= 0, got -0.5",
        ),
        (
            ["run", "--learner", "sarsa", "--value-resolution", "0.01"],
            "--value-resolution: not for --learner sarsa",
        ),
        (["run", "--task", "taxi", "--opponents", "offender"], "only for --task football"),
        (
            ["optimum", "--opponents", "intelligent"],
            "choose from 'static', 'offender', 'midfielder'",
        ),
        (["teleport"], "invalid choice: 'teleport'"),
    ],
)
def test_bad_arguments_get_one_line(args: list[str], message: str) -> None:
    result = run_cli(*args)
    assert result.returncode == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.stderr


def test_help_explains_every_command() -> None:
    result = run_cli("--help")
    assert result.returncode == 0
    for command in ("run", "optimum"):
        assert command in result.stdout
    run_help = run_cli("run", "--help").stdout
    for flag in ("--learner", "--opponents", "--episodes", "--seed", "--out", "--task"):
        assert flag in run_help


def test_optimum_json() -> None:
    result = run_cli("optimum", "--opponents", "static", "--json")
    assert result.returncode == 0, result.stderr
    record = json.loads(result.stdout)
    assert record["expected_actions"] == pytest.approx(10.405303030303, rel=1e-9)
    assert record["opponents"] == ["static", "static"]


def test_taxi_run_reports_the_optimal_return(run_dir: Path) -> None:
    assert (
        main(
            [
                "run",
                "--task",
                "taxi",
                "--episodes",
                "300",
                "--greedy-episodes",
                "20",
                "--out",
                str(run_dir),
                "--no-progress",
            ]
        )
        == 0
    )
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["optimum"]["expected_return"] == pytest.approx(7.93)
    assert summary["opponents"] is None


@pytest.mark.slow
def test_static_sarsa_greedy_is_within_5_percent_of_the_optimum(run_dir: Path) -> None:
    """Done-when item 4: 100,000 static episodes, the thesis's hyper-parameters."""
    assert (
        main(["run", "--episodes", "100000", "--seed", "0", "--out", str(run_dir), "--no-progress"])
        == 0
    )
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["states"] <= 1122
    assert abs(summary["greedy_actions_over_optimum"] - 1) < 0.05


def test_interrupted_run_keeps_what_it_learned(
    run_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C stops after the current episode; files are still written, marked."""
    from broker import experiment

    real = experiment.run_episode
    calls = {"n": 0}

    def interrupt_after_150(learner: object, task: object) -> object:
        calls["n"] += 1
        if calls["n"] > 150:
            raise KeyboardInterrupt
        return real(learner, task)  # type: ignore[arg-type]

    monkeypatch.setattr(experiment, "run_episode", interrupt_after_150)
    code = main(
        [
            "run",
            "--episodes",
            "1000",
            "--greedy-episodes",
            "10",
            "--out",
            str(run_dir),
            "--no-progress",
        ]
    )
    assert code == 130
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["episodes"] == 150
    assert len((run_dir / "episodes.csv").read_text().splitlines()) == 151


@pytest.mark.parametrize(
    "learner", [["--learner", "sarsa"], ["--learner", "utree", "--criterion", "smgr"]]
)
def test_resumed_run_equals_the_uninterrupted_one(tmp_path: Path, learner: list[str]) -> None:
    """Done-when item 4: stopped after episode k and resumed, a run replays exactly."""
    common = ["--opponents", "offender", "--greedy-episodes", "30", "--no-progress", *learner]
    assert main(["run", "--episodes", "240", "--out", str(tmp_path / "whole"), *common]) == 0
    assert main(["run", "--episodes", "110", "--out", str(tmp_path / "first"), *common]) == 0
    assert (
        main(
            [
                "run",
                "--resume",
                str(tmp_path / "first"),
                "--episodes",
                "130",
                "--out",
                str(tmp_path / "rest"),
                "--greedy-episodes",
                "30",
                "--no-progress",
            ]
        )
        == 0
    )
    whole = (tmp_path / "whole" / "episodes.csv").read_text().splitlines()
    first = (tmp_path / "first" / "episodes.csv").read_text().splitlines()
    rest = (tmp_path / "rest" / "episodes.csv").read_text().splitlines()
    assert first[0] == rest[0] == whole[0]
    assert whole[1:] == first[1:] + rest[1:]
    a = json.loads((tmp_path / "whole" / "summary.json").read_text())
    b = json.loads((tmp_path / "rest" / "summary.json").read_text())
    assert a["greedy_actions_mean"] == b["greedy_actions_mean"]


def test_damaged_checkpoint_is_refused_with_a_clear_error(run_dir: Path) -> None:
    assert (
        main(
            [
                "run",
                "--episodes",
                "20",
                "--greedy-episodes",
                "0",
                "--out",
                str(run_dir),
                "--no-progress",
            ]
        )
        == 0
    )
    path = run_dir / "learner.ckpt"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x55
    path.write_bytes(bytes(data))
    result = run_cli("run", "--resume", str(run_dir), "--out", str(run_dir.parent / "next"))
    assert result.returncode == 2
    assert "learner.ckpt" in result.stderr and "damaged" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (run_dir.parent / "next").exists()
    foreign = run_dir.parent / "foreign.ckpt"
    foreign.write_bytes(b"PK\x03\x04 a zip file")
    result = run_cli("tree", "show", str(foreign))
    assert result.returncode == 2 and "foreign.ckpt" in result.stderr


def test_tree_show_prints_and_writes_dot(run_dir: Path) -> None:
    assert (
        main(
            [
                "run",
                "--learner",
                "utree",
                "--criterion",
                "var",
                "--threshold",
                "0.0001",
                "--episodes",
                "60",
                "--greedy-episodes",
                "0",
                "--out",
                str(run_dir),
                "--no-progress",
            ]
        )
        == 0
    )
    result = run_cli("tree", "show", str(run_dir))
    assert result.returncode == 0, result.stderr
    assert "leaves, depth" in result.stdout and "<=" in result.stdout
    dot = (run_dir / "tree.dot").read_text()
    assert dot.startswith("digraph utree {") and "->" in dot
    sarsa = run_dir.parent / "sarsa"
    assert (
        main(
            [
                "run",
                "--episodes",
                "5",
                "--greedy-episodes",
                "0",
                "--out",
                str(sarsa),
                "--no-progress",
            ]
        )
        == 0
    )
    result = run_cli("tree", "show", str(sarsa))
    assert result.returncode == 2 and "has no tree" in result.stderr


def test_class_combines_two_runs_into_a_resumable_checkpoint(tmp_path: Path) -> None:
    common = [
        "--opponents",
        "static",
        "--episodes",
        "300",
        "--greedy-episodes",
        "0",
        "--no-progress",
        "--learner",
        "utree",
    ]
    assert (
        main(
            [
                "run",
                *common,
                "--criterion",
                "sands",
                "--threshold",
                "0.003",
                "--out",
                str(tmp_path / "a"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "run",
                *common,
                "--criterion",
                "var",
                "--threshold",
                "0.001",
                "--seed",
                "1",
                "--out",
                str(tmp_path / "b"),
            ]
        )
        == 0
    )
    out = tmp_path / "c.ckpt"
    result = run_cli("class", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith("first") and "after balance and pruning" in lines[0]
    assert lines[2].startswith("merged:") and "% fewer" in lines[2]
    shown = run_cli("tree", "show", str(out))
    assert shown.returncode == 0 and "leaves, depth" in shown.stdout
    assert (
        main(
            [
                "run",
                "--resume",
                str(out),
                "--episodes",
                "20",
                "--greedy-episodes",
                "0",
                "--out",
                str(tmp_path / "again"),
                "--no-progress",
            ]
        )
        == 0
    )
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert again["first_episode"] == 301
    refused = run_cli("class", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out))
    assert refused.returncode == 2 and "--force" in refused.stderr
    assert (
        main(
            [
                "run",
                "--episodes",
                "5",
                "--greedy-episodes",
                "0",
                "--out",
                str(tmp_path / "flat"),
                "--no-progress",
            ]
        )
        == 0
    )
    flat = run_cli(
        "class", str(tmp_path / "a"), str(tmp_path / "flat"), "--out", str(tmp_path / "d.ckpt")
    )
    assert flat.returncode == 2 and "not one tree" in flat.stderr


@pytest.mark.parametrize("criterion", ["ks", "igr", "uks", "uigr", "sands", "smgr", "var"])
def test_run_works_with_every_criterion(tmp_path: Path, criterion: str) -> None:
    """Done-when item 3 (issue 3): each criterion runs on its default threshold."""
    out = tmp_path / criterion
    argv = f"run --learner utree --criterion {criterion} --episodes 60 --greedy-episodes 5"
    assert main([*argv.split(), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["criterion"] == criterion and summary["leaves"] >= 1
    header = (out / "episodes.csv").read_text().splitlines()[0].split(",")
    assert "leaves" in header
