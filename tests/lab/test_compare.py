"""``lab.compare``: the before/after table of two chapter-4 or chapter-5 reproductions."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from lab import compare
from swarmtree.cli import main
from swarmtree.errors import ConfigError

FIELDS = ["stage", *compare.CHAPTER4.columns(), "folder"]


def write(path: Path, rows: list[tuple[str, str, str, float]]) -> Path:
    """A runs.csv of (stage, method, seed, test actions) rows against static opponents."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        for stage, method, seed, actions in rows:
            writer.writerow({
                "stage": stage, "opponent": "static", "method": method, "threshold": "0.01",
                "seed": seed, "test_actions_mean": actions, "greedy_actions_mean": 10.5,
                "size": 900, "train_seconds": 60, "folder": "x",
            })  # fmt: skip
    return path


def test_section_pairs_the_main_runs_both_hold_and_counts_the_moves(tmp_path: Path) -> None:
    old = write(tmp_path / "old.csv", [
        ("main", "sands", "0", 12.0), ("main", "smgr", "0", 12.0), ("main", "var", "0", 12.0),
        ("main", "ks", "0", 500.0), ("sweep", "igr", "0", 30.0),
    ])  # fmt: skip
    new = write(tmp_path / "new.csv", [
        ("main", "sands", "0", 11.0), ("main", "smgr", "0", 12.05), ("main", "var", "0", 13.0),
        ("main", "uks", "0", 20.0), ("sweep", "igr", "0", 10.0), ("main", "ks", "0", math.nan),
    ])  # fmt: skip
    text = "\n".join(compare.section(old, new))
    # uks is new, ks did not finish here, sweeps never count
    assert "3 of this report's 4 finished runs are in both (1 not finished, left out)" in text
    assert "fewer in 1, more in 1, within 1% in 1." in text
    assert "| ks |" not in text
    rows = [line for line in text.splitlines() if line.startswith("| static")]
    assert [r.split(" | ")[1] for r in rows] == ["sands", "smgr", "var"]
    assert "| 12.00 | 11.00 | -1.00 |" in rows[0]
    none = write(tmp_path / "none.csv", [("main", "igr", "1", 9.0)])
    assert "No run is in both." in "\n".join(compare.section(old, none))


def test_files_that_are_not_runs_csv_are_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        compare.load(tmp_path / "missing.csv")
    binary = tmp_path / "figure.png"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(ConfigError, match="not CSV text"):
        compare.load(binary)
    other = tmp_path / "sweep.csv"
    other.write_text("stage,opponent\nmain,static\n")
    with pytest.raises(ConfigError, match="no column 'method'"):
        compare.load(other)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ConfigError, match="no column 'stage'"):
        compare.load(empty)


def test_a_bad_compare_file_stops_the_reproduction_before_it_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ch4"
    argv = ["reproduce", "chapter4", "--out", str(out), "--episodes", "10", "--seeds", "1",
            "--opponents", "static", "--methods", "sarsa", "--workers", "1",
            "--compare-with", str(tmp_path / "missing.csv")]  # fmt: skip
    with pytest.raises(SystemExit) as refused:
        main(argv)
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert "cannot read" in err and "missing.csv" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_the_command_prints_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    old = write(tmp_path / "old.csv", [("main", "sands", "0", 12.0)])
    new = write(tmp_path / "new.csv", [("main", "sands", "0", 11.5)])
    assert compare.main(["chapter4", str(old), str(new)]) == 0
    assert "| static | sands | 0.01 | 0 | 12.00 | 11.50 | -0.50 |" in capsys.readouterr().out
    assert compare.main(["chapter4", str(old), str(tmp_path / "nope.csv")]) == 2


FIELDS5 = ["stage", *compare.CHAPTER5.columns(), "failed", "folder"]


def write5(path: Path, rows: list[tuple[str, str, str, str, float]]) -> Path:
    """A chapter-5 runs.csv of (stage, method, threshold, seed, test reward) rows."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS5)
        writer.writeheader()
        for stage, method, threshold, seed, reward in rows:
            writer.writerow({
                "stage": stage, "method": method, "threshold": threshold, "seed": seed,
                "test_reward": reward, "test_actions": 35.0, "test_score_ratio": 5.0,
                "leaves_per_tree": 1200, "pruned": 600 if stage == "class" else "",
                "failed": False, "folder": "x",
            })  # fmt: skip
    return path


def test_chapter5_pairs_every_stage_and_counts_higher_reward_as_better(tmp_path: Path) -> None:
    old = write5(tmp_path / "old.csv", [
        ("main", "sands", "0.0002", "0", 0.80), ("main", "sands", "0.0002", "1", 0.80),
        ("ensemble", "sands-var", "", "0", 0.80), ("class", "sands-var", "", "0", 0.80),
        ("class", "var-var", "", "0", math.nan), ("sweep", "var", "0.001", "0", 0.1),
    ])  # fmt: skip
    new = write5(tmp_path / "new.csv", [
        ("main", "sands", "0.0002", "0", 0.85), ("main", "sands", "0.0002", "1", 0.75),
        ("ensemble", "sands-var", "", "0", 0.804), ("class", "sands-var", "", "0", 0.90),
        ("class", "var-var", "", "0", 0.88), ("sweep", "var", "0.001", "0", 0.9),
        ("class", "smgr-var", "", "0", math.nan),
    ])  # fmt: skip
    text = "\n".join(compare.section(old, new, compare.CHAPTER5))
    # var-var did not finish before, smgr-var not now, and the sweep never counts
    assert "4 of this report's 5 finished runs are in both (1 not finished, left out)" in text
    assert "Test-phase reward per episode: higher in 2, lower in 1, within 1% in 1." in text
    rows = [line for line in text.splitlines() if line.startswith(("| main", "| ensemble",
                                                                    "| class"))]  # fmt: skip
    assert [r.split(" | ")[1] for r in rows] == ["sands", "sands", "sands-var", "sands-var"]
    assert rows[0].startswith("| main | sands | 0.0002 | 0 | 0.800 | 0.850 | +0.050 | 35.00 |")
    assert rows[2].startswith("| ensemble | sands-var |  | 0 |")
    assert rows[2].endswith("| 1,200 | 1,200 | - | - |")  # pruned: CLASS rows only
    assert rows[3].endswith("| 1,200 | 1,200 | 600 | 600 |")
    # The same file read as chapter 4 is refused: it has no opponent column.
    with pytest.raises(ConfigError, match=r"not a chapter-4 runs.csv \(no column 'opponent'"):
        compare.load(new, compare.CHAPTER4)


def test_chapter5_refuses_a_bad_compare_file_before_it_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    chapter4_file = write(tmp_path / "ch4.csv", [("main", "sands", "0", 12.0)])
    out = tmp_path / "ch5"
    argv = ["reproduce", "chapter5", "--out", str(out), "--episodes", "10", "--seeds", "1",
            "--workers", "1", "--compare-with", str(chapter4_file)]  # fmt: skip
    with pytest.raises(SystemExit) as refused:
        main(argv)
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert "not a chapter-5 runs.csv (no column 'test_reward')" in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_the_chapter5_note_names_every_moved_better_threshold(tmp_path: Path) -> None:
    old = tmp_path / "summary.json"
    old.write_text('{"better": {"sands": 0.000388, "smgr": 0.0277, "var": 0.00139}}')
    note = compare.better_note(old, {"sands": 0.000217, "smgr": 0.0277, "var": 0.000722})
    assert note is not None
    assert "thresholds of SANDS (0.000388 there, 0.000217 here); VAR (0.00139 there" in note
    assert "SMGR" not in note
    # An earlier folder without a readable summary says nothing rather than guess.
    assert compare.better_note(tmp_path / "missing.json", {"sands": 0.1}) is None
    old.write_text("[1, 2]")
    assert compare.better_note(old, {"sands": 0.1}) is None
