"""Two chapter-4 reproductions side by side: the same runs before and after a change.

``python -m lab.compare4 OLD/runs.csv NEW/runs.csv`` pairs the main-stage runs of two
``swarmtree reproduce chapter4`` folders by opponent, method, threshold and seed (the
runs both hold), and prints a Markdown table: test-phase actions per episode, greedy
actions, leaves and training minutes, before and after.  Issue 9 uses it to say what
examining every leaf (the thesis's rule) changed against the committed report, which
examined only the leaves that gained samples.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from swarmtree.errors import ConfigError

Key = tuple[str, str, str, str]
COLUMNS = ("test_actions_mean", "greedy_actions_mean", "size", "train_seconds")


def load(path: Path) -> dict[Key, dict[str, str]]:
    """The main-stage rows of a chapter-4 ``runs.csv``, keyed by opponent, method,
    threshold and seed."""
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            header = reader.fieldnames or []
    except OSError as error:
        raise ConfigError(f"cannot read {path}: {error.strerror}") from None
    except (UnicodeDecodeError, csv.Error):
        raise ConfigError(f"{path} is not a chapter-4 runs.csv (not CSV text)") from None
    missing = [c for c in ("stage", "opponent", "method", "threshold", "seed", *COLUMNS)
               if c not in header]  # fmt: skip
    if missing:
        raise ConfigError(f"{path} is not a chapter-4 runs.csv (no column {missing[0]!r})")
    return {
        (r["opponent"], r["method"], r["threshold"], r["seed"]): r
        for r in rows
        if r["stage"] == "main"
    }


def _finished(row: dict[str, str]) -> bool:
    """The run has a test-phase figure (a run not run or failed has none)."""
    return math.isfinite(_number(row["test_actions_mean"]))


def _cell(value: float, spec: str) -> str:
    return format(value, spec) if math.isfinite(value) else "-"


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def table(old: dict[Key, dict[str, str]], new: dict[Key, dict[str, str]]) -> str:
    """The Markdown table of the runs both hold, in ``new``'s order.

    Examples
    --------
    >>> row = {"test_actions_mean": "12.0", "greedy_actions_mean": "11", "size": "900",
    ...        "train_seconds": "120"}
    >>> key = ("static", "sands", "0.003", "0")
    >>> print(table({key: row}, {key: {**row, "test_actions_mean": "11.5"}}).splitlines()[2])
    | static | sands | 0.003 | 0 | 12.00 | 11.50 | -0.50 | 11.00 | 11.00 | 900 | 900 | 2.0 | 2.0 |
    """
    lines = [
        "| opponents | method | threshold | seed | test actions before | after | change "
        "| greedy before | after | leaves before | after | minutes before | after |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for key, after in new.items():
        before = old.get(key)
        if before is None:
            continue
        tb, ta = _number(before["test_actions_mean"]), _number(after["test_actions_mean"])
        gb, ga = _number(before["greedy_actions_mean"]), _number(after["greedy_actions_mean"])
        lb, la = _number(before["size"]), _number(after["size"])
        mb, ma = _number(before["train_seconds"]) / 60, _number(after["train_seconds"]) / 60
        cells = [_cell(tb, ".2f"), _cell(ta, ".2f"), _cell(ta - tb, "+.2f"), _cell(gb, ".2f"),
                 _cell(ga, ".2f"), _cell(lb, ",.0f"), _cell(la, ",.0f"), _cell(mb, ".1f"),
                 _cell(ma, ".1f")]  # fmt: skip
        lines.append(f"| {' | '.join(key)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def section(old_path: Path, new_path: Path) -> list[str]:
    """The report's *Before and after* section: ``new_path``'s main runs beside the same
    runs in ``old_path``, and a count of which moved which way (test-phase actions
    within 1% of each other count as unchanged).
    """
    old, everything = load(old_path), load(new_path)
    new = {k: r for k, r in everything.items() if _finished(r)}
    both = [k for k in new if k in old]
    unfinished = len(everything) - len(new)
    lines = [
        "## Before and after\n",
        f"The main runs beside the same runs (opponent, method, threshold, seed) of an "
        f"earlier reproduction, `{old_path}`: {len(both)} of this report's {len(new)} "
        f"finished runs are in both"
        + (f" ({unfinished} not finished, left out)" if unfinished else "")
        + ". That reproduction's report says which rules produced it.\n",
    ]
    if not both:
        return [*lines, "No run is in both.\n"]
    better = worse = same = 0
    for key in both:
        before = _number(old[key]["test_actions_mean"])
        after = _number(new[key]["test_actions_mean"])
        if abs(after - before) <= 0.01 * before:
            same += 1
        elif after < before:
            better += 1
        else:
            worse += 1
    lines.append(
        f"Test-phase actions per episode: fewer in {better}, more in {worse}, within 1% in "
        f"{same}.\n"
    )
    lines.append(table(old, {k: new[k] for k in both}))
    lines.append("")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lab.compare4", description=__doc__.splitlines()[0] if __doc__ else None
    )
    parser.add_argument("old", type=Path, help="runs.csv of the reproduction before")
    parser.add_argument("new", type=Path, help="runs.csv of the reproduction after")
    args = parser.parse_args(argv)
    try:
        old, new = load(args.old), load(args.new)
    except ConfigError as error:
        print(f"lab.compare4: {error}", file=sys.stderr)
        return 2
    print(table(old, new))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
