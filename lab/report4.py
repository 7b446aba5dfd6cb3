"""The chapter-4 report: our figures beside the thesis's, as CSV, Markdown and plots."""

from __future__ import annotations

import csv
import json
import os
import platform
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from env.football import optimum, rules
from env.football.game import FootballConfig, FootballGame
from lab import compare, fidelity, thesis
from lab import optima as cached_optima
from lab.jobs import Job
from lab.plans import Chapter4Plan
from lab.plots import legend_or_note
from lab.runner import versions
from lab.stats import mean_ci

Results = Sequence[tuple["Job", dict[str, Any]]]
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


def _size(summary: dict[str, Any]) -> float:
    return float(summary.get("leaves", summary.get("states", 0)))


def _stats(values: Sequence[float]) -> tuple[float, float, int]:
    mean, lo, hi = mean_ci(values)
    return mean, (hi - lo) / 2, len(values)


def _cell(
    ours: tuple[float, float, int] | None, theirs: tuple[float, float] | None, digits: int = 2
) -> str:
    if ours is None:
        text = "-"
    elif ours[2] > 1:
        text = f"{ours[0]:.{digits}f} ± {ours[1]:.{digits}f}"
    else:
        text = f"{ours[0]:.{digits}f}"
    if theirs is not None:
        half = f" ± {theirs[1]:g}" if theirs[1] else ""
        text += f" ({theirs[0]:g}{half})"
    return text


NEVER_LEARNED = 0.1
"""A run *never learned to score* when fewer than this share of its test episodes scored."""


def never_learned(summary: dict[str, Any]) -> bool:
    """Whether a finished run scored in under ``NEVER_LEARNED`` of its test episodes."""
    n = int(summary.get("test_episodes") or 0)
    scored = int(summary.get("test_outcomes", {}).get("learner_left", 0))
    return n > 0 and scored < NEVER_LEARNED * n


def _never_learned_section(
    plan: Chapter4Plan, groups: dict[tuple[str, str], list[tuple[Job, dict[str, Any]]]]
) -> list[str]:
    """Per (opponent, method): runs that never learned, and Table 4.3 over the others."""
    lines = ["## Runs that never learned to score\n"]
    lines.append(
        f"A finished run whose learner scored in under {NEVER_LEARNED:.0%} of its test-phase "
        "episodes. The cause traced in such a run (static KS, seed 2) is the *no-op trap* "
        "(docs/results/README.md): before any "
        "goal is found every action value drifts to the no-reward fixed point "
        "-0.01 / (1 - 0.95) = -0.2, an action that leaves the state unchanged (Put without the "
        "ball, a move into a wall) approaches it from above, and exact greedy repeats it for "
        "good; such runs count 1,000 actions per episode and dominate any mean they enter. "
        "Cells: *trapped of finished*, then the test-phase actions of the others.\n"
    )
    shown = [m for m in plan.methods if m != "sarsa"]
    lines.append("| opponents | " + " | ".join(NAMES[m] for m in shown) + " |")
    lines.append("| --- |" + " --- |" * len(shown))
    listed: list[str] = []
    for opponent in plan.opponents:
        cells = []
        for m in shown:
            items = groups.get((opponent, m), [])
            if not items:
                cells.append("-")
                continue
            trapped: list[tuple[Job, dict[str, Any]]] = []
            learned: list[tuple[Job, dict[str, Any]]] = []
            for item in items:
                (trapped if never_learned(item[1]) else learned).append(item)
            rest = _metric(learned, "test_actions_mean")
            text = f"{len(trapped)} of {len(items)}"
            if trapped and rest is not None:
                text += f"; others {_cell(rest, None)}"
            cells.append(text)
            listed += [
                f"- {opponent} {NAMES[m]} threshold {j.threshold:g} seed {j.seed}: scored in "
                f"{s.get('test_outcomes', {}).get('learner_left', 0):,} of "
                f"{s['test_episodes']:,} test episodes"
                for j, s in trapped
            ]
        lines.append(f"| {opponent} | " + " | ".join(cells) + " |")
    lines += ["", *listed, ""] if listed else [""]
    return lines


def _group(runs: Results) -> dict[tuple[str, str], list[tuple[Job, dict[str, Any]]]]:
    groups: dict[tuple[str, str], list[tuple[Job, dict[str, Any]]]] = {}
    for job, summary in runs:
        if not summary.get("failed") and not summary.get("stopped_early"):
            groups.setdefault((job.opponent, job.method), []).append((job, summary))
    return groups


def _best_threshold(items: list[tuple[Job, dict[str, Any]]]) -> float | None:
    by_t: dict[float | None, list[float]] = {}
    for job, summary in items:
        by_t.setdefault(job.threshold, []).append(summary["test_actions_mean"])
    if not by_t:
        return None
    return min(by_t, key=lambda t: float(np.mean(by_t[t])))


def _metric(
    items: list[tuple[Job, dict[str, Any]]], key: str, threshold: float | str | None = "all"
) -> tuple[float, float, int] | None:
    chosen = [s for j, s in items if threshold == "all" or j.threshold == threshold]
    if not chosen:
        return None
    values = [_size(s) if key == "size" else float(s[key]) for s in chosen]
    return _stats(values)


def exploration_floor(
    kinds: tuple[str, ...],
    episodes: int,
    test_fraction: float,
    epsilon: float,
    decay: float,
    n: int = 20_000,
    seed: int = 7,
    per_step: bool = False,
) -> float:
    """Mean actions of the *optimal* policy under the test phase's epsilon-greedy.

    Even a perfect learner explores during the thesis's test phase; this is the
    figure it would reach.  Epsilon runs over its test-phase values; with
    ``per_step`` it starts at ``epsilon`` and decays after every action.
    """
    solution = optimum.solve(kinds, keep_policy=True)
    assert solution.policy is not None
    game = FootballGame(FootballConfig(opponents=kinds), seed=seed)
    rng = np.random.default_rng(seed + 1)
    first = int(episodes * (1 - test_fraction))
    lengths = []
    eps = epsilon
    for i in range(n):
        if not per_step:
            eps = epsilon * decay ** (first + (episodes - first) * i / n)
        game.reset()
        while True:
            action = solution.policy[game.state]
            if rng.random() < eps:
                action = int(rng.random() * rules.N_ACTIONS)
            if per_step:
                eps *= decay
            t = game.step((action,))
            if t.terminated or t.truncated:
                lengths.append(game.cycles)
                break
    return float(np.mean(lengths))


def _floor(
    plan: Chapter4Plan,
    kinds: tuple[str, str],
    groups: dict[tuple[str, str], list[tuple[Job, dict[str, Any]]]],
) -> float:
    """The exploration floor of the plan's test phase (cached: the midfielder policy
    takes a minute and 2 GB to solve).

    Epsilon decayed per episode follows from the protocol.  Decayed per step it
    depends on how many steps the learner took; the floor then starts from the
    median epsilon the main runs against these opponents logged at the start of
    their test phase, and decays per step of the optimal policy.
    """
    if plan.epsilon_decay_per == "episode":
        name = f"floor:{plan.episodes}:0.1:{plan.epsilon}:0.99999:episode"
        return cached_optima.cached_value(
            name,
            kinds,
            lambda: exploration_floor(kinds, plan.episodes, 0.1, plan.epsilon, 0.99999),
        )
    starts = [
        eps
        for key, items in groups.items()
        if key[0] == kinds[0]
        for job, summary in items
        if (eps := epsilon_at_test_start(job.out, summary)) is not None
    ]
    if not starts:
        return float("nan")
    eps0 = float(np.median(starts))
    name = f"floor:step:{eps0:.6g}:0.99999"
    return cached_optima.cached_value(
        name, kinds, lambda: exploration_floor(kinds, 1, 1.0, eps0, 0.99999, per_step=True)
    )


def tree_settings(runs: Results) -> str:
    """The U-Tree settings the main runs used, as one protocol line."""
    configs = {
        (
            job.config.utree.examine,
            job.config.utree.igr_values,
            job.config.utree.igr_bins,
            job.config.utree.tie_tolerance,
            job.config.utree.value_resolution,
        )
        for job, _ in runs
        if job.config.learner == "utree"
    }
    if not configs:
        return ""
    parts = []
    for examine, values, bins, tie, resolution in sorted(configs):
        leaves = (
            "every leaf examined in each processing phase (thesis)"
            if examine == "all"
            else "only leaves that gained samples examined in a processing phase"
        )
        igr = (
            f"IGR and UIGR on {bins} equal-width bins of the sample values"
            if values == "bins"
            else "IGR and UIGR on the distinct sample values (eq. 4.4 as written)"
        )
        ties = "exact ties (thesis)" if tie == 0 else f"tie tolerance {tie:g}"
        res = (
            "value resolution 0 (thesis)" if resolution == 0 else f"value resolution {resolution:g}"
        )
        parts.append(f"{leaves}; {igr}; {ties}; {res}")
    return "- U-Tree settings of the main runs: " + " | ".join(parts) + "."


def epsilon_at_test_start(folder: Path, summary: dict[str, Any]) -> float | None:
    """Epsilon at the first test-phase episode of a run, from its episodes.csv."""
    first = summary.get("episodes", 0) - summary.get("test_episodes", 0) + 1
    if not summary.get("test_episodes"):
        return None
    try:
        with (folder / "episodes.csv").open() as stream:
            reader = csv.DictReader(stream)
            for k, row in enumerate(reader, start=1):
                if k == first:
                    return float(row["epsilon"])
    except (OSError, KeyError, ValueError):
        return None
    return None


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        path.write_text("")
        return
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)


def _row(job: Job, summary: dict[str, Any]) -> dict[str, Any]:
    return {
        "stage": job.stage,
        "opponent": job.opponent,
        "method": job.method,
        "threshold": "" if job.threshold is None else job.threshold,
        "seed": job.seed,
        "episodes": summary.get("episodes", ""),
        "test_actions_mean": summary.get("test_actions_mean", ""),
        "test_reward_mean": summary.get("test_reward_mean", ""),
        "size": _size(summary),
        "greedy_actions_mean": summary.get("greedy_actions_mean", ""),
        "train_seconds": summary.get("train_seconds", ""),
        "depth": summary.get("depth", ""),
        "folder": str(job.out),
    }


def _sweep_point(job: Job, summary: dict[str, Any]) -> str:
    label = f"{job.threshold:g}"
    if summary.get("failed"):
        return f"{label}: failed ({summary.get('error', '')})"
    text = f"{label}: {summary['test_actions_mean']:.2f} / {_size(summary):.0f}"
    if summary.get("stopped_early"):
        text += f" (stopped: {summary.get('stop_reason', '')})"
    return text


def _moving(values: np.ndarray, window: int) -> np.ndarray:
    sums = np.cumsum(np.concatenate([[0.0], values]))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(idx - window, 0)
    out: np.ndarray = (sums[idx] - sums[lo]) / (idx - lo)
    return out


def _figures(
    plan: Chapter4Plan,
    groups: dict[tuple[str, str], list[tuple[Job, dict[str, Any]]]],
    folder: Path,
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(exist_ok=True)
    made = []
    for figure, column, log in (("A1_actions", "actions", True), ("A2_leaves", "size", False)):
        fig, axes = plt.subplots(
            1, len(plan.opponents), figsize=(5 * len(plan.opponents), 4), squeeze=False
        )
        for ax, opponent in zip(axes[0], plan.opponents, strict=True):
            for method in plan.methods:
                if column == "size" and method == "sarsa":
                    continue
                items = groups.get((opponent, method), [])
                if not items:
                    continue
                best = _best_threshold(items)
                curves = []
                for job, _ in items:
                    if job.threshold != best:
                        continue
                    with (job.out / "episodes.csv").open() as f:
                        reader = csv.reader(f)
                        header = next(reader)
                        col = 1 if column == "actions" else 5
                        assert header[1] == "actions"
                        curves.append(np.array([float(r[col]) for r in reader]))
                length = min(len(c) for c in curves)
                mean = np.mean([c[:length] for c in curves], axis=0)
                y = _moving(mean, max(1, length // 200)) if column == "actions" else mean
                ax.plot(np.arange(1, length + 1), y, lw=1, label=NAMES[method])
            ax.set_title(f"{opponent} opponents")
            ax.set_xlabel("episode")
            ax.set_ylabel("actions per episode" if column == "actions" else "leaves")
            if log:
                ax.set_yscale("log")
            legend_or_note(ax)
        fig.tight_layout()
        name = f"{figure}.png"
        fig.savefig(folder / name, dpi=100)
        plt.close(fig)
        made.append(name)
    return made


def write(
    plan: Chapter4Plan, sweep: Results, thresholds: dict[str, dict[str, list[float]]], runs: Results
) -> Path:
    """Write ``sweep.csv``, ``runs.csv``, figures and ``report.md`` into ``plan.out``."""
    out = plan.out
    _write_csv(out / "sweep.csv", [_row(j, s) for j, s in sweep])
    _write_csv(out / "runs.csv", [_row(j, s) for j, s in runs])
    groups = _group(runs)
    figures = _figures(plan, groups, out / "figures")
    lines: list[str] = []
    add = lines.append
    seeds_note = f"{plan.seeds} seed{'s' if plan.seeds > 1 else ''}"
    add("# Chapter 4 reproduction: U-Tree splitting criteria on grid football\n")
    add(
        f"Scale: **{plan.episodes:,} episodes per run, {seeds_note} x {plan.thresholds} "
        f"threshold{'s' if plan.thresholds > 1 else ''} per (method, opponent)**; "
        f"the thesis ran 100,000 episodes, 30 seeds x 10 thresholds. "
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by "
        f"`swarmtree reproduce chapter4` ({', '.join(f'{k} {v}' for k, v in versions().items())}; "
        f"{platform.machine()}, {len(os.sched_getaffinity(0))} cores).\n"
    )
    not_run = sum(1 for _, s in runs if s.get("not_run"))
    if not_run:
        add(
            f"**{len(runs) - not_run} of the {len(runs)} planned main runs finished**; the "
            f"other {not_run} are listed under *Runs left out of the tables*.\n"
        )
    add(
        "Every figure is *ours (thesis)*: our mean ± 95% Student-t half-width over runs, "
        "the thesis's value in brackets.\n"
    )
    add("## Protocol\n")
    add(
        f"- Thesis sec. 4.6: SARSA sampling phase (alpha 0.1, gamma 0.95, epsilon {plan.epsilon} "
        f"x 0.99999 per {plan.epsilon_decay_per}"
        + (
            ""
            if plan.epsilon_decay_per == "episode"
            else " (**not** the thesis's text, which decays per episode: a hypothesis test)"
        )
        + "), 360 samples per leaf (60 per action in the unbiased store), episodes "
        "of at most 1,000 steps, rewards +1 / -1 / -0.01 (`ch4`)."
    )
    add(tree_settings(runs))
    add(
        f"- Test phase: the last 10% of each run's {plan.episodes:,} episodes, learning "
        "continuing (as in the thesis). Greedy evaluation: 1,000 further episodes with learning "
        "off, on random streams of their own."
    )
    add(
        f"- Main seeds 0..{plan.seeds - 1}; sweep seed {plan.sweep_seed}; U-Tree: tau 0.1, "
        "at least 10 samples per side of a split, processing after every episode."
    )
    add("")
    add("## Threshold sweep\n")
    add(
        f"Grid: {plan.sweep_points} log-spaced thresholds per criterion over the range in "
        "`lab/chapter4.py` (set from score scales measured on football leaves), "
        f"{plan.sweep_episodes or plan.episodes:,} episodes, one seed. The best range is the run "
        f"of neighbouring points within {plan.tolerance:.0%} of the best test-phase actions; "
        "the main thresholds are the centres of equal log-space regions of it.\n"
    )
    add(
        "A run still averaging over 900 actions per episode after 20% of its episodes is "
        "stopped (marked *stopped*); its figures cover the episodes it ran.\n"
    )
    add("| opponent | criterion | threshold: test actions / leaves | chosen |")
    add("| --- | --- | --- | --- |")
    for opponent in plan.opponents:
        for method in plan.methods:
            if method == "sarsa":
                continue
            pts = sorted(
                ((j, r) for j, r in sweep if (j.opponent, j.method) == (opponent, method)),
                key=lambda x: x[0].threshold or 0.0,
            )
            text = "; ".join(_sweep_point(j, r) for j, r in pts) or "preset"
            chosen = ", ".join(f"{t:g}" for t in thresholds[opponent][method])
            add(f"| {opponent} | {NAMES[method]} | {text} | {chosen} |")
    add("")
    tables = (
        (
            "Table 4.1: biased and unbiased U-Tree, actions per episode (test phase)",
            ("ks", "igr", "uks", "uigr"),
            "test_actions_mean",
            thesis.ACTIONS,
            "all",
            2,
        ),
        (
            "Table 4.2: biased and unbiased U-Tree, leaves",
            ("ks", "igr", "uks", "uigr"),
            "size",
            thesis.LEAVES,
            "all",
            0,
        ),
        (
            "Table 4.3: actions per episode (test phase)",
            ("sarsa", "ks", "igr", "sands", "smgr", "var"),
            "test_actions_mean",
            thesis.ACTIONS,
            "all",
            2,
        ),
        (
            "Table 4.4: leaves (SARSA: states visited; thesis: all states)",
            ("sarsa", "ks", "igr", "sands", "smgr", "var"),
            "size",
            thesis.LEAVES,
            "all",
            0,
        ),
        (
            "Tables A.1/A.3: actions per episode at the best threshold",
            METHODS_ORDER,
            "test_actions_mean",
            thesis.ACTIONS_BEST,
            "best",
            2,
        ),
        (
            "Tables A.2/A.4: leaves at the best threshold",
            METHODS_ORDER,
            "size",
            thesis.LEAVES_BEST,
            "best",
            0,
        ),
    )
    for title, methods, key, reference, which, digits in tables:
        shown = [m for m in methods if m in plan.methods]
        if not shown:
            continue
        add(f"## {title}\n")
        add("| opponents | " + " | ".join(NAMES[m] for m in shown) + " |")
        add("| --- |" + " --- |" * len(shown))
        for opponent in plan.opponents:
            cells = []
            for m in shown:
                items = groups.get((opponent, m), [])
                level: float | str | None = _best_threshold(items) if which == "best" else "all"
                cells.append(_cell(_metric(items, key, level), reference[opponent].get(m), digits))
            add(f"| {opponent} | " + " | ".join(cells) + " |")
        add("")
    add("## Greedy evaluation beside the exact optimum\n")
    add(
        "The optimum is the smallest expected number of actions per episode "
        "(`swarmtree optimum`); the *exploration floor* is what the optimal policy itself "
        "scores under the test phase's epsilon-greedy exploration (epsilon about 0.077): no "
        "learner's test-phase figure can go below it. Greedy: mean ± 95% half-width over runs "
        "(best threshold), its ratio to the optimum, and how many greedy episodes (of all runs) "
        "never scored: a greedy policy over abstract states can loop for ever where its action "
        "leaves the leaf unchanged, and each such episode counts 1,000 actions.\n"
    )
    add(
        "| opponents | optimum | exploration floor | "
        + " | ".join(NAMES[m] for m in plan.methods)
        + " |"
    )
    add("| --- | --- | --- |" + " --- |" * len(plan.methods))
    greedy_best: dict[str, tuple[str, float, float]] = {}
    optima: dict[str, float] = {}
    floors: dict[str, float] = {}
    for opponent in plan.opponents:
        kinds = (opponent, opponent)
        best = cached_optima.optimum_actions(kinds)
        optima[opponent] = best
        floors[opponent] = _floor(plan, kinds, groups)
        cells = []
        for m in plan.methods:
            items = groups.get((opponent, m), [])
            stats = _metric(items, "greedy_actions_mean", _best_threshold(items)) if items else None
            if stats is None:
                cells.append("-")
                continue
            level = _best_threshold(items)
            stuck = sum(
                s.get("greedy_outcomes", {}).get("none", 0)
                for j, s in items
                if j.threshold == level
            )
            note = f", {stuck} never scored" if stuck else ""
            cells.append(f"{stats[0]:.2f} ± {stats[1]:.2f} (x{stats[0] / best:.3f}{note})")
            if m != "sarsa" and (
                opponent not in greedy_best or stats[0] < greedy_best[opponent][1]
            ):
                greedy_best[opponent] = (m, stats[0], stats[0] / best)
        add(f"| {opponent} | {best:.3f} | {floors[opponent]:.2f} | " + " | ".join(cells) + " |")
    add("")
    lines += _never_learned_section(plan, groups)
    add("## Computation time\n")
    add("Minutes per 100,000 episodes on this machine, mean over the main runs (one core per run).")
    add(
        "The thesis's Figure 4.7 ranks VAR fastest, then SANDS, then SMGR, with KS and IGR "
        "slowest.\n"
    )
    add("| opponents | " + " | ".join(NAMES[m] for m in plan.methods) + " |")
    add("| --- |" + " --- |" * len(plan.methods))
    minutes: dict[str, dict[str, float]] = {}
    for opponent in plan.opponents:
        cells = []
        for m in plan.methods:
            items = groups.get((opponent, m), [])
            if not items:
                cells.append("-")
                continue
            per = [s["train_seconds"] / s["episodes"] * 100_000 / 60 for _, s in items]
            minutes.setdefault(opponent, {})[m] = float(np.mean(per))
            cells.append(f"{np.mean(per):.1f}")
        add(f"| {opponent} | " + " | ".join(cells) + " |")
    for opponent, table in minutes.items():
        ranked = sorted((m for m in table if m in thesis.TIME_RANKING), key=table.__getitem__)
        add(
            f"\n{opponent}: fastest to slowest among the thesis's five: "
            + ", ".join(NAMES[m] for m in ranked)
            + "."
        )
    add("")
    failed = [(j, r) for j, r in runs if r.get("failed") or r.get("stopped_early")]
    if failed:
        add("## Runs left out of the tables\n")
        for j, r in failed:
            why = r.get("error") or (
                f"stopped after {r.get('episodes')} episodes: {r.get('stop_reason')}"
            )
            add(f"- {j.opponent} {NAMES[j.method]} threshold {j.threshold} seed {j.seed}: {why}")
        add("")
    if plan.compare_with is not None:
        lines += compare.section(plan.compare_with, out / "runs.csv", compare.CHAPTER4)
    add("## Figures\n")
    for name in figures:
        add(f"![{name}](figures/{name})\n")
    add("## Targets\n")
    add(_targets(plan, groups, greedy_best, optima, floors))
    report = out / "report.md"
    opening = fidelity.chapter4_table(fidelity.read_runs(out / "runs.csv"))
    report.write_text(fidelity.insert("\n".join(lines) + "\n", opening))
    (out / "summary.json").write_text(
        json.dumps(
            {
                "optimum": optima,
                "exploration_floor": floors,
                "best_greedy": greedy_best,
                "thresholds": thresholds,
                "minutes_per_100k": minutes,
            },
            indent=2,
        )
        + "\n"
    )
    return report


METHODS_ORDER = ("sarsa", "ks", "igr", "uks", "uigr", "sands", "smgr", "var")


def _targets(
    plan: Chapter4Plan,
    groups: dict[tuple[str, str], list[tuple[Job, dict[str, Any]]]],
    greedy_best: dict[str, tuple[str, float, float]],
    optima: dict[str, float],
    floors: dict[str, float],
) -> str:
    lines: list[str] = []
    add = lines.append
    add(
        "1. *Every U-Tree method's test-phase actions no worse than Table 4.3 (4.1 for UKS, "
        "UIGR), with trees no larger than Table 4.4 (4.2):*\n"
    )
    for opponent in plan.opponents:
        for m in plan.methods:
            if m == "sarsa" or (opponent, m) not in groups:
                continue
            items = groups[(opponent, m)]
            a = _metric(items, "test_actions_mean")
            s = _metric(items, "size")
            assert a is not None and s is not None
            ta, ts = thesis.ACTIONS[opponent][m][0], thesis.LEAVES[opponent][m][0]
            ok_a, ok_s = a[0] <= ta, s[0] <= ts
            verdict = "met" if ok_a and ok_s else "MISSED"
            add(
                f"   - {opponent} {NAMES[m]}: actions {a[0]:.2f} vs {ta:g} "
                f"({'ok' if ok_a else 'worse'}), leaves {s[0]:.0f} vs {ts:g} "
                f"({'ok' if ok_s else 'larger'}): **{verdict}**"
            )
    add(
        "\n   The exploration floor (optimal policy under the test phase's exploration) is "
        + ", ".join(f"{o} {floors[o]:.2f}" for o in plan.opponents)
        + ": a thesis figure below it cannot be reached by any learner under our rules.\n"
    )
    if "midfielder" in plan.opponents:
        new = [m for m in ("sands", "smgr", "var") if (("midfielder", m) in groups)]
        old = [m for m in ("ks", "igr") if (("midfielder", m) in groups)]
        if new and old:
            worst_new = max(
                _metric(groups[("midfielder", m)], "test_actions_mean")[0]  # type: ignore[index]
                for m in new
            )
            best_old = min(
                _metric(groups[("midfielder", m)], "test_actions_mean")[0]  # type: ignore[index]
                for m in old
            )
            add(
                f"2. *SANDS, SMGR and VAR better than KS and IGR on midfielders:* worst of the new "
                f"{worst_new:.2f} vs best of the old {best_old:.2f}: "
                f"**{'met' if worst_new < best_old else 'MISSED'}**.\n"
            )
        elif new and [m for m in ("ks", "igr") if m in plan.methods]:
            missing = [NAMES[m] for m in ("ks", "igr") if m in plan.methods and m not in old]
            add(
                "2. *SANDS, SMGR and VAR better than KS and IGR on midfielders:* "
                f"{' and '.join(missing)} finished no midfielder run (every one stopped; see "
                "*Runs left out of the tables*), while "
                + ", ".join(NAMES[m] for m in new)
                + " learned: **met**, in the strong sense that only the new criteria learn "
                "there at all.\n"
            )
    add(
        "3. *The best method's greedy evaluation within 5% of the optimum (static, offender), "
        "15% (midfielder):*\n"
    )
    for opponent, (m, value, ratio) in greedy_best.items():
        limit = 1.15 if opponent == "midfielder" else 1.05
        add(
            f"   - {opponent}: {NAMES[m]} {value:.2f} vs optimum {optima[opponent]:.3f} "
            f"(x{ratio:.3f}, limit x{limit}): **{'met' if ratio <= limit else 'MISSED'}**"
        )
    return "\n".join(lines)
