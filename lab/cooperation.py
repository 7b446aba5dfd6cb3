"""Do cooperating robots learn faster or better than the same robots alone?

The thesis's claim (ch. 5) run on the service: one ``swarmtree trial --seeds N``
for every cell (opponents x mode x composition), each seed a cooperative arm and
its solo control, and one report over the cells.  A cell's trial runs as its own
process (its command line from ``broker.launch``) into ``OUT/<cell>``; a rerun
keeps the seeds it finished before.

The statistics are the trial's own (``lab.trial_report.over_seeds``): per seed
and arm a figure is the mean over the robots; over seeds, each arm's mean with a
95% Student-t interval, and the paired difference cooperative minus solo (per
seed) with its interval and verdict.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from broker import launch
from lab import trial_report
from swarmtree.errors import ConfigError
from swarmtree.progress import Progress


@dataclass(frozen=True)
class Cell:
    """One kind of trial: who learns, against whom, combined how."""

    label: str
    opponents: str
    mode: str
    members: tuple[str, ...]
    reward_preset: str = "ch4"
    extra: tuple[str, ...] = ()
    """Further flags of ``swarmtree trial`` for this cell."""


CH5 = ("--robot-args", "--epsilon 0.1")
"""The thesis's ch. 5 exploration rate.  Its thresholds (the committed chapter-5
reproduction's better ones, docs/results/chapter5) go with the members: the ch5 step
penalty is a hundredth of ch4's, and the default thresholds are ch4's."""
SANDS5, SMGR5, VAR5 = "sands:0.000388", "smgr:0.0277", "var:0.000722"

CELLS: tuple[Cell, ...] = (
    Cell("offender-class-hetero", "offender", "class", ("sands", "smgr", "var", "sands")),
    Cell("offender-class-homo", "offender", "class", ("sands",)),
    Cell("offender-wss-sarsa", "offender", "wss", ("sarsa",)),
    Cell(
        "intelligent-class-hetero",
        "intelligent",
        "class",
        (SANDS5, SMGR5, VAR5, SANDS5),
        "ch5",
        CH5,
    ),
    Cell("intelligent-class-homo", "intelligent", "class", (SANDS5,), "ch5", CH5),
    Cell("intelligent-wss-sarsa", "intelligent", "wss", ("sarsa",), "ch5", CH5),
)
"""The study's cells: CLASS over heterogeneous and homogeneous U-Tree robots and
weighted strategy sharing over SARSA robots, against offenders (ch4 rewards) and
the intelligent opponent (ch5 rewards)."""

FIGURES = (
    ("greedy_actions_mean", "greedy actions", "lower"),
    ("greedy_reward_mean", "greedy reward", "higher"),
    ("tail_actions_mean", "learning actions", "lower"),
    ("tail_reward_mean", "learning reward", "higher"),
)


@dataclass(frozen=True)
class StudyPlan:
    """What the study runs."""

    out: Path
    seeds: int = 3
    robots: int = 4
    rounds: int = 10
    round_episodes: int = 1000
    greedy_episodes: int = 1000
    cells: tuple[str, ...] = tuple(c.label for c in CELLS)
    asynchronous: bool = False
    """Run the trials with asynchronous rounds (``swarmtree trial --async``)."""

    def __post_init__(self) -> None:
        known = {c.label for c in CELLS}
        bad = [c for c in self.cells if c not in known]
        if bad:
            raise ConfigError(f"unknown cells {', '.join(bad)}; valid: {', '.join(known)}")
        for name in ("seeds", "robots", "rounds", "round_episodes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1")


def trial_args(plan: StudyPlan, cell: Cell) -> list[str]:
    """The ``swarmtree trial`` command line of one cell: every seed of it."""
    return [
        "trial",
        "--robots", str(plan.robots),
        "--members", ",".join(cell.members),
        "--mode", cell.mode,
        "--rounds", str(plan.rounds),
        "--round-episodes", str(plan.round_episodes),
        "--opponents", cell.opponents,
        "--reward-preset", cell.reward_preset,
        "--seed", "0",
        "--seeds", str(plan.seeds),
        "--name", cell.label,
        "--greedy-episodes", str(plan.greedy_episodes),
        "--no-progress",
        "--out", str(plan.out / cell.label),
        *(["--async"] if plan.asynchronous else []),
        *cell.extra,
    ]  # fmt: skip


def run(plan: StudyPlan) -> Path:
    """Every cell (each one ``swarmtree trial`` over every seed, which keeps the seeds it
    finished in an earlier run), one after the other, then the report."""
    cells = [c for c in CELLS if c.label in plan.cells]
    plan.out.mkdir(parents=True, exist_ok=True)
    (plan.out / "plan.json").write_text(
        json.dumps(
            {k: str(v) if isinstance(v, Path) else v for k, v in plan.__dict__.items()}, indent=2
        )
        + "\n"
    )
    with Progress(len(cells), "cells", "cells") as bar:
        for k, cell in enumerate(cells):
            folder = plan.out / cell.label
            folder.mkdir(parents=True, exist_ok=True)
            with (folder / "trial.log").open("a") as log:
                args = launch.command(*trial_args(plan, cell))
                done = subprocess.run(args, stdout=log, stderr=subprocess.STDOUT, check=False)
            if done.returncode != 0:
                print(
                    f"  {cell.label}: exit {done.returncode} (see {folder}/trial.log)",
                    file=sys.stderr,
                )
            bar.update(k + 1)
    return write_report(plan)


def write_report(plan: StudyPlan) -> Path:
    """``OUT/report.md`` and ``OUT/summary.json`` over every cell's trial (its figures over
    seeds, as ``swarmtree trial`` reports them: ``lab.trial_report.over_seeds``)."""
    rows: dict[str, Any] = {}
    lines = ["# Cooperating robots beside the same robots alone, on the service\n"]
    a = lines.append
    pace = "asynchronous" if plan.asynchronous else "synchronous"
    a(
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `swarmtree reproduce cooperation "
        f"--out {plan.out} --seeds {plan.seeds} --robots {plan.robots} --rounds {plan.rounds} "
        f"--round-episodes {plan.round_episodes} --greedy-episodes {plan.greedy_episodes}"
        + (" --async" if plan.asynchronous else "")
        + ("" if len(plan.cells) == len(CELLS) else f" --cells {','.join(plan.cells)}")
        + "`.\n"
    )
    a(
        f"Each cell is one `swarmtree trial --seeds {plan.seeds}`: per seed, {plan.robots} "
        f"robot processes on one broker, {plan.rounds} {pace} rounds of "
        f"{plan.round_episodes} episodes, then the same robots, seeds and episodes alone (the "
        "solo control: rounds that only gather). Robot i of seed s is seeded s + i in both "
        "arms (seeds 0, 1000, 2000, ...). A seed's figure for an arm is the mean over its "
        f"robots: the last 10% of each robot's learning episodes (learning continuing), and "
        f"{plan.greedy_episodes} greedy episodes of its final learner (learning off). Over "
        "seeds: mean [95% Student-t interval; for actions clipped at 1, marked †]; coop - solo "
        "is paired by seed, and the verdict says whether its interval excludes 0.\n"
    )
    for cell in [c for c in CELLS if c.label in plan.cells]:
        path = plan.out / cell.label / "summary.json"
        a(f"## {cell.label}\n")
        summary = json.loads(path.read_text()) if path.exists() else None
        seeds = len(summary["seeds"]) if summary else 0
        a(
            f"{cell.mode} over robots {', '.join(cell.members)} (cycled) against {cell.opponents} "
            f"({cell.reward_preset} rewards); {seeds} of {plan.seeds} seeds finished.\n"
        )
        if not summary:
            continue
        a("| figure | coop | solo | coop - solo | coop / solo | verdict |")
        a("| --- | --- | --- | --- | --- | --- |")
        cell_rows = {}
        for key, label, _, digits in trial_report.FIGURES:
            row = summary["figures"][key]
            pair = row["paired"]
            diff = ratio = "-"
            if pair["n"]:
                lo, hi = pair["ci95"]
                diff = f"{pair['difference']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"
            if "ratio" in pair:
                rl, rh = pair["ratio_ci95"]
                ratio = f"{pair['ratio']:.3f} [{rl:.3f}, {rh:.3f}]"
            coop = trial_report.interval_text(row["coop"], digits)
            solo = trial_report.interval_text(row["solo"], digits)
            a(f"| {label} | {coop} | {solo} | {diff} | {ratio} | {pair['verdict']} |")
            cell_rows[key] = {
                "coop": row["coop"]["values"],
                "solo": row["solo"]["values"],
                "paired": pair,
                "verdict": pair["verdict"],
            }
        rows[cell.label] = cell_rows
        a("")
    a("Each cell's trial report (every seed, robot and round, the plots) is in its folder.\n")
    report = plan.out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    (plan.out / "summary.json").write_text(json.dumps(rows, indent=2) + "\n")
    return report
