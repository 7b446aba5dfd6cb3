"""Local learning runs: ``run`` (train, evaluate, save a run folder), ``show`` (its
summary again), ``optimum`` (football's exact optimum), ``class`` (combine two learned
trees) and ``export`` (a learner as C source).

The bodies live in the lab (``lab.commands``) and in ``agents.compact.export``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from swarmtree.cli.flags import flag, number, path, path_text, seed, sub
from swarmtree.cli.learner import add_run_flags, given_settings, run_config

if TYPE_CHECKING:
    from swarmtree.cli.flags import Commands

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

SHOW_HELP = """\
Print a run folder's summary again, as 'swarmtree run' printed it when it
finished (or all of summary.json with --json).
"""

OPTIMUM_HELP = """\
Compute by value iteration the smallest expected number of learner actions
per episode (over the start distribution) for a learner that ends every
episode by scoring in its own goal.  Static and offender take about a second;
midfielder about a minute and 2.2 GB of memory.  Results are cached (in
$SWARMTREE_CACHE_DIR or ~/.cache/swarmtree) and read back on later calls;
football runs report the cached optimum in their summary.json.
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

EXPORT_HELP = """\
Write the Compact Q-learner of thesis ch. 3 as C99 for a micro-controller:
OUT/compact.h and OUT/compact.c (the 16-bit xorshift generator, roulette
selection and the saturating update, integer additions only, with the initial
table and the generator's state as data) and OUT/main.c, a host driver that
reads "state reward next_state" lines from stdin and prints one action per
line, then the final table in hex.  Build: cc -std=c99 -o learner OUT/*.c.
Fed the same steps it selects what CompactQ(..., seed=SEED) selects.
"""


# ---------------------------------------------------------------- parsers


def add_run(commands: Commands) -> None:
    """``swarmtree run``: the learner and task flags, and where the run goes."""
    parser = sub(commands, "run", "train a learner and save results", RUN_HELP, run)
    add_run_flags(parser)


def add_show(commands: Commands) -> None:
    """``swarmtree show RUN``."""
    parser = sub(commands, "show", "print a run folder's summary again", SHOW_HELP, show)
    parser.add_argument("run", type=path, help="a run folder")
    parser.add_argument("--json", action="store_true", help="print all of summary.json")


def add_optimum(commands: Commands) -> None:
    """``swarmtree optimum --opponents KIND``."""
    from env.football.optimum import PASSIVE_KINDS

    opt = sub(
        commands,
        "optimum",
        "exact optimum of football by value iteration",
        OPTIMUM_HELP,
        optimum,
    )
    opt.add_argument(
        "--opponents", choices=PASSIVE_KINDS, required=True, help="the two passive opponents' kind"
    )
    opt.add_argument("--json", action="store_true", help="print the result as JSON")
    opt.add_argument(
        "--recompute", action="store_true", help="solve again even if the result is cached"
    )


def add_class(commands: Commands) -> None:
    """``swarmtree class FIRST SECOND --out CHECKPOINT``."""
    from agents.classtree.balance import FACTORS
    from agents.sharing import EXPERTNESS, WEIGHTINGS

    cls = sub(commands, "class", "combine two learned trees (CLASS)", CLASS_HELP, class_)
    cls.add_argument("first", type=path, help="run folder or checkpoint of the first tree (T1)")
    cls.add_argument("second", type=path, help="run folder or checkpoint of the second tree")
    cls.add_argument(
        "--out",
        type=path_text,  # a trailing slash (folder) must survive: Path() drops it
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
        type=seed,
        default=0,
        help="seed of the combined learner's generator; default 0",
    )
    cls.add_argument("--force", action="store_true", help="overwrite --out")


def add_export(commands: Commands) -> None:
    """``swarmtree export c --task TASK --out DIR``."""
    from agents.compact.export import TASKS
    from agents.compact.learner import INITIAL_MODES

    exp = sub(commands, "export", "write a learner as source code", EXPORT_HELP)
    languages = exp.add_subparsers(dest="export_language", metavar="LANGUAGE", required=True)
    exc = sub(languages, "c", "the Compact Q-learner as C99 (thesis ch. 3)", EXPORT_HELP, export_c)
    exc.add_argument("--task", choices=list(TASKS), required=True, help="the table size")
    exc.add_argument("--out", type=path, required=True, help="folder to write the files into")
    exc.add_argument("--seed", type=seed, default=0, help="the learner's seed; default 0")
    exc.add_argument(
        "--initial", choices=INITIAL_MODES, default="fixed", help="initial table; default fixed"
    )
    exc.add_argument(
        "--init-value",
        type=number(int, 0, 240, "an integer in 0..240"),
        default=0,
        help="the fixed initial value, or the largest random one; default 0",
    )
    exc.add_argument("--force", action="store_true", help="overwrite existing files")


ADD: dict[str, Callable[[Commands], None]] = {
    "run": add_run,
    "show": add_show,
    "optimum": add_optimum,
    "class": add_class,
    "export": add_export,
}
"""The commands this group owns, each with the function that adds its parser."""
COMMANDS = tuple(ADD)


# ---------------------------------------------------------------- handlers


def run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree run``: a new run, or ``--resume`` a saved one."""
    import dataclasses
    from datetime import datetime
    from pathlib import Path

    from lab import commands
    from swarmtree.errors import ConfigError
    from swarmtree.run.checkpoints import load_run

    if args.resume is not None:
        given = given_settings(args)
        if args.members is not None:
            given.append("members")
        if given:
            flags = ", ".join(map(flag, given))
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


def show(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree show``."""
    from lab import commands

    return commands.show(args.run, args.json)


def optimum(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree optimum``."""
    from lab import commands

    return commands.optimum(args.opponents, args.json, args.recompute)


def class_(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree class``."""
    from lab import commands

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


def export_c(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree export c``: the Compact Q-learner's C files in ``--out``."""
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
