"""The report of a ``swarmtree trial``: cooperating robots beside the same robots alone.

It reads only files: each arm's ``rounds.jsonl`` and each robot's state folder
(``episodes.csv``, ``robot.ckpt``), evaluates every robot's final learner
greedily (learning off, on evaluation streams of its own) beside the exact
optimum, and writes ``report.md``, ``summary.json`` and the figures
(``learning_curves.png``, ``leaves_per_round.png``, ``greedy.png``).

The comparison: for every robot, the mean actions and reward over the last
``tail`` fraction of its learning episodes and over its greedy episodes, the
arm's mean over robots with a 95% Student-t interval, and cooperative minus
solo.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.loop import greedy_episode
from lab import optima
from lab.runner import phase_summary
from lab.stats import mean_ci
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
            mean, lo, hi = mean_ci(log[key][-tail:]) if tail else (float("nan"),) * 3
            row[f"tail_{key}_mean"], row[f"tail_{key}_ci95"] = mean, [lo, hi]
        row["leaves"] = log["size"][-1] if log["size"] else None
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


def _arm_stats(robots: dict[str, dict[str, Any]], key: str) -> tuple[float, float, float, int]:
    values = [r[key] for r in robots.values() if isinstance(r.get(key), int | float)]
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return float("nan"), float("nan"), float("nan"), 0
    mean, lo, hi = mean_ci(values)
    return mean, lo, hi, len(values)


def _fmt(stats: tuple[float, float, float, int], digits: int = 2) -> str:
    mean, lo, hi, n = stats
    if not n or not np.isfinite(mean):
        return "-"
    if n == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {(hi - lo) / 2:.{digits}f}"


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


def write(
    out: Path,
    conf: dict[str, Any],
    arms: list[str],
    *,
    greedy_episodes: int = 1000,
    seconds: float | None = None,
) -> Path:
    """Evaluate every robot, write ``report.md``, ``summary.json`` and the figures."""
    results = {arm: evaluate(out / arm, greedy_episodes) for arm in arms}
    rounds = {arm: _rounds(out / arm) for arm in arms}
    logs = {
        arm: {
            d.name: _episodes(d / "episodes.csv") for d in sorted((out / arm / "robots").glob("*"))
        }
        for arm in arms
    }
    opponents = str(conf.get("opponents", "offender"))
    best = optima.football_optimum((opponents, opponents)) if opponents != "intelligent" else None
    optimum = float(best["expected_actions"]) if best else None
    figures = _figures(out, arms, logs, rounds, results, optimum)
    keys_ = ("tail_actions_mean", "tail_reward_mean", "greedy_actions_mean", "greedy_reward_mean")
    arm_stats = {arm: {k: _arm_stats(results[arm], k) for k in keys_} for arm in arms}
    summary = {
        "config": conf,
        "seconds": seconds,
        "optimum_actions": optimum,
        "arms": {
            arm: {
                "robots": results[arm],
                "rounds": rounds[arm],
                "means": {
                    k: {"mean": s[0], "ci95": [s[1], s[2]], "n": s[3]}
                    for k, s in arm_stats[arm].items()
                },
            }
            for arm in arms
        },
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    lines = _markdown(conf, arms, results, rounds, arm_stats, optimum, figures, seconds)
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def _markdown(
    conf: dict[str, Any],
    arms: list[str],
    results: dict[str, dict[str, dict[str, Any]]],
    rounds: dict[str, list[dict[str, Any]]],
    arm_stats: dict[str, dict[str, tuple[float, float, float, int]]],
    optimum: float | None,
    figures: list[str],
    seconds: float | None,
) -> list[str]:
    add: list[str] = []
    a = add.append
    a("# Trial: cooperating robots beside the same robots alone\n")
    a(
        f"{conf.get('robots')} robots ({', '.join(conf.get('members', []))}, cycled), mode "
        f"**{conf.get('mode')}**, {conf.get('rounds')} rounds of {conf.get('round_episodes')} "
        f"episodes against {conf.get('opponents')} ({conf.get('reward_preset')} rewards); robot i "
        f"seeded {conf.get('seed')} + i in both arms"
        + (f"; {seconds:.0f} s in all." if seconds is not None else ".")
        + "\n"
    )
    a(
        "Figures: each robot's mean over the last 10% of its learning episodes (learning "
        "continuing) and over "
        f"{conf.get('greedy_episodes')} greedy episodes of its final learner (learning off); "
        "arms: mean over robots ± 95% Student-t half-width.\n"
    )
    a("## Cooperative beside solo\n")
    a("| arm | learning actions | learning reward | greedy actions | greedy reward |")
    a("| --- | --- | --- | --- | --- |")
    for arm in arms:
        s = arm_stats[arm]
        a(
            f"| {arm} | {_fmt(s['tail_actions_mean'])} | {_fmt(s['tail_reward_mean'], 3)} | "
            f"{_fmt(s['greedy_actions_mean'])} | {_fmt(s['greedy_reward_mean'], 3)} |"
        )
    if optimum is not None:
        a(f"| optimum | | | {optimum:.2f} | |")
    a("")
    if "coop" in arms and "solo" in arms:
        verdicts = []
        for key, label in (
            ("greedy_actions_mean", "greedy actions"),
            ("tail_actions_mean", "learning actions"),
        ):
            co, so = arm_stats["coop"][key], arm_stats["solo"][key]
            if co[3] and so[3]:
                disjoint = co[2] < so[1] or so[2] < co[1]
                winner = "coop" if co[0] < so[0] else "solo"
                verdicts.append(
                    f"{label}: coop {co[0]:.2f} vs solo {so[0]:.2f} ({winner} lower; the intervals "
                    + ("do not overlap" if disjoint else "overlap: no significant difference")
                    + ")"
                )
        a("Reading: " + "; ".join(verdicts) + ".\n")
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
        a(
            "| round | status | participants | missing | stale | leaves before | leaves after "
            "| wait s | gather s | combine s | push s |"
        )
        a("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for line in rounds[arm]:
            lb, la = line.get("leaves_before") or {}, line.get("leaves_after") or {}
            missing = ", ".join(f"{k}: {v}" for k, v in (line.get("missing") or {}).items()) or "-"
            a(
                f"| {line['round']} | {line['status']} | {len(line.get('participants', []))} | "
                f"{missing} | {line.get('stale_rejected', 0)} | "
                f"{np.mean(list(lb.values())) if lb else float('nan'):.0f} | "
                f"{np.mean(list(la.values())) if la else float('nan'):.0f} | "
                f"{line.get('wait_s', 0):.1f} | {line.get('gather_s', 0):.2f} | "
                f"{line.get('combine_s', 0):.2f} | {line.get('push_s', 0):.2f} |"
            )
        a("")
    a("## Figures\n")
    for name in figures:
        a(f"![{name}]({name})\n")
    return add


def terminal_summary(out: Path) -> str:
    """A few lines of ``summary.json`` for the terminal."""
    data = json.loads((out / "summary.json").read_text())
    lines = []
    for arm, body in data["arms"].items():
        g = body["means"]["greedy_actions_mean"]
        t = body["means"]["tail_actions_mean"]
        lines.append(
            f"  {arm}: greedy actions {g['mean']:.2f} [{g['ci95'][0]:.2f}, {g['ci95'][1]:.2f}], "
            f"learning actions {t['mean']:.2f} [{t['ci95'][0]:.2f}, {t['ci95'][1]:.2f}] "
            f"({g['n']} robots)"
        )
    if data.get("optimum_actions"):
        lines.append(f"  optimum: {data['optimum_actions']:.4f} actions")
    return "\n".join(lines)
