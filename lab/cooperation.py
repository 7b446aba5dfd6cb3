"""Do cooperating robots learn faster or better than the same robots alone?

The thesis's claim (ch. 5) run on the service: ``swarmtree trial`` for every
cell (opponents x mode x composition) and seed, each trial with its solo
control, and one report over them.  A trial runs as its own ``swarmtree
trial`` process (its command line from ``broker.launch``), into
``OUT/<cell>/s<seed>``; a rerun skips trials whose folder holds a finished
``summary.json``.

Per trial and arm, a figure is the mean over the trial's robots; over seeds,
the report gives each arm's mean with a 95% Student-t interval, and the
paired difference cooperative minus solo (per seed) with its interval.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from broker import launch
from lab.stats import mean_ci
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

    def __post_init__(self) -> None:
        known = {c.label for c in CELLS}
        bad = [c for c in self.cells if c not in known]
        if bad:
            raise ConfigError(f"unknown cells {', '.join(bad)}; valid: {', '.join(known)}")
        for name in ("seeds", "robots", "rounds", "round_episodes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1")


def trial_args(plan: StudyPlan, cell: Cell, seed: int) -> list[str]:
    """The ``swarmtree trial`` command line of one trial."""
    return [
        "trial",
        "--robots", str(plan.robots),
        "--members", ",".join(cell.members),
        "--mode", cell.mode,
        "--rounds", str(plan.rounds),
        "--round-episodes", str(plan.round_episodes),
        "--opponents", cell.opponents,
        "--reward-preset", cell.reward_preset,
        "--seed", str(1000 * seed),
        "--name", f"{cell.label}-s{seed}",
        "--greedy-episodes", str(plan.greedy_episodes),
        "--no-progress",
        "--out", str(plan.out / cell.label / f"s{seed}"),
        *cell.extra,
    ]  # fmt: skip


def run(plan: StudyPlan) -> Path:
    """Every trial not yet finished, one after the other, then the report."""
    cells = [c for c in CELLS if c.label in plan.cells]
    todo = [(c, s) for s in range(plan.seeds) for c in cells]  # every cell before more seeds
    plan.out.mkdir(parents=True, exist_ok=True)
    (plan.out / "plan.json").write_text(
        json.dumps(
            {k: str(v) if isinstance(v, Path) else v for k, v in plan.__dict__.items()}, indent=2
        )
        + "\n"
    )
    with Progress(len(todo), "trials", "trials") as bar:
        for k, (cell, seed) in enumerate(todo):
            folder = plan.out / cell.label / f"s{seed}"
            if not (folder / "summary.json").exists():
                args = launch.command(*trial_args(plan, cell, seed))
                folder.mkdir(parents=True, exist_ok=True)
                with (folder / "trial.log").open("w") as log:
                    done = subprocess.run(args, stdout=log, stderr=subprocess.STDOUT, check=False)
                if done.returncode != 0:
                    print(
                        f"  {cell.label} s{seed}: exit {done.returncode} (see {folder}/trial.log)",
                        file=sys.stderr,
                    )
            bar.update(k + 1)
    return write_report(plan)


def _arm_value(summary: dict[str, Any], arm: str, key: str) -> float | None:
    body = summary.get("arms", {}).get(arm)
    if not body:
        return None
    value = body["means"].get(key, {}).get("mean")
    return float(value) if isinstance(value, int | float) and value == value else None


def _ci(values: Sequence[float], digits: int) -> str:
    if not values:
        return "-"
    mean, lo, hi = mean_ci(values)
    if len(values) == 1:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def write_report(plan: StudyPlan) -> Path:
    """``OUT/report.md`` and ``OUT/summary.json`` over every finished trial."""
    rows: dict[str, Any] = {}
    lines = ["# Cooperating robots beside the same robots alone, on the service\n"]
    a = lines.append
    a(
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC by `swarmtree reproduce cooperation "
        f"--out {plan.out} --seeds {plan.seeds} --robots {plan.robots} --rounds {plan.rounds} "
        f"--round-episodes {plan.round_episodes} --greedy-episodes {plan.greedy_episodes}"
        + ("" if len(plan.cells) == len(CELLS) else f" --cells {','.join(plan.cells)}")
        + "`.\n"
    )
    a(
        f"Each trial: {plan.robots} robot processes on one broker, {plan.rounds} rounds of "
        f"{plan.round_episodes} episodes (a round waits until every robot has done them), "
        "then the same robots, seeds and episodes alone (the solo control: rounds that only "
        f"gather). Robot i of the trial with seed s is seeded 1000 s + i in both arms. Figures "
        f"per trial and arm are means over its robots: the last 10% of each robot's learning "
        f"episodes (learning continuing), and {plan.greedy_episodes} greedy episodes of its "
        "final learner (learning off). Over seeds: mean [95% Student-t interval]; "
        "coop - solo is the per-seed paired difference.\n"
    )
    for cell in [c for c in CELLS if c.label in plan.cells]:
        summaries = []
        for seed in range(plan.seeds):
            path = plan.out / cell.label / f"s{seed}" / "summary.json"
            if path.exists():
                summaries.append(json.loads(path.read_text()))
        a(f"## {cell.label}\n")
        a(
            f"{cell.mode} over robots {', '.join(cell.members)} (cycled) against {cell.opponents} "
            f"({cell.reward_preset} rewards); {len(summaries)} of {plan.seeds} seeds finished.\n"
        )
        if not summaries:
            continue
        a("| figure | coop | solo | coop - solo | better |")
        a("| --- | --- | --- | --- | --- |")
        cell_rows = {}
        for key, label, direction in FIGURES:
            coop = [v for s in summaries if (v := _arm_value(s, "coop", key)) is not None]
            solo = [v for s in summaries if (v := _arm_value(s, "solo", key)) is not None]
            pairs = [
                (c, s)
                for summary in summaries
                if (c := _arm_value(summary, "coop", key)) is not None
                and (s := _arm_value(summary, "solo", key)) is not None
            ]
            diff = [c - s for c, s in pairs]
            digits = 3 if "reward" in key else 2
            verdict = "-"
            if len(diff) >= 2:
                _, lo, hi = mean_ci(diff)
                good = (hi < 0) if direction == "lower" else (lo > 0)
                bad = (lo > 0) if direction == "lower" else (hi < 0)
                verdict = "coop" if good else "solo" if bad else "no significant difference"
            cells = (label, _ci(coop, digits), _ci(solo, digits), _ci(diff, digits), verdict)
            a("| " + " | ".join(cells) + " |")
            cell_rows[key] = {"coop": coop, "solo": solo, "diff": diff, "verdict": verdict}
        rows[cell.label] = cell_rows
        a("")
    a("The trials' own reports (every robot, every round, the plots) are in their folders.\n")
    report = plan.out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    (plan.out / "summary.json").write_text(json.dumps(rows, indent=2) + "\n")
    return report
