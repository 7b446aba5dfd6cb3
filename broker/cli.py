"""The ``swarmtree`` command line: flags in, typed configurations out, one call each.

Only this module reads flags.  Defaults and choices come from the frozen
configurations and the registries (``RunConfig``, ``SarsaConfig``,
``UTreeConfig``, ``agents.learners.KINDS``, ``CRITERIA``, ...), so help texts
cannot drift from what the code does.  Every command body lives in the lab
(``lab.commands``) or the service (``broker``).  Errors in the user's input end
in one line on stderr and exit code 2; nothing is written in that case.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import shlex
import sys
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any, NoReturn

from agents.classtree.balance import FACTORS
from agents.compact.export import TASKS as COMPACT_TASKS
from agents.compact.learner import INITIAL_MODES
from agents.learners import KINDS
from agents.sarsa import DECAY_UNITS, SarsaConfig
from agents.sharing import EXPERTNESS, ROBUST, WEIGHTINGS
from agents.utree.criteria import CRITERIA, IGR_VALUES
from agents.utree.learner import EXAMINE, UTreeConfig
from env.football.game import REWARD_PRESETS
from env.football.optimum import PASSIVE_KINDS
from lab.plans import CRITERIA5, METHODS, OPPONENTS, Chapter4Plan, Chapter5Plan
from swarmtree.errors import ConfigError, SwarmtreeError
from swarmtree.run.config import MAX_EPISODES, OPPONENT_CHOICES, TASKS, RunConfig

DESCRIPTION = """\
swarmtree: hierarchical reinforcement learning under resource constraints.

Learners (flat SARSA, U-Tree state abstraction with seven splitting criteria,
ensembles, CLASS) on the thesis's grid-football task and on Gymnasium's
Taxi-v4, the thesis's reproductions, and (coming) robots learning together
over Eclipse Zenoh.  Run 'swarmtree COMMAND --help' for one command's flags.
"""

RUN_HELP = """\
Train a learner, evaluate it greedily and save the run folder.

Writes to --out: config.json (resolved configuration), episodes.csv (one row
per episode: actions, reward, outcome, states or leaves, epsilon),
summary.json (test phase = the last --test-fraction of the episodes with
learning continuing, as in the thesis; a separate greedy evaluation; the
exact optimum when known), learning_curve.png, and learner.ckpt (the final
checkpoint).  The defaults (SARSA, static opponents, 100,000 episodes) take
about 20 seconds.  Ctrl-C (or SIGTERM) stops after the current episode and
still saves everything, marked interrupted (exit code 130, or 143).

--learner utree learns a U-Tree with --criterion and its --threshold (default:
the criterion's tuned default).  --resume CHECKPOINT continues a saved run for
--episodes more episodes with the configuration stored in the checkpoint.
"""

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
midfielder about a minute and 2.2 GB of memory.  Results are cached (in
$SWARMTREE_CACHE_DIR or ~/.cache/swarmtree) and read back on later calls;
football runs report the cached optimum in their summary.json.
"""

SHOW_HELP = """\
Print a run folder's summary again, as 'swarmtree run' printed it when it
finished (or all of summary.json with --json).
"""


# ---------------------------------------------------------------- argument types


def _number(
    kind: type[int] | type[float],
    low: float,
    high: float,
    label: str,
    *,
    open_low: bool = False,
) -> Callable[[str], Any]:
    """An argparse type accepting a finite ``kind`` number in ``[low, high]``
    (``(low, high]`` with ``open_low``)."""

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {label}, got {text!r}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected {label}, got {text!r}")
        if not (low < value if open_low else low <= value) or not value <= high:
            raise argparse.ArgumentTypeError(f"expected {label}, got {text}")
        return value

    return parse


_episodes = _number(int, 1, MAX_EPISODES, f"an integer in 1..{MAX_EPISODES:,}")
_positive_int = _number(int, 1, 10**9, "a positive integer")
_nonnegative_int = _number(int, 0, MAX_EPISODES, "an integer >= 0")
_seed = _number(int, 0, 2**63 - 1, "an integer in 0..2**63-1")
_fraction = _number(float, 0.0, 1.0, "a number in [0, 1]")
_open_fraction = _number(float, 0.0, 1.0, "a number in (0, 1]", open_low=True)
_nonnegative_float = _number(float, 0.0, math.inf, "a number >= 0")
_positive_float = _number(float, 0.0, math.inf, "a number > 0", open_low=True)


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty string")
    return Path(text)


def _path_text(text: str) -> str:
    _path(text)
    return text


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _default(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(map(str, value))
    if isinstance(value, int) and not isinstance(value, bool) and value >= 10_000:
        return f"{value:_}".replace("_", ",")
    return str(value)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _sub(commands: Any, name: str, help: str, description: str) -> argparse.ArgumentParser:
    parser: argparse.ArgumentParser = commands.add_parser(
        name,
        help=help,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    return parser


# ---------------------------------------------------------------- run flags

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


def _add_run_flags(run: argparse.ArgumentParser, robot: bool = False) -> None:
    """The learner and task flags of ``run`` (``robot``: those a robot process takes)."""
    base = RunConfig()
    sarsa = SarsaConfig()
    tree = UTreeConfig()
    run.add_argument(
        "--task",
        choices=list(TASKS),
        default=base.task,
        help=f"football (the thesis's task) or taxi (Gymnasium Taxi-v4); default {base.task}",
    )
    run.add_argument(
        "--learner",
        choices=list(KINDS),
        default=base.learner,
        help="; ".join(f"{k}: {v.help}" for k, v in KINDS.items()) + f"; default {base.learner}",
    )
    run.add_argument(
        "--opponents",
        choices=OPPONENT_CHOICES,
        default=None,
        help="football opponents: two static, offender or midfielder players, "
        f"or one intelligent player; default {base.opponents}",
    )
    presets = ", ".join(
        f"{k} (+{p.correct:g} / {p.wrong:g} / step {p.step:g})" for k, p in REWARD_PRESETS.items()
    )
    run.add_argument(
        "--reward-preset",
        choices=list(REWARD_PRESETS),
        default=None,
        help=f"football rewards: {presets}; default {base.reward_preset}",
    )
    run.add_argument(
        "--max-cycles",
        type=_positive_int,
        default=None,
        help=f"football steps before an episode is truncated; default {base.max_cycles}",
    )
    run.add_argument(
        "--intelligent-error",
        type=_fraction,
        default=None,
        help="probability that the intelligent opponent takes a wrong action; "
        f"default {base.intelligent_error}",
    )
    run.add_argument(
        "--episodes",
        type=_episodes,
        default=base.episodes,
        help=(
            "most episodes the robot learns before it leaves on its own"
            if robot
            else "learning episodes"
        )
        + f"; default {_default(base.episodes)}",
    )
    run.add_argument(
        "--seed",
        type=_seed,
        default=base.seed,
        help=f"seed of every random stream; default {base.seed}",
    )
    run.add_argument(
        "--alpha",
        type=_open_fraction,
        default=sarsa.alpha,
        help=f"learning rate; default {sarsa.alpha}",
    )
    run.add_argument(
        "--gamma",
        type=_fraction,
        default=sarsa.gamma,
        help=f"discount factor; default {sarsa.gamma}",
    )
    run.add_argument(
        "--epsilon",
        type=_fraction,
        default=sarsa.epsilon,
        help=f"initial exploration rate; default {sarsa.epsilon}",
    )
    run.add_argument(
        "--epsilon-decay",
        type=_fraction,
        default=sarsa.epsilon_decay,
        help=f"epsilon factor after each episode (or step); default {sarsa.epsilon_decay}",
    )
    run.add_argument(
        "--epsilon-decay-per",
        choices=DECAY_UNITS,
        default=sarsa.epsilon_decay_per,
        help="apply --epsilon-decay after every episode (the thesis's text) or every step; "
        f"default {sarsa.epsilon_decay_per}",
    )
    thresholds = ", ".join(f"{n} {c.default_threshold:g}" for n, c in CRITERIA.items())
    tree_flags: dict[str, dict[str, Any]] = {
        "criterion": {"choices": list(CRITERIA), "help": "U-Tree splitting criterion"},
        "threshold": {
            "type": _nonnegative_float,
            "help": f"U-Tree confidence threshold (>= 0); default: the criterion's ({thresholds})",
            "no_default": True,
        },
        "tau": {"type": _positive_float, "help": "softmax temperature of SANDS and SMGR"},
        "min_side": {"type": _positive_int, "help": "fewest samples on each side of a split"},
        "capacity": {"type": _positive_int, "help": "samples per leaf"},
        "process_every": {"type": _positive_int, "help": "episodes between processing phases"},
        "tie_tolerance": {
            "type": _nonnegative_float,
            "help": "action values within this of a leaf's best count as tied in the greedy "
            "choice (0: exact ties, as the thesis; 0.005 escapes the no-op trap)",
        },
        "value_resolution": {
            "type": _nonnegative_float,
            "help": "KS, UKS, IGR, UIGR: sample values closer than this count as equal "
            "(0: every difference, as the thesis; 0.01 stops splits on rounding noise)",
        },
        "examine": {
            "choices": EXAMINE,
            "help": "processing phase: 'all' leaves (the thesis; leaves whose samples and sample "
            "values did not change are skipped, which gives the same result) or only those "
            "that gained samples ('changed': cheaper, inexact)",
        },
        "igr_values": {
            "choices": IGR_VALUES,
            "help": "IGR, UIGR: sample values in equal-width bins (--igr-bins) or one class per "
            "distinct value (eq. 4.4 as written)",
        },
        "igr_bins": {"type": _positive_int, "help": "IGR, UIGR: equal-width bins of the values"},
    }
    for name, spec in tree_flags.items():
        extra = {k: v for k, v in spec.items() if k in ("type", "choices")}
        text = spec["help"]
        if not spec.get("no_default"):
            text += f"; default {_default(getattr(tree, name))}"
        run.add_argument(_flag(name), default=None, help=text, **extra)
    run.add_argument(
        "--members",
        default=None,
        metavar="C:T,C:T",
        help="ensemble members as criterion:threshold, comma-separated (required with "
        "--learner ensemble), e.g. sands:0.01,smgr:0.1; a threshold may be left out",
    )
    if robot:
        return
    run.add_argument(
        "--resume",
        type=_path,
        default=None,
        metavar="CHECKPOINT",
        help="continue the run saved in CHECKPOINT (a file or a run folder)",
    )
    run.add_argument(
        "--test-fraction",
        type=_open_fraction,
        default=base.test_fraction,
        help=f"last fraction of episodes reported as the test phase; default {base.test_fraction}",
    )
    run.add_argument(
        "--greedy-episodes",
        type=_nonnegative_int,
        default=base.greedy_episodes,
        help=f"episodes of the greedy evaluation after learning; default {base.greedy_episodes}",
    )
    run.add_argument(
        "--out",
        type=_path,
        default=None,
        help="run folder; default runs/<task>-<opponents>-<learner>-s<seed>-<time>",
    )
    run.add_argument(
        "--force", action="store_true", help="overwrite --out if it already holds a run"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")


def _add_reproduce_flags(commands: Any) -> None:
    rep = _sub(commands, "reproduce", "reproduce a chapter of the thesis", REPRODUCE_HELP)
    chapters = rep.add_subparsers(dest="chapter", metavar="CHAPTER", required=True)
    p4 = {f.name: f.default for f in dataclasses.fields(Chapter4Plan)}
    ch4 = _sub(chapters, "chapter4", "Tables 4.1-4.4 and A.1-A.4 (U-Tree criteria)", REPRODUCE_HELP)
    ch4.add_argument("--out", type=_path, required=True, help="output folder")
    ch4.add_argument(
        "--seeds",
        type=_positive_int,
        default=None,
        help=f"seeds per method, opponent and threshold; default {p4['seeds']} (thesis 30); "
        "more seeds than OUT holds adds the new seeds' runs to it",
    )
    ch4.add_argument(
        "--episodes",
        type=_episodes,
        default=None,
        help=f"episodes per run; default {_default(p4['episodes'])} (the thesis's)",
    )
    ch4.add_argument(
        "--thresholds",
        type=_positive_int,
        default=None,
        help=f"thresholds per criterion from the best range; default {p4['thresholds']} "
        "(thesis 10)",
    )
    ch4.add_argument(
        "--opponents",
        type=_names,
        default=None,
        help=f"comma-separated opponents; default {_default(OPPONENTS)}",
    )
    ch4.add_argument(
        "--methods",
        type=_names,
        default=None,
        help=f"comma-separated methods; default all eight ({_default(METHODS)})",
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
        default=None,
        help=f"thresholds per criterion in the sweep grid; default {p4['sweep_points']}",
    )
    ch4.add_argument(
        "--sweep-episodes",
        type=_episodes,
        default=None,
        help="episodes per sweep run; default --episodes",
    )
    ch4.add_argument(
        "--epsilon-decay-per",
        choices=DECAY_UNITS,
        default=None,
        help="decay epsilon after every episode (the thesis's text) or every step "
        f"(a reading tested against Table 4.3); default {p4['epsilon_decay_per']}",
    )
    _examine_flag(ch4, p4["examine"])
    ch4.add_argument(
        "--thresholds-from",
        type=_path,
        default=None,
        metavar="JSON",
        help="take thresholds from an earlier thresholds.json and skip the sweep",
    )
    _compare_flag(ch4)
    ch4.add_argument(
        "--keep-checkpoints", action="store_true", help="keep learner.ckpt in every main run folder"
    )
    ch4.add_argument(
        "--report-only",
        action="store_true",
        help="write the report from the runs finished so far; start no run (the scale comes "
        "from OUT/plan.json, or from the flags for a folder that has none)",
    )
    from lab.cooperation import CELLS, StudyPlan

    sp = StudyPlan(out=Path("unused"))
    coop = _sub(
        chapters,
        "cooperation",
        "the thesis's claim on the service: cooperating robots beside the same robots alone",
        COOPERATION_HELP,
    )
    coop.add_argument("--out", type=_path, required=True, help="output folder")
    coop.add_argument("--seeds", type=_positive_int, default=None, help=f"default {sp.seeds}")
    coop.add_argument(
        "--robots",
        type=_positive_int,
        default=None,
        help=f"robots per trial; default {sp.robots}",
    )
    coop.add_argument("--rounds", type=_positive_int, default=None, help=f"default {sp.rounds}")
    coop.add_argument(
        "--round-episodes",
        type=_positive_int,
        default=None,
        help=f"default {_default(sp.round_episodes)}",
    )
    coop.add_argument(
        "--greedy-episodes",
        type=_nonnegative_int,
        default=None,
        help=f"greedy episodes per robot; default {sp.greedy_episodes}",
    )
    coop.add_argument(
        "--cells",
        type=_names,
        default=None,
        help="comma-separated cells; default all: " + ",".join(c.label for c in CELLS),
    )
    coop.add_argument(
        "--report-only", action="store_true", help="write the report from the trials finished"
    )
    ch2 = _sub(chapters, "chapter2", "Table 2.1, Figs 2.14-2.16 (mixed society)", CHAPTER2_HELP)
    _add_society_flags(ch2)
    ch3 = _sub(chapters, "chapter3", "Figs 3.4-3.10 (Compact Q-learning, Alice)", CHAPTER3_HELP)
    ch3.add_argument("--out", type=_path, required=True, help="output folder")
    ch3.add_argument(
        "--seeds", type=_positive_int, default=40, help="replicates per curve; default 40"
    )
    ch3.add_argument("--seed", type=int, default=0, help="base seed; default 0")
    ch3.add_argument(
        "--scale",
        type=_positive_float,
        default=1.0,
        help="fraction of the default durations (thesis minutes); default 1",
    )
    ch3.add_argument(
        "--figures",
        type=_names,
        default=None,
        help="comma-separated figures; default all: 3.4,3.6,3.8,3.9,3.10",
    )
    ch3.add_argument("--no-progress", action="store_true", help="no progress lines")
    p5 = {f.name: f.default for f in dataclasses.fields(Chapter5Plan)}
    ch5 = _sub(chapters, "chapter5", "Tables 5.1-5.2 (ensembles and CLASS)", REPRODUCE_HELP)
    ch5.add_argument("--out", type=_path, required=True, help="output folder")
    ch5.add_argument(
        "--seeds",
        type=_positive_int,
        default=None,
        help=f"seeds per configuration; default {p5['seeds']}",
    )
    ch5.add_argument(
        "--episodes",
        type=_episodes,
        default=None,
        help=f"episodes per individual and ensemble run; default {_default(p5['episodes'])}",
    )
    ch5.add_argument(
        "--class-episodes",
        type=_episodes,
        default=None,
        help=f"test episodes of each CLASS tree; default {_default(p5['class_episodes'])} "
        "(the thesis's)",
    )
    ch5.add_argument(
        "--criteria",
        type=_names,
        default=None,
        help=f"comma-separated criteria; default {_default(CRITERIA5)}",
    )
    _examine_flag(ch5, p5["examine"])
    ch5.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="processes running in parallel; default one per core",
    )
    ch5.add_argument(
        "--sweep-points",
        type=_positive_int,
        default=None,
        help=f"thresholds per criterion in the sweep grid; default {p5['sweep_points']}",
    )
    ch5.add_argument(
        "--sweep-episodes",
        type=_episodes,
        default=None,
        help="episodes per sweep run; default --episodes",
    )
    ch5.add_argument(
        "--thresholds-from",
        type=_path,
        default=None,
        metavar="JSON",
        help="take two thresholds per criterion from an earlier thresholds.json",
    )
    _compare_flag(ch5)
    ch5.add_argument(
        "--report-only",
        action="store_true",
        help="write the report from the runs finished so far; start no run (the scale comes "
        "from OUT/plan.json, or from the flags for a folder that has none)",
    )


def _compare_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--compare-with",
        type=_path,
        default=None,
        metavar="CSV",
        help="an earlier reproduction's runs.csv: the report puts the same runs of both side by "
        "side (section 'Before and after')",
    )


def _add_society_flags(parser: argparse.ArgumentParser, one: bool = False) -> None:
    parser.add_argument("--out", type=_path, required=True, help="output folder")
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
        type=_positive_int,
        default=1000,
        help="trials per condition; default 1,000 (the issue's minimum)",
    )
    if not one:
        parser.add_argument(
            "--conditions",
            type=_names,
            default=None,
            help="comma-separated conditions to (re)run into OUT; default all: "
            "o1-cockroach, o1-insbot, o2-pure, o2-mixed, o3-pure, o3-mixed, o4-mixed",
        )
    parser.add_argument(
        "--mixed-trials",
        type=_positive_int,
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
        "--workers", type=_positive_int, default=None, help="worker processes; default: cores"
    )
    parser.add_argument(
        "--report-only", action="store_true", help="write the report from OUT; simulate nothing"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress lines")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command."""
    parser = _Parser(
        prog="swarmtree",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    run = _sub(commands, "run", "train a learner and save results", RUN_HELP)
    _add_run_flags(run)

    show = _sub(commands, "show", "print a run folder's summary again", SHOW_HELP)
    show.add_argument("run", type=_path, help="a run folder")
    show.add_argument("--json", action="store_true", help="print all of summary.json")

    opt = _sub(commands, "optimum", "exact optimum of football by value iteration", OPTIMUM_HELP)
    opt.add_argument(
        "--opponents", choices=PASSIVE_KINDS, required=True, help="the two passive opponents' kind"
    )
    opt.add_argument("--json", action="store_true", help="print the result as JSON")
    opt.add_argument(
        "--recompute", action="store_true", help="solve again even if the result is cached"
    )

    _add_reproduce_flags(commands)
    pki = _sub(commands, "pki", "certificates for the secure service", PKI_HELP)
    pki_commands = pki.add_subparsers(dest="pki_command", metavar="ACTION", required=True)
    init = _sub(pki_commands, "init", "create a certificate authority", PKI_HELP)
    init.add_argument("dir", type=_path, help="the folder of the CA (created 0700)")
    init.add_argument("--days", type=_positive_int, default=3650, help="validity; default 3650")
    init.add_argument("--force", action="store_true", help="replace an existing CA")
    iss = _sub(pki_commands, "issue", "issue a key and certificate", PKI_HELP)
    iss.add_argument("dir", type=_path, help="the folder of the CA")
    from broker.acl import ROLES

    iss.add_argument("--role", choices=ROLES, required=True, help="what it is to the service")
    iss.add_argument(
        "--id", required=True, help="the robot's, coordinator's, operator's or game host's id"
    )
    iss.add_argument("--days", type=_positive_int, default=365, help="validity; default 365")
    iss.add_argument(
        "--san",
        action="append",
        default=None,
        help="a host name or IP address the certificate is valid for (repeatable); "
        "default localhost and 127.0.0.1",
    )
    iss.add_argument("--force", action="store_true", help="replace an existing identity")
    users = _sub(commands, "users", "passwords for a broker run with --users", USERS_HELP)
    users_commands = users.add_subparsers(dest="users_command", metavar="ACTION", required=True)
    uadd = _sub(users_commands, "add", "give a user a random password", USERS_HELP)
    uadd.add_argument("file", type=_path, help="the broker's users file (made 0600 if missing)")
    uadd.add_argument("--user", required=True, help="the user: a participant id of the roster")
    uadd.add_argument(
        "--password-file",
        type=_path,
        default=None,
        metavar="OUT",
        help="where the password goes (mode 0600); default USER.password beside FILE",
    )
    uadd.add_argument("--force", action="store_true", help="give an existing user a new password")
    soc = _sub(commands, "society", "simulate one condition of the mixed society", SOCIETY_HELP)
    _add_society_flags(soc, one=True)

    cls = _sub(commands, "class", "combine two learned trees (CLASS)", CLASS_HELP)
    cls.add_argument("first", type=_path, help="run folder or checkpoint of the first tree (T1)")
    cls.add_argument("second", type=_path, help="run folder or checkpoint of the second tree")
    cls.add_argument(
        "--out",
        type=_path_text,  # a trailing slash (folder) must survive: Path() drops it
        required=True,
        help="checkpoint file to write (a folder, or a path ending in /, gets learner.ckpt)",
    )
    cls.add_argument(
        "--expertness",
        choices=list(EXPERTNESS),
        default="absolute",
        help="leaf expertness for merging values; default absolute",
    )
    cls.add_argument(
        "--weighting",
        choices=list(WEIGHTINGS),
        default="all",
        help="weighted strategy sharing; default all (learning from all)",
    )
    cls.add_argument(
        "--balance",
        choices=FACTORS,
        default="similarity",
        help="balance factor before each pruning; default similarity",
    )
    cls.add_argument(
        "--seed",
        type=_seed,
        default=0,
        help="seed of the combined learner's generator; default 0",
    )
    cls.add_argument("--force", action="store_true", help="overwrite --out")

    tree_cmd = _sub(commands, "tree", "inspect learned trees", TREE_HELP)
    tree_sub = tree_cmd.add_subparsers(dest="tree_command", metavar="ACTION", required=True)
    tshow = _sub(tree_sub, "show", "print a tree and write its DOT file", TREE_HELP)
    tshow.add_argument("source", type=_path, help="a run folder or a checkpoint file")
    tshow.add_argument(
        "--depth",
        type=_positive_int,
        default=None,
        help="print only this many levels (DOT always holds the whole tree)",
    )
    exp = _sub(commands, "export", "write a learner as source code", EXPORT_HELP)
    exp_sub = exp.add_subparsers(dest="export_language", metavar="LANGUAGE", required=True)
    exc = _sub(exp_sub, "c", "the Compact Q-learner as C99 (thesis ch. 3)", EXPORT_HELP)
    exc.add_argument("--task", choices=list(COMPACT_TASKS), required=True, help="the table size")
    exc.add_argument("--out", type=_path, required=True, help="folder to write the files into")
    exc.add_argument("--seed", type=_seed, default=0, help="the learner's seed; default 0")
    exc.add_argument(
        "--initial", choices=INITIAL_MODES, default="fixed", help="initial table; default fixed"
    )
    exc.add_argument(
        "--init-value",
        type=_number(int, 0, 240, "an integer in 0..240"),
        default=0,
        help="the fixed initial value, or the largest random one; default 0",
    )
    exc.add_argument("--force", action="store_true", help="overwrite existing files")
    _add_service_commands(commands, tree_sub)
    return parser


EXPORT_HELP = """\
Write the Compact Q-learner of thesis ch. 3 as C99 for a micro-controller:
OUT/compact.h and OUT/compact.c (the 16-bit xorshift generator, roulette
selection and the saturating update, integer additions only, with the initial
table and the generator's state as data) and OUT/main.c, a host driver that
reads "state reward next_state" lines from stdin and prints one action per
line, then the final table in hex.  Build: cc -std=c99 -o learner OUT/*.c.
Fed the same steps it selects what CompactQ(..., seed=SEED) selects.
"""


PKI_HELP = """\
Certificates for the secure service (mutual TLS): 'pki init DIR' creates a
certificate authority in DIR (ca.key, readable by you only, and ca.pem);
'pki issue DIR --role robot|coordinator|reader|host|broker --id ID' issues a
key and a certificate signed by it (DIR/ROLE-ID.key and .pem; CN = the id, the
role in the certificate's OU).  Keys are never printed.  Give every robot,
the coordinator, each operator (reader), a hosted game's host and each broker
its own identity.
"""

USERS_HELP = """\
Passwords for a lab broker run with --users FILE --roster FILE (the simpler
alternative to --secure): 'users add FILE --user NAME' draws a random password
(32 characters), adds the line NAME:PASSWORD to FILE and writes the password
alone to NAME.password beside it, both readable by you only.  The password is
never printed: hand the password file to the robot, coordinator or operator
NAME, who gives --user NAME --password-file FILE.
"""

BROKER_HELP = """\
Run the broker: a Zenoh router that the robots, the coordinator and the
operator's commands connect to.  Prints the endpoint it listens on and runs
until SIGINT or SIGTERM (exit 0).  Listening anywhere but loopback exposes the
service to the network: do it deliberately (deploy/README.md).
"""

AGENT_HELP = """\
Run one learning robot as a process: it learns episode after episode in its
own game (the learner and task flags of 'swarmtree run'), declares itself on
the broker, publishes a heartbeat at least once a second, answers queries for
its tree with a snapshot taken between episodes, and takes commands from the
coordinator (pause, resume, adopt a round's result, stop).  With --state-dir
it checkpoints there every --checkpoint-every episodes and on SIGTERM, and
started again on the same folder it resumes from the checkpoint.

With --controller insbot --game --player robot_K it learns nothing: it drives
body K of a hosted mixed society (swarmtree game --env society) with the
InsBot controller of thesis ch. 2, seeded from --seed and K, and leaves when
the host says the game is over (no learner, tree, heartbeat or checkpoint).
"""

COORDINATOR_HELP = """\
Run the rounds of a trial: wait until every live robot has done
--round-episodes more episodes (or --deadline passes), gather the trees with
one query, combine them (class: CLASS over all trees; wss: weighted strategy
sharing over tables or same-shaped trees; none: gather only, the control),
and push the result back.  Each round appends a line to OUT/rounds.jsonl;
restarted on the same --out it continues with the next round.
"""

AGENTS_HELP = """\
List the live robots (of one trial, or of every trial) with their last
heartbeat: learner, episode, leaves, round, state and the heartbeat's age.
"""

TREE_GET_HELP = """\
Fetch one robot's tree from the running service (the robot keeps learning)
and print it as 'swarmtree tree show' does; --out writes a checkpoint that
'tree show', 'class' and 'run --resume' accept.
"""

GAME_HELP = """\
Host one PettingZoo game for many robot processes: grid football
(football_v1) with blue and red teams of 1 to 4 players, any slot scripted.
Each step the host sends every learning player its observation and reward in
one query and waits up to --step-timeout for their moves; a missing move is
played as Pick (it does nothing unless the free ball lies on the player's
cell) and counted.  A robot in a coordinator's round holds the game (at most
--hold seconds).  Robots join with `swarmtree agent --game --player blue_0`.
OUT gets episodes.csv (per episode: steps, goal, scorer, passes, missed
moves) and game.json (goals and passes per player, totals).

With --env society it hosts the mixed society of thesis ch. 2 (society_v0):
--cockroaches simulated by the env and --robots InsBots robot_0, robot_1, ...,
each driven by a robot process (`swarmtree agent --controller insbot --game
--player robot_0`) that answers each step with two wheel speeds; a missing move
stops the robot for that step (wheels 0, 0) and is counted.  An episode is one
trial of --hours.  OUT gets snapshots.csv (every --snapshot-s simulated
seconds: cockroaches and robots under each shelter) and game.json (steps,
missed moves per player, seconds, a digest of the final state).
"""

TRIAL_HELP = """\
Run a cooperative trial end to end, the service's main job.  Without
--connect it starts a broker on a free loopback port, one robot process per
member and the coordinator, runs the rounds, stops every process it started,
then runs the solo control (the same robots, seeds and episodes, rounds that
only gather) unless --no-control.  It writes OUT/report.md (cooperative beside
solo with 95% intervals, greedy evaluation beside the exact optimum, every
round), OUT/summary.json and plots.  The defaults (4 robots: SANDS, SMGR, VAR,
SANDS; CLASS rounds; 10 rounds of 300 episodes against static opponents)
take about 2.5 minutes on two cores.  Offenders need about ten times the
episodes (--opponents offender --round-episodes 1000: about 13 minutes).

With --game football it runs a hosted team game instead (football_v1: a game
host, a robot per learning player, a coordinator per cooperating team) in
three arms with the same seeds and episodes: coop (blue cooperates with
--mode), solo (independent learners) and scripted (blue scripted intelligent
players), against --red (scripted kinds, or learning).  OUT/report.md gives
the share of episodes each team won per round, goals and passes by player.
"""


def _examine_flag(parser: argparse.ArgumentParser, default: object) -> None:
    from agents.utree.learner import EXAMINE

    parser.add_argument(
        "--examine",
        choices=EXAMINE,
        default=None,
        help="leaves a processing phase examines: 'all' (the thesis) or 'changed' (only "
        f"leaves that gained samples, the rule before issue 9; much cheaper); default {default}",
    )


def _connect_flag(parser: argparse.ArgumentParser) -> None:
    from broker.config import DEFAULT_CONNECT

    parser.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"the broker's endpoint (repeatable); default {DEFAULT_CONNECT[0]}",
    )
    parser.add_argument(
        "--config",
        type=_path,
        default=None,
        metavar="FILE",
        help="a Zenoh JSON5 file laid over the built client configuration (deploy/robot.json5)",
    )


DEFAULT_READER = "reader"
"""An operator's id in a PKI directory unless told otherwise (``--as``): its certificate
is ``reader-reader.pem``."""


def _secure_flag(parser: argparse.ArgumentParser, role: str, whose: str) -> None:
    """``--secure DIR``: connect to a secure broker with ``role``'s identity in DIR."""
    from broker.secure import DEFAULT_CONNECT

    parser.add_argument(
        "--secure",
        type=_path,
        default=None,
        metavar="DIR",
        help=f"PKI directory ('swarmtree pki') holding ca.pem and {whose}: connect to a"
        f" secure broker over mutual TLS as a {role} (tls/ endpoints only; default"
        f" {DEFAULT_CONNECT[0]})",
    )


def _login_flags(parser: argparse.ArgumentParser, who: str) -> None:
    """``--user NAME --password-file FILE``: log in to a broker run with ``--users``."""
    parser.add_argument(
        "--user",
        default=None,
        metavar="NAME",
        help=f"the {who}'s user name at a broker run with --users (its id in the roster);"
        " needs --password-file",
    )
    parser.add_argument(
        "--password-file",
        type=_path,
        default=None,
        metavar="FILE",
        help="the file holding the password alone (mode 0600; 'swarmtree users add');"
        " a password is never given on the command line",
    )


def _reader_flags(parser: argparse.ArgumentParser) -> None:
    _secure_flag(parser, "reader", "your key and certificate reader-ID.key and .pem")
    _login_flags(parser, "reader")
    parser.add_argument(
        "--as",
        dest="as_id",
        default=None,
        metavar="ID",
        help=f"with --secure: your id as a reader in DIR; default {DEFAULT_READER}",
    )


def _add_service_commands(commands: Any, tree_sub: Any) -> None:
    from broker.config import DEFAULT_LEASE_MS, DEFAULT_LISTEN, DEFAULT_MAX_MESSAGE_SIZE
    from broker.coordinator import MODES, CoordinatorConf
    from broker.game import ENVS
    from broker.player import CONTROLLERS
    from broker.robot import RobotConf
    from lab.trial import TrialConf

    broker = _sub(commands, "broker", "run the broker (a Zenoh router)", BROKER_HELP)
    broker.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"endpoint to listen on (repeatable; port 0 picks one); default {DEFAULT_LISTEN[0]}",
    )
    broker.add_argument(
        "--config",
        type=_path,
        default=None,
        metavar="FILE",
        help="a Zenoh JSON5 file laid over the built router configuration (deploy/router.json5)",
    )
    broker.add_argument(
        "--lease",
        type=_positive_int,
        default=DEFAULT_LEASE_MS,
        metavar="MS",
        help=f"link lease in milliseconds; default {DEFAULT_LEASE_MS}",
    )
    broker.add_argument(
        "--max-message-size",
        type=_positive_int,
        default=DEFAULT_MAX_MESSAGE_SIZE,
        metavar="BYTES",
        help=f"largest message; default {DEFAULT_MAX_MESSAGE_SIZE}",
    )
    broker.add_argument(
        "--secure",
        type=_path,
        default=None,
        metavar="DIR",
        help="PKI directory ('swarmtree pki'): mutual TLS on tls/ endpoints (default"
        " tls/127.0.0.1:7447) and the roster's access control; needs --id and --roster",
    )
    broker.add_argument(
        "--id",
        default=None,
        metavar="BROKER_ID",
        help="the broker's id in DIR (its key and certificate DIR/broker-BROKER_ID.*)",
    )
    broker.add_argument(
        "--roster",
        type=_path,
        default=None,
        metavar="FILE",
        help="TOML roster: the trial and its participants' ids and roles (broker/acl.py)",
    )
    broker.add_argument(
        "--users",
        type=_path,
        default=None,
        metavar="FILE",
        help="a lab's alternative to --secure: accept only clients proving a password of FILE"
        " (lines user:password, mode 0600; 'swarmtree users add'), the roster's access control"
        " by user name; needs --roster.  A challenge/response keeps passwords off the wire,"
        " but every message is in the clear on tcp/: loopback only unless --insecure",
    )
    broker.add_argument(
        "--insecure",
        action="store_true",
        help="without --secure, listen beyond loopback anyway (a warning says so)",
    )
    broker.add_argument(
        "--peer",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another host's broker to mesh with, router to router (repeatable; tls/ with"
        " --secure); retried until it answers (deploy/README.md)",
    )

    rc = RobotConf(robot="x", trial="x")
    agent = _sub(commands, "agent", "run one learning robot", AGENT_HELP)
    agent.add_argument("--id", required=True, help="the robot's id (letters, digits, _ . -)")
    agent.add_argument("--trial", required=True, help="the trial it takes part in")
    _connect_flag(agent)
    _secure_flag(agent, "robot", "its key and certificate robot-ID.key and .pem")
    _login_flags(agent, "robot")
    agent.add_argument(
        "--state-dir",
        type=_path,
        default=None,
        help="checkpoint and episode log folder (resumed from when it holds a checkpoint)",
    )
    agent.add_argument(
        "--checkpoint-every",
        type=_positive_int,
        default=rc.checkpoint_every,
        help=f"episodes between checkpoints; default {rc.checkpoint_every}",
    )
    agent.add_argument(
        "--heartbeat",
        type=_positive_float,
        default=rc.heartbeat,
        metavar="S",
        help=f"seconds between heartbeats; default {rc.heartbeat}",
    )
    agent.add_argument(
        "--wait-timeout",
        type=_positive_float,
        default=rc.wait_timeout,
        metavar="S",
        help="longest wait for a round's result after sending its tree; "
        f"default {rc.wait_timeout:g}",
    )
    agent.add_argument(
        "--max-message-size",
        type=_positive_int,
        default=DEFAULT_MAX_MESSAGE_SIZE,
        metavar="BYTES",
        help="largest message it receives, and the largest tree it sends (a larger one is "
        f"refused with an error reply); default {DEFAULT_MAX_MESSAGE_SIZE}",
    )
    agent.add_argument(
        "--game",
        action="store_true",
        help="play a player of the game hosted for the trial (swarmtree game) instead of "
        "learning in an env of its own",
    )
    agent.add_argument("--player", default="", help="with --game: the player, e.g. blue_0")
    agent.add_argument(
        "--controller",
        choices=tuple(CONTROLLERS),
        default="",
        help="with --game: drive the player with this fixed controller instead of a "
        "learner (insbot: the InsBot of thesis ch. 2, for --env society games)",
    )
    agent.add_argument(
        "--game-timeout",
        type=_positive_float,
        default=rc.game_timeout,
        metavar="S",
        help=f"with --game: seconds to wait for the host at the start; default {rc.game_timeout:g}",
    )
    agent.add_argument(
        "--turn-timeout",
        type=_positive_float,
        default=rc.turn_timeout,
        metavar="S",
        help="with --game: seconds without a turn before the robot ends its episode; "
        f"default {rc.turn_timeout:g}",
    )
    agent.add_argument("--fault", default="", help=argparse.SUPPRESS)  # tests only
    _add_run_flags(agent, robot=True)

    cc = {f.name: f.default for f in dataclasses.fields(CoordinatorConf)}
    coord = _sub(commands, "coordinator", "run the rounds of a trial", COORDINATOR_HELP)
    coord.add_argument("--trial", required=True, help="the trial whose robots it coordinates")
    coord.add_argument("--mode", choices=MODES, default=cc["mode"], help=f"default {cc['mode']}")
    coord.add_argument(
        "--rounds", type=_positive_int, default=cc["rounds"], help=f"default {cc['rounds']}"
    )
    coord.add_argument(
        "--round-episodes",
        type=_positive_int,
        default=cc["round_episodes"],
        help=f"episodes every robot does between rounds; default {cc['round_episodes']}",
    )
    coord.add_argument(
        "--quorum",
        type=_positive_int,
        default=cc["quorum"],
        help=f"fewest trees a round combines; default {cc['quorum']}",
    )
    coord.add_argument(
        "--deadline",
        type=_positive_float,
        default=cc["deadline"],
        metavar="S",
        help=f"seconds a round waits for its episodes; default {cc['deadline']:g}",
    )
    coord.add_argument(
        "--expect",
        type=_nonnegative_int,
        default=cc["expect"],
        help="robots to wait for before the first round; default 0 (whoever is there)",
    )
    coord.add_argument(
        "--expertness",
        choices=list(EXPERTNESS),
        default=cc["expertness"],
        help=f"expertness measure of strategy sharing; default {cc['expertness']}",
    )
    coord.add_argument(
        "--weighting",
        choices=list(WEIGHTINGS),
        default=cc["weighting"],
        help=f"weighting of strategy sharing; default {cc['weighting']}",
    )
    coord.add_argument(
        "--robust",
        choices=ROBUST,
        default=cc["robust"] or None,
        help="with --mode wss: every robot adopts the coordinate-wise median or trimmed mean "
        "of the tables, ignoring expertness (resists one hostile robot of four); default: "
        "weighted by --weighting",
    )
    coord.add_argument(
        "--stall-after",
        type=_positive_float,
        default=cc["stall_after"],
        metavar="S",
        help=f"a robot silent for this long is stalled; default {cc['stall_after']:g}",
    )
    coord.add_argument(
        "--gather-timeout",
        type=_positive_float,
        default=cc["gather_timeout"],
        metavar="S",
        help=f"seconds a gather waits for the trees; default {cc['gather_timeout']:g}",
    )
    coord.add_argument(
        "--push-timeout",
        type=_positive_float,
        default=cc["push_timeout"],
        metavar="S",
        help=f"seconds a command waits for its acknowledgement; default {cc['push_timeout']:g}",
    )
    coord.add_argument(
        "--rate-limit",
        type=_nonnegative_float,
        default=cc["rate_limit"],
        metavar="N",
        help="heartbeats (and late results) a second each robot may send; the excess is "
        f"dropped and counted; 0: no limit; default {cc['rate_limit']:g}",
    )
    coord.add_argument(
        "--rate-burst",
        type=_positive_float,
        default=cc["rate_burst"],
        metavar="N",
        help=f"messages a robot may send at once above --rate-limit; default {cc['rate_burst']:g}",
    )
    coord.add_argument(
        "--queue-size",
        type=_nonnegative_int,
        default=cc["queue_size"],
        metavar="N",
        help="most messages waiting for the round loop, more are dropped and counted; "
        f"0: unbounded; default {cc['queue_size']}",
    )
    coord.add_argument(
        "--team",
        default="",
        help="coordinate only the robots playing for this team of a hosted game (blue, red)",
    )
    coord.add_argument("--fault", default="", help=argparse.SUPPRESS)  # tests only
    coord.add_argument("--stop-robots", action="store_true", help="stop every robot at the end")
    coord.add_argument(
        "--out", type=_path, required=True, help="rounds.jsonl and checkpoint folder"
    )
    _connect_flag(coord)
    _secure_flag(coord, "coordinator", "its key and certificate coordinator-ID.key and .pem")
    _login_flags(coord, "coordinator")
    coord.add_argument(
        "--id",
        default=None,
        metavar="ID",
        help=f"with --secure: the coordinator's id in DIR; default {cc['secure_id']}",
    )

    from broker.game import SHELTERS, GameConf

    gc = {f.name: f.default for f in dataclasses.fields(GameConf)}
    hours = GameConf(trial="x").duration_s / 3600
    game = _sub(commands, "game", "host one game for many robot processes", GAME_HELP)
    game.add_argument("--trial", required=True, help="the trial whose robots play")
    game.add_argument("--env", choices=ENVS, default=gc["env"], help=f"default {gc['env']}")
    game.add_argument(
        "--team-size", default="2,2", metavar="BLUE,RED", help="players per team; default 2,2"
    )
    game.add_argument(
        "--scripted",
        default="",
        metavar="P=KIND,...",
        help="scripted slots, e.g. red_0=intelligent,red_1=static (kinds: "
        + ", ".join(OPPONENT_CHOICES)
        + "); default none",
    )
    game.add_argument(
        "--field", default="7,5", metavar="W,H", help="field size (odd height); default 7,5"
    )
    game.add_argument(
        "--reward-preset",
        choices=list(REWARD_PRESETS),
        default=gc["reward_preset"],
        help=f"default {gc['reward_preset']}",
    )
    game.add_argument(
        "--max-cycles",
        type=_positive_int,
        default=gc["max_cycles"],
        help=f"steps before an episode is truncated; default {gc['max_cycles']}",
    )
    game.add_argument(
        "--order",
        choices=("random", "fixed"),
        default=gc["order"],
        help="order of resolving the players' actions each step; default random",
    )
    game.add_argument(
        "--episodes",
        type=_positive_int,
        default=None,
        help=f"episodes to host (society: trials); default {gc['episodes']} (society: 1)",
    )
    game.add_argument(
        "--cockroaches",
        type=_nonnegative_int,
        default=gc["cockroaches"],
        help=f"with --env society: cockroaches; default {gc['cockroaches']}",
    )
    game.add_argument(
        "--robots",
        type=_positive_int,
        default=gc["robots"],
        help=f"with --env society: InsBots (robot_0, ...); default {gc['robots']}",
    )
    game.add_argument(
        "--shelters",
        choices=SHELTERS,
        default=gc["shelters"],
        help=f"with --env society: the shelters; default {gc['shelters']}",
    )
    game.add_argument(
        "--hours",
        type=_positive_float,
        default=hours,
        help=f"with --env society: simulated hours of a trial; default {hours:g} (the thesis's)",
    )
    game.add_argument(
        "--dt",
        type=_positive_float,
        default=gc["dt"],
        metavar="S",
        help=f"with --env society: simulated seconds per step; default {gc['dt']:g}",
    )
    game.add_argument(
        "--snapshot-s",
        type=_positive_float,
        default=gc["snapshot_s"],
        metavar="S",
        help="with --env society: simulated seconds between two snapshots; "
        f"default {gc['snapshot_s']:g}",
    )
    game.add_argument("--seed", type=_seed, default=gc["seed"], help="the env's seed; default 0")
    game.add_argument(
        "--step-timeout",
        type=_positive_float,
        default=gc["step_timeout"],
        metavar="S",
        help=f"seconds a step waits for the moves; default {gc['step_timeout']:g}",
    )
    game.add_argument(
        "--hold",
        type=_positive_float,
        default=gc["hold"],
        metavar="S",
        help=f"longest hold for a robot in a round; default {gc['hold']:g}",
    )
    game.add_argument(
        "--expect",
        type=int,
        default=gc["expect"],
        help="players that must join before the first episode; default all",
    )
    game.add_argument(
        "--start-timeout",
        type=_positive_float,
        default=gc["start_timeout"],
        metavar="S",
        help=f"seconds to wait for them; default {gc['start_timeout']:g}",
    )
    game.add_argument(
        "--out",
        type=_path,
        default=None,
        help="folder of game.json and episodes.csv (society: snapshots.csv)",
    )
    _connect_flag(game)
    _secure_flag(game, "game host", "its key and certificate host-ID.key and .pem")
    game.add_argument(
        "--id",
        default=None,
        metavar="ID",
        help=f"with --secure: the host's id in DIR; default {gc['secure_id']}",
    )

    agents = _sub(commands, "agents", "list the live robots", AGENTS_HELP)
    agents.add_argument("--trial", default=None, help="one trial (default: every trial)")
    agents.add_argument("--json", action="store_true", help="print a JSON list")
    _connect_flag(agents)
    _reader_flags(agents)

    get = _sub(tree_sub, "get", "fetch a robot's tree from the service", TREE_GET_HELP)
    get.add_argument("robot", metavar="ID", help="the robot's id")
    get.add_argument("--trial", required=True, help="its trial")
    get.add_argument("--out", type=_path, default=None, help="write a checkpoint file here")
    get.add_argument("--samples", action="store_true", help="fetch its samples too (larger)")
    get.add_argument(
        "--depth", type=_positive_int, default=None, help="print only this many levels"
    )
    _connect_flag(get)
    _reader_flags(get)

    from lab.game_trial import GameTrialConf

    tc = {f.name: f.default for f in dataclasses.fields(TrialConf)}
    gt = {f.name: f.default for f in dataclasses.fields(GameTrialConf)}
    trial = _sub(commands, "trial", "run a cooperative trial and its solo control", TRIAL_HELP)
    trial.add_argument(
        "--robots", type=_positive_int, default=tc["robots"], help=f"default {tc['robots']}"
    )
    trial.add_argument(
        "--members",
        type=_names,
        default=None,
        help="criteria (criterion or criterion:threshold) or sarsa of the robots, cycled; "
        "default " + ",".join(TrialConf(out=Path("unused")).members) + " (with --game: "
        "sands, or sarsa for --mode wss)",
    )
    trial.add_argument("--mode", choices=MODES, default=tc["mode"], help=f"default {tc['mode']}")
    trial.add_argument(
        "--rounds",
        type=_positive_int,
        default=None,
        help=f"default {tc['rounds']} (with --game: {gt['rounds']})",
    )
    trial.add_argument(
        "--round-episodes",
        type=_positive_int,
        default=None,
        help=f"default {_default(tc['round_episodes'])} (with --game: {gt['round_episodes']})",
    )
    trial.add_argument(
        "--game",
        choices=ENVS,
        default=None,
        help="a hosted team game instead: one game host, a robot per learning player, a "
        "coordinator per cooperating team; arms coop, solo (independent learners) and "
        "scripted (blue scripted intelligent players; see --arms)",
    )
    trial.add_argument(
        "--team-size", default="2,2", metavar="BLUE,RED", help="with --game; default 2,2"
    )
    trial.add_argument(
        "--red",
        default=gt["red"],
        help="with --game: the red team, 'learning' or scripted kinds for its slots, cycled; "
        f"default {gt['red']}",
    )
    trial.add_argument(
        "--red-mode",
        choices=MODES,
        default=gt["red_mode"],
        help=f"with --game and --red learning: red's cooperation; default {gt['red_mode']}",
    )
    trial.add_argument(
        "--field", default="7,5", metavar="W,H", help="with --game: field size; default 7,5"
    )
    trial.add_argument(
        "--max-cycles",
        type=_positive_int,
        default=gt["max_cycles"],
        help=f"with --game: steps before an episode is truncated; default {gt['max_cycles']}",
    )
    trial.add_argument(
        "--arms",
        type=_names,
        default=None,
        help="with --game: arms to run, of coop, solo, scripted; default all three",
    )
    trial.add_argument(
        "--opponents",
        choices=OPPONENT_CHOICES,
        default=tc["opponents"],
        help=f"default {tc['opponents']}",
    )
    trial.add_argument(
        "--reward-preset",
        choices=list(REWARD_PRESETS),
        default=None,
        help=f"default {tc['reward_preset']} (with --game: {gt['reward_preset']})",
    )
    trial.add_argument(
        "--seed", type=_seed, default=tc["seed"], help="robot i gets seed + i; default 0"
    )
    trial.add_argument(
        "--name", default=tc["name"], help=f"the trial's name on the broker; default {tc['name']}"
    )
    trial.add_argument(
        "--quorum",
        type=_positive_int,
        default=None,
        help="fewest trees a round combines; default half the robots (at least 2 for class)",
    )
    trial.add_argument(
        "--greedy-episodes",
        type=_nonnegative_int,
        default=tc["greedy_episodes"],
        help=f"greedy evaluation episodes per robot; default {tc['greedy_episodes']}",
    )
    trial.add_argument(
        "--robot-args",
        default="",
        metavar="FLAGS",
        help='further flags for every robot, quoted, e.g. "--epsilon 0.1 --tie-tolerance 0"',
    )
    trial.add_argument("--no-control", action="store_true", help="skip the solo control")
    trial.add_argument("--no-progress", action="store_true", help="no progress bar")
    trial.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="use this broker and the robots already there (no control)",
    )
    trial.add_argument(
        "--secure",
        type=_path,
        default=None,
        metavar="DIR",
        help="run everything over mutual TLS with access control: the trial makes in DIR"
        " what is missing of a CA and the identities of its broker, coordinator and robots"
        " (and with --game its host); with --connect DIR holds the coordinator's identity"
        " coordinator-coordinator.*",
    )
    _login_flags(trial, "coordinator")  # with --connect only (TrialConf)
    trial.add_argument("--out", type=_path, default=None, help="default trials/<name>-<time>")
    _ = (DEFAULT_LEASE_MS, DEFAULT_MAX_MESSAGE_SIZE)


# ---------------------------------------------------------------- commands


def run_config(args: argparse.Namespace, robot: bool = False) -> RunConfig:
    """The run configuration the ``run`` flags describe (not for ``--resume``)."""
    given = [n for n in (*FOOTBALL_ONLY, *UTREE_ONLY) if getattr(args, n) is not None]
    if args.task != "football":
        wrong = [n for n in given if n in FOOTBALL_ONLY]
        if wrong:
            flags = ", ".join(map(_flag, wrong))
            raise ConfigError(f"{flags}: only for --task football, not --task {args.task}")
    allowed = {"utree": UTREE_ONLY, "ensemble": TREE_SETTINGS}.get(args.learner, ())
    wrong = [n for n in given if n in UTREE_ONLY and n not in allowed]
    if wrong:
        flags = ", ".join(map(_flag, wrong))
        hint = "--learner utree" if args.learner == "sarsa" else "--members"
        raise ConfigError(f"{flags}: not for --learner {args.learner} (see {hint})")
    if args.learner == "ensemble" and args.members is None:
        raise ConfigError(
            "--learner ensemble needs --members, the criteria of its trees, "
            "e.g. --members sands:0.01,smgr:0.1"
        )
    if args.members is not None and args.learner != "ensemble":
        raise ConfigError("--members goes with --learner ensemble (and only with it)")
    members: tuple[tuple[str, float | None], ...] = ()
    if args.members is not None:
        from agents.ensemble import parse_members

        members = tuple((m.criterion, m.threshold) for m in parse_members(args.members))
    football = {k: getattr(args, k) for k in FOOTBALL_ONLY if getattr(args, k) is not None}
    tree = {k: getattr(args, k) for k in UTREE_ONLY if getattr(args, k) is not None}
    if robot and getattr(args, "game", False) and "capacity" not in tree:
        from broker.game import GAME_CAPACITY

        tree["capacity"] = GAME_CAPACITY  # the thesis's 60 samples per action, 7 actions
    return RunConfig(
        task=args.task,
        learner=args.learner,
        episodes=args.episodes,
        seed=args.seed,
        test_fraction=RunConfig.test_fraction if robot else args.test_fraction,
        greedy_episodes=RunConfig.greedy_episodes if robot else args.greedy_episodes,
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


def _run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from lab import commands
    from swarmtree.run.checkpoints import load_run

    if args.resume is not None:
        given = [n for n in (*FOOTBALL_ONLY, *UTREE_ONLY) if getattr(args, n) is not None]
        if args.members is not None:
            given.append("members")
        if given:
            flags = ", ".join(map(_flag, given))
            raise ConfigError(f"{flags}: a resumed run keeps the configuration of its checkpoint")
        config = dataclasses.replace(load_run(args.resume).config, episodes=args.episodes)
    else:
        config = run_config(args)
    out = args.out
    if out is None:
        out = Path("runs") / f"{config.name}-{datetime.now():%Y%m%d-%H%M%S}"
    return commands.run(
        config,
        out,
        resume=args.resume,
        progress=not args.no_progress,
        force=args.force,
        argv=["swarmtree", *argv],
    )


def _society(args: argparse.Namespace, argv: Sequence[str], conditions: Any = None) -> int:
    from lab import chapter2
    from lab.jobs import default_workers

    if not 0 < args.hours <= 48:
        raise ConfigError(f"--hours must be in (0, 48], got {args.hours}")
    if not 0 < args.dt <= 1:
        raise ConfigError(f"--dt must be in (0, 1] seconds, got {args.dt}")
    workers = args.workers or default_workers()
    names = conditions if conditions is not None else (args.condition,)
    plan = chapter2.Chapter2Plan(
        out=args.out,
        trials=args.trials,
        mixed_trials=args.mixed_trials,
        duration_s=args.hours * 3600.0,
        o1_duration_s=min(args.hours, 2.0) * 3600.0,
        dt=args.dt,
        seed=args.seed,
        workers=workers,
        chunks=max(workers, 1),
        conditions=tuple(names),
        report_only=args.report_only,
        progress=not args.no_progress,
    )
    report = chapter2.run_chapter2(plan, command=" ".join(["swarmtree", *argv]))
    print(f"report written to {report}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from agents.compact.export import export_learner, task_size
    from agents.compact.learner import CompactQ

    n_states, n_actions = task_size(args.task)
    learner = CompactQ(n_states, n_actions, args.seed, args.initial, args.init_value)
    files = export_learner(learner)
    existing = [name for name in files if (args.out / name).exists()]
    if existing and not args.force:
        raise FileExistsError(f"{args.out} already holds {', '.join(existing)}; use --force")
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (args.out / name).write_text(text)
    print(f"{args.task} ({n_states} x {n_actions}) written to {args.out}: {', '.join(files)}")
    return 0


def _pki(args: argparse.Namespace) -> int:
    from broker import pki

    if args.pki_command == "init":
        path = pki.init_ca(args.dir, days=args.days, force=args.force)
        print(f"certificate authority written to {path} (its key is readable by you only)")
        return 0
    sans = tuple(args.san) if args.san else pki.DEFAULT_SANS
    who = pki.issue(
        args.dir, role=args.role, id=args.id, days=args.days, sans=sans, force=args.force
    )
    print(
        f"{who.role} {who.id}: {who.certificate} and {who.key} (valid until "
        f"{who.not_after:%Y-%m-%d})"
    )
    return 0


def _users(args: argparse.Namespace) -> int:
    from broker import usrpwd

    path = usrpwd.add_user(args.file, args.user, args.password_file, force=args.force)
    print(f"user {args.user} added to {args.file}; its password is in {path} (yours only)")
    return 0


def _reproduce(args: argparse.Namespace, argv: Sequence[str] = ()) -> int:
    from lab import chapter4, chapter5, commands
    from lab.jobs import default_workers

    if args.chapter == "chapter3":
        from lab import chapter3

        plan3 = chapter3.Chapter3Plan(
            out=args.out,
            seeds=args.seeds,
            seed=args.seed,
            scale=args.scale,
            figures=args.figures or chapter3.FIGURES,
            progress=not args.no_progress,
        )
        report3 = chapter3.run_chapter3(plan3, command=" ".join(["swarmtree", *argv]))
        print(f"report written to {report3}")
        return 0

    if args.chapter == "chapter2":
        from lab import chapter2

        every = (*chapter2.O1_CONDITIONS, *chapter2.CONDITIONS)
        return _society(args, argv, args.conditions or every)

    if args.chapter == "cooperation":
        from lab import cooperation

        plan_fields = ("seeds", "robots", "rounds", "round_episodes", "greedy_episodes", "cells")
        flags = {k: getattr(args, k) for k in plan_fields if getattr(args, k) is not None}
        fields = dataclasses.fields(cooperation.StudyPlan)
        known = {f.name: f.default for f in fields if f.name in plan_fields}
        study_scale = chapter4.resolve_scale(args.out, flags, args.report_only, known)
        study_scale["cells"] = tuple(study_scale["cells"])
        study = cooperation.StudyPlan(out=args.out, **study_scale)
        report = cooperation.write_report(study) if args.report_only else cooperation.run(study)
        print(f"report written to {report}")
        return 0

    workers = args.workers or default_workers()
    chapter5_ = args.chapter == "chapter5"
    cls: Any = Chapter5Plan if chapter5_ else Chapter4Plan
    names = chapter5.SCALE5 if chapter5_ else chapter4.SCALE
    given = {k: getattr(args, k) for k in names if getattr(args, k, None) is not None}
    defaults = {f.name: f.default for f in dataclasses.fields(cls) if f.name in names}
    growable = () if chapter5_ else chapter4.GROWABLE_SCALE
    scale = chapter4.resolve_scale(args.out, given, args.report_only, defaults, growable=growable)
    scale = {k: tuple(v) if isinstance(v, list) else v for k, v in scale.items()}
    if args.compare_with is not None:
        from lab import compare

        # A bad file is refused before any run starts.
        compare.load(args.compare_with, compare.LAYOUTS[args.chapter])
    if chapter5_:
        plan5 = Chapter5Plan(
            out=args.out,
            workers=workers,
            report_only=args.report_only,
            compare_with=args.compare_with,
            **scale,
        )
        if args.thresholds_from is not None:
            plan5 = chapter5.with_presets(plan5, args.thresholds_from)
        return commands.reproduce("chapter5", plan5)
    plan = Chapter4Plan(
        out=args.out,
        workers=workers,
        compare_with=args.compare_with,
        keep_checkpoints=args.keep_checkpoints,
        report_only=args.report_only,
        **scale,
    )
    if args.thresholds_from is not None:
        plan = chapter4.with_presets(plan, args.thresholds_from)
    return commands.reproduce("chapter4", plan)


def _connect(args: argparse.Namespace) -> tuple[str, ...]:
    from broker import config, secure

    if args.connect:
        return tuple(args.connect)
    return secure.DEFAULT_CONNECT if getattr(args, "secure", None) else config.DEFAULT_CONNECT


def _reader(args: argparse.Namespace) -> Any:
    """The reader's identity of ``--secure DIR --as ID`` (checked), or None without it."""
    if args.secure is None:
        if args.as_id is not None:
            raise ConfigError("--as names your certificate in --secure DIR: give --secure too")
        return None
    from broker import pki

    return pki.load_identity(args.secure, role="reader", id=args.as_id or DEFAULT_READER)


def _login(args: argparse.Namespace, own_id: str | None = None) -> Any:
    """The ``broker.usrpwd.Login`` of ``--user NAME --password-file FILE``, or None.

    ``own_id``: the id the user name must be (a robot's: the roster grants its keys
    to the user of that name)."""
    user, password_file = getattr(args, "user", None), getattr(args, "password_file", None)
    if user is None and password_file is None:
        return None
    if user is None or password_file is None:
        raise ConfigError("--user NAME and --password-file FILE go together: give both")
    if getattr(args, "secure", None) is not None:
        raise ConfigError(
            "give --secure DIR (mutual TLS) or --user NAME --password-file FILE"
            " (user/password), not both"
        )
    if own_id is not None and user != own_id:
        raise ConfigError(
            f"--user {user} is not the robot's --id {own_id}: the broker's roster grants a"
            " robot its keys by its user name, so log in as the robot's id"
        )
    from broker.usrpwd import Login

    return Login(user, password_file)


def _service(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """The service's commands."""
    if args.command == "broker":
        from broker import router, secure
        from broker.config import DEFAULT_LISTEN

        default_listen = secure.DEFAULT_LISTEN if args.secure else DEFAULT_LISTEN
        return router.main(
            router.RouterConf(
                listen=tuple(args.listen) if args.listen else default_listen,
                config_file=args.config,
                lease_ms=args.lease,
                max_message_size=args.max_message_size,
                secure=args.secure,
                secure_id=args.id,
                roster=args.roster,
                users=args.users,
                insecure=args.insecure,
                peers=tuple(args.peer),
            )
        )
    if args.command == "agent":
        from broker import robot

        return robot.main(
            robot.RobotConf(
                robot=args.id,
                trial=args.trial,
                run=run_config(args, robot=True),
                connect=_connect(args),
                state_dir=args.state_dir,
                checkpoint_every=args.checkpoint_every,
                heartbeat=args.heartbeat,
                wait_timeout=args.wait_timeout,
                max_message_size=args.max_message_size,
                config_file=args.config,
                secure=args.secure,
                login=_login(args, own_id=args.id),
                game=args.game,
                player=args.player,
                game_timeout=args.game_timeout,
                turn_timeout=args.turn_timeout,
                controller=args.controller,
                fault=args.fault,
            )
        )
    if args.command == "game":
        from broker import game

        if args.id is not None and args.secure is None:
            raise ConfigError(
                "--id names the host's certificate in --secure DIR: give --secure too"
            )
        return game.main(
            game.GameConf(
                trial=args.trial,
                env=args.env,
                team_size=game.parse_team_size(args.team_size),
                scripted=game.parse_scripted(args.scripted),
                field_size=game.parse_pair(args.field, "--field", "W,H (e.g. 9,7)"),
                reward_preset=args.reward_preset,
                max_cycles=args.max_cycles,
                order=args.order,
                episodes=args.episodes or game.DEFAULT_EPISODES[args.env],
                seed=args.seed,
                step_timeout=args.step_timeout,
                hold=args.hold,
                expect=args.expect,
                start_timeout=args.start_timeout,
                out=args.out,
                connect=_connect(args),
                config_file=args.config,
                secure=args.secure,
                secure_id=args.id or game.HOST_ID,
                cockroaches=args.cockroaches,
                robots=args.robots,
                shelters=args.shelters,
                duration_s=args.hours * 3600.0,
                dt=args.dt,
                snapshot_s=args.snapshot_s,
            )
        )
    if args.command == "coordinator":
        from broker import coordinator

        if args.id is not None and args.secure is None:
            raise ConfigError(
                "--id names the coordinator's certificate in --secure DIR: give --secure too"
            )
        return coordinator.main(
            coordinator.CoordinatorConf(
                trial=args.trial,
                out=args.out,
                mode=args.mode,
                rounds=args.rounds,
                round_episodes=args.round_episodes,
                quorum=args.quorum,
                deadline=args.deadline,
                expect=args.expect,
                expertness=args.expertness,
                weighting=args.weighting,
                robust=args.robust or "",
                stall_after=args.stall_after,
                gather_timeout=args.gather_timeout,
                push_timeout=args.push_timeout,
                rate_limit=args.rate_limit,
                rate_burst=args.rate_burst,
                queue_size=args.queue_size,
                stop_robots=args.stop_robots,
                team=args.team,
                connect=_connect(args),
                config_file=args.config,
                secure=args.secure,
                secure_id=args.id or coordinator.DEFAULT_ID,
                login=_login(args),
                fault=args.fault,
            )
        )
    if args.command == "agents":
        return _agents(args)
    if args.command == "tree" and args.tree_command == "get":
        return _tree_get(args)
    if args.command == "trial" and args.game:
        return _game_trial(args)
    if args.command == "trial":
        from lab import trial

        out = args.out or Path("trials") / f"{args.name}-{datetime.now():%Y%m%d-%H%M%S}"
        tc = trial.TrialConf(out=out)
        return trial.main(
            trial.TrialConf(
                out=out,
                robots=args.robots,
                members=args.members or tc.members,
                mode=args.mode,
                rounds=args.rounds or tc.rounds,
                round_episodes=args.round_episodes or tc.round_episodes,
                opponents=args.opponents,
                reward_preset=args.reward_preset or tc.reward_preset,
                seed=args.seed,
                name=args.name,
                connect=tuple(args.connect or ()),
                control=not args.no_control,
                greedy_episodes=args.greedy_episodes,
                quorum=args.quorum or 0,
                robot_args=tuple(shlex.split(args.robot_args)),
                progress=not args.no_progress,
                secure=args.secure,
                login=_login(args),
            )
        )
    raise ConfigError(f"unknown command {args.command!r}")


def _game_trial(args: argparse.Namespace) -> int:
    from broker.game import parse_pair, parse_team_size
    from lab import game_trial

    if args.user is not None or args.password_file is not None or args.connect:
        raise ConfigError(
            "--user and --connect are not for --game: a game trial starts a broker of its own"
            " for each arm (use --secure DIR for mutual TLS and access control)"
        )
    name = args.name if args.name != "trial" else "game"
    out = args.out or Path("trials") / f"{name}-{datetime.now():%Y%m%d-%H%M%S}"
    gt = game_trial.GameTrialConf(out=out)
    arms = args.arms or ("coop", "solo", "scripted")
    if args.no_control:
        arms = tuple(a for a in arms if a != "solo")
    return game_trial.main(
        game_trial.GameTrialConf(
            out=out,
            team_size=parse_team_size(args.team_size),
            red=args.red,
            mode=args.mode,
            red_mode=args.red_mode,
            members=tuple(args.members or ()),
            rounds=args.rounds or gt.rounds,
            round_episodes=args.round_episodes or gt.round_episodes,
            reward_preset=args.reward_preset or gt.reward_preset,
            field_size=parse_pair(args.field, "--field", "W,H (e.g. 9,7)"),
            max_cycles=args.max_cycles,
            seed=args.seed,
            name=name,
            arms=tuple(arms),
            robot_args=tuple(shlex.split(args.robot_args)),
            progress=not args.no_progress,
            secure=args.secure,
        )
    )


def _agents(args: argparse.Namespace) -> int:
    import json

    from broker.client import live_robots, trials_with_robots
    from broker.session import open_client

    identity, login = _reader(args), _login(args)
    if (identity is not None or login is not None) and not args.trial:
        which = "--secure" if identity is not None else "--user"
        raise ConfigError(
            f"with {which} give --trial: a broker with access control lets a reader see the"
            " robots of its own trial only"
        )
    connect = _connect(args)
    with open_client(connect, config_file=args.config, identity=identity, login=login) as session:
        robots = live_robots(session, args.trial)
        if not robots and args.trial:
            others = trials_with_robots(session)
            raise ConfigError(
                f"trial {args.trial!r} has no live robots; trials with robots: "
                + (", ".join(others) if others else "none")
            )
    rows = [r.row() for r in robots]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    if not rows:
        print("no live robots")
        return 0
    header = ("trial", "id", "learner", "episode", "leaves", "round", "state", "heartbeat_age_s")
    table = [[str(row[h]) if row[h] is not None else "-" for h in header] for row in rows]
    widths = [max(len(h), *(len(r[k]) for r in table)) for k, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    for r in table:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)))
    return 0


def _tree_get(args: argparse.Namespace) -> int:
    from agents.learners import restore
    from agents.utree import render
    from broker import keys
    from broker.client import fetch_tree
    from broker.session import open_client
    from swarmtree.run.checkpoints import run_state, save

    keys.check_name(args.robot, "robot id")
    keys.check_name(args.trial, "trial name")
    identity, login = _reader(args), _login(args)
    connect = _connect(args)
    with open_client(connect, config_file=args.config, identity=identity, login=login) as session:
        snap = fetch_tree(session, args.trial, args.robot, samples=args.samples)
    learner = restore(snap.state)
    print(
        f"robot {snap.robot} of trial {snap.trial}: {snap.learner} "
        f"({snap.criterion or 'table'}), episode {snap.episode}, version {snap.version}, "
        f"round {snap.round}, {learner.size} {learner.size_name}"
    )
    for k, member in enumerate(learner.members):
        if len(learner.members) > 1:
            print(f"member {k + 1} ({member.config.criterion}):")
        print(render.text(member.tree, snap.feature_names, snap.action_names, max_depth=args.depth))
    if args.out is not None:
        import numpy as np

        config = RunConfig.from_dict(snap.run) if snap.run else RunConfig(learner=snap.learner)
        state = run_state(
            config,
            learner,
            snap.episode,
            snap.feature_names,
            snap.action_names,
            np.random.default_rng(0),
        )
        state["fetched"] = {"robot": snap.robot, "trial": snap.trial, "version": snap.version}
        save(args.out, state)
        print(f"checkpoint written to {args.out}", file=sys.stderr)
    return 0


def _dispatch(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from lab import commands

    if args.command in ("broker", "agent", "coordinator", "agents", "trial", "game") or (
        args.command == "tree" and args.tree_command == "get"
    ):
        return _service(args, argv)

    if args.command == "run":
        return _run(args, argv)
    if args.command == "show":
        return commands.show(args.run, args.json)
    if args.command == "optimum":
        return commands.optimum(args.opponents, args.json, args.recompute)
    if args.command == "tree":
        return commands.tree_show(args.source, args.depth)
    if args.command == "reproduce":
        return _reproduce(args, argv)
    if args.command == "society":
        return _society(args, argv)
    if args.command == "pki":
        return _pki(args)
    if args.command == "users":
        return _users(args)
    if args.command == "export":
        return _export(args)
    if args.command == "class":
        return commands.class_(
            args.first,
            args.second,
            args.out,
            expertness=args.expertness,
            weighting=args.weighting,
            factor=args.balance,
            seed=args.seed,
            force=args.force,
        )
    raise ConfigError(f"unknown command {args.command!r}")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swarmtree`` console script."""
    from lab.jobs import JobsInterrupted

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    name = " ".join(a for a in (args.command, getattr(args, "chapter", None)) if a)
    try:
        return _dispatch(args, argv)
    except (SwarmtreeError, FileExistsError) as error:
        parser.exit(2, f"swarmtree {name}: error: {error}\n")
    except JobsInterrupted as error:
        parser.exit(130, f"swarmtree {name}: {error}\n")
    except KeyboardInterrupt:
        parser.exit(130, f"swarmtree {name}: interrupted\n")
    except MemoryError:
        parser.exit(1, f"swarmtree {name}: error: out of memory\n")
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (Python's documented remedy)
        return 141
    except OSError as error:
        where = f" ({error.filename})" if error.filename else ""
        parser.exit(1, f"swarmtree {name}: error: {error.strerror or error}{where}\n")


if __name__ == "__main__":
    sys.exit(main())
