"""Trials: ``trial`` runs a cooperative trial end to end with its solo control, or with
``--game`` a hosted team game in three arms (the launchers are ``lab.trial`` and
``lab.game_trial``).

Defaults come from ``TrialConf`` and ``GameTrialConf``; where the two differ the help
names both.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from swarmtree.cli.flags import (
    add_login,
    field_defaults,
    login,
    names,
    nonnegative_int,
    path,
    positive_int,
    seed,
    shown,
    sub,
)

if TYPE_CHECKING:
    from swarmtree.cli.flags import Commands

TRIAL_HELP = """\
Run a cooperative trial end to end, the service's main job.  Without
--connect it starts a broker on a free loopback port, one robot process per
member and the coordinator, runs the rounds, stops every process it started,
then runs the solo control (the same robots, seeds and episodes, rounds that
only gather) unless --no-control.  Rounds are synchronous: every robot
learns exactly --rounds x --round-episodes episodes and the same seeds give the
same trial (--async: learning never pauses, counts depend on timing).  --seeds N
runs N replicates (OUT/s<seed>), each a cooperative arm and its solo control on
the same robot seeds; the comparison is the paired difference coop - solo over
replicates with a 95% interval and a verdict.  It writes OUT/report.md (that
comparison, greedy evaluation beside the exact optimum, every round),
OUT/summary.json and plots.  The defaults (3 robots: SANDS, SMGR, VAR; CLASS
rounds; 8 rounds of 400 episodes against offenders; 3 seeds) are the smallest
scale of the pilot in docs/results/service/pilot.md that resolved cooperation's
effect.

With --game football it runs a hosted team game instead (football_v1: a game
host, a robot per learning player, a coordinator per cooperating team) in
three arms with the same seeds and episodes: coop (blue cooperates with
--mode), solo (independent learners) and scripted (blue scripted intelligent
players), against --red (scripted kinds, or learning).  OUT/report.md gives
the share of episodes each team won per round, goals and passes by player.
"""


def add_trial(commands: Commands) -> None:
    """``swarmtree trial``: the robots and rounds, the game, the task, how it connects."""
    from broker.coordinator import MODES
    from lab.game_trial import GameTrialConf
    from lab.trial import TrialConf

    tc, gt = field_defaults(TrialConf), field_defaults(GameTrialConf)
    trial = sub(
        commands, "trial", "run a cooperative trial and its solo control", TRIAL_HELP, run_trial
    )
    trial.add_argument(
        "--robots", type=positive_int, default=tc["robots"], help=f"default {tc['robots']}"
    )
    trial.add_argument(
        "--members",
        type=names,
        default=None,
        help="criteria (criterion or criterion:threshold) or sarsa of the robots, cycled; "
        "default " + ",".join(TrialConf(out=Path("unused")).members) + " (with --game: "
        "sands, or sarsa for --mode wss)",
    )
    trial.add_argument("--mode", choices=MODES, default=tc["mode"], help=f"default {tc['mode']}")
    trial.add_argument(
        "--rounds",
        type=positive_int,
        default=None,
        help=f"default {tc['rounds']} (with --game: {gt['rounds']})",
    )
    trial.add_argument(
        "--round-episodes",
        type=positive_int,
        default=None,
        help=f"default {shown(tc['round_episodes'])} (with --game: {gt['round_episodes']})",
    )
    _add_game_flags(trial, gt)
    _add_task_flags(trial, tc, gt)
    _add_connection_flags(trial)


def _add_game_flags(trial: argparse.ArgumentParser, gt: dict[str, Any]) -> None:
    """``--game`` and what only a game trial takes."""
    from broker.coordinator import MODES
    from broker.game import ENVS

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
        type=positive_int,
        default=gt["max_cycles"],
        help=f"with --game: steps before an episode is truncated; default {gt['max_cycles']}",
    )
    trial.add_argument(
        "--arms",
        type=names,
        default=None,
        help="with --game: arms to run, of coop, solo, scripted; default all three",
    )


def _add_task_flags(trial: argparse.ArgumentParser, tc: dict[str, Any], gt: dict[str, Any]) -> None:
    """The opponents and rewards, the seeds and name, the evaluation, the robots' flags."""
    from env.football.game import REWARD_PRESETS
    from swarmtree.run.config import OPPONENT_CHOICES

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
        "--seed", type=seed, default=tc["seed"], help="robot i gets seed + i; default 0"
    )
    trial.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        help="replicates, each a cooperative arm and its solo control (robot i of "
        "replicate j seeded seed + 1000 j + i); the report compares the arms over them; "
        f"default {tc['seeds']} (not with --game)",
    )
    trial.add_argument(
        "--async",
        dest="asynchronous",
        action="store_true",
        help="rounds that never pause learning: robots learn on while a round waits for the "
        "slowest, so how many episodes each does depends on timing (default: synchronous "
        "rounds, every robot learns exactly rounds x round-episodes episodes and the same "
        "seeds give the same trial)",
    )
    trial.add_argument(
        "--name", default=tc["name"], help=f"the trial's name on the broker; default {tc['name']}"
    )
    trial.add_argument(
        "--quorum",
        type=positive_int,
        default=None,
        help="fewest trees a round combines; default half the robots (at least 2 for class)",
    )
    trial.add_argument(
        "--greedy-episodes",
        type=nonnegative_int,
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


def _add_connection_flags(trial: argparse.ArgumentParser) -> None:
    """A broker of its own or ``--connect``; ``--secure`` or a login; ``--out``."""
    trial.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="use this broker and the robots already there (no control)",
    )
    trial.add_argument(
        "--secure",
        type=path,
        default=None,
        metavar="DIR",
        help="run everything over mutual TLS with access control: the trial makes in DIR"
        " what is missing of a CA and the identities of its broker, coordinator and robots"
        " (and with --game its host); with --connect DIR holds the coordinator's identity"
        " coordinator-coordinator.*",
    )
    add_login(trial, "coordinator")  # with --connect only (TrialConf)
    trial.add_argument("--out", type=path, default=None, help="default trials/<name>-<time>")


ADD: dict[str, Callable[[Commands], None]] = {"trial": add_trial}
"""The commands this group owns, each with the function that adds its parser."""
COMMANDS = tuple(ADD)


# ---------------------------------------------------------------- handlers


def run_trial(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree trial``: the cooperative trial, or with ``--game`` the game trial."""
    if args.game:
        return _game_trial(args)
    import shlex
    from datetime import datetime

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
            seeds=args.seeds or tc.seeds,
            asynchronous=args.asynchronous,
            name=args.name,
            connect=tuple(args.connect or ()),
            control=not args.no_control,
            greedy_episodes=args.greedy_episodes,
            quorum=args.quorum or 0,
            robot_args=tuple(shlex.split(args.robot_args)),
            progress=not args.no_progress,
            secure=args.secure,
            login=login(args),
        )
    )


def _game_trial(args: argparse.Namespace) -> int:
    """``swarmtree trial --game``: the coop, solo and scripted arms of a hosted game."""
    import shlex
    from datetime import datetime

    from broker.game import parse_pair, parse_team_size
    from lab import game_trial
    from swarmtree.errors import ConfigError

    if args.user is not None or args.password_file is not None or args.connect:
        raise ConfigError(
            "--user and --connect are not for --game: a game trial starts a broker of its own"
            " for each arm (use --secure DIR for mutual TLS and access control)"
        )
    if args.seeds not in (None, 1):  # None: not given (the plain trial's default is 3)
        raise ConfigError("--seeds is not for --game yet: run one game trial per --seed")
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
            asynchronous=args.asynchronous,
            robot_args=tuple(shlex.split(args.robot_args)),
            progress=not args.no_progress,
            secure=args.secure,
        )
    )
