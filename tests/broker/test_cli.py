"""The ``swarmtree`` command: runs, their files, errors, the optimum."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmtree.cli import main


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "swarmtree", *args], capture_output=True, text=True, check=False
    )


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.integration
@pytest.mark.slow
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


BAD_ARGUMENTS = [
    (
        ["run", "--opponents", "goalie"],
        "choose from 'static', 'offender', 'midfielder', 'intelligent'",
    ),
    (["run", "--learner", "dqn"], "choose from 'sarsa', 'utree', 'ensemble'"),
    (["run", "--criterion", "gini"], "choose from 'ks', 'igr', 'uks', 'uigr', 'sands'"),
    (["run", "--criterion", "sands"], "--criterion: not for --learner sarsa (see --learner utree)"),
    (["tree", "show", "/nonexistent"], "no such checkpoint"),
    (["show", "/nonexistent"], "not a run folder"),
    (["run", "--episodes", "0"], "expected an integer in 1..1,000,000,000,000"),
    (["run", "--episodes", "99999999999999999999999999"], "expected an integer in 1.."),
    (["run", "--alpha", "2"], "expected a number in (0, 1]"),
    (["run", "--alpha", "0"], "expected a number in (0, 1]"),
    (["run", "--test-fraction", "0"], "--test-fraction: expected a number in (0, 1], got 0 "),
    (["run", "--learner", "utree", "--threshold", "-1"], "--threshold: expected a number >= 0"),
    (["run", "--learner", "utree", "--threshold", "nan"], "--threshold: expected a number >= 0"),
    (["run", "--learner", "utree", "--tie-tolerance", "-1"], "--tie-tolerance: expected a number"),
    (["run", "--learner", "utree", "--tie-tolerance", "inf"], "--tie-tolerance: expected a number"),
    (["run", "--learner", "utree", "--value-resolution", "-0.5"], "--value-resolution: expected"),
    (["run", "--learner", "sarsa", "--value-resolution", "0.01"], "not for --learner sarsa"),
    (["run", "--learner", "ensemble"], "needs --members, the criteria of its trees, e.g."),
    (["run", "--learner", "ensemble", "--members", "sands:x"], "threshold 'x' is not a number"),
    (["run", "--task", "taxi", "--opponents", "offender"], "only for --task football"),
    (["run", "--out", ""], "--out: expected a path, got an empty string"),
    (["run", "--episodes", "5", "--out", "/proc/nope/run"], "--out /proc/nope/run: cannot write"),
    (["optimum", "--opponents", "intelligent"], "choose from 'static', 'offender', 'midfielder'"),
    (["reproduce", "chapter4", "--out", "/nonexistent/x", "--report-only"], "not a reproduction"),
    (["teleport"], "invalid choice: 'teleport'"),
]


@pytest.mark.parametrize(("args", "message"), BAD_ARGUMENTS)
def test_bad_arguments_get_one_line(
    args: list[str],
    message: str,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """In-process: exit code 2, one line on stderr naming the problem, nothing written."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2, err
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.integration
def test_a_bad_argument_from_the_console_is_one_line_too() -> None:
    result = run_cli("run", "--learner", "dqn")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "invalid choice: 'dqn'" in result.stderr


HELP = {
    ("run",): [
        "--learner",
        "--opponents",
        "--episodes",
        "--seed",
        "--out",
        "--task",
        "--examine",
        "--igr-values",
        "--epsilon-decay-per",
        "default 100,000",
    ],
    ("show",): ["--json", "summary"],
    ("optimum",): ["--opponents", "--recompute", "cached"],
    ("class",): ["--out", "--expertness", "--weighting", "--balance"],
    ("tree", "show"): ["--depth", "DOT"],
    ("reproduce", "chapter4"): ["--report-only", "--seeds", "--thresholds-from", "plan.json"],
    ("reproduce", "chapter5"): ["--report-only", "--class-episodes", "--criteria"],
}


def test_help_explains_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    """Every command's --help exits 0 and explains its flags; the top-level help lists
    every command; no unformatted %% slips into the text."""
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    top = capsys.readouterr().out
    assert done.value.code == 0
    for command in {c[0] for c in HELP}:
        assert command in top
    for command, words in HELP.items():
        with pytest.raises(SystemExit) as done:
            main([*command, "--help"])
        text = capsys.readouterr().out
        assert done.value.code == 0
        for word in words:
            assert word in text, (command, word)
        assert "%%" not in text


@pytest.mark.integration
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


@pytest.mark.slow
@pytest.mark.parametrize("learner", ["sarsa", "utree", "ensemble"])
def test_an_interrupt_mid_episode_finishes_the_episode_and_saves(
    run_dir: Path, monkeypatch: pytest.MonkeyPatch, learner: str
) -> None:
    """SIGINT arriving inside episode 151 (the old code raised there and lost U-Tree and
    ensemble runs): the episode is finished, then everything is saved, marked."""
    from lab import runner

    real = runner.run_episode
    calls = {"n": 0}

    def interrupt_in_episode_151(learner: object, task: object) -> object:
        calls["n"] += 1
        if calls["n"] == 151:
            os.kill(os.getpid(), signal.SIGINT)  # handled before the episode's first step
        return real(learner, task)  # type: ignore[arg-type]

    monkeypatch.setattr(runner, "run_episode", interrupt_in_episode_151)
    extra = {"utree": ["--criterion", "smgr"], "ensemble": ["--members", "sands,var"]}
    code = main(
        [
            "run",
            "--learner",
            learner,
            *extra.get(learner, []),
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
    assert summary["interrupted"] is True and summary["episodes"] == 151
    assert summary["signal"] == "SIGINT"
    assert len((run_dir / "episodes.csv").read_text().splitlines()) == 152
    assert (run_dir / "learning_curve.png").exists()
    from swarmtree.run.checkpoints import load_run

    assert load_run(run_dir).episodes == 151


HANG_S = 600.0
"""How long a real run may take to start learning, or to finish after SIGINT, before the
test calls it hung."""


@pytest.mark.integration
@pytest.mark.slow
def test_sigint_to_a_real_utree_run_saves_the_folder(run_dir: Path) -> None:
    """A real process, interrupted with SIGINT while it learns: exit 130, the summary
    marked interrupted, a checkpoint that loads and resumes, the plot written."""
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "swarmtree",
            "run",
            "--learner",
            "utree",
            "--opponents",
            "offender",
            "--episodes",
            "100000",
            "--greedy-episodes",
            "20",
            "--no-progress",
            "--out",
            str(run_dir),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Hang bounds, not speed: on two cores loaded to 12 the run's 20 greedy episodes
    # after the interrupt took over 60 s.
    try:
        deadline = time.monotonic() + HANG_S
        csv_file = run_dir / "episodes.csv"
        while time.monotonic() < deadline:
            if csv_file.exists() and len(csv_file.read_text().splitlines()) > 300:
                break
            time.sleep(0.1)
        else:
            pytest.fail(f"the run did not get going within {HANG_S:g} s")
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=HANG_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=10)
    assert process.returncode == 130, err
    assert "Traceback" not in err
    assert "INTERRUPTED" in out
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["interrupted"] is True and 300 <= summary["episodes"] < 100_000
    for name in ("config.json", "episodes.csv", "learning_curve.png", "learner.ckpt"):
        assert (run_dir / name).exists(), name
    from swarmtree.run.checkpoints import load_run

    assert load_run(run_dir).episodes == summary["episodes"]


@pytest.mark.parametrize(
    "learner", [["--learner", "sarsa"], ["--learner", "utree", "--criterion", "smgr"]]
)
@pytest.mark.slow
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


@pytest.mark.integration
@pytest.mark.slow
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


@pytest.mark.integration
@pytest.mark.slow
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


@pytest.mark.integration
@pytest.mark.slow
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
    folder = tmp_path / "new" / "folder"  # a trailing slash means a folder (was: a file)
    assert main(["class", str(tmp_path / "a"), str(tmp_path / "b"), "--out", f"{folder}/"]) == 0
    assert (folder / "learner.ckpt").is_file()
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


@pytest.mark.slow
@pytest.mark.parametrize("criterion", ["ks", "igr", "uks", "uigr", "sands", "smgr", "var"])
def test_run_works_with_every_criterion(tmp_path: Path, criterion: str) -> None:
    """Each criterion on its default threshold splits and learns within 300 episodes:
    the tree grows past 10 leaves, the checkpoint holds that tree, and the test phase
    takes fewer actions than the first 30 episodes (about 900 each, a random walk)."""
    from swarmtree.run.checkpoints import load_run

    out = tmp_path / criterion
    argv = f"run --learner utree --criterion {criterion} --episodes 300 --greedy-episodes 5"
    assert main([*argv.split(), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["criterion"] == criterion and summary["leaves"] > 10
    assert load_run(out).learner.size == summary["leaves"]
    with (out / "episodes.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    assert [int(r["leaves"]) for r in rows][-1] == summary["leaves"]
    first = sum(int(r["actions"]) for r in rows[:30]) / 30
    assert summary["test_actions_mean"] < first


def test_show_reprints_what_run_printed(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "--episodes", "50", "--greedy-episodes", "5", "--out", str(run_dir)]
    assert main([*args, "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert main(["show", str(run_dir)]) == 0
    assert capsys.readouterr().out == printed
    assert main(["show", str(run_dir), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 50


def test_force_leaves_nothing_of_the_old_run(run_dir: Path) -> None:
    """--force over a U-Tree run with a tree.dot: the SARSA run that replaces it has no
    tree, so no stale tree.dot (or checkpoint of the old learner) may remain."""
    common = ["--episodes", "40", "--greedy-episodes", "0", "--out", str(run_dir), "--no-progress"]
    assert main(["run", "--learner", "utree", "--criterion", "ks", *common]) == 0
    assert main(["tree", "show", str(run_dir)]) == 0
    assert (run_dir / "tree.dot").exists()
    assert main(["run", "--force", "--no-progress", *common[:-1]]) == 0
    assert not (run_dir / "tree.dot").exists()
    from swarmtree.run.checkpoints import load_run

    assert load_run(run_dir).config.learner == "sarsa"


def test_progress_in_a_log_is_plain_lines(tmp_path: Path) -> None:
    """Not a terminal: no carriage-return redraws, one plain line per interval."""
    from swarmtree.progress import Progress

    log = tmp_path / "log.txt"
    with log.open("w") as stream, Progress(1000, "run", "ep", stream=stream, log_interval=0.0) as p:
        for i in range(1, 1001, 100):
            p.update(i, actions="12.0")
    text = log.read_text()
    assert "\r" not in text and len(text.splitlines()) >= 10
    assert text.splitlines()[-1].startswith("run: 901/1,000 ep (90%), actions 12.0")
    # A figure given as None leaves the line (the job runner's "running" note at the end).
    assert "running" not in Progress(3, "runs", "runs", enabled=False).line()
    p = Progress(3, "runs", "runs", enabled=False)
    p.update(1, running="static ks s0 10/100")
    assert p.line().startswith("runs: 1/3 runs (33%), running static ks s0 10/100, ")
    p.update(3, running=None)
    assert p.line().startswith("runs: 3/3 runs (100%), ") and "running" not in p.line()


@pytest.mark.slow
def test_the_default_utree_learns_where_the_thesis_settings_are_trapped(tmp_path: Path) -> None:
    """Issue 9: 'swarmtree run --learner utree' on its defaults never scored in 600 static
    episodes (the no-op trap).  The defaults now break near ties (0.005) and ignore value
    differences under 0.01; the thesis's settings, the control, stay trapped."""
    common = ["run", "--learner", "utree", "--episodes", "600", "--greedy-episodes", "0"]
    assert main([*common, "--out", str(tmp_path / "d"), "--no-progress"]) == 0
    thesis = ["--tie-tolerance", "0", "--value-resolution", "0"]
    assert main([*common, *thesis, "--out", str(tmp_path / "t"), "--no-progress"]) == 0
    default = json.loads((tmp_path / "d" / "summary.json").read_text())
    trapped = json.loads((tmp_path / "t" / "summary.json").read_text())
    assert default["test_actions_mean"] < 500
    assert trapped["test_actions_mean"] > 900


@pytest.mark.slow
@pytest.mark.integration
def test_a_run_logged_to_a_file_writes_plain_progress_lines(run_dir: Path) -> None:
    """Issue 9: reproductions and runs wrote carriage-return redraws into redirected logs.
    With stderr a file (not a terminal) the progress is plain lines, the last one final."""
    result = run_cli("run", "--episodes", "3000", "--greedy-episodes", "0", "--out", str(run_dir))
    assert result.returncode == 0, result.stderr
    assert "\r" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if " ep (" in line]
    assert lines and lines[-1].startswith("football-static-sarsa-s0: 3,000/3,000 ep (100%)")
