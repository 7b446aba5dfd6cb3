"""Before and after the issue-9 fixes: chapter-4 main runs, one table per rerun folder.

Usage: python docs/results/rerun/compare.py BEFORE_RUNS_CSV AFTER_RUNS_CSV [LABEL]

Prints, per (opponent, method), the mean over seeds of the test-phase actions,
the greedy actions, the leaves and the minutes per run, before and after, with
the seeds that went into each mean.  Run folders are not needed: both CSVs are
the reproduction's runs.csv.
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path


def rows(path: Path) -> dict[tuple[str, str], list[dict[str, str]]]:
    out: dict[tuple[str, str], list[dict[str, str]]] = defaultdict(list)
    with path.open() as stream:
        for row in csv.DictReader(stream):
            if row.get("stage", "main") == "main":
                out[row["opponent"], row["method"]].append(row)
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
    return f"{sum(values) / len(values):,.2f} ({len(values)})"


def main(before: Path, after: Path, label: str = "after") -> None:
    old, new = rows(before), rows(after)
    print(
        f"| opponents | method | test actions: before | {label} | greedy actions: before | "
        f"{label} | leaves: before | {label} | minutes per run: before | {label} |"
    )
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for key in sorted(new, key=lambda k: (["static", "offender", "midfielder"].index(k[0]), k[1])):
        b, a = old.get(key, []), new[key]
        cells = [
            mean(b, "test_actions_mean"), mean(a, "test_actions_mean"),
            mean(b, "greedy_actions_mean"), mean(a, "greedy_actions_mean"),
            mean(b, "size"), mean(a, "size"),
            mean(b, "train_seconds", 1 / 60), mean(a, "train_seconds", 1 / 60),
        ]  # fmt: skip
        print(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), *(sys.argv[3:4]))
