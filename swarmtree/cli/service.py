"""The service's processes and its operator's look: ``broker`` (the Zenoh router),
``agent`` (one robot process), ``coordinator`` (a trial's rounds), ``game`` (the host
of one game) and ``agents`` (the live robots).

Defaults come from the processes' configurations (``RobotConf``, ``CoordinatorConf``,
``GameConf``) and ``broker.config``.  Nothing here imports the lab: a robot process
loads the service and the one environment it plays (see ``swarmtree.cli.app``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from swarmtree.cli.flags import (
    add_connect,
    add_login,
    add_reader,
    add_secure,
    connect,
    field_defaults,
    login,
    nonnegative_float,
    nonnegative_int,
    path,
    positive_float,
    positive_int,
    reader,
    seed,
    sub,
)
from swarmtree.cli.learner import add_run_flags, run_config

if TYPE_CHECKING:
    from broker.agent import RobotConf
    from swarmtree.cli.flags import Commands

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

AGENTS_HELP = """\
List the live robots (of one trial, or of every trial) with their last
heartbeat: learner, episode, leaves, round, state and the heartbeat's age.
"""


# ---------------------------------------------------------------- broker


def add_broker(commands: Commands) -> None:
    """``swarmtree broker``: where it listens, its links, its access control."""
    from broker.config import (
        DEFAULT_LEASE_MS,
        DEFAULT_LISTEN,
        DEFAULT_MAX_MESSAGE_SIZE,
        DEFAULT_PUBLISH_LIMIT,
    )

    parser = sub(commands, "broker", "run the broker (a Zenoh router)", BROKER_HELP, run_broker)
    parser.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"endpoint to listen on (repeatable; port 0 picks one); default {DEFAULT_LISTEN[0]}",
    )
    parser.add_argument(
        "--config",
        type=path,
        default=None,
        metavar="FILE",
        help="a Zenoh JSON5 file laid over the built router configuration (deploy/router.json5)",
    )
    parser.add_argument(
        "--lease",
        type=positive_int,
        default=DEFAULT_LEASE_MS,
        metavar="MS",
        help=f"link lease in milliseconds; default {DEFAULT_LEASE_MS}",
    )
    parser.add_argument(
        "--max-message-size",
        type=positive_int,
        default=DEFAULT_MAX_MESSAGE_SIZE,
        metavar="BYTES",
        help=f"largest message; default {DEFAULT_MAX_MESSAGE_SIZE}",
    )
    _add_broker_access(parser)
    parser.add_argument(
        "--publish-limit",
        type=nonnegative_float,
        default=DEFAULT_PUBLISH_LIMIT,
        metavar="HZ",
        help="with --roster: most puts a second forwarded on each robot key (heartbeats, late"
        " results) from each link, the rest dropped at the router, so that one robot's flood"
        " never queues ahead of the others' traffic; 0: no limit; default"
        f" {DEFAULT_PUBLISH_LIMIT:g}",
    )
    parser.add_argument(
        "--peer",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another host's broker to mesh with, router to router (repeatable; tls/ with"
        " --secure); retried until it answers (deploy/README.md)",
    )


def _add_broker_access(parser: argparse.ArgumentParser) -> None:
    """The broker's ``--secure``, ``--id``, ``--roster``, ``--users`` and ``--insecure``."""
    parser.add_argument(
        "--secure",
        type=path,
        default=None,
        metavar="DIR",
        help="PKI directory ('swarmtree pki'): mutual TLS on tls/ endpoints (default"
        " tls/127.0.0.1:7447) and the roster's access control; needs --id and --roster",
    )
    parser.add_argument(
        "--id",
        default=None,
        metavar="BROKER_ID",
        help="the broker's id in DIR (its key and certificate DIR/broker-BROKER_ID.*)",
    )
    parser.add_argument(
        "--roster",
        type=path,
        default=None,
        metavar="FILE",
        help="TOML roster: the trial and its participants' ids and roles (broker/acl.py)",
    )
    parser.add_argument(
        "--users",
        type=path,
        default=None,
        metavar="FILE",
        help="a lab's alternative to --secure: accept only clients proving a password of FILE"
        " (lines user:password, mode 0600; 'swarmtree users add'), the roster's access control"
        " by user name; needs --roster.  A challenge/response keeps passwords off the wire,"
        " but every message is in the clear on tcp/: loopback only unless --insecure",
    )
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="without --secure, listen beyond loopback anyway (a warning says so)",
    )


def run_broker(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree broker``: the router, until SIGINT or SIGTERM."""
    from broker import broker, secure
    from broker.config import DEFAULT_LISTEN

    default_listen = secure.DEFAULT_LISTEN if args.secure else DEFAULT_LISTEN
    return broker.main(
        broker.BrokerConf(
            listen=tuple(args.listen) if args.listen else default_listen,
            config_file=args.config,
            lease_ms=args.lease,
            max_message_size=args.max_message_size,
            secure=args.secure,
            secure_id=args.id,
            roster=args.roster,
            users=args.users,
            insecure=args.insecure,
            publish_limit=args.publish_limit,
            peers=tuple(args.peer),
        )
    )


# ---------------------------------------------------------------- agent


def add_agent(commands: Commands) -> None:
    """``swarmtree agent --id ID --trial TRIAL``: the process's flags, then the learner's."""
    from broker.agent import RobotConf
    from broker.config import DEFAULT_MAX_MESSAGE_SIZE

    rc = RobotConf(robot="x", trial="x")
    agent = sub(commands, "agent", "run one learning robot", AGENT_HELP, run_agent)
    agent.add_argument("--id", required=True, help="the robot's id (letters, digits, _ . -)")
    agent.add_argument("--trial", required=True, help="the trial it takes part in")
    add_connect(agent)
    add_secure(agent, "robot", "its key and certificate robot-ID.key and .pem")
    add_login(agent, "robot")
    agent.add_argument(
        "--state-dir",
        type=path,
        default=None,
        help="checkpoint and episode log folder (resumed from when it holds a checkpoint)",
    )
    agent.add_argument(
        "--checkpoint-every",
        type=positive_int,
        default=rc.checkpoint_every,
        help=f"episodes between checkpoints; default {rc.checkpoint_every}",
    )
    agent.add_argument(
        "--heartbeat",
        type=positive_float,
        default=rc.heartbeat,
        metavar="S",
        help=f"seconds between heartbeats; default {rc.heartbeat}",
    )
    agent.add_argument(
        "--wait-timeout",
        type=positive_float,
        default=rc.wait_timeout,
        metavar="S",
        help="longest wait for a round's result after sending its tree; "
        f"default {rc.wait_timeout:g}",
    )
    agent.add_argument(
        "--round-episodes",
        type=nonnegative_int,
        default=rc.round_episodes,
        metavar="N",
        help="synchronous rounds: stop learning after every N episodes, offer the tree and "
        "wait (at most --wait-timeout) for the round's result; 0, the default: learn on "
        "while rounds run",
    )
    agent.add_argument(
        "--max-message-size",
        type=positive_int,
        default=DEFAULT_MAX_MESSAGE_SIZE,
        metavar="BYTES",
        help="largest message it receives, and the largest tree it sends (a larger one is "
        f"refused with an error reply); default {DEFAULT_MAX_MESSAGE_SIZE}",
    )
    _add_agent_game_flags(agent, rc)
    agent.add_argument("--fault", default="", help=argparse.SUPPRESS)  # tests only
    add_run_flags(agent, robot=True)


def _add_agent_game_flags(agent: argparse.ArgumentParser, rc: RobotConf) -> None:
    """How a robot plays a player of a hosted game (``--game``)."""
    from broker.player import CONTROLLERS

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
        type=positive_float,
        default=rc.game_timeout,
        metavar="S",
        help=f"with --game: seconds to wait for the host at the start; default {rc.game_timeout:g}",
    )
    agent.add_argument(
        "--turn-timeout",
        type=positive_float,
        default=rc.turn_timeout,
        metavar="S",
        help="with --game: seconds without a turn before the robot ends its episode; "
        f"default {rc.turn_timeout:g}",
    )


def run_agent(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree agent``: one robot process, until it is stopped or done."""
    from broker import agent

    return agent.main(
        agent.RobotConf(
            robot=args.id,
            trial=args.trial,
            run=run_config(args, robot=True),
            connect=connect(args),
            state_dir=args.state_dir,
            checkpoint_every=args.checkpoint_every,
            heartbeat=args.heartbeat,
            wait_timeout=args.wait_timeout,
            round_episodes=args.round_episodes,
            max_message_size=args.max_message_size,
            config_file=args.config,
            secure=args.secure,
            login=login(args, own_id=args.id),
            game=args.game,
            player=args.player,
            game_timeout=args.game_timeout,
            turn_timeout=args.turn_timeout,
            controller=args.controller,
            fault=args.fault,
        )
    )


# ---------------------------------------------------------------- coordinator


def add_coordinator(commands: Commands) -> None:
    """``swarmtree coordinator --trial TRIAL --out DIR``: rounds, sharing, limits, security."""
    from broker.coordinator import MODES, CoordinatorConf

    cc = field_defaults(CoordinatorConf)
    coord = sub(
        commands, "coordinator", "run the rounds of a trial", COORDINATOR_HELP, run_coordinator
    )
    coord.add_argument("--trial", required=True, help="the trial whose robots it coordinates")
    coord.add_argument("--mode", choices=MODES, default=cc["mode"], help=f"default {cc['mode']}")
    coord.add_argument(
        "--rounds", type=positive_int, default=cc["rounds"], help=f"default {cc['rounds']}"
    )
    coord.add_argument(
        "--round-episodes",
        type=positive_int,
        default=cc["round_episodes"],
        help=f"episodes every robot does between rounds; default {cc['round_episodes']}",
    )
    coord.add_argument(
        "--quorum",
        type=positive_int,
        default=cc["quorum"],
        help=f"fewest trees a round combines; default {cc['quorum']}",
    )
    coord.add_argument(
        "--deadline",
        type=positive_float,
        default=cc["deadline"],
        metavar="S",
        help=f"seconds a round waits for its episodes; default {cc['deadline']:g}",
    )
    coord.add_argument(
        "--expect",
        type=nonnegative_int,
        default=cc["expect"],
        help="robots to wait for before the first round; default 0 (whoever is there)",
    )
    _add_sharing_flags(coord, cc)
    _add_coordinator_limits(coord, cc)
    coord.add_argument(
        "--team",
        default="",
        help="coordinate only the robots playing for this team of a hosted game (blue, red)",
    )
    coord.add_argument(
        "--roster",
        type=path,
        default=None,
        metavar="FILE",
        help="with --team: the robots of the team are those the roster binds to its players "
        "(player = ...), not those whose heartbeat names the team",
    )
    coord.add_argument("--fault", default="", help=argparse.SUPPRESS)  # tests only
    coord.add_argument("--stop-robots", action="store_true", help="stop every robot at the end")
    coord.add_argument("--out", type=path, required=True, help="rounds.jsonl and checkpoint folder")
    add_connect(coord)
    add_secure(coord, "coordinator", "its key and certificate coordinator-ID.key and .pem")
    add_login(coord, "coordinator")
    coord.add_argument(
        "--id",
        default=None,
        metavar="ID",
        help=f"with --secure: the coordinator's id in DIR; default {cc['secure_id']}",
    )


def _add_sharing_flags(coord: argparse.ArgumentParser, cc: dict[str, Any]) -> None:
    """How a round combines the trees: expertness, weighting, a robust aggregate."""
    from agents.sharing import EXPERTNESS, ROBUST, WEIGHTINGS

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
        "of the tables, ignoring expertness (resists one hostile robot of four; needs "
        "--quorum 3 for the median, 4 trimmed); default: weighted by --weighting",
    )


def _add_coordinator_limits(coord: argparse.ArgumentParser, cc: dict[str, Any]) -> None:
    """The coordinator's timeouts, rate limit and queue."""
    coord.add_argument(
        "--stall-after",
        type=positive_float,
        default=cc["stall_after"],
        metavar="S",
        help=f"a robot silent for this long is stalled; default {cc['stall_after']:g}",
    )
    coord.add_argument(
        "--gather-timeout",
        type=positive_float,
        default=cc["gather_timeout"],
        metavar="S",
        help=f"seconds a gather waits for the trees; default {cc['gather_timeout']:g}",
    )
    coord.add_argument(
        "--push-timeout",
        type=positive_float,
        default=cc["push_timeout"],
        metavar="S",
        help=f"seconds a command waits for its acknowledgement; default {cc['push_timeout']:g}",
    )
    coord.add_argument(
        "--rate-limit",
        type=nonnegative_float,
        default=cc["rate_limit"],
        metavar="N",
        help="heartbeats (and late results) a second each robot may send; the excess is "
        f"dropped and counted; 0: no limit; default {cc['rate_limit']:g}",
    )
    coord.add_argument(
        "--rate-burst",
        type=positive_float,
        default=cc["rate_burst"],
        metavar="N",
        help=f"messages a robot may send at once above --rate-limit; default {cc['rate_burst']:g}",
    )
    coord.add_argument(
        "--queue-size",
        type=nonnegative_int,
        default=cc["queue_size"],
        metavar="N",
        help="most messages waiting for the round loop, more are dropped and counted; "
        f"0: unbounded; default {cc['queue_size']}",
    )


def run_coordinator(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree coordinator``: the trial's rounds."""
    from broker import coordinator
    from swarmtree.errors import ConfigError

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
            roster=args.roster,
            connect=connect(args),
            config_file=args.config,
            secure=args.secure,
            secure_id=args.id or coordinator.DEFAULT_ID,
            login=login(args),
            fault=args.fault,
        )
    )


# ---------------------------------------------------------------- game


def add_game(commands: Commands) -> None:
    """``swarmtree game --trial TRIAL``: the game, its pace, where it writes, security."""
    from broker.game import ENVS, GameConf

    gc = field_defaults(GameConf)
    game = sub(commands, "game", "host one game for many robot processes", GAME_HELP, run_game)
    game.add_argument("--trial", required=True, help="the trial whose robots play")
    game.add_argument("--env", choices=ENVS, default=gc["env"], help=f"default {gc['env']}")
    _add_football_game_flags(game, gc)
    _add_society_game_flags(game, gc)
    game.add_argument("--seed", type=seed, default=gc["seed"], help="the env's seed; default 0")
    game.add_argument(
        "--step-timeout",
        type=positive_float,
        default=gc["step_timeout"],
        metavar="S",
        help=f"seconds a step waits for the moves; default {gc['step_timeout']:g}",
    )
    game.add_argument(
        "--hold",
        type=positive_float,
        default=gc["hold"],
        metavar="S",
        help=f"longest hold for a robot in a round; default {gc['hold']:g}",
    )
    game.add_argument(
        "--lockstep",
        action="store_true",
        help="wait for every player's move (a slow robot holds the game, a silent one is "
        "waited for at most a few seconds), so the same seeds play the same game",
    )
    game.add_argument(
        "--expect",
        type=int,
        default=gc["expect"],
        help="players that must join before the first episode; default all",
    )
    game.add_argument(
        "--start-timeout",
        type=positive_float,
        default=gc["start_timeout"],
        metavar="S",
        help=f"seconds to wait for them; default {gc['start_timeout']:g}",
    )
    game.add_argument(
        "--out",
        type=path,
        default=None,
        help="folder of game.json and episodes.csv (society: snapshots.csv)",
    )
    add_connect(game)
    add_secure(game, "game host", "its key and certificate host-ID.key and .pem")
    game.add_argument(
        "--roster",
        type=path,
        default=None,
        metavar="FILE",
        help="the trial's roster: a player it binds to a robot (player = ...) takes that "
        "robot's moves only; default: the first robot to answer holds a player",
    )
    game.add_argument(
        "--id",
        default=None,
        metavar="ID",
        help=f"with --secure: the host's id in DIR; default {gc['secure_id']}",
    )


def _add_football_game_flags(game: argparse.ArgumentParser, gc: dict[str, Any]) -> None:
    """The teams, the field and the episodes of a hosted football game."""
    from env.football.game import REWARD_PRESETS
    from swarmtree.run.config import OPPONENT_CHOICES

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
        type=positive_int,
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
        type=positive_int,
        default=None,
        help=f"episodes to host (society: trials); default {gc['episodes']} (society: 1)",
    )


def _add_society_game_flags(game: argparse.ArgumentParser, gc: dict[str, Any]) -> None:
    """The bodies, shelters and simulated time of a hosted mixed society."""
    from broker.game import SHELTERS, GameConf

    hours = GameConf(trial="x").duration_s / 3600
    game.add_argument(
        "--cockroaches",
        type=nonnegative_int,
        default=gc["cockroaches"],
        help=f"with --env society: cockroaches; default {gc['cockroaches']}",
    )
    game.add_argument(
        "--robots",
        type=positive_int,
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
        type=positive_float,
        default=hours,
        help=f"with --env society: simulated hours of a trial; default {hours:g} (the thesis's)",
    )
    game.add_argument(
        "--dt",
        type=positive_float,
        default=gc["dt"],
        metavar="S",
        help=f"with --env society: simulated seconds per step; default {gc['dt']:g}",
    )
    game.add_argument(
        "--snapshot-s",
        type=positive_float,
        default=gc["snapshot_s"],
        metavar="S",
        help="with --env society: simulated seconds between two snapshots; "
        f"default {gc['snapshot_s']:g}",
    )


def run_game(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree game``: host the game until its episodes are played."""
    from broker import game
    from swarmtree.errors import ConfigError

    if args.id is not None and args.secure is None:
        raise ConfigError("--id names the host's certificate in --secure DIR: give --secure too")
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
            lockstep=args.lockstep,
            expect=args.expect,
            start_timeout=args.start_timeout,
            out=args.out,
            connect=connect(args),
            config_file=args.config,
            secure=args.secure,
            secure_id=args.id or game.HOST_ID,
            roster=args.roster,
            cockroaches=args.cockroaches,
            robots=args.robots,
            shelters=args.shelters,
            duration_s=args.hours * 3600.0,
            dt=args.dt,
            snapshot_s=args.snapshot_s,
        )
    )


# ---------------------------------------------------------------- agents


def add_agents(commands: Commands) -> None:
    """``swarmtree agents [--trial TRIAL]``."""
    agents = sub(commands, "agents", "list the live robots", AGENTS_HELP, list_agents)
    agents.add_argument("--trial", default=None, help="one trial (default: every trial)")
    agents.add_argument("--json", action="store_true", help="print a JSON list")
    add_connect(agents)
    add_reader(agents)


def list_agents(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree agents``: the live robots as a table (or JSON)."""
    import json

    from broker.client import live_robots, trials_with_robots
    from broker.session import open_client
    from swarmtree.errors import ConfigError

    identity, login_ = reader(args), login(args)
    if (identity is not None or login_ is not None) and not args.trial:
        which = "--secure" if identity is not None else "--user"
        raise ConfigError(
            f"with {which} give --trial: a broker with access control lets a reader see the"
            " robots of its own trial only"
        )
    with open_client(
        connect(args), config_file=args.config, identity=identity, login=login_
    ) as session:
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


ADD: dict[str, Callable[[Commands], None]] = {
    "broker": add_broker,
    "agent": add_agent,
    "coordinator": add_coordinator,
    "game": add_game,
    "agents": add_agents,
}
"""The commands this group owns, each with the function that adds its parser."""
COMMANDS = tuple(ADD)
