"""The thesis's reproductions: ``reproduce chapter2|chapter3|chapter4|chapter5|cooperation``
and ``society`` (one condition of chapter 2's mixed society, with chapter 2's flags).

Scales default to the plans' fields (``Chapter4Plan``, ``Chapter5Plan``,
``StudyPlan``); the bodies live in the lab.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from swarmtree.cli.flags import (
    episodes,
    field_defaults,
    names,
    nonnegative_int,
    path,
    positive_float,
    positive_int,
    shown,
    sub,
)

if TYPE_CHECKING:
    from swarmtree.cli.flags import Commands

REPRODUCE_HELP = """\
Reproduce the thesis's experiments with our numbers beside the thesis's.

chapter4: every method (sarsa, ks, igr, uks, uigr, sands, smgr, var) against
every opponent kind (static, offender, midfielder), 100,000 episodes per run
with the last 10% as the test phase.  A sweep first runs each criterion on a
log-spaced threshold grid (one seed), widening the grid past an edge where
the best lies; the best range's thresholds then run with every seed.  Writes
OUT/report.md (Tables 4.1-4.4, A.1-A.4, greedy evaluation beside the exact
optimum, computation time, Figures A.1-A.2), sweep.csv, runs.csv,
thresholds.json, plan.json (the scale) and one run folder per run.

chapter5: against one intelligent opponent (ch5 rewards, epsilon 0.1):
individual SANDS, SMGR and VAR trees, homogeneous and heterogeneous ensembles
of two trees, and CLASS on pairs of the individually learned trees (Tables
5.1 and 5.2, Figures 5.5-5.8).

Rerunning with the same OUT continues: finished runs are kept, and the scale
is read from OUT/plan.json (flags that contradict it are refused).
--report-only never starts a run.
"""

CHAPTER2_HELP = """\
Reproduce thesis ch. 2: cockroaches and InsBots choosing between two shelters
(sec. 2.5.2).  Simulates every condition with thousands of trials stepped
together (env.society.sim) and the batched InsBot controller (agents.insbot):
O1 lone residence times (Table 2.1), O2 identical shelters (Fig. 2.14), O3 a
dark and a bright shelter (Fig. 2.15), O4 robots preferring the bright shelter
(Fig. 2.16, held out of every fit).  Writes OUT/report.md with both "choosing a
shelter" rules and Wilson 95% intervals, summary.json, the figures, and one
folder per condition (occupancy.npz: who is under which shelter every minute).
"""

CHAPTER3_HELP = """\
Reproduce thesis ch. 3: Compact Q-learning on simulated Alice robots (env.alice,
agents.compact), in simulated time: Fig. 3.4 (light-attraction), Figs 3.6 and 3.8
(safe-wandering in the cross and H mazes), Fig. 3.9 (compact against float
Q-learning, 20 min learning and 10 min test) and Fig. 3.10 (light-search).
Beside the faithful learner (the default) every figure is rerun without the
240 cap and without v(y) (--ablations; 'none' runs the faithful learner alone).
Writes OUT/report.md beside the thesis's numbers, results.json, one CSV per
curve and the PNG figures.  The default scale takes several minutes on one core.
"""

SOCIETY_HELP = """\
Simulate one condition of the mixed society (see 'swarmtree reproduce chapter2
--help' for the conditions) and write its report to OUT: o2-pure, o2-mixed,
o3-pure, o3-mixed, o4-mixed (groups of 16), o1-cockroach, o1-insbot (one
individual, for the residence times).  Also writes OUT/top_view.png, the
arena at the end of one trial.
"""

COOPERATION_HELP = """\
Run the thesis's claim on the service: do cooperating robots learn faster or
better than the same robots alone?  One 'swarmtree trial' (with its solo
control) per cell and seed: CLASS over heterogeneous (SANDS, SMGR, VAR, SANDS)
and homogeneous (SANDS) U-Tree robots, and weighted strategy sharing over
SARSA robots, against offenders (ch4 rewards) and the intelligent opponent
(ch5 rewards).  Writes OUT/report.md (cooperative beside solo, over seeds,
with 95% intervals and the paired difference), OUT/summary.json, and every
trial's own folder.  A rerun skips finished trials.
"""

REPORT_ONLY_HELP = (
    "write the report from the runs finished so far; start no run (the scale comes "
    "from OUT/plan.json, or from the flags for a folder that has none)"
)
"""``--report-only`` of chapters 4 and 5."""


# ---------------------------------------------------------------- parsers


def add_reproduce(commands: Commands) -> None:
    """``swarmtree reproduce CHAPTER``: one parser per chapter, each with its handler."""
    rep = sub(commands, "reproduce", "reproduce a chapter of the thesis", REPRODUCE_HELP)
    chapters = rep.add_subparsers(dest="chapter", metavar="CHAPTER", required=True)
    _add_chapter4(chapters)
    _add_cooperation(chapters)
    ch2 = sub(
        chapters,
        "chapter2",
        "Table 2.1, Figs 2.14-2.16 (mixed society)",
        CHAPTER2_HELP,
        chapter2,
    )
    _add_society_flags(ch2)
    _add_chapter3(chapters)
    _add_chapter5(chapters)


def add_society(commands: Commands) -> None:
    """``swarmtree society --condition NAME``."""
    soc = sub(
        commands, "society", "simulate one condition of the mixed society", SOCIETY_HELP, society
    )
    _add_society_flags(soc, one=True)


def _add_chapter4(chapters: Commands) -> None:
    from agents.sarsa import DECAY_UNITS
    from lab.plans import METHODS, OPPONENTS, Chapter4Plan

    p4 = field_defaults(Chapter4Plan)
    ch4 = sub(
        chapters,
        "chapter4",
        "Tables 4.1-4.4 and A.1-A.4 (U-Tree criteria)",
        REPRODUCE_HELP,
        chapter4,
    )
    ch4.add_argument("--out", type=path, required=True, help="output folder")
    ch4.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        help=f"seeds per method, opponent and threshold; default {p4['seeds']} (thesis 30); "
        "more seeds than OUT holds adds the new seeds' runs to it",
    )
    ch4.add_argument(
        "--episodes",
        type=episodes,
        default=None,
        help=f"episodes per run; default {shown(p4['episodes'])} (the thesis's)",
    )
    ch4.add_argument(
        "--thresholds",
        type=positive_int,
        default=None,
        help=f"thresholds per criterion from the best range; default {p4['thresholds']} "
        "(thesis 10)",
    )
    ch4.add_argument(
        "--opponents",
        type=names,
        default=None,
        help=f"comma-separated opponents; default {shown(OPPONENTS)}",
    )
    ch4.add_argument(
        "--methods",
        type=names,
        default=None,
        help=f"comma-separated methods; default all eight ({shown(METHODS)})",
    )
    _add_workers(ch4)
    _add_sweep_flags(ch4, p4["sweep_points"])
    ch4.add_argument(
        "--epsilon-decay-per",
        choices=DECAY_UNITS,
        default=None,
        help="decay epsilon after every episode (the thesis's text) or every step "
        f"(a reading tested against Table 4.3); default {p4['epsilon_decay_per']}",
    )
    _add_examine(ch4, p4["examine"])
    _add_thresholds_from(ch4, "take thresholds from an earlier thresholds.json and skip the sweep")
    _add_compare(ch4)
    ch4.add_argument(
        "--keep-checkpoints", action="store_true", help="keep learner.ckpt in every main run folder"
    )
    ch4.add_argument("--report-only", action="store_true", help=REPORT_ONLY_HELP)


def _add_cooperation(chapters: Commands) -> None:
    from lab.cooperation import CELLS, StudyPlan

    sp = StudyPlan(out=Path("unused"))
    coop = sub(
        chapters,
        "cooperation",
        "the thesis's claim on the service: cooperating robots beside the same robots alone",
        COOPERATION_HELP,
        cooperation,
    )
    coop.add_argument("--out", type=path, required=True, help="output folder")
    coop.add_argument("--seeds", type=positive_int, default=None, help=f"default {sp.seeds}")
    coop.add_argument(
        "--robots",
        type=positive_int,
        default=None,
        help=f"robots per trial; default {sp.robots}",
    )
    coop.add_argument("--rounds", type=positive_int, default=None, help=f"default {sp.rounds}")
    coop.add_argument(
        "--round-episodes",
        type=positive_int,
        default=None,
        help=f"default {shown(sp.round_episodes)}",
    )
    coop.add_argument(
        "--greedy-episodes",
        type=nonnegative_int,
        default=None,
        help=f"greedy episodes per robot; default {sp.greedy_episodes}",
    )
    coop.add_argument(
        "--cells",
        type=names,
        default=None,
        help="comma-separated cells; default all: " + ",".join(c.label for c in CELLS),
    )
    coop.add_argument(
        "--async",
        dest="asynchronous",
        action="store_const",
        const=True,
        default=None,
        help="run the trials with asynchronous rounds (swarmtree trial --async); default "
        "synchronous",
    )
    coop.add_argument(
        "--report-only", action="store_true", help="write the report from the trials finished"
    )


def _add_chapter3(chapters: Commands) -> None:
    ch3 = sub(
        chapters,
        "chapter3",
        "Figs 3.4-3.10 (Compact Q-learning, Alice)",
        CHAPTER3_HELP,
        chapter3,
    )
    ch3.add_argument("--out", type=path, required=True, help="output folder")
    ch3.add_argument(
        "--seeds", type=positive_int, default=40, help="replicates per curve; default 40"
    )
    ch3.add_argument("--seed", type=int, default=0, help="base seed; default 0")
    ch3.add_argument(
        "--scale",
        type=positive_float,
        default=1.0,
        help="fraction of the default durations (thesis minutes); default 1",
    )
    ch3.add_argument(
        "--figures",
        type=names,
        default=None,
        help="comma-separated figures; default all: 3.4,3.6,3.8,3.9,3.10",
    )
    ch3.add_argument(
        "--ablations",
        type=names,
        default=None,
        help="comma-separated ablations run beside the faithful learner, or none; "
        "default without-cap,without-v",
    )
    ch3.add_argument("--no-progress", action="store_true", help="no progress lines")


def _add_chapter5(chapters: Commands) -> None:
    from lab.plans import CRITERIA5, Chapter5Plan

    p5 = field_defaults(Chapter5Plan)
    ch5 = sub(
        chapters, "chapter5", "Tables 5.1-5.2 (ensembles and CLASS)", REPRODUCE_HELP, chapter5
    )
    ch5.add_argument("--out", type=path, required=True, help="output folder")
    ch5.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        help=f"seeds per configuration; default {p5['seeds']}",
    )
    ch5.add_argument(
        "--episodes",
        type=episodes,
        default=None,
        help=f"episodes per individual and ensemble run; default {shown(p5['episodes'])}",
    )
    ch5.add_argument(
        "--class-episodes",
        type=episodes,
        default=None,
        help=f"test episodes of each CLASS tree; default {shown(p5['class_episodes'])} "
        "(the thesis's)",
    )
    ch5.add_argument(
        "--criteria",
        type=names,
        default=None,
        help=f"comma-separated criteria; default {shown(CRITERIA5)}",
    )
    _add_examine(ch5, p5["examine"])
    _add_workers(ch5)
    _add_sweep_flags(ch5, p5["sweep_points"])
    _add_thresholds_from(ch5, "take two thresholds per criterion from an earlier thresholds.json")
    _add_compare(ch5)
    ch5.add_argument("--report-only", action="store_true", help=REPORT_ONLY_HELP)


def _add_workers(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="processes running in parallel; default one per core",
    )


def _add_sweep_flags(parser: argparse.ArgumentParser, points: int) -> None:
    parser.add_argument(
        "--sweep-points",
        type=positive_int,
        default=None,
        help=f"thresholds per criterion in the sweep grid; default {points}",
    )
    parser.add_argument(
        "--sweep-episodes",
        type=episodes,
        default=None,
        help="episodes per sweep run; default --episodes",
    )


def _add_thresholds_from(parser: argparse.ArgumentParser, text: str) -> None:
    parser.add_argument("--thresholds-from", type=path, default=None, metavar="JSON", help=text)


def _add_examine(parser: argparse.ArgumentParser, default: object) -> None:
    from agents.utree.learner import EXAMINE

    parser.add_argument(
        "--examine",
        choices=EXAMINE,
        default=None,
        help="leaves a processing phase examines: 'all' (the thesis) or 'changed' (only "
        f"leaves that gained samples, the rule before issue 9; much cheaper); default {default}",
    )


def _add_compare(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--compare-with",
        type=path,
        default=None,
        metavar="CSV",
        help="an earlier reproduction's runs.csv: the report puts the same runs of both side by "
        "side (section 'Before and after')",
    )


def _add_society_flags(parser: argparse.ArgumentParser, one: bool = False) -> None:
    """Chapter 2's flags (``one``: those of ``society``, one condition)."""
    parser.add_argument("--out", type=path, required=True, help="output folder")
    if one:
        from lab.chapter2 import CONDITIONS, O1_CONDITIONS

        parser.add_argument(
            "--condition",
            choices=(*CONDITIONS, *O1_CONDITIONS),
            required=True,
            help="the condition to simulate",
        )
    parser.add_argument(
        "--trials",
        type=positive_int,
        default=1000,
        help="trials per condition; default 1,000 (the issue's minimum)",
    )
    if not one:
        parser.add_argument(
            "--conditions",
            type=names,
            default=None,
            help="comma-separated conditions to (re)run into OUT; default all: "
            "o1-cockroach, o1-insbot, o2-pure, o2-mixed, o3-pure, o3-mixed, o4-mixed",
        )
    parser.add_argument(
        "--mixed-trials",
        type=positive_int,
        default=None,
        help="trials of the conditions with robots (they cost several times as much); "
        "default --trials",
    )
    parser.add_argument(
        "--hours",
        type=float,
        default=3.0,
        help="simulated hours per trial; default 3 (the thesis's experiment length)",
    )
    parser.add_argument(
        "--dt", type=float, default=0.1, help="seconds per simulated step; default 0.1"
    )
    parser.add_argument("--seed", type=int, default=0, help="base seed; default 0")
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="worker processes; default: cores"
    )
    parser.add_argument(
        "--report-only", action="store_true", help="write the report from OUT; simulate nothing"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress lines")


ADD: dict[str, Callable[[Commands], None]] = {
    "reproduce": add_reproduce,
    "society": add_society,
}
"""The commands this group owns, each with the function that adds its parser."""
COMMANDS = tuple(ADD)


# ---------------------------------------------------------------- handlers


def chapter2(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree reproduce chapter2``: every condition, or ``--conditions``."""
    from lab import chapter2 as ch2

    return _simulate(args, argv, args.conditions or (*ch2.O1_CONDITIONS, *ch2.CONDITIONS))


def society(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree society``: one condition."""
    return _simulate(args, argv, (args.condition,))


def _simulate(args: argparse.Namespace, argv: Sequence[str], conditions: Sequence[str]) -> int:
    """Simulate chapter 2's ``conditions`` into ``--out`` and write the report."""
    from lab import chapter2 as ch2
    from lab.jobs import default_workers
    from swarmtree.errors import ConfigError

    if not 0 < args.hours <= 48:
        raise ConfigError(f"--hours must be in (0, 48], got {args.hours}")
    if not 0 < args.dt <= 1:
        raise ConfigError(f"--dt must be in (0, 1] seconds, got {args.dt}")
    workers = args.workers or default_workers()
    plan = ch2.Chapter2Plan(
        out=args.out,
        trials=args.trials,
        mixed_trials=args.mixed_trials,
        duration_s=args.hours * 3600.0,
        o1_duration_s=min(args.hours, 2.0) * 3600.0,
        dt=args.dt,
        seed=args.seed,
        workers=workers,
        chunks=max(workers, 1),
        conditions=tuple(conditions),
        report_only=args.report_only,
        progress=not args.no_progress,
    )
    report = ch2.run_chapter2(plan, command=" ".join(["swarmtree", *argv]))
    print(f"report written to {report}")
    return 0


def chapter3(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree reproduce chapter3``."""
    from lab import chapter3 as ch3

    plan = ch3.Chapter3Plan(
        out=args.out,
        seeds=args.seeds,
        seed=args.seed,
        scale=args.scale,
        figures=args.figures or ch3.FIGURES,
        ablations=ch3.ABLATIONS if args.ablations is None else ch3.parse_ablations(args.ablations),
        progress=not args.no_progress,
    )
    report = ch3.run_chapter3(plan, command=" ".join(["swarmtree", *argv]))
    print(f"report written to {report}")
    return 0


def cooperation(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree reproduce cooperation``: the study's trials (the scale kept in OUT)."""
    from lab import chapter4 as ch4
    from lab import cooperation as coop

    plan_fields = (
        "seeds", "robots", "rounds", "round_episodes", "greedy_episodes", "cells", "asynchronous",
    )  # fmt: skip
    flags = {k: getattr(args, k) for k in plan_fields if getattr(args, k) is not None}
    known = {k: v for k, v in field_defaults(coop.StudyPlan).items() if k in plan_fields}
    scale = ch4.resolve_scale(args.out, flags, args.report_only, known)
    scale["cells"] = tuple(scale["cells"])
    study = coop.StudyPlan(out=args.out, **scale)
    report = coop.write_report(study) if args.report_only else coop.run(study)
    print(f"report written to {report}")
    return 0


def chapter4(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree reproduce chapter4``: the sweep and the main runs (the scale kept in OUT)."""
    from lab import chapter4 as ch4
    from lab import commands
    from lab.plans import Chapter4Plan

    scale = _scale(args, Chapter4Plan, ch4.SCALE, growable=ch4.GROWABLE_SCALE)
    plan = Chapter4Plan(
        out=args.out,
        workers=_workers(args),
        compare_with=args.compare_with,
        keep_checkpoints=args.keep_checkpoints,
        report_only=args.report_only,
        **scale,
    )
    if args.thresholds_from is not None:
        plan = ch4.with_presets(plan, args.thresholds_from)
    return commands.reproduce("chapter4", plan)


def chapter5(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree reproduce chapter5``: individual trees, ensembles, CLASS."""
    from lab import chapter5 as ch5
    from lab import commands
    from lab.plans import Chapter5Plan

    scale = _scale(args, Chapter5Plan, ch5.SCALE5, growable=())
    plan = Chapter5Plan(
        out=args.out,
        workers=_workers(args),
        report_only=args.report_only,
        compare_with=args.compare_with,
        **scale,
    )
    if args.thresholds_from is not None:
        plan = ch5.with_presets(plan, args.thresholds_from)
    return commands.reproduce("chapter5", plan)


def _workers(args: argparse.Namespace) -> int:
    from lab.jobs import default_workers

    workers: int = args.workers or default_workers()
    return workers


def _scale(
    args: argparse.Namespace, plan: Any, names: Sequence[str], growable: Sequence[str]
) -> dict[str, Any]:
    """The scale of chapter 4 or 5: the flags given, checked against OUT/plan.json, the
    plan's defaults for the rest; a bad ``--compare-with`` file refused before any run."""
    from lab import chapter4 as ch4

    given = {k: getattr(args, k) for k in names if getattr(args, k, None) is not None}
    defaults = {k: v for k, v in field_defaults(plan).items() if k in names}
    scale = ch4.resolve_scale(args.out, given, args.report_only, defaults, growable=growable)
    scale = {k: tuple(v) if isinstance(v, list) else v for k, v in scale.items()}
    if args.compare_with is not None:
        from lab import compare

        # A bad file is refused before any run starts.
        compare.load(args.compare_with, compare.LAYOUTS[args.chapter])
    return scale
