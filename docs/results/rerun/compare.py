"""Before and after the issue-9 fixes: one markdown table from two reproductions' runs.csv.

Usage: python docs/results/rerun/compare.py {4|5} BEFORE_RUNS_CSV AFTER_RUNS_CSV [LABEL]

Chapter 4: per (opponent, method) of the main stage, the mean over seeds of
the test-phase actions, the greedy actions, the leaves and the minutes per
run.  Chapter 5: per (stage, method), the leaves per tree, the test-phase
actions, reward and score ratio (CLASS rows: the pruned leaves).  The
"before" mean takes only the seeds (and thresholds) the "after" file holds,
so both columns average the same configurations; the count of runs is in
brackets.  Run folders are not needed: both CSVs are the reproduction's
runs.csv.
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

Key = tuple[str, str]

COLUMNS = {
    "4": [
        ("test actions", "test_actions_mean", 1.0),
        ("greedy actions", "greedy_actions_mean", 1.0),
        ("leaves", "size", 1.0),
        ("minutes per run", "train_seconds", 1 / 60),
    ],
    "5": [
        ("leaves", "leaves_per_tree", 1.0),
        ("test actions", "test_actions", 1.0),
        ("test reward", "test_reward", 1.0),
        ("test score ratio", "test_score_ratio", 1.0),
    ],
}


def rows(path: Path, chapter: str) -> dict[Key, list[dict[str, str]]]:
    out: dict[Key, list[dict[str, str]]] = defaultdict(list)
    with path.open() as stream:
        for row in csv.DictReader(stream):
            stage = row.get("stage", "main")
            if chapter == "4" and stage == "main":
                out[row["opponent"], row["method"]].append(row)
            elif chapter == "5" and stage != "sweep":
                if stage == "class" and row.get("pruned"):
                    row = {**row, "leaves_per_tree": row["pruned"]}
                out[stage, row["method"]].append(row)
    return out


def mean(items: list[dict[str, str]], key: str, scale: float = 1.0) -> str:
    values = []
    for item in items:
        try:
            value = float(item[key])
        except (KeyError, ValueError):
            continue
        if math.isfinite(value):
            values.append(value * scale)
    if not values:
        return "-"
    m = sum(values) / len(values)
    return f"{m:,.3f} ({len(values)})" if abs(m) < 10 else f"{m:,.1f} ({len(values)})"


def order(chapter: str, key: Key) -> tuple[int, str]:
    first = ["static", "offender", "midfielder"]
    if chapter == "5":
        first = ["main", "ensemble", "class"]
    return (first.index(key[0]) if key[0] in first else len(first), key[1])


def main(chapter: str, before: Path, after: Path, label: str = "after") -> None:
    if chapter not in COLUMNS:
        raise SystemExit(f"chapter must be 4 or 5, got {chapter!r}")
    old, new = rows(before, chapter), rows(after, chapter)
    columns = COLUMNS[chapter]
    head = " | ".join(f"{name}: before | {label}" for name, _, _ in columns)
    print(f"| {'opponents' if chapter == '4' else 'stage'} | method | {head} |")
    print("| --- | --- |" + " ---: | ---: |" * len(columns))
    for key in sorted(new, key=lambda k: order(chapter, k)):
        a = new[key]
        same = {(r["seed"], r.get("threshold", "")) for r in a}
        b = [r for r in old.get(key, []) if (r["seed"], r.get("threshold", "")) in same]
        cells = [f"{mean(b, c, s)} | {mean(a, c, s)}" for _, c, s in columns]
        print(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    main(sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]), *(sys.argv[4:5]))
