"""The game host: one PettingZoo game played by many robot processes over Zenoh.

The host owns the env (``env.football_v1``, or ``env.society_v0``: see *The mixed
society* below), its seed and its resets.  Each
step it sends one query, ``swarmtree/<trial>/robots/*/play``, whose payload
is a ``wire.Turn``: every learning player's observation, its reward since its
last move was applied, and whether the episode ended.  Every robot playing in
the game answers for its player with a ``wire.Move``; the host collects the
moves until all have answered or ``step_timeout`` passes, then steps the env.

* A player without a valid move by the deadline plays ``DEFAULT_ACTION``
  (Pick: it does nothing unless the free ball lies on its own cell, so a
  missing player never drops or passes the ball) and is counted in ``missed``.
  A dead robot's queryable is gone, so the query does not wait for it; a
  stopped or hung one costs ``step_timeout`` per step.  An episode therefore
  never hangs on a player.
* The reward a player receives is the sum of its rewards over the steps since
  its last move was applied, so a player that missed steps still sees what
  its team got.
* A robot in a coordinator's round (it answered the gather and waits for the
  result) replies ``hold``: the host then re-asks that robot alone every
  ``HOLD_POLL`` seconds and does not step until it answers with an action, or
  ``hold`` seconds have passed since the hold began, or it has stayed silent
  for ``HOLD_SILENT_S`` (then it plays on with the default).  A round therefore
  freezes the simulated game instead of costing the team steps played without
  its learners.
* A move is taken from the robot the reply's key names (``keys.play_key``),
  for the turn's episode and step, for a learning player.  The first robot to
  answer for a player holds it; another robot's moves for that player are
  refused and counted (``conflicts``) unless the holder has sent no move for
  ``TAKEOVER_S`` seconds (a restarted robot under a new id takes its player
  over).
* When an episode ends the players get a last turn (``end`` set), answered
  with an acknowledgement; after the last episode a turn with ``over`` set.

The host's folder gets ``episodes.csv`` (one row per episode: steps, the goal
and for whom it counted, the scorer, passes per team, moves missed, seconds
held) and ``game.json`` (settings, goals and passes per player, missed moves
per player, totals), written when the host stops (and ``game.json`` every
``save_every`` episodes).  The description of the game (players, teams,
features, actions) is served at ``swarmtree/<trial>/game/info``; the host's
liveliness token is ``swarmtree/<trial>/game``.

The mixed society
-----------------
``--env society`` hosts ``env.society_v0`` (thesis ch. 2): cockroaches simulated by
the env and InsBots ``robot_0 ... robot_{R-1}``, each driven by a robot process
(``swarmtree agent --controller insbot``).  An episode is one trial of
``duration_s`` simulated seconds.  Turns carry the robots' sensor readings as numbers
(``wire.PlayerTurn`` of floats), moves their two wheel speeds (``wire.Move.vector``);
a vector of the wrong length or outside the action space is refused, and a player
without a valid move by the deadline stops (wheels ``(0, 0)``), counted in ``missed``
as football's Pick is.  The host's folder gets ``snapshots.csv`` (one row per
snapshot, every ``snapshot_s`` simulated seconds: the cockroaches and the robots
under each shelter) and ``game.json`` (settings, shelters, steps, missed moves per
player, seconds, and a digest of the final positions: two runs with the same digest
followed the same trajectory).
"""

from __future__ import annotations

import csv
import hashlib
import json
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any

import numpy as np
import zenoh

from broker import acl, keys, pki, wire
from broker.config import DEFAULT_LEASE_MS, DEFAULT_MAX_MESSAGE_SIZE, check_security
from broker.session import open_for, undeclare
from swarmtree.errors import ConfigError, SwarmtreeError
from swarmtree.files import write_atomic

ENVS = ("football", "society")
"""Games a host can host."""
FOOTBALL_ID = "swarmtree/football-v1"
SOCIETY_ID = "swarmtree/society-v0"
SHELTERS = ("dark-bright", "identical")
"""The society's shelter conditions."""
DEFAULT_EPISODES = {"football": 1000, "society": 1}
"""Episodes a game's host plays unless told (``--episodes``): a society's is a trial."""
SOCIETY_DEFAULT = (0.0, 0.0)
"""A missing InsBot's wheel speeds: it stops."""
DEFAULT_ACTION = 4
"""A missing player's action: football's Pick (see the module docstring)."""
GAME_CAPACITY = 420
"""A playing U-Tree robot's samples per leaf unless told (``--capacity``): the thesis's 60
per action (360 over football_v0's 6 actions) over football_v1's 7, so that the unbiased
stores of SANDS and SMGR divide evenly."""
HOLD_POLL = 0.02
"""Seconds between two asks of a robot that holds the game."""
HOLD_SILENT_S = 5.0
"""A robot that held the game and then stops answering (busy adopting a large result)
keeps holding it this long (at least ten step timeouts) before the game goes on."""
TAKEOVER_S = 5.0
"""Seconds without a move after which another robot may take a player over."""
EPISODE_COLUMNS = (
    "episode",
    "steps",
    "goal",
    "scorer",
    "passes_blue",
    "passes_red",
    "missed",
    "held_s",
    "time",
)
SNAPSHOT_COLUMNS = (
    "episode",
    "time_s",
    "cockroaches_0",
    "cockroaches_1",
    "robots_0",
    "robots_1",
)
"""``snapshots.csv`` of a society game: who is under shelter 0 and shelter 1 (their kinds
are ``game.json``'s ``shelters``)."""


HOST_ID = "host"
"""The game host's id in a PKI directory unless told otherwise (``--id``)."""


@dataclass(frozen=True)
class GameConf:
    """Everything the game host needs (the CLI builds it from flags)."""

    trial: str
    """The trial its players belong to."""
    env: str = "football"
    """The game (``ENVS``)."""
    team_size: tuple[int, int] = (2, 2)
    """Blue and red players."""
    scripted: tuple[tuple[str, str], ...] = ()
    """Scripted slots as ``(player, kind)``; the others are learning players."""
    field_size: tuple[int, int] = (7, 5)
    """The field's width and height."""
    reward_preset: str = "ch4"
    max_cycles: int = 1000
    """Steps before an episode is truncated."""
    intelligent_error: float = 0.4
    order: str = "random"
    """``random`` or ``fixed`` order of resolving the players' actions."""
    episodes: int = 1000
    """Episodes to host (the society: trials); then the players get a last turn with
    ``over`` set."""
    seed: int = 0
    """The env's seed (its first reset; later resets continue its generator)."""
    step_timeout: float = 0.5
    """Seconds a step waits for the players' moves."""
    hold: float = 300.0
    """Longest hold for one robot in a round, in seconds."""
    lockstep: bool = False
    """Wait for every player's move: a robot that has not answered within
    ``step_timeout`` is asked again, as if it held the game, until it moves, or it has
    been silent ``HOLD_SILENT_S`` (then it plays the default and is not waited for again
    until it answers).  Every learning player's moves then do not depend on how loaded
    the machine is, so a game played twice with the same seeds is the same game (the
    synchronous trials use it).  Off: a move missing at ``step_timeout`` is played as
    the default."""
    expect: int = -1
    """Learning players that must have joined before the first episode (-1: all)."""
    start_timeout: float = 120.0
    """Seconds to wait for them."""
    out: Path | None = None
    """Folder of ``game.json`` and ``episodes.csv`` (the society: ``snapshots.csv``);
    None keeps nothing."""
    save_every: int = 100
    """Episodes between two writes of ``game.json``."""
    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    lease_ms: int = DEFAULT_LEASE_MS
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE
    config_file: Path | None = None
    secure: Path | None = None
    """A PKI directory (``broker.pki``) holding ``ca.pem`` and the host's
    ``host-<secure_id>.key`` and ``.pem``: connect to a secure broker over mutual TLS,
    as the roster's ``host`` (``broker.acl``)."""
    secure_id: str = HOST_ID
    roster: Path | None = None
    """The trial's roster (``broker.acl``): a player it binds to a robot (``player =``)
    takes moves from that robot only, whoever answers first; None: the first robot to
    answer for a player holds it."""
    cockroaches: int = 12
    """Society: cockroaches, simulated by the env."""
    robots: int = 4
    """Society: InsBots, the players ``robot_0 ... robot_{R-1}``."""
    shelters: str = "dark-bright"
    """Society: ``dark-bright`` or ``identical`` (``SHELTERS``)."""
    duration_s: float = 10800.0
    """Society: simulated seconds of one trial (an episode); the thesis's 3 hours."""
    dt: float = 0.1
    """Society: simulated seconds per step (the InsBots' reactive cycle)."""
    snapshot_s: float = 60.0
    """Society: simulated seconds between two snapshots of who is under which shelter."""

    def __post_init__(self) -> None:
        keys.check_name(self.trial, "trial name")
        object.__setattr__(
            self, "connect", tuple(check_security(self.connect, secure=self.secure is not None))
        )
        keys.check_name(self.secure_id, "host id")
        if self.secure is not None:
            object.__setattr__(self, "secure", Path(self.secure))
        if self.env not in ENVS:
            raise ConfigError(f"unknown --env {self.env!r}; valid: {', '.join(ENVS)}")
        if not 1 <= self.robots <= wire.MAX_PLAYERS or not 0 <= self.cockroaches <= 10_000:
            raise ConfigError(
                f"--robots must lie in 1..{wire.MAX_PLAYERS} and --cockroaches in 0..10,000, "
                f"got {self.robots} and {self.cockroaches}"
            )
        if self.shelters not in SHELTERS:
            raise ConfigError(f"unknown --shelters {self.shelters!r}; valid: {', '.join(SHELTERS)}")
        if not 0 < self.dt <= 1 or not self.dt <= self.duration_s <= 10 * 86400:
            raise ConfigError(
                f"--dt must lie in (0, 1] s and the duration in [dt, 10 days], got {self.dt} "
                f"and {self.duration_s} s"
            )
        if not self.snapshot_s > 0:
            raise ConfigError(f"snapshot_s must be positive, got {self.snapshot_s}")
        if not 1 <= self.episodes <= 10**12:
            raise ConfigError(f"--episodes must lie in 1..10^12, got {self.episodes}")
        for name in ("step_timeout", "hold", "start_timeout"):
            if not 0 < getattr(self, name) <= 86400:
                raise ConfigError(
                    f"{name} must lie in (0, 86400] seconds, got {getattr(self, name)}"
                )
        if self.save_every < 1:
            raise ConfigError(f"save_every must be >= 1, got {self.save_every}")

    def make_env(self) -> Any:
        """The env, built (and so checked) from the settings."""
        return MAKE_ENV[self.env](self)

    def settings(self) -> dict[str, Any]:
        """The env's arguments as plain values."""
        return SETTINGS[self.env](self)

    def football_settings(self) -> dict[str, Any]:
        """Football's arguments as plain values."""
        return {
            "team_size": list(self.team_size),
            "scripted": {p: k for p, k in self.scripted},
            "field": list(self.field_size),
            "reward_preset": self.reward_preset,
            "max_cycles": self.max_cycles,
            "intelligent_error": self.intelligent_error,
            "order": self.order,
            "seed": self.seed,
        }

    def society_settings(self) -> dict[str, Any]:
        """The society's arguments as plain values."""
        return {
            "n_cockroaches": self.cockroaches,
            "n_robots": self.robots,
            "shelters": self.shelters,
            "duration_s": self.duration_s,
            "dt": self.dt,
            "snapshot_s": self.snapshot_s,
            "seed": self.seed,
        }


def _football_env(conf: GameConf) -> Any:
    from env import football_v1

    return football_v1.parallel_env(
        team_size=conf.team_size,
        scripted=dict(conf.scripted),
        field=conf.field_size,
        reward_preset=conf.reward_preset,
        max_cycles=conf.max_cycles,
        intelligent_error=conf.intelligent_error,
        order=conf.order,
    )


def _society_env(conf: GameConf) -> Any:
    from env import society_v0

    return society_v0.parallel_env(
        n_cockroaches=conf.cockroaches,
        n_robots=conf.robots,
        shelters=conf.shelters,
        duration_s=conf.duration_s,
        dt=conf.dt,
        snapshot_s=conf.snapshot_s,
    )


MAKE_ENV = {"football": _football_env, "society": _society_env}
"""Each game's env from the host's settings."""
SETTINGS = {"football": GameConf.football_settings, "society": GameConf.society_settings}
"""Each game's settings as plain values (``GameInfo.settings``, ``game.json``)."""


def society_features(n_robots: int) -> tuple[str, ...]:
    """The names of an InsBot's observation entries (``env.society_v0``).

    Examples
    --------
    >>> society_features(2)[-4:]
    ('light_0', 'light_1', 'heard_robot_0', 'heard_robot_1')
    """
    ir = tuple(f"ir_{side}_{k}" for side in ("front", "right", "back", "left") for k in range(3))
    return (*ir, "light_0", "light_1", *(f"heard_robot_{i}" for i in range(n_robots)))


def team_of(player: str) -> str:
    """``blue_1`` -> ``blue``."""
    return player.rpartition("_")[0]


@dataclass
class Tally:
    """What the host counts over the game."""

    episodes: int = 0
    steps: int = 0
    goals: dict[str, int] = field(default_factory=dict)
    """Goals counted for each team."""
    scorers: dict[str, int] = field(default_factory=dict)
    """Goals scored by each player (own goals included, under the player's name)."""
    passes: dict[str, int] = field(default_factory=dict)
    missed: dict[str, int] = field(default_factory=dict)
    conflicts: int = 0
    refused: int = 0
    """Replies refused: undecodable, from the wrong key, for another step."""
    held_s: float = 0.0
    holds: int = 0
    joined: dict[str, str] = field(default_factory=dict)
    """The robot holding each player (the last one)."""
    seconds: float = 0.0


class _Stop:
    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signum


class Host:
    """The game loop over one session (``main`` opens it)."""

    RECORD = "episodes.csv"
    """The host's record in its folder, a row per episode."""
    COLUMNS: tuple[str, ...] = EPISODE_COLUMNS

    def __init__(self, conf: GameConf, session: zenoh.Session, log: IO[str]) -> None:
        self.conf = conf
        self.session = session
        self.log = log
        self.env = conf.make_env()
        self.players: tuple[str, ...] = tuple(self.env.possible_agents)
        self.info = self.describe()
        self.owner: dict[str, str] = {}
        """Player -> the robot holding it."""
        self.bound: dict[str, str] = (
            {p: r for p, r in acl.read_roster(conf.roster).players().items() if p in self.players}
            if conf.roster is not None
            else {}
        )
        """Player -> the only robot whose moves it takes (the roster's binding)."""
        self.last_move: dict[str, float] = {}
        """Player -> monotonic time of its holder's last valid move."""
        self.absent: set[str] = set()
        """Players whose robot stayed silent through a hold or a lockstep wait: asked
        with ``step_timeout`` only, until they answer again."""
        self.tally = Tally(missed={p: 0 for p in self.players}, passes={p: 0 for p in self.players})
        self.stop = _Stop()
        self.play_key = keys.all_plays(conf.trial)

    def describe(self) -> wire.GameInfo:
        """The description of the game served to the robots."""
        return wire.GameInfo(
            trial=self.conf.trial,
            env=FOOTBALL_ID,
            players=self.players,
            teams={p: team_of(p) for p in self.players},
            features={p: tuple(self.env.feature_names(p)) for p in self.players},
            actions=tuple(self.env.action_names),
            settings=self.conf.settings(),
        )

    def banner(self) -> str:
        """The host's first line (once its session is open)."""
        conf = self.conf
        return (
            f"swarmtree game {conf.trial}: {conf.env} {conf.team_size[0]}v{conf.team_size[1]}, "
            f"players {', '.join(self.players)}, {conf.episodes} episodes"
        )

    def action_of(self, move: wire.Move) -> Any:
        """The env's action a move gives, or None if it gives none (an acknowledgement, or
        a vector: football's actions are indices)."""
        return move.action if move.action >= 0 and not move.vector else None

    def say(self, text: str) -> None:
        print(text, file=self.log, flush=True)

    # ------------------------------------------------------------ one query

    def ask(
        self, turn: wire.Turn, timeout: float, key: str | None = None
    ) -> tuple[dict[str, wire.Move], set[str]]:
        """Send ``turn`` (to every player, or to ``key`` only); the valid moves by player
        and the players whose robot replied ``hold``."""
        payload = wire.encode_turn(turn)
        replies = self.session.get(
            key or self.play_key,
            payload=payload,
            encoding=wire.TURN.encoding,
            timeout=timeout,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        moves: dict[str, wire.Move] = {}
        held: set[str] = set()
        now = time.monotonic()
        for reply in replies:
            sample = reply.ok
            if sample is None:
                self.tally.refused += 1
                continue
            try:
                parts = keys.parse_key(str(sample.key_expr))
                if parts.kind != "play" or parts.robot is None:
                    raise ConfigError("not a play key")
                move = wire.decode_move(sample.payload.to_bytes(), robot=parts.robot)
            except SwarmtreeError:
                self.tally.refused += 1
                continue
            player = move.player
            if player not in turn.players or (move.episode, move.step) != (turn.episode, turn.step):
                self.tally.refused += 1
                continue
            if not self._may_play(move):
                self.tally.conflicts += 1
                continue
            holder = self.owner.get(player)
            if holder is not None and holder != move.robot:
                if now - self.last_move.get(player, 0.0) < TAKEOVER_S:
                    self.tally.conflicts += 1
                    continue
                self.say(f"  player {player}: robot {move.robot} takes over from {holder}")
            if holder != move.robot:
                self.owner[player] = move.robot
                self.tally.joined[player] = move.robot
                if holder is None:
                    self.say(f"  player {player} joined: robot {move.robot}")
            self.last_move[player] = now
            if move.hold:
                held.add(player)
            else:
                moves[player] = move
        return moves, held

    def collect(self, turn: wire.Turn) -> tuple[dict[str, Any], float]:
        """The players' actions for ``turn`` (missing ones are absent) and the seconds the
        game was held."""
        conf = self.conf
        moves, held = self.ask(turn, conf.step_timeout)
        actions = {}
        for player, move in moves.items():
            action = self.action_of(move)
            if action is not None:
                actions[player] = action
        self.absent -= set(moves) | held  # answered again: waited for again
        if conf.lockstep:
            slow = {p for p in turn.players if p in self.owner and p not in actions}
            held |= slow - held - self.absent
        if not held:
            return actions, 0.0
        self.tally.holds += 1
        started = time.monotonic()
        heard = {p: started for p in held}
        silent = max(HOLD_SILENT_S, 10 * conf.step_timeout)
        while held and time.monotonic() - started < conf.hold and self.stop.signal is None:
            time.sleep(HOLD_POLL)
            still: set[str] = set()
            for player in held:
                robot = self.owner[player]
                more, again = self.ask(turn, conf.step_timeout, keys.play_key(conf.trial, robot))
                now = time.monotonic()
                action = self.action_of(more[player]) if player in more else None
                if action is not None:
                    actions[player] = action
                elif player in again:
                    heard[player] = now
                    still.add(player)
                elif now - heard[player] < silent:
                    still.add(player)  # busy adopting a large result: not yet a dead robot
                else:
                    self.absent.add(player)  # silent too long: not waited for again
            held = still
        return actions, time.monotonic() - started

    # ------------------------------------------------------------ the game

    def lobby(self) -> None:
        """Wait until the expected learning players have joined (``start_timeout``)."""
        conf = self.conf
        need = len(self.players) if conf.expect < 0 else min(conf.expect, len(self.players))
        deadline = time.monotonic() + conf.start_timeout
        turn = wire.Turn(trial=conf.trial, episode=0, step=0, over=False, goal="", players={})
        while len(self.owner) < need:
            if time.monotonic() > deadline:
                raise ConfigError(
                    f"only {len(self.owner)} of {need} players joined within "
                    f"{conf.start_timeout:g} s ({', '.join(sorted(self.owner)) or 'none'})"
                )
            if self.stop.signal is not None:
                return
            self.join_round(turn)
            time.sleep(0.1)

    def _may_play(self, move: wire.Move) -> bool:
        """Whether the roster lets ``move``'s robot (authenticated: the key it replied on
        is its own) play ``move``'s player: a bound player only by its robot, and a robot
        bound to a player no other."""
        robot_of = self.bound.get(move.player)
        if robot_of is not None:
            return robot_of == move.robot
        return move.robot not in self.bound.values()

    def join_round(self, turn: wire.Turn) -> None:
        """Ask every playing robot which player it plays (a turn of episode 0)."""
        replies = self.session.get(
            self.play_key,
            payload=wire.encode_turn(turn),
            encoding=wire.TURN.encoding,
            timeout=1.0,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        for reply in replies:
            sample = reply.ok
            if sample is None:
                continue
            try:
                parts = keys.parse_key(str(sample.key_expr))
                move = wire.decode_move(sample.payload.to_bytes(), robot=parts.robot)
            except SwarmtreeError:
                self.tally.refused += 1
                continue
            if not self._may_play(move):
                self.tally.conflicts += 1
                continue
            if move.player in self.players and move.player not in self.owner:
                self.owner[move.player] = move.robot
                self.tally.joined[move.player] = move.robot
                self.last_move[move.player] = time.monotonic()
                self.say(f"  player {move.player} joined: robot {move.robot}")

    def play(self, writer: Any, started: float, flush: Any = None) -> None:
        """Host ``conf.episodes`` episodes (fewer if stopped)."""
        conf = self.conf
        env = self.env
        obs, _ = env.reset(seed=conf.seed)
        tally = self.tally
        for episode in range(1, conf.episodes + 1):
            if episode > 1:
                obs, _ = env.reset()
            acc = {p: 0.0 for p in self.players}
            step = 0
            passes = {"blue": 0, "red": 0}
            missed = 0
            held_s = 0.0
            goal = scorer = ""
            while True:
                turn = wire.Turn(
                    trial=conf.trial,
                    episode=episode,
                    step=step,
                    over=False,
                    goal="",
                    players={
                        p: wire.PlayerTurn(obs=tuple(int(v) for v in obs[p]), reward=acc[p], end="")
                        for p in env.agents
                    },
                )
                actions, held = self.collect(turn)
                held_s += held
                for p in env.agents:
                    if p in actions:
                        acc[p] = 0.0
                    else:
                        actions[p] = DEFAULT_ACTION
                        tally.missed[p] += 1
                        missed += 1
                obs, rewards, terms, truncs, infos = env.step(actions)
                step += 1
                for p, r in rewards.items():
                    acc[p] += float(r)
                info = next(iter(infos.values())) if infos else {}
                for giver, _taker in info.get("passes", ()):
                    passes[team_of(giver)] = passes.get(team_of(giver), 0) + 1
                    if giver in tally.passes:
                        tally.passes[giver] += 1
                if any(terms.values()) or any(truncs.values()) or not env.agents:
                    goal = info.get("team") or ""
                    scorer = info.get("scorer") or ""
                    end = "terminated" if any(terms.values()) else "truncated"
                    last = wire.Turn(
                        trial=conf.trial,
                        episode=episode,
                        step=step,
                        over=False,
                        goal=goal,
                        players={
                            p: wire.PlayerTurn(
                                obs=tuple(int(v) for v in obs[p]), reward=acc[p], end=end
                            )
                            for p in self.players
                            if p in obs
                        },
                    )
                    self.ask(last, conf.step_timeout)
                    break
                if self.stop.signal is not None:
                    break
            tally.episodes = episode
            tally.steps += step
            tally.held_s += held_s
            if goal:
                tally.goals[goal] = tally.goals.get(goal, 0) + 1
            if scorer:
                tally.scorers[scorer] = tally.scorers.get(scorer, 0) + 1
            writer.writerow(
                (
                    episode,
                    step,
                    goal,
                    scorer,
                    passes.get("blue", 0),
                    passes.get("red", 0),
                    missed,
                    f"{held_s:.3f}",
                    f"{time.time():.3f}",
                )
            )
            if flush is not None:
                flush()  # a row per episode, readable while the game goes on
            tally.seconds = time.time() - started
            if episode % conf.save_every == 0 or episode == conf.episodes:
                goals = ", ".join(f"{t} {n}" for t, n in sorted(tally.goals.items())) or "none"
                self.say(
                    f"episode {episode}/{conf.episodes}: goals {goals}; "
                    f"{tally.steps / max(tally.seconds, 1e-9):.0f} steps/s; "
                    f"missed {sum(tally.missed.values())}"
                )
                self.save_summary()
            if self.stop.signal is not None:
                break
        self.finish()

    def finish(self) -> None:
        """Tell the players the game is over (a turn with ``over`` set)."""
        conf = self.conf
        final = wire.Turn(
            trial=conf.trial, episode=self.tally.episodes, step=0, over=True, goal="", players={}
        )
        for _reply in self.session.get(
            self.play_key,
            payload=wire.encode_turn(final),
            encoding=wire.TURN.encoding,
            timeout=conf.step_timeout,
            congestion_control=zenoh.CongestionControl.BLOCK,
        ):
            pass  # acknowledgements: nothing to learn from them

    def record(self, started: float) -> None:
        """Play the game (unless stopped), writing its records to ``conf.out``."""
        conf = self.conf
        rows: IO[str] | None = None
        try:
            if conf.out is not None:
                conf.out.mkdir(parents=True, exist_ok=True)
                rows = (conf.out / self.RECORD).open("w", newline="")
            writer = csv.writer(rows if rows is not None else _Null(), lineterminator="\n")
            writer.writerow(self.COLUMNS)
            if self.stop.signal is None:
                self.play(writer, started, rows.flush if rows is not None else None)
        finally:
            if rows is not None:
                rows.close()

    def summary(self) -> dict[str, Any]:
        """``game.json``'s content."""
        tally = asdict(self.tally)
        return {
            "trial": self.conf.trial,
            "settings": self.conf.settings(),
            "players": list(self.players),
            "teams": self.info.teams,
            "step_timeout": self.conf.step_timeout,
            "default_action": DEFAULT_ACTION,
            **tally,
        }

    def save_summary(self) -> None:
        if self.conf.out is not None:
            text = json.dumps(self.summary(), indent=1) + "\n"
            write_atomic(self.conf.out / "game.json", text.encode())


class SocietyHost(Host):
    """The host of the mixed society (``env.society_v0``; see the module docstring)."""

    RECORD = "snapshots.csv"
    """The host's record in its folder, a row per snapshot."""
    COLUMNS = SNAPSHOT_COLUMNS

    def __init__(self, conf: GameConf, session: zenoh.Session, log: IO[str]) -> None:
        super().__init__(conf, session, log)
        space = self.env.action_space(self.players[0])
        self.low = space.low.astype(np.float64)
        self.high = space.high.astype(np.float64)
        self.default = np.array(SOCIETY_DEFAULT, dtype=np.float64)
        self.tally.passes = {}
        self.digests: list[str] = []
        """``society_digest`` at the end of each trial."""

    def describe(self) -> wire.GameInfo:
        """The description of the game (``society_info``)."""
        return society_info(self.conf, self.env)

    def banner(self) -> str:
        """The host's first line (once its session is open)."""
        conf = self.conf
        return (
            f"swarmtree game {conf.trial}: society {conf.shelters}, {conf.cockroaches} "
            f"cockroaches and {conf.robots} InsBots ({', '.join(self.players)}), "
            f"{conf.episodes} trial{'s' if conf.episodes != 1 else ''} of {conf.duration_s:g} s "
            f"at dt {conf.dt:g} s"
        )

    def action_of(self, move: wire.Move) -> Any:
        """A move's wheel speeds, or None without a valid vector (one of the wrong length
        or outside the action space is refused and counted)."""
        vector = move.vector
        if not vector:
            return None
        wheels = np.array(vector, dtype=np.float64)
        if wheels.shape != self.low.shape or not (
            bool(np.all(wheels >= self.low)) and bool(np.all(wheels <= self.high))
        ):
            self.tally.refused += 1
            return None
        return wheels

    def turn(self, episode: int, step: int, obs: dict[str, Any], end: str = "") -> wire.Turn:
        """The turn of one step: every InsBot's readings, as numbers."""
        return wire.Turn(
            trial=self.conf.trial,
            episode=episode,
            step=step,
            over=False,
            goal="",
            players={
                p: wire.PlayerTurn(
                    obs=tuple(obs[p].astype(np.float64).tolist()), reward=0.0, end=end
                )
                for p in self.players
            },
        )

    def play(self, writer: Any, started: float, flush: Any = None) -> None:
        """Host ``conf.episodes`` trials (fewer if stopped), a snapshot row at a time."""
        conf, env, tally = self.conf, self.env, self.tally
        obs, _ = env.reset(seed=conf.seed)
        for episode in range(1, conf.episodes + 1):
            if episode > 1:
                obs, _ = env.reset()
            written = 0
            step = 0
            while True:
                written = self.snapshots(writer, episode, written, flush)
                actions, held = self.collect(self.turn(episode, step, obs))
                tally.held_s += held
                for p in env.agents:
                    if p not in actions:
                        actions[p] = self.default  # it stops
                        tally.missed[p] += 1
                obs, _, _, truncs, _ = env.step(actions)
                step += 1
                tally.steps += 1
                if any(truncs.values()) or not env.agents:
                    self.snapshots(writer, episode, written, flush)
                    self.ask(self.turn(episode, step, obs, "truncated"), conf.step_timeout)
                    break
                if self.stop.signal is not None:
                    self.snapshots(writer, episode, written, flush)
                    break
            tally.episodes = episode
            tally.seconds = time.time() - started
            self.digests.append(society_digest(env))
            self.say(
                f"episode {episode}/{conf.episodes}: {step} steps; "
                f"{tally.steps / max(tally.seconds, 1e-9):.0f} steps/s; "
                f"missed {sum(tally.missed.values())}"
            )
            self.save_summary()
            if self.stop.signal is not None:
                break
        self.finish()

    def snapshots(self, writer: Any, episode: int, written: int, flush: Any = None) -> int:
        """Write the env's snapshots from ``written`` on; how many are written now."""
        snapshots = self.env.snapshots
        for t, cockroaches, robots in snapshots[written:]:
            writer.writerow((episode, repr(float(t)), *cockroaches, *robots))
            self.say(f"  t {t:g} s: under the shelters cockroaches {cockroaches}, robots {robots}")
        if flush is not None and len(snapshots) > written:
            flush()
        return len(snapshots)

    def summary(self) -> dict[str, Any]:
        """``game.json``'s content."""
        out = super().summary()
        for name in ("goals", "scorers", "passes"):
            del out[name]
        return out | {
            "default_action": list(SOCIETY_DEFAULT),
            "shelters": [s.kind for s in self.env.params.arena.shelters],
            "digests": self.digests,
        }


def society_info(conf: GameConf, env: Any) -> wire.GameInfo:
    """The description of a society game: its InsBots, their readings, the wheel speeds
    (the action space's bounds in the settings, ``action_low`` and ``action_high``)."""
    players = tuple(env.possible_agents)
    space = env.action_space(players[0])
    return wire.GameInfo(
        trial=conf.trial,
        env=SOCIETY_ID,
        players=players,
        teams=dict.fromkeys(players, "insbot"),
        features=dict.fromkeys(players, society_features(len(players))),
        actions=("left", "right"),
        settings=conf.settings()
        | {
            "action_low": [float(v) for v in space.low],
            "action_high": [float(v) for v in space.high],
        },
    )


def society_digest(env: Any) -> str:
    """A SHA-256 of the society's state (everyone's position, heading and mode): equal
    digests after equal steps mean equal trajectories."""
    sim = env.sim
    digest = hashlib.sha256()
    for array in (sim.cx, sim.cy, sim.chx, sim.chy, sim.cmode, sim.rxy, sim.rphi):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


HOSTS: dict[str, type[Host]] = {"football": Host, "society": SocietyHost}
"""The host of each game."""


def _serve_info(host: Host) -> Any:
    data = wire.encode_game(host.info)

    def callback(query: zenoh.Query) -> None:
        with query:
            query.reply(keys.game_info_key(host.conf.trial), data, encoding=wire.GAME.encoding)

    return host.session.declare_queryable(keys.game_info_key(host.conf.trial), callback)


def fetch_info(
    session: zenoh.Session, trial: str, timeout: float, stop: Any = None
) -> wire.GameInfo:
    """The description of the game hosted for ``trial``, asked until ``timeout`` passes
    (``ConfigError`` then)."""
    deadline = time.monotonic() + timeout
    while True:
        for reply in session.get(keys.game_info_key(trial), timeout=1.0):
            if reply.ok is not None:
                try:
                    return wire.decode_game(reply.ok.payload.to_bytes(), trial=trial)
                except SwarmtreeError as error:
                    raise ConfigError(f"the game host sent a bad description: {error}") from None
        if time.monotonic() > deadline or (stop is not None and stop()):
            raise ConfigError(
                f"no game host answered for trial {trial!r} within {timeout:g} s; "
                "is 'swarmtree game' running there?"
            )
        time.sleep(0.2)


def main(conf: GameConf, *, stdout: IO[str] = sys.stdout, stderr: IO[str] = sys.stderr) -> int:
    """Host the game until its episodes are played, SIGINT or SIGTERM."""
    try:
        host_env_check = conf.make_env()
        del host_env_check
    except (SwarmtreeError, ValueError) as error:
        print(f"swarmtree game: error: {error}", file=stderr)
        return 2
    stop = _Stop()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, stop)
    try:
        identity = (
            None
            if conf.secure is None
            else pki.load_identity(conf.secure, role="host", id=conf.secure_id)
        )
        session = open_for(conf, identity)
    except ConfigError as error:
        print(f"swarmtree game: error: {error}", file=stderr)
        return 1
    started = time.time()
    code = 0
    with session:
        host = HOSTS[conf.env](conf, session, stdout)
        host.stop = stop
        token = session.liveliness().declare_token(keys.game_key(conf.trial))
        info_q = _serve_info(host)
        try:
            print(host.banner(), file=stdout, flush=True)
            host.lobby()
            host.record(started)
        except ConfigError as error:
            print(f"swarmtree game: error: {error}", file=stderr)
            code = 1
        finally:
            host.tally.seconds = time.time() - started
            host.save_summary()
            undeclare(info_q, token)
    if stop.signal is not None and code == 0:
        code = 128 + stop.signal
    print(
        f"swarmtree game {conf.trial}: {host.tally.episodes} episodes, "
        f"{host.tally.steps} steps in {host.tally.seconds:.1f} s",
        file=stdout,
        flush=True,
    )
    return code


class _Null:
    def write(self, text: str) -> int:
        return len(text)


def parse_scripted(text: str) -> tuple[tuple[str, str], ...]:
    """``red_0=intelligent,red_1=static`` -> ``(("red_0", "intelligent"), ...)``."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        player, sep, kind = part.partition("=")
        if not sep or not player or not kind:
            raise ConfigError(f"--scripted {part!r} is not PLAYER=KIND (e.g. red_0=intelligent)")
        out.append((player, kind))
    return tuple(out)


def parse_pair(text: str, flag: str, form: str) -> tuple[int, int]:
    """``"2,2"`` -> ``(2, 2)``; ``ConfigError`` naming ``flag`` and ``form`` otherwise."""
    try:
        first, second = (int(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{flag} {text!r} is not {form}") from None
    return first, second


def parse_team_size(text: str) -> tuple[int, int]:
    """``2,2`` -> ``(2, 2)``."""
    return parse_pair(text, "--team-size", "BLUE,RED (e.g. 2,2)")


__all__ = [
    "HOST_ID",
    "GameConf",
    "Host",
    "SocietyHost",
    "fetch_info",
    "main",
    "parse_pair",
    "parse_scripted",
    "parse_team_size",
    "society_digest",
    "society_features",
    "society_info",
]
