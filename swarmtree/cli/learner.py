"""The learner and task flags that ``run`` and ``agent`` share, and the run
configuration (``swarmtree.run.config.RunConfig``) they describe.

Every default and choice is read from ``RunConfig``, ``SarsaConfig``,
``UTreeConfig`` and the registries (``agents.learners.KINDS``, ``CRITERIA``,
``REWARD_PRESETS``), inside the functions: importing this module loads nothing
but the standard library and ``swarmtree.cli.flags``.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from swarmtree.cli.flags import (
    episodes,
    flag,
    fraction,
    nonnegative_float,
    nonnegative_int,
    open_fraction,
    path,
    positive_float,
    positive_int,
    seed,
    shown,
)

if TYPE_CHECKING:
    from swarmtree.run.config import RunConfig

FOOTBALL_ONLY = ("opponents", "reward_preset", "max_cycles", "intelligent_error")
"""Flags that only ``--task football`` takes."""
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
"""Flags that only ``--learner utree`` takes (``TREE_SETTINGS`` also ``ensemble``)."""


def add_run_flags(run: argparse.ArgumentParser, robot: bool = False) -> None:
    """The learner and task flags of ``run`` (``robot``: those a robot process takes)."""
    _add_task_flags(run, robot)
    _add_sarsa_flags(run)
    _add_tree_flags(run)
    if not robot:
        _add_local_run_flags(run)


def _add_task_flags(run: argparse.ArgumentParser, robot: bool) -> None:
    from agents.learners import KINDS
    from env.football.game import REWARD_PRESETS
    from swarmtree.run.config import OPPONENT_CHOICES, TASKS, RunConfig

    base = RunConfig()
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
        type=positive_int,
        default=None,
        help=f"football steps before an episode is truncated; default {base.max_cycles}",
    )
    run.add_argument(
        "--intelligent-error",
        type=fraction,
        default=None,
        help="probability that the intelligent opponent takes a wrong action; "
        f"default {base.intelligent_error}",
    )
    run.add_argument(
        "--episodes",
        type=episodes,
        default=base.episodes,
        help=(
            "most episodes the robot learns before it leaves on its own"
            if robot
            else "learning episodes"
        )
        + f"; default {shown(base.episodes)}",
    )
    run.add_argument(
        "--seed",
        type=seed,
        default=base.seed,
        help=f"seed of every random stream; default {base.seed}",
    )


def _add_sarsa_flags(run: argparse.ArgumentParser) -> None:
    from agents.sarsa import DECAY_UNITS, SarsaConfig

    sarsa = SarsaConfig()
    run.add_argument(
        "--alpha",
        type=open_fraction,
        default=sarsa.alpha,
        help=f"learning rate; default {sarsa.alpha}",
    )
    run.add_argument(
        "--gamma",
        type=fraction,
        default=sarsa.gamma,
        help=f"discount factor; default {sarsa.gamma}",
    )
    run.add_argument(
        "--epsilon",
        type=fraction,
        default=sarsa.epsilon,
        help=f"initial exploration rate; default {sarsa.epsilon}",
    )
    run.add_argument(
        "--epsilon-decay",
        type=fraction,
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


def _tree_flags() -> dict[str, dict[str, Any]]:
    """The U-Tree flags by ``UTreeConfig`` field: their type or choices and help."""
    from agents.utree.criteria import CRITERIA, IGR_VALUES
    from agents.utree.learner import EXAMINE

    thresholds = ", ".join(f"{n} {c.default_threshold:g}" for n, c in CRITERIA.items())
    return {
        "criterion": {"choices": list(CRITERIA), "help": "U-Tree splitting criterion"},
        "threshold": {
            "type": nonnegative_float,
            "help": f"U-Tree confidence threshold (>= 0); default: the criterion's ({thresholds})",
            "no_default": True,
        },
        "tau": {"type": positive_float, "help": "softmax temperature of SANDS and SMGR"},
        "min_side": {"type": positive_int, "help": "fewest samples on each side of a split"},
        "capacity": {"type": positive_int, "help": "samples per leaf"},
        "process_every": {"type": positive_int, "help": "episodes between processing phases"},
        "tie_tolerance": {
            "type": nonnegative_float,
            "help": "action values within this of a leaf's best count as tied in the greedy "
            "choice (0: exact ties, as the thesis; 0.005 escapes the no-op trap)",
        },
        "value_resolution": {
            "type": nonnegative_float,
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
        "igr_bins": {"type": positive_int, "help": "IGR, UIGR: equal-width bins of the values"},
    }


def _add_tree_flags(run: argparse.ArgumentParser) -> None:
    from agents.utree.learner import UTreeConfig

    tree = UTreeConfig()
    for name, spec in _tree_flags().items():
        extra = {k: v for k, v in spec.items() if k in ("type", "choices")}
        text = spec["help"]
        if not spec.get("no_default"):
            text += f"; default {shown(getattr(tree, name))}"
        run.add_argument(flag(name), default=None, help=text, **extra)
    run.add_argument(
        "--members",
        default=None,
        metavar="C:T,C:T",
        help="ensemble members as criterion:threshold, comma-separated (required with "
        "--learner ensemble), e.g. sands:0.01,smgr:0.1; a threshold may be left out",
    )


def _add_local_run_flags(run: argparse.ArgumentParser) -> None:
    from swarmtree.run.config import RunConfig

    base = RunConfig()
    run.add_argument(
        "--resume",
        type=path,
        default=None,
        metavar="CHECKPOINT",
        help="continue the run saved in CHECKPOINT (a file or a run folder)",
    )
    run.add_argument(
        "--test-fraction",
        type=open_fraction,
        default=base.test_fraction,
        help=f"last fraction of episodes reported as the test phase; default {base.test_fraction}",
    )
    run.add_argument(
        "--greedy-episodes",
        type=nonnegative_int,
        default=base.greedy_episodes,
        help=f"episodes of the greedy evaluation after learning; default {base.greedy_episodes}",
    )
    run.add_argument(
        "--out",
        type=path,
        default=None,
        help="run folder; default runs/<task>-<opponents>-<learner>-s<seed>-<time>",
    )
    run.add_argument(
        "--force", action="store_true", help="overwrite --out if it already holds a run"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")


def given_settings(args: argparse.Namespace) -> list[str]:
    """The football and U-Tree settings given on the command line, by field name."""
    return [n for n in (*FOOTBALL_ONLY, *UTREE_ONLY) if getattr(args, n) is not None]


def run_config(args: argparse.Namespace, robot: bool = False) -> RunConfig:
    """The run configuration the ``run`` flags describe (not for ``--resume``)."""
    from agents.sarsa import SarsaConfig
    from agents.utree.learner import UTreeConfig
    from swarmtree.run.config import RunConfig

    _check_settings(args)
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


def _check_settings(args: argparse.Namespace) -> None:
    """Refuse settings the task or the learner does not take, and ``--members`` misused."""
    from swarmtree.errors import ConfigError

    given = given_settings(args)
    if args.task != "football":
        wrong = [n for n in given if n in FOOTBALL_ONLY]
        if wrong:
            flags = ", ".join(map(flag, wrong))
            raise ConfigError(f"{flags}: only for --task football, not --task {args.task}")
    allowed = {"utree": UTREE_ONLY, "ensemble": TREE_SETTINGS}.get(args.learner, ())
    wrong = [n for n in given if n in UTREE_ONLY and n not in allowed]
    if wrong:
        flags = ", ".join(map(flag, wrong))
        hint = "--learner utree" if args.learner == "sarsa" else "--members"
        raise ConfigError(f"{flags}: not for --learner {args.learner} (see {hint})")
    if args.learner == "ensemble" and args.members is None:
        raise ConfigError(
            "--learner ensemble needs --members, the criteria of its trees, "
            "e.g. --members sands:0.01,smgr:0.1"
        )
    if args.members is not None and args.learner != "ensemble":
        raise ConfigError("--members goes with --learner ensemble (and only with it)")
