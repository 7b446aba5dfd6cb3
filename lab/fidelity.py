"""The opening table of the chapter reports: every thesis figure beside ours (issue 27).

Each report opens with one table, ``thesis figure | thesis | ours | inside /
outside | cause``, built from what the report already holds (``runs.csv`` of
chapters 4 and 5, ``summary.json`` of chapter 2; chapter 3 builds its own in
``lab.chapter3``).  "Inside" means inside the thesis's own uncertainty where it
gives one: the 95% intervals of Tables 4.1-4.4, the binomial (Wilson 95%)
interval of a proportion from its biological experiments (n = 13 without and
21 with InsBots, Fig. 2.14).  Where the thesis gives none (Tables 5.1-5.2), the
thesis's value is set against our own 95% interval over seeds.  The causes are
one line each, from measured facts (a tree's size against the thesis's, a run
that never learned, the scale) or from the issue that measured them.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lab import thesis
from lab.society_stats import wilson
from lab.stats import mean_ci

TITLE = "## Every thesis figure beside ours"
HEADER = (
    "| thesis figure | thesis | ours | inside / outside | cause of the difference |",
    "| --- | --- | --- | --- | --- |",
)
NAMES = {
    "sarsa": "SARSA",
    "ks": "KS",
    "igr": "IGR",
    "uks": "UKS",
    "uigr": "UIGR",
    "sands": "SANDS",
    "smgr": "SMGR",
    "var": "VAR",
}
Row = tuple[str, str, str, str, str]


def read_runs(path: Path) -> list[dict[str, str]]:
    """The rows of a report's ``runs.csv``."""
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def _table(note: str, rows: Sequence[Row]) -> list[str]:
    lines = ["", TITLE, "", note, "", *HEADER]
    lines += [f"| {a} | {b} | {c} | {d} | {e} |" for a, b, c, d, e in rows]
    return [*lines, ""]


def insert(report: str, lines: Sequence[str]) -> str:
    """``report`` with ``lines`` as its opening table: after the paragraphs under the
    title, before the first section; an existing table is replaced.

    Examples
    --------
    >>> text = "# T\\n\\nScale.\\n\\n## Protocol\\n\\nx\\n"
    >>> once = insert(text, ["", TITLE, "", "| a |", ""])
    >>> once.split("\\n")[:8]
    ['# T', '', 'Scale.', '', '## Every thesis figure beside ours', '', '| a |', '']
    >>> insert(once, ["", TITLE, "", "| b |", ""]).count(TITLE), "| a |" in insert(once, [])
    (1, False)
    """
    text = report
    if TITLE in text:
        start = text.index(TITLE)
        end = text.find("\n## ", start + len(TITLE))
        text = text[:start].rstrip("\n") + "\n\n" + (text[end + 1 :] if end >= 0 else "")
    first = text.find("\n## ")
    block = "\n".join(lines).strip("\n")
    if not block:
        return text
    if first < 0:
        return text.rstrip("\n") + "\n\n" + block + "\n"
    return text[: first + 1].rstrip("\n") + "\n\n" + block + "\n\n" + text[first + 1 :]


def _interval(value: float, half: float) -> str:
    return f"{value:g} ± {half:g}"


# ------------------------------------------------------------------- chapter 4


def chapter4_rows(runs: Sequence[Mapping[str, str]]) -> list[Row]:
    """Tables 4.1-4.4 (test actions, leaves) per opponent and method, from ``runs.csv``."""
    main: dict[tuple[str, str], list[Mapping[str, str]]] = {}
    for r in runs:
        if r.get("stage") == "main" and r.get("test_actions_mean"):
            main.setdefault((r["opponent"], r["method"]), []).append(r)
    rows: list[Row] = []
    for opponent in thesis.OPPONENTS:
        for method, name in NAMES.items():
            got = main.get((opponent, method))
            if not got:
                continue
            actions = [float(r["test_actions_mean"]) for r in got]
            leaves = [float(r["size"]) for r in got if r.get("size")]
            seeds = f"{len(got)} run{'s' if len(got) > 1 else ''}"
            a_mean, a_hw = thesis.ACTIONS[opponent][method]
            ours_a = sum(actions) / len(actions)
            table = "4.1/4.3" if method in ("ks", "igr", "uks", "uigr") else "4.3"
            l_mean, l_hw = thesis.LEAVES[opponent][method]
            ours_l = sum(leaves) / len(leaves) if leaves else None
            leaf_ratio = None if ours_l is None or l_mean == 0 else ours_l / l_mean
            inside_a = abs(ours_a - a_mean) <= a_hw
            rows.append(
                (
                    f"Table {table} test actions, {opponent}, {name}",
                    _interval(a_mean, a_hw),
                    f"{ours_a:.2f} ({seeds})",
                    "inside" if inside_a else "outside",
                    _actions_cause(method, ours_a, a_mean, leaf_ratio, inside_a),
                )
            )
            if method == "sarsa" or ours_l is None or leaf_ratio is None:
                continue  # SARSA's "leaves" are its state space
            inside_l = abs(ours_l - l_mean) <= l_hw
            table = "4.2/4.4" if method in ("ks", "igr", "uks", "uigr") else "4.4"
            rows.append(
                (
                    f"Table {table} leaves, {opponent}, {name}",
                    _interval(l_mean, l_hw),
                    f"{ours_l:,.0f} (x{leaf_ratio:.2f})",
                    "inside" if inside_l else "outside",
                    "as the thesis" if inside_l else _leaves_cause(leaf_ratio),
                )
            )
    return rows


def _actions_cause(
    method: str, ours: float, theirs: float, leaf_ratio: float | None, inside: bool
) -> str:
    if inside:
        return "as the thesis"
    if ours > 3 * theirs:
        return f"the run did not learn to score (x{ours / theirs:.1f} the actions)"
    if method == "sarsa":
        return "not isolated (one seed; the thesis averaged 300 runs)"
    if leaf_ratio is not None and leaf_ratio > 2:
        return f"a tree x{leaf_ratio:.1f} the thesis's: its threshold (issue 27, open)"
    return "not isolated (one seed at one threshold; the thesis: 30 seeds x 10 thresholds)"


def _leaves_cause(ratio: float) -> str:
    if ratio > 1.5:
        return "threshold chosen by the best test actions picks big trees (issue 27, open)"
    if ratio < 1 / 1.5:
        return "its threshold gives smaller trees than the thesis's range"
    return "not isolated (one seed at one threshold; the thesis: 30 seeds x 10 thresholds)"


def chapter4_table(runs: Sequence[Mapping[str, str]]) -> list[str]:
    """The chapter-4 opening table in Markdown lines."""
    rows = chapter4_rows(runs)
    if not rows:
        return []
    note = (
        "Inside or outside the thesis's 95% interval (Tables 4.1-4.4: 30 seeds x 10 "
        "thresholds, averaged over thresholds); ours are the main runs' means."
    )
    return _table(note, rows)


# ------------------------------------------------------------------- chapter 5

_T51_COLUMNS = (
    (0, "leaves_per_tree", "leaves per tree", 0),
    (2, "test_actions", "test actions", 1),
    (4, "test_reward", "test reward", 3),
    (6, "test_score_ratio", "test score ratio", 1),
)
_T52_COLUMNS = (
    (1, "pruned", "leaves after pruning", 0),
    (3, "test_actions", "actions", 1),
    (4, "test_reward", "reward", 3),
    (5, "test_score_ratio", "score ratio", 1),
)


def _ci(values: Sequence[float]) -> tuple[float, float, float]:
    if len(values) == 1:
        return values[0], values[0], values[0]
    m, lo, hi = mean_ci(list(values))
    return m, lo, hi


def chapter5_rows(runs: Sequence[Mapping[str, str]]) -> list[Row]:
    """Tables 5.1 (individual, ensemble) and 5.2 (CLASS) per method, from ``runs.csv``."""
    by: dict[tuple[str, str], list[Mapping[str, str]]] = {}
    for r in runs:
        if r.get("failed", "False") != "True":
            by.setdefault((r["stage"], r["method"]), []).append(r)
    rows: list[Row] = []
    for stage, table, columns, ref in (
        ("main", "5.1", _T51_COLUMNS, thesis.TABLE_5_1),
        ("ensemble", "5.1", _T51_COLUMNS, thesis.TABLE_5_1),
        ("class", "5.2", _T52_COLUMNS, thesis.TABLE_5_2),
    ):
        for method, values in ref.items():
            got = by.get((stage, method))
            if not got:
                continue
            for index, key, label, digits in columns:
                xs = [float(r[key]) for r in got if r.get(key)]
                if not xs:
                    continue
                m, lo, hi = _ci(xs)
                theirs = values[index]
                inside = lo <= theirs <= hi
                kind = "CLASS " if stage == "class" else ""
                rows.append(
                    (
                        f"Table {table} {label}, {kind}{method.upper()}",
                        f"{theirs:g}",
                        f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}] ({len(xs)} runs)",
                        "inside" if inside else "outside",
                        "as the thesis" if inside else _chapter5_cause(key, m, theirs),
                    )
                )
    return rows


def _chapter5_cause(key: str, ours: float, theirs: float) -> str:
    higher = ours > theirs
    if key == "test_score_ratio":
        if higher:
            return "higher score ratio than the thesis's"
        return "the thesis's ratios come from 100,000 episodes (below 1 until 50,000); ours earlier"
    if key in ("leaves_per_tree", "pruned"):
        more = "bigger" if higher else "smaller"
        return f"trees {more} than the thesis's: thresholds from our own sweep"
    if key == "test_actions":
        if higher:
            return "more actions: still learning at our shorter scale"
        return "fewer actions: ours learns faster than the thesis's (issue 27, cause open)"
    return "higher reward than the thesis's" if higher else "lower reward at our shorter scale"


def chapter5_table(runs: Sequence[Mapping[str, str]], scale: str = "") -> list[str]:
    """The chapter-5 opening table in Markdown lines; ``scale`` says ours (a sentence)."""
    rows = chapter5_rows(runs)
    if not rows:
        return []
    note = (
        "The thesis gives no uncertainty for Tables 5.1-5.2 (10 runs each, 100,000 "
        "episodes; CLASS tested 30,000); its value is set against our 95% Student-t "
        "interval over runs (a single run: the value)." + (f"  {scale}" if scale else "")
    )
    return _table(note, rows)


# ------------------------------------------------------------------- chapter 2

THESIS_N = {"pure": 13, "mixed": 21}
"""Experiments behind the thesis's proportions: Fig. 2.14 gives n = 13 without and
21 with InsBots; the thesis gives no n for Figs 2.15-2.16, which are taken to be
the same groups."""


def chapter2_rows(summary: Mapping[str, Any], rule: str = "half") -> list[Row]:
    """O1-O4 from a chapter-2 ``summary.json``; proportions under collective-choice ``rule``."""
    th = summary.get("thesis", {})
    conditions = summary.get("conditions", {})
    rows: list[Row] = []
    for key, rate in th.get("table_2_1", {}).items():
        got = summary.get("o1", {}).get(key)
        if got is None:
            continue
        ratio = got["rate"] / rate
        inside = abs(ratio - 1) <= 0.10
        rows.append(
            (
                f"Table 2.1 leaving rate, {key}",
                f"{rate:g} /s",
                f"{got['rate']:.4f} [{got['lo']:.4f}, {got['hi']:.4f}] /s",
                "inside ±10%" if inside else "outside ±10%",
                "fitted to it (O1 calibration)" if inside else "the O1 fit did not reach it",
            )
        )

    def proportion(
        label: str, cond: str, outcome: str, theirs: float, cause: str, inside_note: str = ""
    ) -> None:
        got = conditions.get(cond, {}).get("rules", {}).get(rule, {}).get("outcomes", {})
        if outcome not in got:
            return
        n = THESIS_N["mixed" if "mixed" in cond else "pure"]
        _, lo, hi = wilson(round(theirs * n), n)
        p = got[outcome]["p"]
        inside = lo <= p <= hi
        more = "> " if outcome == "one" else ""
        rows.append(
            (
                label,
                f"{more}{100 * theirs:.0f}% of n = {n} [{100 * lo:.0f}, {100 * hi:.0f}]",
                f"{100 * p:.1f}% of {got[outcome]['n']:,}",
                "inside" if inside else "outside",
                (inside_note or "as the thesis") if inside else cause,
            )
        )

    o2_cause = "the model makes no collective choice: counts split like coin flips (issue 27)"
    o2_inside = "inside, yet independent coin flips give about as much (80.4% pure; issue 27)"
    o2 = th.get("o2_one_chosen_min")
    if o2 is not None:
        for kind in ("pure", "mixed"):
            label = f"Fig. 2.14 one shelter chosen, {kind}"
            proportion(label, f"o2-{kind}", "one", o2, o2_cause, o2_inside)
    lam = "lambda 5000 freezes each group's split (issue 27)"
    for outcome, theirs in th.get("o3", {}).items():
        for cond in ("o3-pure", "o3-mixed"):
            kind = cond.split("-")[1]
            proportion(f"Fig. 2.15 {outcome}, {kind}", cond, outcome, theirs, lam)
    o4_cause = "robots under the dark shelter read it bright (perception; issue 27, open)"
    for outcome, theirs in th.get("o4", {}).items():
        proportion(
            f"Fig. 2.16 {outcome}, bright-preferring robots", "o4-mixed", outcome, theirs, o4_cause
        )
    return rows


def chapter2_table(summary: Mapping[str, Any], rule: str = "half") -> list[str]:
    """The chapter-2 opening table in Markdown lines."""
    rows = chapter2_rows(summary, rule)
    if not rows:
        return []
    note = (
        "Inside or outside the thesis's own uncertainty: Table 2.1 within 10% (the "
        "report's target), each proportion inside the Wilson 95% interval of its "
        f"biological experiments (n = 13 pure, 21 mixed: Fig. 2.14); ours by rule `{rule}` "
        "(more than half of the group under one shelter)."
    )
    return _table(note, rows)
