"""``lab.compare4``: the before/after table of two chapter-4 reproductions."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from broker.cli import main
from lab import compare4
from swarmtree.errors import ConfigError

FIELDS = ["stage", "opponent", "method", "threshold", "seed", *compare4.COLUMNS, "folder"]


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
    text = "\n".join(compare4.section(old, new))
    # uks is new, ks did not finish here, sweeps never count
    assert "3 of this report's 4 finished runs are in both (1 not finished, left out)" in text
    assert "fewer in 1, more in 1, within 1% in 1." in text
    assert "| ks |" not in text
    rows = [line for line in text.splitlines() if line.startswith("| static")]
    assert [r.split(" | ")[1] for r in rows] == ["sands", "smgr", "var"]
    assert "| 12.00 | 11.00 | -1.00 |" in rows[0]
    none = write(tmp_path / "none.csv", [("main", "igr", "1", 9.0)])
    assert "No run is in both." in "\n".join(compare4.section(old, none))


def test_files_that_are_not_runs_csv_are_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        compare4.load(tmp_path / "missing.csv")
    binary = tmp_path / "figure.png"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(ConfigError, match="not CSV text"):
        compare4.load(binary)
    other = tmp_path / "sweep.csv"
    other.write_text("stage,opponent\nmain,static\n")
    with pytest.raises(ConfigError, match="no column 'method'"):
        compare4.load(other)
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ConfigError, match="no column 'stage'"):
        compare4.load(empty)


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
    assert compare4.main([str(old), str(new)]) == 0
    assert "| static | sands | 0.01 | 0 | 12.00 | 11.50 | -0.50 |" in capsys.readouterr().out
    assert compare4.main([str(old), str(tmp_path / "nope.csv")]) == 2
