"""The report of a ``swarmtree trial``: cooperating robots beside the same robots alone.

It reads only files: each arm's ``rounds.jsonl`` and each robot's state folder
(``episodes.csv``, ``robot.ckpt``), evaluates every robot's final learner
greedily (learning off, on evaluation streams of its own) beside the exact
optimum, and writes, per replicate (``OUT/s<seed>``), ``report.md``,
``summary.json`` and the figures (``learning_curves.png``,
``leaves_per_round.png``, ``greedy.png``), and over the replicates
``OUT/report.md``, ``OUT/summary.json`` and ``OUT/greedy_by_seed.png``.

The unit of replication is the seed: one cooperative arm and its solo control on
the same robot seeds.  A replicate's figure for an arm is the mean over its robots
(for every robot: the mean actions and reward over the last ``TAIL`` of its learning
episodes and over its greedy episodes); no interval is taken over the robots of one
arm, since after a CLASS round they share one tree.  Over seeds, each arm's mean has
a 95% Student-t interval (for actions, clipped at 1 and marked where it ran below),
and coop - solo is the paired difference by seed with its interval and a verdict
(``lab.stats.paired``).  Everything that depends on the machine's speed (stage
seconds, wall times, episodes per second, the date) is in each report's last
section, ``## Time``, and in ``summary.json`` under ``timing``: the rest of a report
is the same for the same seeds.
"""

from __future__ import annotations

import csv
import json
import math
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from agents.loop import greedy_episode
from lab import optima
from lab.runner import phase_summary
from lab.stats import clipped_ci, paired
from swarmtree.run.checkpoints import load_run
from swarmtree.run.config import streams

TAIL = 0.1
"""Share of each robot's last learning episodes its learning figures cover."""


def _episodes(path: Path) -> dict[str, list[float]]:
    try:
        with path.open() as stream:
            rows = list(csv.DictReader(stream))
    except OSError:
        return {"actions": [], "reward": [], "size": [], "round": []}
    return {
        "actions": [float(r["actions"]) for r in rows],
        "reward": [float(r["reward"]) for r in rows],
        "size": [float(r["size"]) for r in rows],
        "round": [float(r["round"]) for r in rows],
    }


def _rounds(folder: Path) -> list[dict[str, Any]]:
    try:
        return [json.loads(line) for line in (folder / "rounds.jsonl").read_text().splitlines()]
    except (OSError, ValueError):
        return []


def evaluate(folder: Path, greedy_episodes: int) -> dict[str, dict[str, Any]]:
    """Every robot of an arm: learning tail and greedy figures."""
    out: dict[str, dict[str, Any]] = {}
    for robot_dir in sorted((folder / "robots").glob("*")):
        log = _episodes(robot_dir / "episodes.csv")
        row: dict[str, Any] = {"robot": robot_dir.name, "episodes": len(log["actions"])}
        n = len(log["actions"])
        tail = max(1, round(n * TAIL)) if n else 0
        for key in ("actions", "reward"):
            values = log[key][-tail:]
            row[f"tail_{key}_mean"] = float(np.mean(values)) if values else float("nan")
        row["leaves"] = int(log["size"][-1]) if log["size"] else None
        try:
            run = load_run(robot_dir / "robot.ckpt")
        except Exception as error:  # a robot that never checkpointed: report it, go on
            row["greedy_error"] = str(error)
            out[robot_dir.name] = row
            continue
        seeds = streams(run.config.seed)
        task = run.config.make_task(seeds["eval_task"])
        rng = np.random.default_rng(seeds["eval_policy"])
        greedy = [greedy_episode(run.learner, task, rng) for _ in range(greedy_episodes)]
        row.update(phase_summary("greedy", greedy))
        row["opponents"] = run.config.opponents
        row["learner"] = run.config.method
        out[robot_dir.name] = row
    return out


def _arm_mean(robots: dict[str, dict[str, Any]], key: str) -> tuple[float, int]:
    """The mean of ``key`` over an arm's robots, and how many robots had it."""
    values = [r[key] for r in robots.values() if isinstance(r.get(key), int | float)]
    values = [v for v in values if np.isfinite(v)]
    return (float(np.mean(values)), len(values)) if values else (float("nan"), 0)


def _fmt(value: float, digits: int = 2) -> str:
    return "-" if not np.isfinite(value) else f"{value:.{digits}f}"


def _figures(
    out: Path,
    arms: list[str],
    logs: dict[str, dict[str, dict[str, list[float]]]],
    rounds: dict[str, list[dict[str, Any]]],
    results: dict[str, dict[str, dict[str, Any]]],
    optimum: float | None,
) -> list[str]:
    import matplotlib.pyplot as plt

    from lab.plots import legend_or_note, moving_average

    figures = []
    fig, ax = plt.subplots(figsize=(9, 5))
    styles = {"coop": "-", "solo": "--"}
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    robots = sorted({r for arm in arms for r in logs[arm]})
    for i, robot in enumerate(robots):
        for arm in arms:
            actions = logs[arm].get(robot, {}).get("actions", [])
            if actions:
                window = max(1, len(actions) // 100)
                ax.plot(
                    moving_average(actions, window),
                    ls=styles.get(arm, ":"),
                    lw=1,
                    color=colours[i % len(colours)],
                    label=f"{robot} {arm}",
                )
    if optimum is not None:
        ax.axhline(optimum, color="black", ls=":", lw=1, label=f"optimum {optimum:.2f}")
    ax.set_yscale("log")
    ax.set_xlabel("episode")
    ax.set_ylabel("actions per episode (moving mean)")
    ax.set_title("Learning curves: cooperative (solid) and solo (dashed)")
    legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(out / "learning_curves.png", dpi=110)
    plt.close(fig)
    figures.append("learning_curves.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for arm in arms:
        xs, before, after = [], [], []
        for line in rounds[arm]:
            lb, la = line.get("leaves_before") or {}, line.get("leaves_after") or {}
            if lb:
                xs.append(line["round"])
                before.append(np.mean(list(lb.values())))
                after.append(np.mean(list(la.values())) if la else np.nan)
        if xs:
            ax.plot(xs, before, marker="o", ls=styles.get(arm, ":"), label=f"{arm}: before")
            if arm == "coop":
                ax.plot(xs, after, marker="s", ls=styles.get(arm, ":"), label=f"{arm}: after")
    ax.set_xlabel("round")
    ax.set_ylabel("leaves per robot (mean)")
    ax.set_title("Leaves per round, before and after combining")
    legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(out / "leaves_per_round.png", dpi=110)
    plt.close(fig)
    figures.append("leaves_per_round.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / max(1, len(arms))
    for k, arm in enumerate(arms):
        names = sorted(results[arm])
        values = [results[arm][r].get("greedy_actions_mean", np.nan) for r in names]
        ax.bar(np.arange(len(names)) + k * width, values, width, label=arm)
        ax.set_xticks(np.arange(len(names)) + width * (len(arms) - 1) / 2, names, fontsize=7)
    if optimum is not None:
        ax.axhline(optimum, color="black", ls=":", lw=1, label=f"optimum {optimum:.2f}")
    ax.set_yscale("log")
    ax.set_ylabel("greedy actions per episode")
    ax.set_title("Greedy evaluation beside the exact optimum")
    legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(out / "greedy.png", dpi=110)
    plt.close(fig)
    figures.append("greedy.png")
    return figures


FIGURES = (
    ("greedy_actions_mean", "greedy actions", True, 2),
    ("greedy_reward_mean", "greedy reward", False, 3),
    ("tail_actions_mean", "learning actions", True, 2),
    ("tail_reward_mean", "learning reward", False, 3),
)
"""(key, label, lower is better, digits) of the figures an arm is judged by."""


def _optimum(conf: dict[str, Any]) -> float | None:
    opponents = str(conf.get("opponents", "offender"))
    best = optima.football_optimum((opponents, opponents)) if opponents != "intelligent" else None
    return float(best["expected_actions"]) if best else None


def write(
    out: Path,
    conf: dict[str, Any],
    arms: list[str],
    *,
    greedy_episodes: int = 1000,
    arm_seconds: dict[str, float] | None = None,
) -> Path:
    """One replicate: evaluate every robot, write ``report.md``, ``summary.json`` and
    the figures in ``out`` (``arm_seconds``: each arm's wall time)."""
    results = {arm: evaluate(out / arm, greedy_episodes) for arm in arms}
    rounds = {arm: _rounds(out / arm) for arm in arms}
    logs = {
        arm: {
            d.name: _episodes(d / "episodes.csv") for d in sorted((out / arm / "robots").glob("*"))
        }
        for arm in arms
    }
    optimum = _optimum(conf)
    figures = _figures(out, arms, logs, rounds, results, optimum)
    means = {arm: {k: _arm_mean(results[arm], k) for k, *_ in FIGURES} for arm in arms}
    seconds = arm_seconds or {}
    episodes = {arm: sum(r["episodes"] for r in results[arm].values()) for arm in arms}
    timing = {
        "arm_seconds": seconds,
        "episodes_per_second": {
            arm: episodes[arm] / seconds[arm] for arm in arms if seconds.get(arm)
        },
    }
    summary = {
        "config": conf,
        "optimum_actions": optimum,
        "arms": {
            arm: {
                "robots": results[arm],
                "rounds": rounds[arm],
                "episodes": episodes[arm],
                "means": {k: {"mean": m, "n": n} for k, (m, n) in means[arm].items()},
            }
            for arm in arms
        },
        "timing": timing,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    lines = _markdown(conf, arms, results, rounds, means, optimum, figures)
    lines += _time_section(arms, rounds, timing, episodes)
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def _markdown(
    conf: dict[str, Any],
    arms: list[str],
    results: dict[str, dict[str, dict[str, Any]]],
    rounds: dict[str, list[dict[str, Any]]],
    means: dict[str, dict[str, tuple[float, int]]],
    optimum: float | None,
    figures: list[str],
) -> list[str]:
    add: list[str] = []
    a = add.append
    pace = "asynchronous" if conf.get("asynchronous") else "synchronous"
    a(f"# Trial seed {conf.get('seed')}: cooperating robots beside the same robots alone\n")
    a(
        f"{conf.get('robots')} robots ({', '.join(conf.get('members', []))}, cycled), mode "
        f"**{conf.get('mode')}**, {conf.get('rounds')} {pace} rounds of "
        f"{conf.get('round_episodes')} episodes against {conf.get('opponents')} "
        f"({conf.get('reward_preset')} rewards); robot i seeded {conf.get('seed')} + i in both "
        "arms.\n"
    )
    a(
        "Figures: each robot's mean over the last 10% of its learning episodes (learning "
        f"continuing) and over {conf.get('greedy_episodes')} greedy episodes of its final "
        "learner (learning off); an arm's figure is the mean over its robots. This is one "
        "seed: the comparison with intervals is over seeds, in the trial's own report "
        "(`../report.md`).\n"
    )
    a("## Cooperative beside solo\n")
    a("| arm | learning actions | learning reward | greedy actions | greedy reward | robots |")
    a("| --- | --- | --- | --- | --- | --- |")
    for arm in arms:
        m = means[arm]
        a(
            f"| {arm} | {_fmt(m['tail_actions_mean'][0])} | {_fmt(m['tail_reward_mean'][0], 3)} "
            f"| {_fmt(m['greedy_actions_mean'][0])} | {_fmt(m['greedy_reward_mean'][0], 3)} "
            f"| {m['greedy_actions_mean'][1]} |"
        )
    if optimum is not None:
        a(f"| optimum | | | {optimum:.2f} | | |")
    a("")
    for arm in arms:
        a(f"## {arm}: robots\n")
        a(
            "| robot | learner | episodes | leaves | learning actions | greedy actions "
            "| greedy / optimum |"
        )
        a("| --- | --- | --- | --- | --- | --- | --- |")
        for name, row in sorted(results[arm].items()):
            g = row.get("greedy_actions_mean")
            ratio = f"{g / optimum:.3f}" if g is not None and optimum else "-"
            a(
                f"| {name} | {row.get('learner', '-')} | {row['episodes']} | "
                f"{row.get('leaves') or '-'} | {row['tail_actions_mean']:.2f} | "
                f"{'-' if g is None else f'{g:.2f}'} | {ratio} |"
            )
        a("")
        a(f"## {arm}: rounds\n")
        a("| round | status | participants | missing | stale | leaves before | leaves after |")
        a("| --- | --- | --- | --- | --- | --- | --- |")
        for line in rounds[arm]:
            lb, la = line.get("leaves_before") or {}, line.get("leaves_after") or {}
            missing = ", ".join(f"{k}: {v}" for k, v in (line.get("missing") or {}).items()) or "-"
            a(
                f"| {line['round']} | {line['status']} | {len(line.get('participants', []))} | "
                f"{missing} | {line.get('stale_rejected', 0)} | "
                f"{np.mean(list(lb.values())) if lb else float('nan'):.0f} | "
                f"{np.mean(list(la.values())) if la else float('nan'):.0f} |"
            )
        a("")
    a("## Figures\n")
    for name in figures:
        a(f"![{name}]({name})\n")
    return add


def _time_section(
    arms: list[str],
    rounds: dict[str, list[dict[str, Any]]],
    timing: dict[str, Any],
    episodes: dict[str, int],
) -> list[str]:
    """What depends on the machine: each arm's wall time and speed, every round's stages."""
    add = ["## Time\n"]
    a = add.append
    a(f"Written {datetime.now(UTC):%Y-%m-%d %H:%M} UTC, load average {os.getloadavg()[0]:.1f}.\n")
    a("| arm | wall s | episodes | episodes per second |")
    a("| --- | --- | --- | --- |")
    for arm in arms:
        wall = timing["arm_seconds"].get(arm)
        rate = timing["episodes_per_second"].get(arm)
        a(
            f"| {arm} | {'-' if wall is None else f'{wall:.1f}'} | {episodes[arm]} | "
            f"{'-' if rate is None else f'{rate:.1f}'} |"
        )
    a("")
    a("| arm | round | wait s | gather s | combine s | push s |")
    a("| --- | --- | --- | --- | --- | --- |")
    for arm in arms:
        for line in rounds[arm]:
            a(
                f"| {arm} | {line['round']} | {line.get('wait_s', 0):.1f} | "
                f"{line.get('gather_s', 0):.2f} | {line.get('combine_s', 0):.2f} | "
                f"{line.get('push_s', 0):.2f} |"
            )
    a("")
    return add


def _episode_counts(summary: dict[str, Any], arms: list[str]) -> dict[str, list[int]]:
    """The distinct episode counts of each arm's robots (one value: all learned alike)."""
    return {
        arm: sorted({r["episodes"] for r in summary["arms"][arm]["robots"].values()})
        for arm in arms
    }


def _seed_figures(out: Path, seeds: list[int], arms: list[str]) -> dict[str, dict[str, Any]]:
    """Each finished replicate's summary, by seed label (``s<seed>``)."""
    found = {}
    for seed in seeds:
        path = out / f"s{seed}" / "summary.json"
        if path.exists():
            data = json.loads(path.read_text())
            if all(arm in data.get("arms", {}) for arm in arms):
                found[f"s{seed}"] = data
    return found


def _value(summary: dict[str, Any], arm: str, key: str) -> float:
    value = summary["arms"][arm]["means"][key]["mean"]
    return float(value) if isinstance(value, int | float) else float("nan")


def over_seeds(summaries: dict[str, dict[str, Any]], arms: list[str]) -> dict[str, dict[str, Any]]:
    """Every figure over the replicates: each arm's per-seed values, mean and interval,
    and (with both arms) the paired comparison (``lab.stats.paired``)."""
    table: dict[str, dict[str, Any]] = {}
    for key, _, lower, _ in FIGURES:
        row: dict[str, Any] = {}
        for arm in arms:
            values = [_value(s, arm, key) for s in summaries.values()]
            values = [v for v in values if np.isfinite(v)]
            limit = 1.0 if "actions" in key else -math.inf
            mean, lo, hi, clipped = clipped_ci(values, limit)
            row[arm] = {"values": values, "mean": mean, "ci95": [lo, hi], "clipped": clipped}
        if "coop" in arms and "solo" in arms:
            pairs = [(_value(s, "coop", key), _value(s, "solo", key)) for s in summaries.values()]
            pairs = [(c, o) for c, o in pairs if np.isfinite(c) and np.isfinite(o)]
            row["paired"] = paired(
                [c for c, _ in pairs], [o for _, o in pairs], lower_is_better=lower
            )
        table[key] = row
    return table


def interval_text(body: dict[str, Any], digits: int) -> str:
    if not body["values"]:
        return "-"
    if len(body["values"]) == 1:
        return f"{body['mean']:.{digits}f}"
    lo, hi = body["ci95"]
    mark = "†" if body["clipped"] else ""
    return f"{body['mean']:.{digits}f} [{lo:.{digits}f}{mark}, {hi:.{digits}f}]"


def verdict_line(label: str, pair: dict[str, Any], digits: int) -> str:
    """One figure's comparison in words: the paired difference, its interval, the verdict."""
    n = pair["n"]
    if pair["verdict"] == "too few seeds":
        return (
            f"{label}: coop - solo = {pair['difference']:.{digits}f} on {n} seed; an interval "
            "needs two or more (--seeds)"
        )
    lo, hi = pair["ci95"]
    words = {
        "better": "cooperation better",
        "worse": "cooperation worse",
        "no significant difference": "no significant difference at this scale",
    }[pair["verdict"]]
    return (
        f"{label}: coop - solo = {pair['difference']:.{digits}f} [{lo:.{digits}f}, "
        f"{hi:.{digits}f}] over {n} seeds: {words}"
    )


def write_seeds(
    out: Path, conf: dict[str, Any], seeds: list[int], arms: list[str], *, seconds: float
) -> Path:
    """The report over every finished replicate: ``OUT/report.md``, ``OUT/summary.json``,
    ``OUT/seeds.csv`` and ``OUT/greedy_by_seed.png``."""
    summaries = _seed_figures(out, seeds, arms)
    table = over_seeds(summaries, arms)
    optimum = _optimum(conf)
    arm_total = _arm_seconds(summaries)
    timing = {
        "seconds": seconds,
        "arm_seconds_total": arm_total,
        "arm_seconds": {
            k: s.get("timing", {}).get("arm_seconds", {}) for k, s in summaries.items()
        },
        "episodes_per_second": {
            k: s.get("timing", {}).get("episodes_per_second", {}) for k, s in summaries.items()
        },
    }
    summary = {
        "config": conf,
        "seeds": list(summaries),
        "optimum_actions": optimum,
        "figures": table,
        "verdicts": {k: row["paired"]["verdict"] for k, row in table.items() if "paired" in row},
        "episodes_per_robot": {
            k: {
                arm: sorted({r["episodes"] for r in s["arms"][arm]["robots"].values()})
                for arm in arms
            }
            for k, s in summaries.items()
        },
        "timing": timing,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    _seeds_csv(out / "seeds.csv", summaries, arms)
    figure = _seed_plot(out, summaries, arms, optimum)
    lines = _seeds_markdown(conf, summaries, arms, table, optimum, figure)
    lines += _seeds_time(summaries, arms, seconds, arm_total)
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def _seeds_csv(path: Path, summaries: dict[str, dict[str, Any]], arms: list[str]) -> None:
    """One row per replicate and arm: its figures (means over its robots), the unit the
    comparison over seeds is made of."""
    keys = [key for key, *_ in FIGURES]
    rows = [["seed", "arm", *keys]]
    for name, data in summaries.items():
        for arm in arms:
            rows.append([name, arm, *(repr(_value(data, arm, key)) for key in keys)])
    path.write_text("".join(",".join(row) + "\n" for row in rows))


def _seeds_markdown(
    conf: dict[str, Any],
    summaries: dict[str, dict[str, Any]],
    arms: list[str],
    table: dict[str, dict[str, Any]],
    optimum: float | None,
    figure: str | None,
) -> list[str]:
    add: list[str] = []
    a = add.append
    pace = "asynchronous" if conf.get("asynchronous") else "synchronous"
    a("# Trial: cooperating robots beside the same robots alone\n")
    a(
        f"{conf.get('robots')} robots ({', '.join(conf.get('members', []))}, cycled), mode "
        f"**{conf.get('mode')}**, {conf.get('rounds')} {pace} rounds of "
        f"{conf.get('round_episodes')} episodes against {conf.get('opponents')} "
        f"({conf.get('reward_preset')} rewards); {len(summaries)} seeds "
        f"({', '.join(summaries)}): robot i of seed s is seeded s + i, in the cooperative "
        "arm and in its solo control alike.\n"
    )
    a("## Answer\n")
    if "paired" in table["greedy_actions_mean"]:
        for key, label, _, digits in FIGURES:
            a("- " + verdict_line(label, table[key]["paired"], digits) + ".")
        a("")
    else:
        a("Only the cooperative arm ran (no control): nothing to compare.\n")
    a(
        "The unit is the seed: each seed's figure for an arm is the mean over its robots, "
        "and coop - solo is paired by seed, with a 95% Student-t interval over seeds; "
        "the verdict is 'better' or 'worse' when that interval excludes 0. No interval "
        "is taken over the robots of one arm: after a CLASS round they share one tree. "
        "An arm's interval for actions that ran below 1 (fewer actions than an episode "
        "can have) is clipped at 1 and marked †.\n"
    )
    a("## Over seeds\n")
    a("| figure | coop | solo | coop - solo | coop / solo | verdict |")
    a("| --- | --- | --- | --- | --- | --- |")
    for key, label, _, digits in FIGURES:
        row = table[key]
        coop = interval_text(row["coop"], digits) if "coop" in row else "-"
        solo = interval_text(row["solo"], digits) if "solo" in row else "-"
        pair = row.get("paired")
        diff = ratio = verdict = "-"
        if pair is not None and pair["n"]:
            lo, hi = pair["ci95"]
            diff = f"{pair['difference']:.{digits}f}" + (
                f" [{lo:.{digits}f}, {hi:.{digits}f}]" if pair["n"] > 1 else ""
            )
            if "ratio" in pair:
                rl, rh = pair["ratio_ci95"]
                ratio = f"{pair['ratio']:.3f}" + (f" [{rl:.3f}, {rh:.3f}]" if pair["n"] > 1 else "")
            verdict = pair["verdict"]
        a(f"| {label} | {coop} | {solo} | {diff} | {ratio} | {verdict} |")
    if optimum is not None:
        a(f"| optimum (greedy actions) | {optimum:.2f} | {optimum:.2f} | | | |")
    a("")
    a("## Seed by seed\n")
    header = "| seed |" + "".join(
        f" {arm} greedy actions | {arm} learning actions |" for arm in arms
    )
    a(header + " episodes per robot |")
    a("| --- |" + " --- | --- |" * len(arms) + " --- |")
    for label, s in summaries.items():
        cells = "".join(
            f" {_fmt(_value(s, arm, 'greedy_actions_mean'))} |"
            f" {_fmt(_value(s, arm, 'tail_actions_mean'))} |"
            for arm in arms
        )
        counts = sorted({r["episodes"] for arm in arms for r in s["arms"][arm]["robots"].values()})
        a(f"| [{label}]({label}/report.md) |{cells} {', '.join(map(str, counts))} |")
    a("")
    if figure is not None:
        a(f"![{figure}]({figure})\n")
    return add


def _arm_seconds(summaries: dict[str, dict[str, Any]]) -> float:
    """The arms' wall times of every replicate, summed (each timed when it ran)."""
    return sum(
        float(v)
        for s in summaries.values()
        for v in s.get("timing", {}).get("arm_seconds", {}).values()
    )


def _seeds_time(
    summaries: dict[str, dict[str, Any]], arms: list[str], seconds: float, total: float
) -> list[str]:
    add = ["## Time\n"]
    a = add.append
    # A rerun that keeps finished replicates takes seconds: the arms' own times, taken
    # when each ran, say what the replicates cost.
    a(
        f"Written {datetime.now(UTC):%Y-%m-%d %H:%M} UTC, load average "
        f"{os.getloadavg()[0]:.1f}; this run of the trial took {seconds:.0f} s; the arms of its "
        f"{len(summaries)} replicates took {total:.0f} s, each timed when it ran (a rerun "
        "keeps the replicates finished before).\n"
    )
    a("| seed | arm | wall s | episodes per second |")
    a("| --- | --- | --- | --- |")
    for label, s in summaries.items():
        timing = s.get("timing", {})
        for arm in arms:
            wall = timing.get("arm_seconds", {}).get(arm)
            rate = timing.get("episodes_per_second", {}).get(arm)
            a(
                f"| {label} | {arm} | {'-' if wall is None else f'{wall:.1f}'} | "
                f"{'-' if rate is None else f'{rate:.1f}'} |"
            )
    a("")
    return add


def _seed_plot(
    out: Path, summaries: dict[str, dict[str, Any]], arms: list[str], optimum: float | None
) -> str | None:
    if not summaries:
        return None
    import matplotlib.pyplot as plt

    from lab.plots import legend_or_note

    fig, ax = plt.subplots(figsize=(8, 4))
    labels = list(summaries)
    xs = np.arange(len(labels))
    for arm, marker in zip(arms, ("o", "s"), strict=False):
        values = [_value(summaries[k], arm, "greedy_actions_mean") for k in labels]
        ax.plot(xs, values, marker=marker, ls="", label=arm)
    if "coop" in arms and "solo" in arms:
        for x, k in zip(xs, labels, strict=True):
            pair = [_value(summaries[k], a, "greedy_actions_mean") for a in ("coop", "solo")]
            ax.plot([x, x], pair, color="grey", lw=0.8)
    if optimum is not None:
        ax.axhline(optimum, color="black", ls=":", lw=1, label=f"optimum {optimum:.2f}")
    ax.set_xticks(xs, labels)
    ax.set_yscale("log")
    ax.set_xlabel("seed")
    ax.set_ylabel("greedy actions per episode (mean over robots)")
    ax.set_title("Each seed's cooperative arm beside its solo control")
    legend_or_note(ax)
    fig.tight_layout()
    fig.savefig(out / "greedy_by_seed.png", dpi=110)
    plt.close(fig)
    return "greedy_by_seed.png"


def terminal_summary(out: Path) -> str:
    """A few lines of the trial's ``summary.json`` (over seeds) for the terminal."""
    data = json.loads((out / "summary.json").read_text())
    table = data["figures"]
    lines = []
    n = len(data["seeds"])
    for arm in ("coop", "solo"):
        g = table["greedy_actions_mean"].get(arm)
        t = table["tail_actions_mean"].get(arm)
        if g is None or t is None:
            continue
        greedy, learning = interval_text(g, 2), interval_text(t, 2)
        lines.append(
            f"  {arm}: greedy actions {greedy}, learning actions {learning} "
            f"({n} seed{'s' if n != 1 else ''})"
        )
    for key, label, _, digits in FIGURES[::2]:
        pair = table[key].get("paired")
        if pair is not None and pair["n"]:
            lines.append("  " + verdict_line(label, pair, digits))
    if data.get("optimum_actions"):
        lines.append(f"  optimum: {data['optimum_actions']:.4f} actions")
    return "\n".join(lines)
