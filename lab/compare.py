"""Two reproductions side by side: the same runs before and after a change.

``python -m lab.compare chapter4 OLD/runs.csv NEW/runs.csv`` (or ``chapter5``) pairs the
runs of two ``swarmtree reproduce`` folders that both hold (chapter 4: main-stage runs
by opponent, method, threshold and seed; chapter 5: individual, ensemble and CLASS runs
by stage, method, threshold and seed) and prints a Markdown table of their figures,
before and after.  ``swarmtree reproduce chapter4|chapter5 ... --compare-with
OLD/runs.csv`` adds the same table to the report, as its section *Before and after*.
Issue 9 uses it to say what its fixes changed against the reports committed before.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from swarmtree.errors import ConfigError

Key = tuple[str, ...]
Rows = dict[Key, dict[str, str]]


@dataclass(frozen=True)
class Figure:
    """One figure of a run: its ``runs.csv`` column, table label and format."""

    column: str
    label: str
    spec: str
    divisor: float = 1.0


@dataclass(frozen=True)
class Layout:
    """What one chapter's comparison pairs, shows and counts."""

    chapter: str
    key: tuple[tuple[str, str], ...]
    """(column, table header) of the columns that name a run."""
    stages: tuple[str, ...]
    """The stages compared; the others (the threshold sweep) are left out."""
    runs: str
    """What the compared rows are, for the section's first sentence."""
    headline: Figure
    """The figure the section counts moves of (and the table shows the change of)."""
    counted: str
    """What the section's count is of."""
    lower_is_better: bool
    better: str
    worse: str
    figures: tuple[Figure, ...]
    """The other figures, each shown before and after."""

    def columns(self) -> tuple[str, ...]:
        return (*(c for c, _ in self.key), self.headline.column,
                *(f.column for f in self.figures))  # fmt: skip


CHAPTER4 = Layout(
    chapter="chapter-4",
    key=(
        ("opponent", "opponents"),
        ("method", "method"),
        ("threshold", "threshold"),
        ("seed", "seed"),
    ),
    stages=("main",),
    runs="main runs",
    headline=Figure("test_actions_mean", "test actions", ".2f"),
    counted="Test-phase actions per episode",
    lower_is_better=True,
    better="fewer",
    worse="more",
    figures=(
        Figure("greedy_actions_mean", "greedy", ".2f"),
        Figure("size", "leaves", ",.0f"),
        Figure("train_seconds", "minutes", ".1f", 60.0),
    ),
)
"""Test-phase actions per episode (fewer is better), greedy actions, leaves, minutes."""

CHAPTER5 = Layout(
    chapter="chapter-5",
    key=(("stage", "stage"), ("method", "method"), ("threshold", "threshold"), ("seed", "seed")),
    stages=("main", "ensemble", "class"),
    runs="individual, ensemble and CLASS runs",
    headline=Figure("test_reward", "test reward", ".3f"),
    counted="Test-phase reward per episode",
    lower_is_better=False,
    better="higher",
    worse="lower",
    figures=(
        Figure("test_actions", "test actions", ".2f"),
        Figure("test_score_ratio", "score ratio", ".3f"),
        Figure("leaves_per_tree", "leaves", ",.0f"),
        Figure("pruned", "CLASS pruned", ",.0f"),
    ),
)
"""Test-phase reward per episode (higher is better), actions, score ratio, leaves per
tree at the end of the run, and a CLASS tree's leaves after balance and prune."""

LAYOUTS = {"chapter4": CHAPTER4, "chapter5": CHAPTER5}


def load(path: Path, layout: Layout = CHAPTER4) -> Rows:
    """The compared rows of a ``runs.csv``, keyed by the layout's key columns."""
    what = f"a {layout.chapter} runs.csv"
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            header = reader.fieldnames or []
    except OSError as error:
        raise ConfigError(f"cannot read {path}: {error.strerror}") from None
    except (UnicodeDecodeError, csv.Error):
        raise ConfigError(f"{path} is not {what} (not CSV text)") from None
    missing = [c for c in ("stage", *layout.columns()) if c not in header]
    if missing:
        raise ConfigError(f"{path} is not {what} (no column {missing[0]!r})")
    return {tuple(r[c] for c, _ in layout.key): r for r in rows if r["stage"] in layout.stages}


def _finished(row: dict[str, str], layout: Layout) -> bool:
    """The run has its headline figure (a run not run or failed has none)."""
    return math.isfinite(_number(row[layout.headline.column]))


def _cell(value: float, spec: str) -> str:
    return format(value, spec) if math.isfinite(value) else "-"


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def table(old: Rows, new: Rows, layout: Layout = CHAPTER4) -> str:
    """The Markdown table of the runs both hold, in ``new``'s order.

    Examples
    --------
    >>> row = {"test_actions_mean": "12.0", "greedy_actions_mean": "11", "size": "900",
    ...        "train_seconds": "120"}
    >>> key = ("static", "sands", "0.003", "0")
    >>> print(table({key: row}, {key: {**row, "test_actions_mean": "11.5"}}).splitlines()[2])
    | static | sands | 0.003 | 0 | 12.00 | 11.50 | -0.50 | 11.00 | 11.00 | 900 | 900 | 2.0 | 2.0 |
    """
    h = layout.headline
    header = [name for _, name in layout.key]
    header += [f"{h.label} before", "after", "change"]
    for f in layout.figures:
        header += [f"{f.label} before", "after"]
    lines = [
        "| " + " | ".join(header) + " |",
        "| "
        + " | ".join(["---"] * len(layout.key) + ["---:"] * (len(header) - len(layout.key)))
        + " |",
    ]
    for key, after in new.items():
        before = old.get(key)
        if before is None:
            continue
        hb, ha = _number(before[h.column]), _number(after[h.column])
        cells = [_cell(hb, h.spec), _cell(ha, h.spec), _cell(ha - hb, "+" + h.spec)]
        for f in layout.figures:
            cells += [_cell(_number(r[f.column]) / f.divisor, f.spec) for r in (before, after)]
        lines.append("| " + " | ".join((*key, *cells)) + " |")
    return "\n".join(lines)


def section(old_path: Path, new_path: Path, layout: Layout = CHAPTER4) -> list[str]:
    """The report's *Before and after* section: ``new_path``'s runs beside the same
    runs in ``old_path``, and a count of which moved which way (headline figures
    within 1% of each other count as unchanged).
    """
    old, everything = load(old_path, layout), load(new_path, layout)
    new = {k: r for k, r in everything.items() if _finished(r, layout)}
    both = [k for k in new if k in old and _finished(old[k], layout)]
    unfinished = len(everything) - len(new)
    names = ", ".join(c for c, _ in layout.key)
    lines = [
        "## Before and after\n",
        f"The {layout.runs} beside the same runs ({names}) of an earlier reproduction, "
        f"`{old_path}`: {len(both)} of this report's {len(new)} finished runs are in both"
        + (f" ({unfinished} not finished, left out)" if unfinished else "")
        + ". That reproduction's report says which rules produced it.\n",
    ]
    if not both:
        return [*lines, "No run is in both.\n"]
    better = worse = same = 0
    for key in both:
        before = _number(old[key][layout.headline.column])
        after = _number(new[key][layout.headline.column])
        if abs(after - before) <= 0.01 * abs(before):
            same += 1
        elif (after < before) == layout.lower_is_better:
            better += 1
        else:
            worse += 1
    lines.append(
        f"{layout.counted}: {layout.better} in {better}, {layout.worse} in {worse}, "
        f"within 1% in {same}.\n"
    )
    lines.append(table(old, {k: new[k] for k in both}, layout))
    lines.append("")
    return lines


def better_note(old_summary: Path, better: Mapping[str, float]) -> str | None:
    """A chapter-5 sentence naming the criteria whose better threshold (the one a
    heterogeneous pair takes) differs from the earlier reproduction's, read from its
    ``summary.json``; None when they agree or it cannot be read.

    Examples
    --------
    >>> import json, tempfile
    >>> old = Path(tempfile.mkdtemp()) / "summary.json"
    >>> _ = old.write_text(json.dumps({"better": {"sands": 0.000388, "var": 0.000722}}))
    >>> print(better_note(old, {"sands": 0.000217, "var": 0.000722}))
    The better threshold of SANDS (0.000388 there, 0.000217 here) is not the earlier \
reproduction's: the heterogeneous pairs with it are built from another of its runs, so \
their rows differ in an input as well as in what changed.
    >>> better_note(old, {"sands": 0.000388, "var": 0.000722}) is None
    True
    """
    try:
        earlier = json.loads(old_summary.read_text())["better"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(earlier, dict):
        return None
    moved = [(c, earlier[c], t) for c, t in better.items() if c in earlier and earlier[c] != t]
    if not moved:
        return None
    names = "; ".join(f"{c.upper()} ({a:g} there, {b:g} here)" for c, a, b in moved)
    plural = "s" if len(moved) > 1 else ""
    return (
        f"The better threshold{plural} of {names} {'are' if plural else 'is'} not the earlier "
        f"reproduction's: the heterogeneous pairs with {'them' if plural else 'it'} are built "
        f"from another of {'their' if plural else 'its'} runs, so their rows differ in an "
        "input as well as in what changed."
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m lab.compare", description=__doc__.splitlines()[0] if __doc__ else None
    )
    parser.add_argument("chapter", choices=sorted(LAYOUTS), help="which reproduction")
    parser.add_argument("old", type=Path, help="runs.csv of the reproduction before")
    parser.add_argument("new", type=Path, help="runs.csv of the reproduction after")
    args = parser.parse_args(argv)
    layout = LAYOUTS[args.chapter]
    try:
        old, new = load(args.old, layout), load(args.new, layout)
    except ConfigError as error:
        print(f"lab.compare: {error}", file=sys.stderr)
        return 2
    print(table(old, new, layout))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
