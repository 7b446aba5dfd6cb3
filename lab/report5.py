"""The chapter-5 report: Tables 5.1 and 5.2, ours beside the thesis's, and Figures 5.5-5.8."""

from __future__ import annotations

import csv
import json
import math
import os
import platform
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from lab import compare, fidelity, thesis
from lab.jobs import Job
from lab.plans import Chapter5Plan
from lab.plots import legend_or_note
from lab.runner import versions
from lab.stats import mean_ci

Results = Sequence[tuple["Job", dict[str, Any]]]
NAMES = {"sands": "SANDS", "smgr": "SMGR", "var": "VAR"}


def _label(key: str) -> str:
    return "-".join(NAMES.get(p, p) for p in key.split("-"))


def _ratio(summary: dict[str, Any], phase: str) -> float:
    value = summary.get(f"{phase}_score_ratio")
    if value is None:  # the opponent never scored
        scored = summary.get(f"{phase}_outcomes", {}).get("learner_left", 0)
        return math.inf if scored else math.nan
    return float(value)


def _leaves_per_tree(summary: dict[str, Any]) -> float:
    if "leaves_per_tree" in summary:
        return float(summary["leaves_per_tree"])
    return float(summary.get("leaves", 0))


def _mean(values: Sequence[float]) -> tuple[float, float, int]:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return math.nan, math.nan, 0
    mean, lo, hi = mean_ci(finite)
    return mean, (hi - lo) / 2, len(finite)


def _fmt(stats: tuple[float, float, int], digits: int) -> str:
    mean, half, n = stats
    if n == 0:
        return "-"
    return f"{mean:.{digits}f} ± {half:.{digits}f}" if n > 1 else f"{mean:.{digits}f}"


ROW_51 = (
    ("leaves per tree", lambda s: _leaves_per_tree(s), 0, 0),
    ("actions lrn", lambda s: s["learn_actions_mean"], 1, 1),
    ("actions tst", lambda s: s["test_actions_mean"], 1, 2),
    ("reward lrn", lambda s: s["learn_reward_mean"], 3, 3),
    ("reward tst", lambda s: s["test_reward_mean"], 3, 4),
    ("score ratio lrn", lambda s: _ratio(s, "learn"), 1, 5),
    ("score ratio tst", lambda s: _ratio(s, "test"), 1, 6),
)

ROW_52 = (
    ("leaves merged", lambda s: s["class"]["merged"], 0, 0),
    ("leaves pruned", lambda s: s["class"]["merged_pruned"], 0, 1),
    ("reduction %", lambda s: s["class"]["reduction"], 1, 2),
    ("actions", lambda s: s["all_actions_mean"], 1, 3),
    ("reward", lambda s: s["all_reward_mean"], 3, 4),
    ("score ratio", lambda s: _ratio(s, "all"), 1, 5),
)


def _table(
    groups: dict[str, list[dict[str, Any]]],
    order: Sequence[str],
    columns: Sequence[tuple[str, Any, int, int]],
    reference: Mapping[str, Sequence[float]],
    averages: dict[str, Sequence[str]],
) -> list[str]:
    lines = [
        "| method | " + " | ".join(c[0] for c in columns) + " |",
        "| --- |" + " --- |" * len(columns),
    ]
    rows = list(order)
    for name, members in averages.items():
        rows.insert(rows.index(members[-1]) + 1, name)
        groups[name] = [s for m in members for s in groups.get(m, [])]
    for key in rows:
        items = groups.get(key, [])
        cells = []
        for _, get, digits, col in columns:
            stats = _mean([float(get(s)) for s in items]) if items else (math.nan, 0.0, 0)
            theirs = reference.get(key)
            cell = _fmt(stats, digits)
            if theirs is not None:
                cell += f" ({theirs[col]:g})"
            cells.append(cell)
        title = key if key in averages else _label(key)
        add = f"**{title}**" if key in averages else title
        lines.append(f"| {add} | " + " | ".join(cells) + " |")
    return lines


def _curves(paths: Sequence[Path], per_tree: int) -> dict[str, np.ndarray]:
    """Mean over runs of leaves per tree, running means of actions and reward, score ratio."""
    runs = []
    for path in paths:
        with (path / "episodes.csv").open() as f:
            rows = list(csv.DictReader(f))
        actions = np.array([float(r["actions"]) for r in rows])
        reward = np.array([float(r["reward"]) for r in rows])
        leaves = np.array([float(r.get("leaves", 0)) for r in rows]) / per_tree
        ours = np.cumsum([r["outcome"] == "learner_left" for r in rows])
        theirs = np.cumsum([r["outcome"].startswith("opponent") for r in rows])
        n = np.arange(1, len(rows) + 1)
        ratio = np.where(theirs > 0, ours / np.maximum(theirs, 1), np.nan)
        runs.append(
            {
                "leaves": leaves,
                "actions": np.cumsum(actions) / n,
                "reward": np.cumsum(reward) / n,
                "ratio": ratio,
            }
        )
    length = min(len(r["actions"]) for r in runs)
    return {k: np.nanmean([r[k][:length] for r in runs], axis=0) for k in runs[0]}


def _figures(
    plan: Chapter5Plan,
    individual: Results,
    combined: Results,
    better: dict[str, float],
    folder: Path,
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(exist_ok=True)
    made = []
    figures = (
        ("5_5_leaves", "leaves", "leaves per tree"),
        ("5_6_actions", "actions", "actions per episode (running mean)"),
        ("5_7_reward", "reward", "reward per episode (running mean)"),
        ("5_8_score_ratio", "ratio", "score ratio (cumulative)"),
    )
    curves: dict[str, dict[str, np.ndarray]] = {}
    for c in plan.criteria:
        paths = [
            j.out
            for j, s in individual
            if j.method == c and j.threshold == better[c] and not s.get("failed")
        ]
        if paths:
            curves[c] = _curves(paths, 1)
    for j, s in combined:
        if j.stage == "ensemble" and not s.get("failed") and j.method not in curves:
            paths = [
                k.out
                for k, r in combined
                if k.stage == "ensemble" and k.method == j.method and not r.get("failed")
            ]
            curves[j.method] = _curves(paths, 2)
    for name, key, ylabel in figures:
        fig, axes = plt.subplots(
            1, len(plan.criteria), figsize=(5 * len(plan.criteria), 4), squeeze=False
        )
        for ax, c in zip(axes[0], plan.criteria, strict=True):
            for label, data in curves.items():
                if label == c or (("-" in label) and c in label.split("-")):
                    x = np.arange(1, len(data[key]) + 1)
                    ax.plot(x, data[key], lw=1.2 if label == c else 0.9, label=_label(label))
            ax.set_title(NAMES[c])
            ax.set_xlabel("episode")
            ax.set_ylabel(ylabel)
            if key == "actions":
                ax.set_yscale("log")
            legend_or_note(ax)
        fig.tight_layout()
        fig.savefig(folder / f"{name}.png", dpi=100)
        plt.close(fig)
        made.append(f"{name}.png")
    return made


def _number(value: Any) -> float:
    """``value`` as a float, NaN for a missing one (a score ratio with no goal conceded)."""
    return math.nan if value is None else float(value)


def write(
    plan: Chapter5Plan,
    sweep: Results,
    thresholds: dict[str, list[float]],
    better: dict[str, float],
    individual: Results,
    combined: Results,
) -> Path:
    """Write ``runs.csv``, figures and ``report.md`` into ``plan.out``."""
    out = plan.out
    rows = []
    for job, s in [*individual, *combined]:
        rows.append(
            {
                "stage": job.stage,
                "method": job.method,
                "threshold": job.threshold or "",
                "seed": job.seed,
                "failed": bool(s.get("failed") or s.get("stopped_early")),
                "leaves_per_tree": _leaves_per_tree(s) if not s.get("failed") else "",
                "learn_actions": s.get("learn_actions_mean", ""),
                "test_actions": s.get("test_actions_mean", ""),
                "all_actions": s.get("all_actions_mean", ""),
                "test_reward": s.get("test_reward_mean", ""),
                "test_score_ratio": s.get("test_score_ratio", ""),
                "merged": s.get("class", {}).get("merged", ""),
                "pruned": s.get("class", {}).get("merged_pruned", ""),
                "folder": str(job.out),
            }
        )
    with (out / "runs.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    ok = [
        (j, s)
        for j, s in [*individual, *combined]
        if not s.get("failed") and not s.get("stopped_early")
    ]
    groups51: dict[str, list[dict[str, Any]]] = {}
    groups52: dict[str, list[dict[str, Any]]] = {}
    for job, s in ok:
        if job.stage == "main" or job.stage == "ensemble":
            groups51.setdefault(job.method, []).append(s)
        elif job.stage == "class":
            groups52.setdefault(job.method, []).append(s)
    homog = [f"{c}-{c}" for c in plan.criteria]
    heterog = [f"{a}-{b}" for i, a in enumerate(plan.criteria) for b in plan.criteria[i + 1 :]]
    lines: list[str] = []
    add = lines.append
    add("# Chapter 5 reproduction: ensembles and CLASS against an intelligent opponent\n")
    add(
        f"Scale: **{plan.episodes:,} episodes per individual and ensemble run, "
        f"{plan.seeds} seed{'s' if plan.seeds != 1 else ''}; "
        f"CLASS trees tested {plan.class_episodes:,} episodes**. "
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `swarmtree reproduce chapter5` "
        f"({', '.join(f'{k} {v}' for k, v in versions().items())}; {platform.machine()}, "
        f"{len(os.sched_getaffinity(0))} cores).\n"
    )
    everything = [*individual, *combined]
    not_run = sum(1 for _, s in everything if s.get("not_run"))
    if not_run:
        add(
            f"**{len(everything) - not_run} of the {len(everything)} planned runs finished**; "
            f"the other {not_run} are listed under *Runs left out*.\n"
        )
    add("Every figure is *ours (thesis)*: our mean ± 95% Student-t half-width over runs.\n")
    add("## Protocol\n")
    add(
        "- Thesis sec. 5.4: one intelligent opponent erring with probability 0.4, rewards +1 "
        "for a correct score, -0.1 for a wrong score or any score by the opponent, -0.0001 "
        "otherwise (`ch5`); SARSA sampling phase with alpha 0.1, gamma 0.95, epsilon 0.1 x "
        "0.99999 per episode; 360 samples per leaf (60 per action); "
        + (
            "every leaf examined in each processing phase (thesis)."
            if plan.examine == "all"
            else "only leaves that gained samples examined in a processing phase "
            "(`--examine changed`, the rule before issue 9)."
        )
    )
    add(
        "- Learning phase: the first 90% of a run's episodes; test phase: the last 10%, "
        "learning continuing. Score ratio: the learner's scores over the opponent's."
    )
    add(
        "- Individual runs: each criterion at the two thresholds taken from its best range "
        "(sweep below), every seed. Homogeneous ensembles pair a criterion's two thresholds; "
        "heterogeneous ensembles pair two criteria, each at its better threshold (higher "
        "test-phase reward)."
    )
    add(
        "- CLASS: the same pairs, built from the individually learned trees of the same seed: "
        "balance (similarity) and prune each, merge (leaf values by weighted strategy sharing, "
        "absolute leaf expertness, learning from all), balance and prune; the result then "
        f"learns on for {plan.class_episodes:,} test episodes.\n"
    )
    add(
        "Thresholds: "
        + "; ".join(
            f"{NAMES[c]} {', '.join(f'{t:g}' for t in thresholds[c])} (better: {better[c]:g})"
            for c in plan.criteria
        )
        + ".\n"
    )
    add("## Threshold sweep\n")
    add(
        f"One seed, {plan.sweep_episodes or plan.episodes:,} episodes per point, log-spaced "
        "grid widened past an edge where the best lies (as in chapter 4). The sweep maximises "
        "the test-phase reward, not minimises actions: against this opponent the shortest "
        "episodes belong to learners that never learn, whose opponent scores fast.\n"
    )
    add("| criterion | threshold: test reward / score ratio / leaves |")
    add("| --- | --- |")
    for c in plan.criteria:
        points = sorted(
            ((j, r) for j, r in sweep if j.method == c), key=lambda x: x[0].threshold or 0.0
        )
        text = "; ".join(
            f"{j.threshold:g}: {r.get('test_reward_mean', math.nan):.3f} / "
            f"{_number(r.get('test_score_ratio')):.2f} / {r.get('leaves', 0)}"
            for j, r in points
        )
        add(f"| {NAMES[c]} | {text or 'preset'} |")
    add("")
    add("## Table 5.1: individual and ensemble learning\n")
    lines += _table(
        groups51,
        [*plan.criteria, *homog, *heterog],
        ROW_51,
        thesis.TABLE_5_1,
        {"individual": list(plan.criteria), "homogeneous": homog, "heterogeneous": heterog},
    )
    add("")
    add("## Table 5.2: CLASS on pairs of individually learned trees\n")
    lines += _table(
        groups52,
        [*homog, *heterog],
        ROW_52,
        thesis.TABLE_5_2,
        {"homogeneous": homog, "heterogeneous": heterog},
    )
    add("")
    add("## Figures 5.5 to 5.8\n")
    for name in _figures(plan, individual, combined, better, out / "figures"):
        add(f"![{name}](figures/{name})\n")
    add("## Targets\n")
    add(_targets(plan, groups51, groups52, homog, heterog))
    bad = [(j, s) for j, s in [*individual, *combined] if s.get("failed") or s.get("stopped_early")]
    if bad:
        add("\n## Runs left out\n")
        for j, s in bad:
            add(f"- {j.stage} {j.method} seed {j.seed}: {s.get('error') or s.get('stop_reason')}")
    if plan.compare_with is not None:
        add("")
        lines += compare.section(plan.compare_with, out / "runs.csv", compare.CHAPTER5)
        note = compare.better_note(plan.compare_with.parent / "summary.json", better)
        if note:
            add(note)
    report = out / "report.md"
    scale = (
        f"Ours: {plan.episodes:,} episodes per run, {plan.seeds} seed(s); CLASS trees tested "
        f"{plan.class_episodes:,} episodes."
    )
    opening = fidelity.chapter5_table(fidelity.read_runs(out / "runs.csv"), scale)
    report.write_text(fidelity.insert("\n".join(lines) + "\n", opening))
    (out / "summary.json").write_text(
        json.dumps({"thresholds": thresholds, "better": better}, indent=2) + "\n"
    )
    return report


def _avg(items: Sequence[dict[str, Any]], get: Any) -> float:
    values = [float(get(s)) for s in items]
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def _targets(
    plan: Chapter5Plan,
    g51: dict[str, list[dict[str, Any]]],
    g52: dict[str, list[dict[str, Any]]],
    homog: list[str],
    heterog: list[str],
) -> str:
    ind = [s for c in plan.criteria for s in g51.get(c, [])]
    hom = [s for k in homog for s in g51.get(k, [])]
    het = [s for k in heterog for s in g51.get(k, [])]
    lines = []
    a_ind, a_ens = (
        _avg(ind, lambda s: s["learn_actions_mean"]),
        _avg(hom + het, lambda s: s["learn_actions_mean"]),
    )
    lines.append(
        f"1. *Ensembles converge faster than individuals* (learning-phase actions): "
        f"ensembles {a_ens:.1f} vs individuals {a_ind:.1f}: "
        f"**{'holds' if a_ens < a_ind else 'does not hold'}**."
    )
    r_hom, r_het = (_avg(x, lambda s: s["test_reward_mean"]) for x in (hom, het))
    s_hom, s_het = (_avg(x, lambda s: _ratio(s, "test")) for x in (hom, het))
    holds = r_het >= r_hom and s_het >= s_hom
    lines.append(
        f"2. *Heterogeneous pairs at least as good as homogeneous* (test reward, score "
        f"ratio): heterogeneous {r_het:.3f} / {s_het:.1f} vs homogeneous {r_hom:.3f} / "
        f"{s_hom:.1f}: **{'holds' if holds else 'does not hold'}**."
    )
    classes = [s for k in (*homog, *heterog) for s in g52.get(k, [])]
    red = _avg(classes, lambda s: s["class"]["reduction"])
    lines.append(
        f"3. *Pruning removes at least half of the merged leaves:* {red:.1f}% on average: "
        f"**{'holds' if red >= 50 else 'does not hold'}**."
    )
    act_c = _avg(classes, lambda s: s["all_actions_mean"])
    rat_c = _avg(classes, lambda s: _ratio(s, "all"))
    act_i = _avg(ind, lambda s: s["test_actions_mean"])
    rat_i = _avg(ind, lambda s: _ratio(s, "test"))
    holds = act_c < act_i and rat_c > rat_i
    lines.append(
        f"4. *CLASS trees act faster and score better than their inputs:* CLASS "
        f"{act_c:.1f} actions, score ratio {rat_c:.1f} vs individual test phase "
        f"{act_i:.1f}, {rat_i:.1f}: **{'holds' if holds else 'does not hold'}**."
    )
    lines.append("5. *Our CLASS trees reach Table 5.2's score ratios with fewer leaves:*")
    for key in (*homog, *heterog):
        items = g52.get(key, [])
        if not items:
            continue
        ratio = _avg(items, lambda s: _ratio(s, "all"))
        leaves = _avg(items, lambda s: s["class"]["merged_pruned"])
        ref = thesis.TABLE_5_2[key]
        ok = ratio >= ref[5] and leaves < ref[1]
        lines.append(
            f"   - {_label(key)}: score ratio {ratio:.1f} (thesis {ref[5]:g}), leaves "
            f"{leaves:.0f} (thesis {ref[1]:g}): **{'met' if ok else 'MISSED'}**"
        )
    return "\n".join(lines)
