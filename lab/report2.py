"""The chapter-2 report: mixed-society shelter choice (O1-O4), ours beside the thesis's.

`write_report` turns the per-condition summaries of `lab.society_stats`, the O1
residence fits and the mean-field cross-checks of `lab.meanfield` into
``report.md``, ``summary.json`` and PNG figures in one folder.  It prints our numbers
whatever they are and judges them only as within or outside a stated target.

References
----------
Thesis sec. 2.5.2: Table 2.1, Figs 2.14-2.16 (text lines 685-753).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from lab import fidelity, thesis
from lab.plots import legend_or_note
from lab.runner import versions
from lab.society_stats import RULES, SHARE_BINS, wilson

#: Condition names the runner uses, with their descriptions.
CONDITIONS = {
    "o2-pure": "16 cockroaches, two identical shelters",
    "o2-mixed": "12 cockroaches + 4 InsBots, two identical shelters",
    "o3-pure": "16 cockroaches, dark and bright shelters",
    "o3-mixed": "12 cockroaches + 4 InsBots, dark and bright shelters",
    "o4-mixed": "12 cockroaches + 4 InsBots preferring the bright shelter",
}
#: Rule names and how the report describes them.
RULE_TEXT = {
    "half": "more than half of the whole group under one shelter",
    "75": "at least 75% of the sheltered individuals under one shelter, "
    "at least 25% of the group sheltered",
}
#: "Around" a thesis percentage means within this many percentage points.
AROUND_PP = 10.0
#: O1 rates are on target within this relative difference from Table 2.1.
O1_RELATIVE = 0.10
FIGURES = ("fig2_14.png", "fig2_15.png", "fig2_16.png", "occupancy.png", "meanfield.png")


def _num(value: Any) -> float:
    """``value`` as a float, NaN for a missing one."""
    return math.nan if value is None else float(value)


def _jsonable(value: Any) -> Any:
    """``value`` with NaN and infinities as ``None``, tuples as lists, tuple keys joined."""
    if isinstance(value, Mapping):
        return {
            "/".join(map(str, k)) if isinstance(k, tuple) else str(k): _jsonable(v)
            for k, v in value.items()
        }
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _entry(summary: Mapping[str, Any] | None, rule: str, key: str) -> Mapping[str, Any] | None:
    if summary is None:
        return None
    entry: Mapping[str, Any] | None = summary["rules"][rule]["outcomes"].get(key)
    return entry


def _pct(entry: Mapping[str, Any] | None) -> str:
    """``"61.2% [58.1, 64.2]"`` from an outcome entry; ``"-"`` when missing."""
    if entry is None or not math.isfinite(_num(entry.get("p"))):
        return "-"
    return f"{100 * entry['p']:.1f}% [{100 * _num(entry['lo']):.1f}, {100 * _num(entry['hi']):.1f}]"


def _around(entry: Mapping[str, Any] | None, target: float) -> str:
    if entry is None or not math.isfinite(_num(entry.get("p"))):
        return "-"
    inside = abs(100 * _num(entry["p"]) - 100 * target) <= AROUND_PP
    return "within" if inside else "outside"


def _o1_fit(o1: Mapping[Any, Any], kind: str, shelter: str) -> Mapping[str, Any] | None:
    fit: Mapping[str, Any] | None = o1.get((kind, shelter), o1.get(f"{kind}/{shelter}"))
    return fit


def _o1_table(o1: Mapping[Any, Any]) -> list[str]:
    lines = [
        "| individual | shelter | bouts (censored) | ours: leaving rate s⁻¹ [95% CI] "
        "| mean residence s | KS p | thesis s⁻¹ | ours / thesis | within 10% |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for (kind, shelter), theirs in thesis.TABLE_2_1.items():
        fit = _o1_fit(o1, kind, shelter)
        name = "InsBot" if kind == "insbot" else kind
        if fit is None:
            lines.append(f"| {name} | {shelter} | not run | - | - | - | {theirs:.3f} | - | - |")
            continue
        rate = _num(fit.get("rate"))
        ratio = rate / theirs
        verdict = (
            "-"
            if not math.isfinite(ratio)
            else ("within" if abs(ratio - 1) <= O1_RELATIVE else "outside")
        )
        lines.append(
            f"| {name} | {shelter} | {fit.get('n', 0)} ({fit.get('n_censored', 0)}) "
            f"| {rate:.4f} [{_num(fit.get('lo')):.4f}, {_num(fit.get('hi')):.4f}] "
            f"| {_num(fit.get('mean_s')):.0f} | {_num(fit.get('ks_p')):.3f} "
            f"| {theirs:.3f} | {ratio:.2f} | {verdict} |"
        )
    return lines


def _o2_table(summaries: Mapping[str, Mapping[str, Any]]) -> list[str]:
    lines = [
        "| condition | rule | one shelter chosen [95% CI] | no choice | thesis | target > 85% |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name in ("o2-pure", "o2-mixed"):
        summary = summaries.get(name)
        for rule in RULES:
            one = _entry(summary, rule, "one")
            verdict = "-"
            if one is not None and math.isfinite(_num(one.get("p"))):
                verdict = "within" if one["p"] > thesis.O2_ONE_CHOSEN_MIN else "outside"
            lines.append(
                f"| {name} | {rule} | {_pct(one)} | {_pct(_entry(summary, rule, 'none'))} "
                f"| > 85% | {verdict} |"
            )
    return lines


def _choice_table(
    summaries: Mapping[str, Mapping[str, Any]],
    names: Sequence[str],
    targets: Mapping[str, float],
) -> list[str]:
    keys = list(targets)
    head = " | ".join(f"{k} [95% CI]" for k in ("dark", "bright", "none"))
    thesis_text = ", ".join(f"{k} {100 * v:.0f}%" for k, v in targets.items())
    lines = [
        f"| condition | rule | {head} | thesis | within ±{AROUND_PP:.0f} pp ({', '.join(keys)}) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name in names:
        summary = summaries.get(name)
        for rule in RULES:
            cells = " | ".join(_pct(_entry(summary, rule, k)) for k in ("dark", "bright", "none"))
            verdicts = ", ".join(_around(_entry(summary, rule, k), v) for k, v in targets.items())
            lines.append(f"| {name} | {rule} | {cells} | {thesis_text} | {verdicts} |")
    return lines


def _follow_table(summaries: Mapping[str, Mapping[str, Any]]) -> list[str]:
    text = {
        "agree": "snapshots where the robot-majority shelter is the cockroach-majority one",
        "robots_follow": "sheltered robots under the cockroach-majority shelter",
        "cockroaches_follow": "sheltered cockroaches under the robot-majority shelter",
    }
    lines = [
        "| condition | measure | observed | chance [2.5%, 97.5%] | p (one-sided) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, summary in summaries.items():
        follow = summary.get("who_follows_whom")
        if not follow:
            continue
        for key, label in text.items():
            row = follow[key]
            lines.append(
                f"| {name} | {label} | {_num(row['observed']):.3f} | {_num(row['chance']):.3f} "
                f"[{_num(row['chance_lo']):.3f}, {_num(row['chance_hi']):.3f}] "
                f"| {_num(row['p_value']):.3f} |"
            )
    return lines


def _decision_table(summaries: Mapping[str, Mapping[str, Any]]) -> list[str]:
    lines = [
        "| condition | rule | trials decided | median min [quartiles] |",
        "| --- | --- | --- | --- |",
    ]
    for name, summary in summaries.items():
        for rule in RULES:
            ttd = summary["rules"][rule]["time_to_decision"]
            median = _num(ttd["median_s"]) / 60
            q25, q75 = _num(ttd["q25_s"]) / 60, _num(ttd["q75_s"]) / 60
            lines.append(
                f"| {name} | {rule} | {ttd['decided']} of {ttd['n']} "
                f"| {median:.1f} [{q25:.1f}, {q75:.1f}] |"
            )
    return lines


def _meanfield_table(meanfield: Mapping[str, Mapping[str, Any]]) -> list[str]:
    lines = [
        "| check | Z | shelters: theta s⁻¹ | trials | dt s | start | max abs diff per shelter "
        "| max abs diff, all shelters | stable steady states |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, check in meanfield.items():
        params = check["params"]
        stable = "; ".join(
            "(" + ", ".join(f"{v:.1f}" for v in s["z"]) + ")"
            for s in check.get("steady_states", [])
            if s["stable"]
        )
        lines.append(
            f"| {name} | {_num(params['Z']):g} | "
            + ", ".join(f"{_num(v):g}" for v in params["theta"])
            + f" | {check['trials']} | {_num(check['dt_s']):g} | "
            + ", ".join(f"{_num(v):g}" for v in check["z0"])
            + " | "
            + ", ".join(f"{_num(v):.4f}" for v in check["max_abs_diff"])
            + f" | {_num(check['max_abs_diff_sum']):.4f} | {stable or '-'} |"
        )
    return lines


def _bars(ax: Any, groups: Sequence[str], series: Sequence[tuple[str, Sequence[Any]]]) -> None:
    """Grouped bars with Wilson error bars; each series is ``(label, entries)``."""
    x = np.arange(len(groups))
    width = 0.8 / max(1, len(series))
    for i, (label, entries) in enumerate(series):
        p = np.array([_num(e["p"]) if e else math.nan for e in entries])
        lo = np.array([_num(e["lo"]) if e else math.nan for e in entries])
        hi = np.array([_num(e["hi"]) if e else math.nan for e in entries])
        if np.all(np.isnan(p)):
            continue
        ax.bar(
            x + (i - (len(series) - 1) / 2) * width,
            np.nan_to_num(p),
            width,
            # Wilson bounds can miss p by a rounding error: never a negative bar
            yerr=np.clip(np.nan_to_num(np.stack([p - lo, hi - p])), 0.0, None),
            capsize=3,
            ecolor="dimgrey",
            label=label,
        )
    ax.set_xticks(x, groups)
    ax.set_ylim(0, 1)
    ax.set_ylabel("fraction of trials")


def _mark(ax: Any, xs: Sequence[float], values: Sequence[float], label: str | None) -> None:
    """Thesis values as red diamonds over the bars."""
    ax.scatter(xs, values, marker="D", s=36, color="tab:red", zorder=5, label=label)


def _fig_2_14(summaries: Mapping[str, Mapping[str, Any]], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4))
    series = []
    for name, label in (("o2-pure", "without InsBots"), ("o2-mixed", "with InsBots")):
        summary = summaries.get(name)
        if summary is None:
            continue
        n = int(summary["histogram"]["n"])
        entries = []
        for frac in summary["histogram"]["fractions"]:
            k = round(_num(frac) * n) if math.isfinite(_num(frac)) else 0
            p, lo, hi = wilson(k, n)
            entries.append({"p": p, "lo": lo, "hi": hi})
        series.append((f"{label} (n={n})", entries))
    _bars(ax, SHARE_BINS, series)
    ax.set_xlabel("percentage of individuals under the winner shelter")
    ax.set_title("Fig. 2.14 (ours): two identical shelters")
    legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig_choice(
    summaries: Mapping[str, Mapping[str, Any]],
    panels: Sequence[tuple[str, str, Mapping[str, float]]],
    title: str,
    path: Path,
) -> None:
    """Dark / bright / none bars per condition, one panel per rule, thesis marked."""
    kinds = ("dark", "bright", "none")
    fig, axes = plt.subplots(1, len(RULES), figsize=(5.5 * len(RULES), 4), squeeze=False)
    for ax, rule in zip(axes[0], RULES, strict=True):
        series = [
            (label, [_entry(summaries.get(name), rule, k) for k in kinds])
            for name, label, _ in panels
            if name in summaries
        ]
        _bars(ax, kinds, series)
        width = 0.8 / max(1, len(series))
        shown = [p for p in panels if p[0] in summaries]
        for i, (_, _, targets) in enumerate(shown):
            xs = [kinds.index(k) + (i - (len(shown) - 1) / 2) * width for k in targets]
            _mark(ax, xs, list(targets.values()), "thesis" if i == 0 else None)
        ax.set_title(f"{title}: rule {rule}")
        legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _occupancy(summaries: Mapping[str, Mapping[str, Any]], path: Path) -> None:
    names = list(summaries) or ["none"]
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.5), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        summary = summaries.get(name)
        if summary is not None:
            occ = summary["occupancy"]
            minutes = np.asarray(occ["t_s"], dtype=float) / 60
            kinds = summary["meta"]["shelters"]
            for i, series in enumerate(occ["group"]):
                label = f"shelter {i} ({kinds[i]})" if i < len(kinds) else f"shelter {i}"
                values = np.array([_num(v) for v in series])
                ax.plot(minutes, values, lw=1.2, label=label)
            total = np.sum([[_num(v) for v in s] for s in occ["group"]], axis=0)
            ax.plot(minutes, total, color="grey", ls=":", lw=1, label="any shelter")
        ax.set_ylim(0, 1)
        ax.set_xlabel("time (min)")
        ax.set_ylabel("mean fraction of the group")
        ax.set_title(name)
        legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _meanfield_plot(meanfield: Mapping[str, Mapping[str, Any]], path: Path) -> None:
    names = list(meanfield) or ["none"]
    fig, axes = plt.subplots(1, len(names), figsize=(4.5 * len(names), 3.5), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        check = meanfield.get(name)
        if check is not None:
            minutes = np.asarray(check["t_s"], dtype=float) / 60
            ode = np.asarray(check["ode"], dtype=float)
            chain = np.asarray(check["chain"], dtype=float)
            for i in range(ode.shape[1]):
                line = ax.plot(minutes, ode[:, i], lw=1.2, label=f"ODE, shelter {i}")[0]
                ax.plot(minutes, chain[:, i], ls="--", color=line.get_color(), label=f"chain, {i}")
            z_text = f"Z={_num(check['params']['Z']):g}"
            ax.set_title(name if z_text in name else f"{name} ({z_text})")
        ax.set_ylim(0, 1)
        ax.set_xlabel("time (min)")
        ax.set_ylabel("fraction under shelter")
        legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _protocol(summaries: Mapping[str, Mapping[str, Any]], run: Mapping[str, Any]) -> list[str]:
    metas = [s["meta"] for s in summaries.values()]
    trials = run.get("trials", ", ".join(f"{m['name']} {m['trials']}" for m in metas) or "-")
    duration = _num(run.get("duration_s", metas[0]["duration_s"] if metas else None))
    dt = _num(run.get("dt_s", metas[0]["dt_s"] if metas else None))
    seeds = run.get("seeds", ", ".join(f"{m['name']} {m['seed']}" for m in metas) or "-")
    wall = _num(run.get("wall_time_s"))
    return [
        f"- Trials per condition: {trials}",
        f"- Simulated duration: {duration:g} s ({duration / 3600:.2f} h) per trial; "
        f"thesis experiments last 3 h (thesis line {thesis.CH2_LINES['duration']})",
        f"- Time step: {dt:g} s; snapshots every 60 s",
        f"- Seeds: {seeds}",
        f"- Wall time: {wall:.0f} s ({wall / 3600:.2f} h)",
        f"- Command: `{run.get('command', '-')}`",
    ]


def write_report(
    out_dir: Path,
    summaries: Mapping[str, Mapping[str, Any]],
    o1: Mapping[Any, Mapping[str, Any]],
    meanfield: Mapping[str, Mapping[str, Any]],
    run: Mapping[str, Any],
) -> Path:
    """Write ``report.md``, ``summary.json`` and the PNG figures into ``out_dir``.

    Parameters
    ----------
    out_dir
        The run folder; created if missing.  A ``top_view.png`` already there is
        embedded in the report.
    summaries
        `lab.society_stats.summarise_condition` results keyed by condition name
        (`CONDITIONS`); missing conditions are reported as not run.
    o1
        `lab.society_stats.residence_fit` results keyed ``(kind, shelter)`` (or
        ``"kind/shelter"``), kind ``"cockroach"`` or ``"insbot"``.
    meanfield
        `lab.meanfield.cross_check` results keyed by a label (``"Z=16"``).
    run
        Protocol: ``trials``, ``duration_s``, ``dt_s``, ``seeds``, ``wall_time_s``,
        ``command`` and ``held_out`` (the text saying how O4 was held out); missing
        values are taken from the summaries' ``meta`` or printed as ``-``.

    Returns
    -------
    Path
        The path of ``report.md``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _fig_2_14(summaries, out / "fig2_14.png")
    o3 = dict(thesis.O3_CHOICE)
    _fig_choice(
        summaries,
        [("o3-pure", "without InsBots", o3), ("o3-mixed", "with InsBots", o3)],
        "Fig. 2.15 (ours)",
        out / "fig2_15.png",
    )
    _fig_choice(
        summaries,
        [
            ("o3-mixed", "robots like cockroaches", {"bright": thesis.O4_BRIGHT_BEFORE}),
            ("o4-mixed", "robots prefer bright", dict(thesis.O4_CHOICE)),
        ],
        "Fig. 2.16 (ours)",
        out / "fig2_16.png",
    )
    _occupancy(summaries, out / "occupancy.png")
    _meanfield_plot(meanfield, out / "meanfield.png")

    lines: list[str] = []
    add = lines.append
    add("# Chapter 2 reproduction: collective shelter choice in mixed cockroach-InsBot groups\n")
    add(
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC "
        f"({', '.join(f'{k} {v}' for k, v in versions().items())}). Thesis numbers from "
        f"{thesis.CHAPTER2_SOURCE}, line numbers given per section.\n"
    )
    add("## Protocol\n")
    lines += _protocol(summaries, run)
    add("")
    add("Conditions:\n")
    for name, text in CONDITIONS.items():
        status = "" if name in summaries else " (**not run**)"
        add(f"- `{name}`: {text}{status}")
    add("")
    windows = ", ".join(f"{n} {s['window']}" for n, s in summaries.items()) or "-"
    add(
        "A trial's choice is read from the whole group's counts (cockroaches + robots) per "
        "shelter, averaged over the last snapshots of the trial and rounded half up "
        f"(window: {windows} snapshots). The thesis does not define a collective choice, "
        "so two rules are reported side by side:\n"
    )
    for rule, text in RULE_TEXT.items():
        add(f"- `{rule}`: {text}.")
    add(
        '\nIntervals are 95% Wilson score intervals over trials. "Around" a thesis '
        f"percentage counts as within target when ours is within ±{AROUND_PP:.0f} "
        "percentage points.\n"
    )
    if (out / "top_view.png").exists():
        add("![top view of the arena](top_view.png)\n")

    add(
        "## O1: leaving a shelter alone "
        f"(Table 2.1, thesis lines {thesis.CH2_LINES['Table 2.1']})\n"
    )
    add(
        "Exponential residence times, right-censored at the end of a trial; rate = events "
        "/ exposure, exact chi-square interval; KS p on the uncensored bouts (indicative).\n"
    )
    lines += _o1_table(o1)
    add("")

    add(f"## O2: two identical shelters (Fig. 2.14, thesis line {thesis.CH2_LINES['O2']})\n")
    add(
        'Thesis: "In more than 85% of the experiments, both pure cockroach and mixed '
        'groups choose only one shelter" (biological experiments: '
        f"n={thesis.FIG_2_14_TRIALS['pure']} without, n={thesis.FIG_2_14_TRIALS['mixed']} "
        "with InsBots).\n"
    )
    lines += _o2_table(summaries)
    add("")
    add("Share of the group under the fuller shelter at the end (fractions of trials):\n")
    add("| condition | " + " | ".join(f"{b}%" for b in SHARE_BINS) + " |")
    add("| --- |" + " --- |" * len(SHARE_BINS))
    for name in ("o2-pure", "o2-mixed"):
        if name in summaries:
            fr = summaries[name]["histogram"]["fractions"]
            add(f"| {name} | " + " | ".join(f"{_num(v):.3f}" for v in fr) + " |")
    add("\n![Fig. 2.14](fig2_14.png)\n")

    add(f"## O3: dark against bright shelter (Fig. 2.15, thesis line {thesis.CH2_LINES['O3']})\n")
    add("Thesis: dark around 60%, bright around 25%, no clear choice around 15%, pure and mixed.\n")
    lines += _choice_table(summaries, ("o3-pure", "o3-mixed"), thesis.O3_CHOICE)
    add("\n![Fig. 2.15](fig2_15.png)\n")

    add(
        "## O4: robots preferring the bright shelter "
        f"(Fig. 2.16, thesis line {thesis.CH2_LINES['O4']})\n"
    )
    add(f"{run.get('held_out', 'The runner gave no held-out statement.')}\n")
    add("Thesis: bright chosen in 59%, dark in 32% of the trials.\n")
    lines += _choice_table(summaries, ("o4-mixed",), thesis.O4_CHOICE)
    add("")
    add(
        'Note: the thesis says the bright shelter was chosen "only in 38% of the experiments" '
        'before the robots were modified (line 741), which disagrees with its own "around '
        '25%" for mixed groups in Fig. 2.15 (line 724). Our unmodified mixed group '
        "(`o3-mixed`) chose bright in: "
        + "; ".join(
            f"rule {rule} {_pct(_entry(summaries.get('o3-mixed'), rule, 'bright'))}"
            for rule in RULES
        )
        + ".\n"
    )
    add("![Fig. 2.16](fig2_16.png)\n")

    add("## Who follows whom\n")
    add(
        'Thesis (sec. 2.5.2): "InsBots are found more often under the shelter that contains '
        "most of the cockroaches. Cockroaches are found more often under the shelter that "
        "contains most of the InsBots.\" Chance: robots' trials paired at random with other "
        "trials' cockroaches (permutations of trials), all snapshots pooled.\n"
    )
    follow = _follow_table(summaries)
    lines += follow if len(follow) > 2 else ["No mixed condition was run."]
    add("")

    add("## Time to decision\n")
    add(
        "First snapshot from which the rule's winner stays the same (and is a choice) to the "
        "end of the trial, on single snapshots (no averaging).\n"
    )
    lines += _decision_table(summaries)
    add("\n![occupancy](occupancy.png)\n")

    add(
        f"## Mean-field cross-check (eqs 2.1-2.4, thesis lines {thesis.CH2_LINES['eqs 2.1-2.4']})\n"
    )
    add(
        "Mean over trials of the individual model with motion removed (chain) against the "
        "ODE of eq. 2.1, as fractions of the group. In the chain, O_i counts the other "
        "residents, so theta_i is Table 2.1's lone leaving rate. The chain is not exactly its "
        "mean field at finite Z; the difference should shrink as Z grows with C scaled.\n"
    )
    lines += _meanfield_table(meanfield) if meanfield else ["No cross-check was run."]
    add("\n![mean field](meanfield.png)\n")

    report = out / "report.md"
    payload = {
        "run": run,
        "conditions": summaries,
        "o1": o1,
        "meanfield": meanfield,
        "thesis": {
            "table_2_1": thesis.TABLE_2_1,
            "o2_one_chosen_min": thesis.O2_ONE_CHOSEN_MIN,
            "o3": thesis.O3_CHOICE,
            "o4": thesis.O4_CHOICE,
            "o4_bright_before": thesis.O4_BRIGHT_BEFORE,
            "lines": thesis.CH2_LINES,
        },
    }
    document = _jsonable(payload)
    opening = fidelity.chapter2_table(document)
    report.write_text(fidelity.insert("\n".join(lines) + "\n", opening))
    (out / "summary.json").write_text(json.dumps(document, indent=2, allow_nan=False) + "\n")
    return report
