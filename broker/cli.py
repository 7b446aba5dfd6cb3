"""The ``swarmtree`` command line.

Only this module reads flags; it builds the frozen configurations and calls the
library.  Errors in the user's input end in one line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any, NoReturn

from agents.checkpoint import CheckpointError
from agents.sarsa import DECAY_UNITS, SarsaConfig
from agents.utree.criteria import CRITERIA, IGR_VALUES
from agents.utree.learner import EXAMINE, UTreeConfig

DESCRIPTION = """\
swarmtree: hierarchical reinforcement learning under resource constraints.

Learners (flat SARSA, U-Tree state abstraction with seven splitting criteria)
on the thesis's grid-football task and on Gymnasium's Taxi-v4.  Run
'swarmtree COMMAND --help' for the flags of one command.
"""

RUN_HELP = """\
Train a learner, evaluate it greedily and save the run folder.

Writes to --out: config.json (resolved configuration), episodes.csv (one row
per episode: actions, reward, outcome, states, epsilon), summary.json (test
phase = last 10%% of the episodes with learning continuing, as in the thesis;
a separate greedy evaluation; the exact optimum when known) and
learning_curve.png and learner.ckpt (the final checkpoint).  The defaults
(SARSA, static opponents, 100,000 episodes) finish in well under a minute.

--learner utree learns a U-Tree with --criterion (ks, igr, uks, uigr, sands,
smgr, var) and its --threshold (default: the criterion's tuned default).
--resume CHECKPOINT continues a saved run for --episodes more episodes with
the configuration stored in the checkpoint.
"""

REPRODUCE_HELP = """\
Reproduce the thesis's experiments with our numbers beside the thesis's.

chapter5: against one intelligent opponent (ch5 rewards, epsilon 0.1):
individual SANDS, SMGR and VAR trees, homogeneous and heterogeneous ensembles
of two trees, and CLASS on pairs of the individually learned trees (Tables
5.1 and 5.2, Figures 5.5-5.8).

chapter4: every method (sarsa, ks, igr, uks, uigr, sands, smgr, var) against
every opponent kind (static, offender, midfielder), 100,000 episodes per run
with the last 10% as the test phase.  A sweep first runs each criterion on a
log-spaced threshold grid (one seed), widening the grid past an edge where
the best lies; the best range's thresholds then run with every seed.  Writes
OUT/report.md (Tables 4.1-4.4, A.1-A.4, greedy evaluation beside the exact
optimum, computation time, Figures A.1-A.2), sweep.csv, runs.csv,
thresholds.json and one run folder per run.  Rerunning with the same OUT
skips finished runs.  Flags scale it down.
"""

CLASS_HELP = """\
Combine two learned abstraction trees with CLASS (thesis sec. 5.3.2): balance
(by similarity of the children's greedy actions) and prune each, merge them
(the second's splits inserted into the first; leaf values blended by
weighted strategy sharing with leaf expertness), then balance and prune the
result.  Prints the leaf counts after every stage and writes a checkpoint
that 'swarmtree tree show' draws and 'swarmtree run --resume' continues
(with the first run's configuration).
"""

TREE_HELP = """\
Print a learned tree as indented text with feature names (like the thesis's
Figure 4.6) and write Graphviz DOT beside it (tree.dot in a run folder, or
the checkpoint's name with .dot).
"""

OPTIMUM_HELP = """\
Compute by value iteration the smallest expected number of learner actions
per episode (over the start distribution) for a learner that ends every
episode by scoring in its own goal.  Static and offender take about a second;
midfielder about a minute and 2.5 GB of memory.  The result is cached, and
football runs report it in their summary.json.
"""


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _number(
    kind: type[int] | type[float], low: float, high: float, label: str
) -> Callable[[str], Any]:
    """An argparse type accepting a ``kind`` number in ``[low, high]``."""

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {label}, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected {label}, got {value}")
        return value

    return parse


_positive_int = _number(int, 1, float("inf"), "a positive integer")
_nonnegative_int = _number(int, 0, float("inf"), "an integer >= 0")
_fraction = _number(float, 0.0, 1.0, "a number in [0, 1]")
_nonnegative_float = _number(float, 0.0, float("inf"), "a number >= 0")


FOOTBALL_ONLY = ("opponents", "reward_preset", "max_cycles", "intelligent_error")
TREE_SETTINGS = (
    "tau",
    "min_side",
    "capacity",
    "process_every",
    "tie_tolerance",
    "value_resolution",
    "examine",
    "igr_values",
    "igr_bins",
)
"""U-Tree settings an ensemble's members share."""
UTREE_ONLY = ("criterion", "threshold", *TREE_SETTINGS)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    from broker.experiment import LEARNERS, OPPONENT_CHOICES, TASKS
    from env.football.game import REWARD_PRESETS

    parser = _Parser(
        prog="swarmtree",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    run = commands.add_parser(
        "run",
        help="train a learner and save results",
        description=RUN_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    defaults = SarsaConfig()
    run.add_argument(
        "--task",
        choices=sorted(TASKS),
        default="football",
        help="football (the thesis task) or taxi (Gymnasium Taxi-v4); default football",
    )
    run.add_argument(
        "--learner",
        choices=sorted(LEARNERS),
        default="sarsa",
        help="learning method; default sarsa",
    )
    run.add_argument(
        "--opponents",
        choices=OPPONENT_CHOICES,
        default=None,
        help="football opponents: two static, offender or midfielder players, "
        "or one intelligent player; default static",
    )
    run.add_argument(
        "--reward-preset",
        choices=sorted(REWARD_PRESETS),
        default=None,
        help="football rewards: ch4 (+1/-1/-0.01) or ch5 (+1/-0.1/-0.0001); default ch4",
    )
    run.add_argument(
        "--max-cycles",
        type=_positive_int,
        default=None,
        help="football steps before an episode is truncated; default 1000",
    )
    run.add_argument(
        "--intelligent-error",
        type=_fraction,
        default=None,
        help="probability that the intelligent opponent acts at random; default 0.4",
    )
    run.add_argument(
        "--episodes", type=_positive_int, default=100_000, help="learning episodes; default 100000"
    )
    run.add_argument(
        "--seed", type=_nonnegative_int, default=0, help="seed of every random stream; default 0"
    )
    run.add_argument(
        "--alpha",
        type=_fraction,
        default=defaults.alpha,
        help=f"learning rate; default {defaults.alpha}",
    )
    run.add_argument(
        "--gamma",
        type=_fraction,
        default=defaults.gamma,
        help=f"discount factor; default {defaults.gamma}",
    )
    run.add_argument(
        "--epsilon",
        type=_fraction,
        default=defaults.epsilon,
        help=f"initial exploration rate; default {defaults.epsilon}",
    )
    run.add_argument(
        "--epsilon-decay",
        type=_fraction,
        default=defaults.epsilon_decay,
        help=f"epsilon factor after each episode (or step); default {defaults.epsilon_decay}",
    )
    run.add_argument(
        "--epsilon-decay-per",
        choices=DECAY_UNITS,
        default=defaults.epsilon_decay_per,
        help="apply --epsilon-decay after every episode (the thesis's text) or every step; "
        f"default {defaults.epsilon_decay_per}",
    )
    tree = UTreeConfig()
    run.add_argument(
        "--criterion",
        choices=list(CRITERIA),
        default=None,
        help=f"U-Tree splitting criterion; default {tree.criterion}",
    )
    run.add_argument(
        "--threshold",
        type=float,
        default=None,
        help="U-Tree confidence threshold; default: the criterion's own "
        f"({', '.join(f'{n} {c.default_threshold:g}' for n, c in CRITERIA.items())})",
    )
    run.add_argument(
        "--tau",
        type=float,
        default=None,
        help=f"softmax temperature of SANDS and SMGR; default {tree.tau}",
    )
    run.add_argument(
        "--min-side",
        type=_positive_int,
        default=None,
        help=f"fewest samples on each side of a split; default {tree.min_side}",
    )
    run.add_argument(
        "--capacity",
        type=_positive_int,
        default=None,
        help=f"samples per leaf; default {tree.capacity}",
    )
    run.add_argument(
        "--process-every",
        type=_positive_int,
        default=None,
        help=f"episodes between processing phases; default {tree.process_every}",
    )
    run.add_argument(
        "--tie-tolerance",
        type=_nonnegative_float,
        default=None,
        help="action values within this of a leaf's best count as tied in the greedy choice "
        f"(0: exact ties, as the thesis); e.g. 0.005 escapes the no-op trap; "
        f"default {tree.tie_tolerance}",
    )
    run.add_argument(
        "--value-resolution",
        type=_nonnegative_float,
        default=None,
        help="KS, UKS, IGR, UIGR: sample values closer than this count as equal "
        f"(0: every difference, as the thesis); e.g. 0.01 stops splits on rounding noise; "
        f"default {tree.value_resolution}",
    )
    run.add_argument(
        "--examine",
        choices=EXAMINE,
        default=None,
        help="U-Tree processing phase: all leaves (the thesis; leaves whose samples and "
        "sample values did not change are skipped, which gives the same result) or only "
        f"those that gained samples (cheaper, inexact); default {tree.examine}",
    )
    run.add_argument(
        "--igr-values",
        choices=IGR_VALUES,
        default=None,
        help="IGR, UIGR: sample values in equal-width bins (--igr-bins) or one class per "
        f"distinct value (eq. 4.4 as written); default {tree.igr_values}",
    )
    run.add_argument(
        "--igr-bins",
        type=_positive_int,
        default=None,
        help=f"IGR, UIGR: equal-width bins of the sample values; default {tree.igr_bins}",
    )
    run.add_argument(
        "--members",
        default=None,
        metavar="C:T,C:T",
        help="ensemble members as criterion:threshold, comma-separated (--learner ensemble), "
        "e.g. sands:0.01,smgr:0.1; a threshold may be left out",
    )
    run.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="CHECKPOINT",
        help="continue the run saved in CHECKPOINT (a file or a run folder)",
    )
    run.add_argument(
        "--test-fraction",
        type=_fraction,
        default=0.1,
        help="last fraction of episodes reported as the test phase; default 0.1",
    )
    run.add_argument(
        "--greedy-episodes",
        type=_nonnegative_int,
        default=1000,
        help="episodes of the greedy evaluation after learning; default 1000",
    )
    run.add_argument(
        "--out",
        type=Path,
        default=None,
        help="run folder; default runs/<task>-<opponents>-<learner>-s<seed>-<time>",
    )
    run.add_argument(
        "--force", action="store_true", help="overwrite --out if it already holds a run"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")

    opt = commands.add_parser(
        "optimum",
        help="exact optimum of football by value iteration",
        description=OPTIMUM_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    opt.add_argument(
        "--opponents",
        choices=("static", "offender", "midfielder"),
        required=True,
        help="the two passive opponents' kind",
    )
    opt.add_argument("--json", action="store_true", help="print the result as JSON")

    rep = commands.add_parser(
        "reproduce",
        help="reproduce a chapter of the thesis",
        description=REPRODUCE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    chapters = rep.add_subparsers(dest="chapter", metavar="CHAPTER", required=True)
    ch4 = chapters.add_parser(
        "chapter4",
        help="Tables 4.1-4.4 and A.1-A.4 (U-Tree criteria)",
        description=REPRODUCE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ch4.add_argument("--out", type=Path, required=True, help="output folder")
    ch4.add_argument(
        "--seeds",
        type=_positive_int,
        default=3,
        help="seeds per method, opponent and threshold; default 3 (thesis 30)",
    )
    ch4.add_argument(
        "--episodes",
        type=_positive_int,
        default=100_000,
        help="episodes per run; default 100000 (the thesis's)",
    )
    ch4.add_argument(
        "--thresholds",
        type=_positive_int,
        default=1,
        help="thresholds per criterion from the best range; default 1 (thesis 10)",
    )
    ch4.add_argument(
        "--opponents",
        type=_names,
        default="static,offender,midfielder",
        help="comma-separated opponents; default static,offender,midfielder",
    )
    ch4.add_argument(
        "--methods",
        type=_names,
        default="sarsa,ks,igr,uks,uigr,sands,smgr,var",
        help="comma-separated methods; default all eight",
    )
    ch4.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="processes running in parallel; default one per core",
    )
    ch4.add_argument(
        "--sweep-points",
        type=_positive_int,
        default=4,
        help="thresholds per criterion in the sweep grid; default 4",
    )
    ch4.add_argument(
        "--sweep-episodes",
        type=_positive_int,
        default=None,
        help="episodes per sweep run; default --episodes",
    )
    ch4.add_argument(
        "--thresholds-from",
        type=Path,
        default=None,
        metavar="JSON",
        help="take thresholds from an earlier thresholds.json and skip the sweep",
    )
    ch4.add_argument(
        "--epsilon-decay-per",
        choices=DECAY_UNITS,
        default="episode",
        help="decay epsilon after every episode (the thesis's text) or every step "
        "(a reading tested against Table 4.3); default episode",
    )
    ch4.add_argument(
        "--keep-checkpoints", action="store_true", help="keep learner.ckpt in every main run folder"
    )
    ch4.add_argument(
        "--report-only",
        action="store_true",
        help="write the report from the main runs finished so far (the sweep must be "
        "complete); start no main run",
    )
    ch5 = chapters.add_parser(
        "chapter5",
        help="Tables 5.1-5.2 (ensembles and CLASS)",
        description=REPRODUCE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ch5.add_argument("--out", type=Path, required=True, help="output folder")
    ch5.add_argument(
        "--seeds", type=_positive_int, default=3, help="seeds per configuration; default 3"
    )
    ch5.add_argument(
        "--episodes",
        type=_positive_int,
        default=100_000,
        help="episodes per individual and ensemble run; default 100000",
    )
    ch5.add_argument(
        "--class-episodes",
        type=_positive_int,
        default=30_000,
        help="test episodes of each CLASS tree; default 30000 (the thesis's)",
    )
    ch5.add_argument(
        "--criteria",
        type=_names,
        default="sands,smgr,var",
        help="comma-separated criteria; default sands,smgr,var",
    )
    ch5.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="processes running in parallel; default one per core",
    )
    ch5.add_argument(
        "--sweep-points",
        type=_positive_int,
        default=4,
        help="thresholds per criterion in the sweep grid; default 4",
    )
    ch5.add_argument(
        "--sweep-episodes",
        type=_positive_int,
        default=None,
        help="episodes per sweep run; default --episodes",
    )
    ch5.add_argument(
        "--thresholds-from",
        type=Path,
        default=None,
        metavar="JSON",
        help="take two thresholds per criterion from an earlier thresholds.json",
    )
    ch5.add_argument(
        "--report-only",
        action="store_true",
        help="write the report from the runs finished so far (the sweep must be "
        "complete); start no other run",
    )

    cls = commands.add_parser(
        "class",
        help="combine two learned trees (CLASS)",
        description=CLASS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    cls.add_argument("first", type=Path, help="run folder or checkpoint of the first tree (T1)")
    cls.add_argument("second", type=Path, help="run folder or checkpoint of the second tree")
    cls.add_argument(
        "--out",
        type=Path,
        required=True,
        help="checkpoint file to write (a folder gets learner.ckpt)",
    )
    cls.add_argument(
        "--expertness",
        choices=("normal", "absolute", "positive", "negative"),
        default="absolute",
        help="leaf expertness for merging values; default absolute",
    )
    cls.add_argument(
        "--weighting",
        choices=("all", "experts", "average"),
        default="all",
        help="weighted strategy sharing; default all (learning from all)",
    )
    cls.add_argument(
        "--balance",
        choices=("similarity", "depth"),
        default="similarity",
        help="balance factor before each pruning; default similarity",
    )
    cls.add_argument(
        "--seed",
        type=_nonnegative_int,
        default=0,
        help="seed of the combined learner's generator; default 0",
    )
    cls.add_argument("--force", action="store_true", help="overwrite --out")

    tree_cmd = commands.add_parser(
        "tree",
        help="inspect learned trees",
        description=TREE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    tree_sub = tree_cmd.add_subparsers(dest="tree_command", metavar="ACTION", required=True)
    show = tree_sub.add_parser(
        "show",
        help="print a tree and write its DOT file",
        description=TREE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    show.add_argument("source", type=Path, help="a run folder or a checkpoint file")
    show.add_argument(
        "--depth",
        type=_positive_int,
        default=None,
        help="print only this many levels (DOT always holds the whole tree)",
    )
    return parser


def _run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from broker.experiment import RunConfig, load_run, train

    given = [n for n in (*FOOTBALL_ONLY, *UTREE_ONLY) if getattr(args, n) is not None]
    resume = None
    if args.resume is not None:
        if args.members is not None:
            given.append("members")
        if given:
            flags = ", ".join("--" + g.replace("_", "-") for g in given)
            raise ValueError(f"{flags}: a resumed run keeps the configuration of its checkpoint")
        resume = load_run(args.resume)
        config = dataclasses.replace(resume.config, episodes=args.episodes)
    else:
        if args.task != "football":
            wrong = [n for n in given if n in FOOTBALL_ONLY]
            if wrong:
                flags = ", ".join("--" + g.replace("_", "-") for g in wrong)
                raise ValueError(f"{flags}: only for --task football, not --task {args.task}")
        allowed = {"utree": UTREE_ONLY, "ensemble": TREE_SETTINGS}.get(args.learner, ())
        wrong = [n for n in given if n in UTREE_ONLY and n not in allowed]
        if wrong:
            flags = ", ".join("--" + g.replace("_", "-") for g in wrong)
            hint = "--learner utree" if args.learner == "sarsa" else "--members"
            raise ValueError(f"{flags}: not for --learner {args.learner} (see {hint})")
        if (args.members is not None) != (args.learner == "ensemble"):
            raise ValueError("--members goes with --learner ensemble (and only with it)")
        members: tuple[tuple[str, float | None], ...] = ()
        if args.members is not None:
            from agents.ensemble import parse_members

            members = tuple((m.criterion, m.threshold) for m in parse_members(args.members))
        football = {k: getattr(args, k) for k in FOOTBALL_ONLY if getattr(args, k) is not None}
        tree = {k: getattr(args, k) for k in UTREE_ONLY if getattr(args, k) is not None}
        config = RunConfig(
            task=args.task,
            learner=args.learner,
            episodes=args.episodes,
            seed=args.seed,
            test_fraction=args.test_fraction,
            greedy_episodes=args.greedy_episodes,
            sarsa=SarsaConfig(
                alpha=args.alpha,
                gamma=args.gamma,
                epsilon=args.epsilon,
                epsilon_decay=args.epsilon_decay,
                epsilon_decay_per=args.epsilon_decay_per,
            ),
            utree=UTreeConfig(**tree),
            members=members,
            **football,
        )
    out = args.out
    if out is None:
        out = Path("runs") / f"{config.name}-{datetime.now():%Y%m%d-%H%M%S}"
    summary = train(
        config,
        out,
        progress=not args.no_progress,
        force=args.force,
        argv=["swarmtree", *argv],
        resume=resume,
    )
    print(format_summary(summary, out))
    return 130 if summary["interrupted"] else 0


def _reproduce(args: argparse.Namespace) -> int:
    from broker import reproduce

    if args.chapter == "chapter5":
        from broker import reproduce5

        plan5 = reproduce5.Chapter5Plan(
            out=args.out,
            episodes=args.episodes,
            seeds=args.seeds,
            workers=args.workers or reproduce.default_workers(),
            sweep_points=args.sweep_points,
            sweep_episodes=args.sweep_episodes,
            class_episodes=args.class_episodes,
            criteria=args.criteria,
            report_only=args.report_only,
        )
        if args.thresholds_from is not None:
            plan5 = reproduce5.with_presets(plan5, args.thresholds_from)
        print(f"report written to {reproduce5.run_chapter5(plan5)}")
        return 0

    plan = reproduce.Chapter4Plan(
        out=args.out,
        episodes=args.episodes,
        seeds=args.seeds,
        thresholds=args.thresholds,
        opponents=args.opponents,
        methods=args.methods,
        workers=args.workers or reproduce.default_workers(),
        sweep_points=args.sweep_points,
        sweep_episodes=args.sweep_episodes,
        keep_checkpoints=args.keep_checkpoints,
        report_only=args.report_only,
        epsilon_decay_per=args.epsilon_decay_per,
    )
    if args.thresholds_from is not None:
        plan = reproduce.with_presets(plan, args.thresholds_from)
    report = reproduce.run_chapter4(plan)
    print(f"report written to {report}")
    return 0


def _class(args: argparse.Namespace) -> int:
    from agents.classtree.pipeline import run_class
    from agents.utree.learner import UTree
    from broker import checkpoints
    from broker.experiment import CHECKPOINT, load_run, run_state

    runs = [load_run(args.first), load_run(args.second)]
    for run in runs:
        if not isinstance(run.learner, UTree):
            raise ValueError(f"{run.path} holds a {run.config.learner} learner, not one tree")
    if runs[0].feature_names != runs[1].feature_names:
        raise ValueError(
            f"the trees see different features: {runs[0].feature_names} and {runs[1].feature_names}"
        )
    out = args.out / CHECKPOINT if args.out.is_dir() else args.out
    if out.exists() and not args.force:
        raise FileExistsError(f"{out} exists; pass --force to overwrite it")
    first, second = runs[0].learner, runs[1].learner
    assert isinstance(first, UTree) and isinstance(second, UTree)
    result = run_class(
        first,
        second,
        expertness=args.expertness,
        weighting=args.weighting,
        factor=args.balance,
        seed=args.seed,
    )
    st = result.stages
    print(
        f"first  ({runs[0].path}): {st['first']} leaves, {st['first_pruned']} after balance "
        f"and pruning"
    )
    print(
        f"second ({runs[1].path}): {st['second']} leaves, {st['second_pruned']} after balance "
        f"and pruning"
    )
    print(
        f"merged: {st['merged']} leaves, {st['merged_pruned']} after balance and pruning "
        f"({result.reduction:.1f}% fewer)"
    )

    class _Task:  # what run_state reads of a task
        feature_names = tuple(runs[0].feature_names)
        action_names = tuple(runs[0].action_names)
        np_random = runs[0].task_rng

    state = run_state(runs[0].config, result.learner, _Task(), runs[0].episodes)  # type: ignore[arg-type]
    state["class"] = {
        "inputs": [str(r.path) for r in runs],
        "stages": st,
        "expertness": args.expertness,
        "weighting": args.weighting,
        "balance": args.balance,
    }
    checkpoints.save(out, state)
    print(f"checkpoint written to {out}")
    return 0


def _tree_show(args: argparse.Namespace) -> int:
    from agents.ensemble import Ensemble
    from agents.utree import render
    from agents.utree.learner import UTree
    from broker.experiment import load_run

    run = load_run(args.source)
    learner = run.learner
    trees = learner.trees if isinstance(learner, Ensemble) else [learner]
    if not all(isinstance(t, UTree) for t in trees):
        raise ValueError(f"{run.path} holds a {run.config.learner} learner, which has no tree")
    base = args.source / "tree" if args.source.is_dir() else args.source.with_suffix("")
    for k, member in enumerate(trees):
        assert isinstance(member, UTree)
        tree = member.tree
        label = f" member {k + 1} ({member.config.criterion})" if len(trees) > 1 else ""
        print(
            f"{run.config.name}{label}: {tree.n_leaves} leaves, depth {tree.depth()}, "
            f"after {run.episodes} episodes"
        )
        print(render.text(tree, run.feature_names, run.action_names, max_depth=args.depth))
        suffix = f"-{k + 1}" if len(trees) > 1 else ""
        target = base.with_name(base.name + suffix + ".dot")
        target.write_text(render.dot(tree, run.feature_names, run.action_names))
        print(f"DOT written to {target}", file=sys.stderr)
    return 0


def format_summary(summary: dict[str, Any], out: Path) -> str:
    """A few lines for the terminal; summary.json holds everything."""

    def ci(key: str) -> str:
        lo, hi = summary[key + "_ci95"]
        return f"{summary[key + '_mean']:.3f} [{lo:.3f}, {hi:.3f}]"

    size = "leaves" if "leaves" in summary else "states"
    lines = [
        f"{summary['name']}: {summary['episodes']} episodes, {summary['steps']} steps "
        f"in {summary['train_seconds']:.1f} s, {summary[size]} {size}"
    ]
    if summary["interrupted"]:
        lines.append("  INTERRUPTED: results cover the episodes completed")
    lines.append(
        f"  test phase ({summary['test_episodes']} ep.): actions {ci('test_actions')}, "
        f"reward {ci('test_reward')}"
    )
    if "greedy_actions_mean" in summary:
        lines.append(
            f"  greedy ({summary['greedy_episodes']} ep.):    actions {ci('greedy_actions')}, "
            f"reward {ci('greedy_reward')}"
        )
    best = summary.get("optimum") or {}
    if "expected_actions" in best:
        ratio = summary.get("greedy_actions_over_optimum")
        extra = f" (greedy / optimum = {ratio:.4f})" if ratio is not None else ""
        lines.append(f"  optimum: {best['expected_actions']:.4f} actions{extra}")
    if "expected_return" in best:
        lines.append(f"  optimum: mean return {best['expected_return']:.4f}")
    lines.append(f"  saved in {out}/")
    return "\n".join(lines)


def _optimum(args: argparse.Namespace) -> int:
    from broker import optima
    from env.football.game import parse_opponents

    def note(message: str) -> None:
        print(f"  {message}", file=sys.stderr, flush=True)

    opponents = parse_opponents(args.opponents)
    record = optima.compute(opponents, progress=note)
    if args.json:
        print(json.dumps(record, indent=2))
    else:
        print(
            f"{args.opponents}: {record['expected_actions']:.6f} expected actions per episode "
            f"({sum(record['states']):,} states, {record['iterations']} iterations, "
            f"{record['build_seconds'] + record['solve_seconds']:.1f} s)"
        )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swarmtree`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "run":
            return _run(args, argv)
        if args.command == "optimum":
            return _optimum(args)
        if args.command == "tree":
            return _tree_show(args)
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command == "class":
            return _class(args)
    except (ValueError, FileExistsError, CheckpointError) as error:
        parser.exit(2, f"swarmtree {args.command}: error: {error}\n")
    except MemoryError:
        parser.exit(1, f"swarmtree {args.command}: error: out of memory\n")
    parser.error(f"unknown command {args.command!r}")


if __name__ == "__main__":
    sys.exit(main())
