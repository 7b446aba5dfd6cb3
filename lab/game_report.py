"""The report of a hosted team game (``swarmtree trial --game``): arms side by side.

It reads only files: each arm's ``game/episodes.csv`` and ``game/game.json``
(the host's) and its coordinators' ``rounds.jsonl``, and writes
``report.md``, ``summary.json`` and ``score_per_round.png``.

The figures per arm: the share of episodes won by each team (a goal counted
for it) in every block of ``round_episodes`` episodes (the "score ratio per
round"), over the last block with a 95% Student-t interval over its episodes,
and over the whole game; mean steps per episode; passes per episode by team;
goals by player; moves missed and seconds held; the rounds.  An arm with a
coordinator plays a round more than ``rounds * round_episodes`` (its last round
needs it); only the first ``rounds * round_episodes`` episodes are counted,
except in the host's totals (passes and missed moves by player), which cover
its whole game.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from lab.stats import mean_ci

TEAMS = ("blue", "red")


def _rows(path: Path) -> list[dict[str, str]]:
    try:
        with path.open() as stream:
            return list(csv.DictReader(stream))
    except OSError:
        return []


def _json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _jsonl(path: Path) -> list[dict[str, Any]]:
    try:
        lines = path.read_text().splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out


def arm_summary(folder: Path, block: int, episodes: int | None = None) -> dict[str, Any]:
    """The figures of one arm's first ``episodes`` episodes (all by default)."""
    rows = _rows(folder / "game" / "episodes.csv")[:episodes]
    game = _json(folder / "game" / "game.json")
    n = len(rows)
    goals = [r["goal"] for r in rows]
    out: dict[str, Any] = {"episodes": n}
    if not n:
        return out
    steps = np.array([float(r["steps"]) for r in rows])
    out["mean_steps"] = float(steps.mean())
    blocks = max(1, -(-n // block))
    for team in TEAMS:
        won = np.array([g == team for g in goals], dtype=float)
        out[f"{team}_share"] = float(won.mean())
        out[f"{team}_per_round"] = [
            float(won[i * block : (i + 1) * block].mean()) for i in range(blocks)
        ]
        last = won[-block:]
        mean, lo, hi = mean_ci(list(last))
        out[f"{team}_last"] = {"mean": mean, "ci95": [lo, hi], "episodes": int(last.size)}
        out[f"passes_{team}_per_episode"] = float(
            np.mean([float(r[f"passes_{team}"]) for r in rows])
        )
    out["no_goal_share"] = float(np.mean([g == "" for g in goals]))
    out["missed"] = int(sum(int(r["missed"]) for r in rows))
    out["held_s"] = float(sum(float(r["held_s"]) for r in rows))
    scorers: dict[str, int] = {}
    for r in rows:
        if r["scorer"]:
            scorers[r["scorer"]] = scorers.get(r["scorer"], 0) + 1
    out["scorers"] = scorers
    for name in ("passes", "missed", "joined", "holds", "conflicts", "refused"):
        if name in game:
            out[f"host_{name}"] = game[name]
    out["seconds"] = game.get("seconds")
    out["steps"] = game.get("steps")
    rounds = {}
    for coordinator in sorted(folder.glob("coordinator-*")):
        lines = _jsonl(coordinator / "rounds.jsonl")
        rounds[coordinator.name.removeprefix("coordinator-")] = {
            "rounds": len(lines),
            "merged": sum(1 for r in lines if r.get("status") == "merged"),
            "participants": [r.get("participants", []) for r in lines],
            "leaves_after": [r.get("leaves_after", {}) for r in lines],
        }
    out["rounds"] = rounds
    robots = {}
    for robot in sorted((folder / "robots").glob("*")):
        log = _rows(robot / "episodes.csv")
        if log:
            robots[robot.name] = {"episodes": len(log), "size": int(log[-1]["size"])}
    out["robots"] = robots
    return out


def _figure(out: Path, arms: dict[str, dict[str, Any]], block: int) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for arm, summary in arms.items():
        for team, style in (("blue", "-"), ("red", "--")):
            values = summary.get(f"{team}_per_round")
            if values:
                x = np.arange(1, len(values) + 1)
                ax.plot(x, values, style, marker="o", label=f"{arm}: {team} wins")
                ax.set_xticks(x)
    ax.set_xlabel(f"round (blocks of {block} episodes)")
    ax.set_ylabel("share of episodes won")
    ax.set_ylim(0, 1)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    name = "score_per_round.png"
    fig.savefig(out / name, dpi=120)
    plt.close(fig)
    return name


def _pct(value: Any) -> str:
    return "n/a" if value is None else f"{100 * float(value):.1f}%"


def write(out: Path, conf: dict[str, Any], arms: list[str], seconds: float) -> Path:
    """Write the report of the trial in ``out``; its path."""
    block = int(conf.get("round_episodes", 100))
    episodes = block * int(conf.get("rounds", 1))
    summaries = {arm: arm_summary(out / arm, block, episodes) for arm in arms}
    summary = {"conf": conf, "seconds": seconds, "arms": summaries}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    figure = _figure(out, summaries, block)
    (out / "report.md").write_text(_markdown(conf, summaries, figure, seconds))
    return out / "report.md"


def _markdown(
    conf: dict[str, Any], arms: dict[str, dict[str, Any]], figure: str, seconds: float
) -> str:
    size = conf.get("team_size", [2, 2])
    lines = [
        f"# Hosted football {size[0]}v{size[1]}: cooperating, independent and scripted blue teams",
        "",
        f"Red: {conf.get('red')} (red mode {conf.get('red_mode')}); blue mode in the coop arm: "
        f"{conf.get('mode')}; {conf.get('rounds')} rounds of {conf.get('round_episodes')} "
        f"episodes; rewards {conf.get('reward_preset')}; field {conf.get('field_size')}; "
        f"at most {conf.get('max_cycles')} steps an episode; host seed {conf.get('seed')}, "
        f"robot i seed {conf.get('seed')} + i; members {conf.get('members') or 'default'}. "
        "Every arm is its own hosted game with the same seeds and episodes "
        + ("(asynchronous rounds)." if conf.get("asynchronous") else "(synchronous rounds)."),
        "",
        "## Outcome",
        "",
        "| arm | episodes | blue wins | red wins | no goal | blue wins, last round (95% CI) "
        "| mean steps | blue passes/ep | red passes/ep | missed moves |",
        "| --- | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |",
    ]
    for arm, s in arms.items():
        if not s.get("episodes"):
            lines.append(f"| {arm} | 0 | | | | | | | | |")
            continue
        last = s["blue_last"]
        lines.append(
            f"| {arm} | {s['episodes']} | {_pct(s['blue_share'])} | {_pct(s['red_share'])} | "
            f"{_pct(s['no_goal_share'])} | {_pct(last['mean'])} "
            f"[{_pct(last['ci95'][0])}, {_pct(last['ci95'][1])}] | {s['mean_steps']:.1f} | "
            f"{s['passes_blue_per_episode']:.2f} | {s['passes_red_per_episode']:.2f} | "
            f"{s['missed']} |"
        )
    lines += ["", "## Score ratio per round (share of episodes won)", ""]
    n_rounds = max((len(s.get("blue_per_round", [])) for s in arms.values()), default=0)
    lines.append("| arm | team | " + " | ".join(str(i + 1) for i in range(n_rounds)) + " |")
    lines.append("| --- | --- | " + " | ".join("---:" for _ in range(n_rounds)) + " |")
    for arm, s in arms.items():
        for team in TEAMS:
            values = s.get(f"{team}_per_round", [])
            lines.append(f"| {arm} | {team} | " + " | ".join(_pct(v) for v in values) + " |")
    lines += ["", f"![score per round]({figure})", "", "## Goals and passes by player", ""]
    lines.append(
        "| arm | goals by scorer | passes by player (whole game) | missed moves by player "
        "(whole game) |"
    )
    lines.append("| --- | --- | --- | --- |")
    for arm, s in arms.items():
        lines.append(
            f"| {arm} | {_dict(s.get('scorers'))} | {_dict(s.get('host_passes'))} | "
            f"{_dict(s.get('host_missed'))} |"
        )
    lines += ["", "## Learners", ""]
    for arm, s in arms.items():
        sizes = ", ".join(
            f"{r} {v['size']:,} after {v['episodes']} episodes"
            for r, v in s.get("robots", {}).items()
        )
        lines.append(f"- {arm}: {sizes or 'no learning robot'}")
    lines += [
        "",
        "Size: leaves of a U-Tree, states of a SARSA table (`size` of the robot's last "
        "`episodes.csv` row; a robot's episodes can exceed the host's when it missed ends).",
        "",
        "## Rounds",
        "",
    ]
    for arm, s in arms.items():
        for team, r in s.get("rounds", {}).items():
            lines.append(
                f"- {arm}, {team}: {r['rounds']} rounds, {r['merged']} merged; participants "
                f"{r['participants'][-1] if r['participants'] else []}; leaves after the last "
                f"{r['leaves_after'][-1] if r['leaves_after'] else {}}"
            )
    lines += [
        "",
        "A goal counts for the team whose target it is (an own goal counts for the other "
        "team); the scorer column names the player who carried the ball in.  Missed moves "
        "were played as Pick by the host.",
        "",
        "## Time",
        "",
        f"The whole game trial took {seconds / 60:.1f} min.  Held seconds are the time a "
        "game waited for robots in a round (and, in lockstep, for slow moves).",
        "",
        "| arm | seconds | held s |",
        "| --- | ---: | ---: |",
    ]
    for arm, s in arms.items():
        wall = s.get("seconds")
        lines.append(
            f"| {arm} | {'-' if wall is None else f'{float(wall):.1f}'} | "
            f"{float(s.get('held_s', 0.0)):.1f} |"
        )
    lines.append("")
    return "\n".join(lines)


def _dict(value: Any) -> str:
    if not value:
        return "none"
    return ", ".join(f"{k} {v}" for k, v in sorted(value.items()))


def terminal_summary(out: Path) -> str:
    """A few lines for the terminal."""
    data = _json(out / "summary.json")
    lines = ["arm        episodes  blue wins  red wins  last round blue"]
    for arm, s in data.get("arms", {}).items():
        if not s.get("episodes"):
            lines.append(f"{arm:<10} 0")
            continue
        lines.append(
            f"{arm:<10} {s['episodes']:>8}  {_pct(s['blue_share']):>9}  {_pct(s['red_share']):>8}"
            f"  {_pct(s['blue_last']['mean']):>15}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m lab.game_report OUT``: rewrite a game trial's report from its files."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m lab.game_report TRIAL_FOLDER", file=sys.stderr)
        return 2
    out = Path(args[0])
    summary = _json(out / "summary.json")
    if not summary.get("conf"):
        print(f"{out}: no summary.json of a game trial", file=sys.stderr)
        return 1
    arms = [a for a in summary["conf"].get("arms", summary.get("arms", {})) if (out / a).is_dir()]
    print(write(out, summary["conf"], arms, float(summary.get("seconds", 0.0))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["arm_summary", "main", "terminal_summary", "write"]
