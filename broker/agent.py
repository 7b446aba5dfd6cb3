"""The agent (``swarmtree agent``): a learning robot as a process, serving its tree.

One robot is one process with one Zenoh session (``main`` opens and closes it).
The *learner loop* (the main thread) owns every piece of state: it runs
episodes, and between two episodes it handles what arrived.  Zenoh callbacks
only hand their query to a bounded inbox (``Inbox``); replies are encoded and
sent by a sender thread (``Outbox``), so neither a slow network nor a large
tree ever holds up learning.  What the robot does on the network:

* a liveliness token ``swarmtree/<trial>/robots/<id>`` while its session lives;
* a status heartbeat on ``.../status`` at least every ``heartbeat`` seconds
  (episode, steps, leaves, round, state, recent figures, the time of the last
  finished episode), published from the learner loop itself, so a robot hung in
  its own code stops beating, which its token alone would never show;
* the queryable ``.../tree``: a snapshot of the whole learner taken between
  episodes, never a half-updated one, for anyone allowed to look (a reader's
  ``tree get``); it changes nothing in the robot, whatever its parameters;
* the queryable ``.../gather``: the coordinator's gather of round ``r``
  (``round=r``), which the broker's access control lets only the coordinator
  ask.  The robot answers with the snapshot tagged ``r`` and then *waits* (no
  learning) until the round's result arrives (adopt), it is told to resume, or
  ``wait_timeout`` passes.  A round older than the robot's own, or more than
  ``MAX_ROUND_STEP`` above it, is refused with an error reply naming why (a
  robot far behind is brought up to date by the coordinator's resume of that
  round, and takes part in the next).  If the query's ``deadline`` has
  passed when it answers (it was stopped, or cut off), it also puts the result
  on ``.../result``, so the coordinator hears of the late result and can count
  it as stale (once the coordinator can be reached again: a robot that was
  stopped or cut off puts it only when the coordinator's token answers, since a
  put into a link that died while it slept is lost);
* a reply goes with the congestion control of the query it answers (Zenoh 1.10
  ignores the replier's): the coordinator's gathers and commands are sent with
  ``BLOCK``, so their replies are never dropped on a full queue;
* an error reply to a tree or gather query starts with the robot's id and
  ``": "`` (an oversized tree, say, or a round refused);
* the queryable ``.../command``: pause, resume, adopt (a learner state, for a
  round), stop; every command is answered with an acknowledgement, and one for
  a round older than the robot's own is refused; an adopt for a round adopted
  already is acknowledged and not applied again.  A secure robot (``secure``)
  obeys only a command signed by the coordinator's identity (``pki.verify`` of
  the query's attachment): the broker lets a broker's identity send anything.
  Likewise it answers only a gather whose selector the coordinator signed, and
  signs its gather reply with its own key (the coordinator checks it);
* tree queries (a reader's) are bounded: at most ``MAX_TREE_QUERIES`` in the
  robot, answered from one snapshot per learner version (``TreeGate``); the
  rest are refused at once and counted in ``events.jsonl`` of the state folder.

A robot started with a controller (``controller``, ``--controller insbot``) learns
nothing: it drives one body of a hosted game with that controller
(``broker.player.Driver``).  It has no learner, tree, heartbeat, commands or
checkpoints; only its liveliness token and its play queryable, and it leaves when the
host says the game is over (or it is stopped, or the host is gone).

With a state folder the robot checkpoints its whole learner there every
``checkpoint_every`` episodes and when it stops (SIGTERM, SIGINT or a stop
command), atomically; started again on the same folder it resumes from the
checkpoint (same tree, episode count continued) and appends to its
``episodes.csv``.
"""

from __future__ import annotations

import csv
import json
import os
import queue
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from types import FrameType
from typing import IO, Any, NamedTuple

import numpy as np
import zenoh

from agents.combine import adopt
from agents.learners import restore
from agents.loop import Episode, Learner, Task, run_episode
from agents.observation import Observation
from broker import keys, pki, wire
from broker.config import DEFAULT_LEASE_MS, DEFAULT_MAX_MESSAGE_SIZE, check_security
from broker.player import GameTask, make_driver, read_turn, reply_move
from broker.session import open_for, undeclare
from broker.usrpwd import Login
from swarmtree.errors import ConfigError, SwarmtreeError
from swarmtree.run.checkpoints import load, run_state, save
from swarmtree.run.config import RunConfig, streams

CHECKPOINT = "robot.ckpt"
"""The robot's checkpoint file in its state folder."""
EPISODES = "episodes.csv"
"""The robot's per-episode log in its state folder."""
COLUMNS = (
    "episode",
    "actions",
    "reward",
    "outcome",
    "truncated",
    "size",
    "epsilon",
    "round",
    "time",
)


@dataclass(frozen=True)
class RobotConf:
    """Everything a robot process needs (the CLI builds it from flags)."""

    robot: str
    """The robot's id (``broker.keys`` names)."""
    trial: str
    """The trial it belongs to."""
    run: RunConfig = field(default_factory=RunConfig)
    """Task, learner and seed, as for ``swarmtree run``; ``episodes`` is the most the
    robot learns before it leaves on its own."""
    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    """The broker's endpoints."""
    state_dir: Path | None = None
    """Checkpoint and episode log folder; None keeps nothing on disk."""
    checkpoint_every: int = 1000
    """Episodes between checkpoints (with a state folder)."""
    heartbeat: float = 0.5
    """Seconds between status heartbeats, at most."""
    wait_timeout: float = 120.0
    """Longest wait for a round's result after answering its gather, in seconds (and,
    with ``round_episodes``, after reaching a round's last episode)."""
    round_episodes: int = 0
    """Synchronous rounds: after every ``round_episodes`` episodes the robot stops
    learning, offers its tree (state ``waiting``) and goes on only when the round's
    result (adopt) or the coordinator's resume arrives, or after ``wait_timeout``; so
    every robot learns exactly the episodes of its rounds, however long a round waits
    for the slowest.  0: asynchronous, learning never pauses for a round (how many
    episodes a robot does before a gather depends on timing)."""
    lease_ms: int = DEFAULT_LEASE_MS
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE
    """Largest message in bytes: the session's receive limit, and the limit the encoder
    holds a tree to before sending it (a larger one is refused with an error reply)."""
    config_file: Path | None = None
    """A Zenoh JSON5 file laid over the built client configuration."""
    secure: Path | None = None
    """A PKI directory (``broker.pki``) holding the CA's ``ca.pem`` and the robot's own
    ``robot-<robot>.key`` and ``.pem``: connect to a secure broker over mutual TLS, its
    ``connect`` endpoints all ``tls/``.  None: a plain broker, ``tcp/`` endpoints."""
    login: Login | None = None
    """The robot's user name (its id) and password file for a broker run with ``--users``
    (``broker.usrpwd``); the password is read when the session opens, never stored here."""
    game: bool = False
    """Play a player of the game hosted for the trial (``broker.game``) instead of
    learning in an env of its own.  When the host's game is over the robot stays (its
    tree served, its rounds answered) until it is stopped."""
    player: str = ""
    """The player it plays (``blue_0``, ...), with ``game``."""
    game_timeout: float = 120.0
    """Seconds to wait for the game host's description at the start (with ``game``)."""
    turn_timeout: float = 30.0
    """Seconds without a turn after which a robot in mid-episode ends it (truncated); a
    controller robot then asks whether the host is still there, and leaves if not."""
    controller: str = ""
    """Drive the player with this fixed controller (``broker.player.CONTROLLERS``:
    ``insbot``) instead of a learner; needs ``game``, seeded from ``run.seed`` and the
    player's index; no learner, tree, heartbeats or checkpoints."""
    fault: str = ""
    """Test only: ``hang-after:N`` hangs the learner loop after N episodes (no heartbeats
    from then on, the token stays); ``slow:S`` sleeps S seconds after every episode and
    before carrying out every command (a straggler, slow to acknowledge too);
    ``stop-at-gather:R`` stops the whole process (SIGSTOP to itself) when the gather
    query of round R arrives, before answering it, after printing the time (a robot
    frozen with a query open, at a moment the test does not have to race for);
    ``refuse-adopt:R`` refuses the adopt command of round R (an ack that says so), as a
    robot does whose learner cannot take a merged one."""

    def __post_init__(self) -> None:
        keys.check_name(self.robot, "robot id")
        keys.check_name(self.trial, "trial name")
        # Validate first: tuple() of a string would make a tuple of characters.
        object.__setattr__(
            self, "connect", tuple(check_security(self.connect, secure=self.secure is not None))
        )
        if self.secure is not None:
            object.__setattr__(self, "secure", Path(self.secure))
        if self.checkpoint_every < 1:
            raise ConfigError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        if not 0 < self.heartbeat <= 60:
            raise ConfigError(f"heartbeat must lie in (0, 60] seconds, got {self.heartbeat}")
        if not self.wait_timeout > 0:
            raise ConfigError(f"wait_timeout must be positive, got {self.wait_timeout}")
        if self.round_episodes < 0:
            raise ConfigError(f"round_episodes must be >= 0, got {self.round_episodes}")
        if self.game:
            keys.check_name(self.player, "player")
        elif self.player:
            raise ConfigError("--player needs --game (a player of a hosted game)")
        if self.controller and not self.game:
            raise ConfigError("--controller needs --game (it drives a player of a hosted game)")
        if self.controller and self.state_dir is not None:
            raise ConfigError("--controller keeps no state: leave out --state-dir")
        for name in ("game_timeout", "turn_timeout"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)}")
        kind, _, value = self.fault.partition(":")
        if self.fault and (kind not in FAULTS or not _number(value)):
            raise ConfigError(
                f"unknown fault {self.fault!r}; valid: hang-after:N, slow:S, stop-at-gather:R,"
                " refuse-adopt:R"
            )


MAX_ROUND_STEP = 100
"""The most a gather's round may lie above the robot's own: a robot that missed more rounds
than this (it was cut off, or restarted from an old checkpoint) refuses the gather, and
the coordinator's resume of that round (a command, which only the coordinator may send)
brings its round up to date for the next one.  A bound, so that not even the coordinator's
identity can push a robot's round out of reach of every later round."""

FAULTS = ("hang-after", "slow", "stop-at-gather", "refuse-adopt")
"""The test-only faults of ``RobotConf.fault``."""


def _number(text: str) -> bool:
    try:
        return float(text) >= 0
    except ValueError:
        return False


class RewardTap:
    """The task, with the four expertness sums of every reward it hands out.

    Weighted strategy sharing weighs a robot by its reward history (sum,
    magnitudes, positive and negative parts, ``agents.sharing``), which needs
    every step's reward, not an episode's total.
    """

    def __init__(self, task: Task) -> None:
        self.task = task
        self.feature_names = task.feature_names
        self.action_names = task.action_names
        self.n_actions = task.n_actions
        self.sums = np.zeros(4)

    @property
    def np_random(self) -> np.random.Generator:
        """The wrapped task's generator."""
        return self.task.np_random

    @np_random.setter
    def np_random(self, rng: np.random.Generator) -> None:
        self.task.np_random = rng

    def reset(self) -> Observation:
        """Start an episode."""
        return self.task.reset()

    def step(self, action: int) -> tuple[Observation, float, bool, bool, str]:
        """One step; its reward enters the sums."""
        result = self.task.step(action)
        r = result[1]
        sums = self.sums
        sums[0] += r
        if r > 0:
            sums[1] += r
            sums[2] += r
        elif r < 0:
            sums[1] -= r
            sums[3] -= r
        return result


# ---------------------------------------------------------------- the robot's state


class Robot:
    """The robot's learner and everything the learner loop keeps (no network in here).

    ``main`` drives it: ``learn`` one episode at a time, ``snapshot`` for tree
    queries, ``command`` for commands, ``status`` for heartbeats.
    """

    def __init__(
        self, conf: RobotConf, log: IO[str] | None = None, task: Task | None = None
    ) -> None:
        self.conf = conf
        self.config = conf.run
        seeds = streams(self.config.seed)
        self.task = RewardTap(task if task is not None else self.config.make_task(seeds["task"]))
        self.learner: Learner = self.config.make_learner(
            self.task, np.random.default_rng(seeds["learner"])
        )
        self.episode = 0
        self.steps = 0
        self.round = 0
        self.adopted = 0
        """The last round whose result this robot adopted."""
        self.version = 0
        self.state = "learning"
        self.waiting_for = 0
        self.wait_until = 0.0
        self.progress_at = time.time()
        self.recent: deque[tuple[int, float, bool]] = deque(maxlen=100)
        self.resumed_from: int | None = None
        self.log = log
        self.writer = csv.writer(log, lineterminator="\n") if log is not None else None

    # ------------------------------------------------------------ checkpoints

    def restore(self, path: Path) -> None:
        """Continue from the checkpoint at ``path`` (``ConfigError`` if it is not ours)."""
        state = load(path)
        robot = state.get("robot")
        if not isinstance(robot, dict):
            raise ConfigError(f"{path} is a checkpoint but not a robot's")
        if (robot.get("robot"), robot.get("trial")) != (self.conf.robot, self.conf.trial):
            raise ConfigError(
                f"{path} belongs to robot {robot.get('robot')!r} of trial {robot.get('trial')!r}, "
                f"not {self.conf.robot!r} of {self.conf.trial!r}: use another --state-dir"
            )
        saved = RunConfig.from_dict(state["config"])
        if replace(saved, episodes=self.config.episodes) != self.config:
            raise ConfigError(
                f"{path} holds a robot learning {saved.name}, not {self.config.name}: "
                "start it with the same learner and task flags, or use another --state-dir"
            )
        learner_state = state.get("learner")
        if not isinstance(learner_state, dict):
            raise ConfigError(f"{path}: the learner is missing")
        self.learner = restore(learner_state)
        from agents.checkpoint import rng_from_state

        self.task.np_random = rng_from_state(state.get("task_rng"))
        numbers = {k: robot.get(k) for k in ("episode", "steps", "round", "version")}
        if not all(type(v) is int and v >= 0 for v in numbers.values()):
            raise ConfigError(f"{path}: the robot's counters are damaged")
        self.episode, self.steps = numbers["episode"], numbers["steps"]  # type: ignore[assignment]
        self.round, self.version = numbers["round"], numbers["version"]  # type: ignore[assignment]
        adopted = robot.get("adopted", self.round)
        self.adopted = (
            adopted if type(adopted) is int and 0 <= adopted <= self.round else self.round
        )
        sums = robot.get("expertness")
        if isinstance(sums, np.ndarray) and sums.shape == (4,):
            self.task.sums = sums.astype(np.float64)
        self.resumed_from = self.episode

    def checkpoint(self, path: Path) -> None:
        """Save the whole learner and the robot's counters atomically.

        The episode log is flushed first, so that it always holds at least the
        checkpoint's episodes (a killed robot loses what sat in the log's buffer, and its
        restart cuts the log back to the checkpoint).
        """
        if self.log is not None:
            self.log.flush()
        state = run_state(
            self.config,
            self.learner,
            self.episode,
            self.task.feature_names,
            self.task.action_names,
            self.task.np_random,
        )
        state["robot"] = {
            "robot": self.conf.robot,
            "trial": self.conf.trial,
            "episode": self.episode,
            "steps": self.steps,
            "round": self.round,
            "version": self.version,
            "adopted": self.adopted,
            "expertness": self.task.sums.copy(),
        }
        save(path, state)

    # ------------------------------------------------------------ learning

    def learn(self) -> Episode:
        """One learning episode."""
        episode = run_episode(self.learner, self.task)
        self.episode += 1
        self.steps += episode.actions
        self.version += 1
        self.progress_at = time.time()
        self.recent.append((episode.actions, episode.reward, bool(episode.outcome)))
        if self.writer is not None:
            self.writer.writerow(
                (
                    self.episode,
                    episode.actions,
                    f"{episode.reward:.6g}",
                    episode.outcome,
                    int(episode.truncated),
                    self.learner.size,
                    f"{self.learner.epsilon:.6g}",
                    self.round,
                    f"{self.progress_at:.3f}",
                )
            )
        return episode

    # ------------------------------------------------------------ answers

    def snapshot(self, round_: int, samples: bool = True) -> wire.Snapshot:
        """The whole learner now (between episodes), tagged with ``round_``; without
        ``samples`` the trees' sample stores are left empty (a user's ``tree get``)."""
        return wire.snapshot_of(
            self.learner,
            robot=self.conf.robot,
            trial=self.conf.trial,
            episode=self.episode,
            version=self.version,
            round=round_,
            sent=time.time(),
            feature_names=self.task.feature_names,
            action_names=self.task.action_names,
            expertness=[float(x) for x in self.task.sums],
            # plain settings only on the wire: the JSON round trip turns tuples into lists
            run=json.loads(json.dumps(self.config.to_dict())),
            samples=samples,
        )

    def status(self, seq: int) -> wire.Status:
        """The heartbeat's content."""
        recent = list(self.recent)
        figures: dict[str, float] = {"episodes": float(len(recent))}
        if recent:
            figures["actions"] = sum(r[0] for r in recent) / len(recent)
            figures["reward"] = sum(r[1] for r in recent) / len(recent)
            figures["scored"] = sum(r[2] for r in recent) / len(recent)
        return wire.Status(
            robot=self.conf.robot,
            trial=self.conf.trial,
            learner=self.config.learner,
            criterion=wire.criterion_of(self.learner),
            pid=os.getpid(),
            episode=self.episode,
            steps=self.steps,
            leaves=self.learner.size,
            round=self.round,
            state=self.state,
            version=self.version,
            seq=seq,
            sent=time.time(),
            progress_at=self.progress_at if self.episode else None,
            recent=figures,
            team=self.conf.player.rpartition("_")[0] if self.conf.game else None,
        )

    def ack(self, round_: int, ok: bool, reason: str = "") -> wire.Ack:
        """An acknowledgement of a command for ``round_``."""
        return wire.Ack(
            robot=self.conf.robot,
            round=round_,
            ok=ok,
            reason=reason,
            episode=self.episode,
            version=self.version,
        )

    def refuses_round(self, round_: int) -> str:
        """Why this robot refuses the gather of ``round_`` ("" if it answers it): a round
        is at least 1, not older than the robot's own and at most ``MAX_ROUND_STEP`` above."""
        if round_ < 1:
            return f"a gather names a round of 1 or more, not {round_}"
        if round_ < self.round:
            return f"round {round_} is older than this robot's round {self.round}"
        if round_ > self.round + MAX_ROUND_STEP:
            return (
                f"round {round_} is more than {MAX_ROUND_STEP} above this robot's round "
                f"{self.round}: it takes part once the coordinator's resume of that round "
                "has brought it up to date"
            )
        return ""

    def answered(self, round_: int) -> None:
        """A round's gather was answered: wait for its result."""
        self.round = max(self.round, round_)
        self.state = "waiting"
        self.waiting_for = round_
        self.wait_until = time.monotonic() + self.conf.wait_timeout

    def at_boundary(self) -> bool:
        """Synchronous rounds: whether the episode just finished ends a round, and if so
        stop learning until that round's result (the round numbered as the episodes
        say: round k ends at episode k x ``round_episodes``)."""
        every = self.conf.round_episodes
        if not every or self.episode % every:
            return False
        self.state = "waiting"
        self.waiting_for = self.episode // every
        self.wait_until = time.monotonic() + self.conf.wait_timeout
        return True

    def command(self, command: wire.Command) -> wire.Ack:
        """Carry out a command between episodes; the acknowledgement says how it went."""
        if command.round < self.round:
            return self.ack(
                command.round,
                False,
                f"round {command.round} is older than this robot's round {self.round}",
            )
        if command.kind == "pause":
            self.state = "paused"
        elif command.kind == "resume":
            if self.state == "waiting" and command.round != self.waiting_for:
                return self.ack(command.round, False, f"waiting for round {self.waiting_for}")
            self.state = "learning"
            self.round = max(self.round, command.round)
        elif command.kind == "adopt":
            if command.round <= self.adopted:
                # A repeated push (the coordinator restarted): acknowledged, not applied again.
                # A first adopt is applied even after the wait timed out (the round counts it).
                return self.ack(command.round, True, f"round {command.round} adopted already")
            if command.restored is None:
                return self.ack(command.round, False, "an adopt command carries a learner")
            try:
                self.learner = adopt(self.learner, command.restored)
            except SwarmtreeError as error:
                return self.ack(command.round, False, f"cannot adopt: {error}")
            self.round = self.adopted = command.round
            self.version += 1
            self.task.sums[:] = 0.0  # expertness counts from this round on
            self.state = "learning"
        elif command.kind == "stop":
            self.state = "leaving"
        return self.ack(command.round, True)


# ---------------------------------------------------------------- network plumbing


class Inbox:
    """Zenoh callbacks put their query here and return at once; the loop takes them.

    Bounded: when it is full, a query is answered with an error right in the
    callback (cheap) instead of blocking Zenoh's thread.  Tree queries (anyone allowed
    to look: a reader) are admitted only while fewer than ``trees.limit`` of them are in
    the robot (``TreeGate``), so that they never fill the inbox the coordinator's gathers
    and commands go through.
    """

    def __init__(self, size: int = 256, trees: TreeGate | None = None, tree_key: str = "") -> None:
        self.queue: queue.Queue[tuple[str, zenoh.Query]] = queue.Queue(maxsize=size)
        self.trees = trees if trees is not None else TreeGate()
        self.tree_key = tree_key
        """The robot's tree key: a tree query whose bytes are ready is answered on it in
        the callback (``TreeGate.ready``); empty, never."""

    def handler(self, kind: str) -> Callable[[zenoh.Query], None]:
        """The callback for queries of ``kind`` ("tree", "gather", "command" or "play")."""

        def callback(query: zenoh.Query) -> None:
            if kind == "tree" and not self.trees.admit():
                with query:
                    query.reply_err(f"robot busy: {self.trees.limit} tree queries in hand")
                return
            if kind == "tree" and self.tree_key and self._answer_ready(query):
                return
            try:
                self.queue.put_nowait((kind, query))
            except queue.Full:
                if kind == "tree":
                    self.trees.release(refused=True)
                with query:
                    query.reply_err("robot busy: inbox full")

        return callback

    def _answer_ready(self, query: zenoh.Query) -> bool:
        """Answer an admitted tree query at once if the bytes of the learner as it is are
        encoded already (a robot paused, waiting at a round's end or asked again): two
        hand-overs between threads fewer, each a wait for a core on a loaded machine.
        False: the loop answers it (a parameter it refuses, or no bytes ready)."""
        try:
            samples = _int(parameters(query), "samples", 1) != 0
        except ConfigError:
            return False
        data = self.trees.ready(samples)
        if data is None:
            return False
        try:
            with query:
                query.reply(self.tree_key, data, encoding=wire.SNAPSHOT.encoding)
        except zenoh.ZError:
            pass  # the querier stopped waiting: nothing to answer
        finally:
            self.trees.release()
        return True


MAX_TREE_QUERIES = 8
"""Most tree queries a robot holds at once (in its inbox or waiting for their reply); more
are refused at once with an error reply and counted (``events.jsonl``)."""


class TreeGate:
    """The tree queries in a robot, bounded in count and in bytes.

    In count: at most ``limit`` admitted and not yet answered.  In bytes: the replies
    are not snapshots each, but the latest snapshot the loop offered (``offer``, at most
    one per learner version and kind), encoded once (``payload``): however many queries
    come, the robot holds at most two snapshots and their encodings.  Callbacks, the
    loop and the outbox share it (``lock``).
    """

    def __init__(self, limit: int = MAX_TREE_QUERIES) -> None:
        self.limit = limit
        self.lock = threading.Lock()
        self.in_hand = 0
        self.refused = 0
        """Tree queries refused since the loop last took the count (``take_refused``)."""
        self.latest: dict[bool, tuple[tuple[int, ...], wire.Snapshot]] = {}
        """Samples or not -> (the learner's stamp, its snapshot)."""
        self.encoded: dict[bool, tuple[int, bytes]] = {}
        """Samples or not -> (id of the snapshot encoded, its bytes)."""
        self.current: tuple[int, ...] | None = None
        """The learner's stamp as the loop last saw it, between episodes (``ready``)."""

    def admit(self) -> bool:
        """Whether one more tree query may come in (counted if not)."""
        with self.lock:
            if self.in_hand >= self.limit:
                self.refused += 1
                return False
            self.in_hand += 1
            return True

    def release(self, refused: bool = False) -> None:
        """One tree query answered (or ``refused`` after all)."""
        with self.lock:
            self.in_hand = max(0, self.in_hand - 1)
            self.refused += int(refused)

    def take_refused(self) -> int:
        """The tree queries refused since the last call."""
        with self.lock:
            n, self.refused = self.refused, 0
        return n

    def offer(
        self, samples: bool, stamp: tuple[int, ...], make: Callable[[], wire.Snapshot]
    ) -> None:
        """Make the latest snapshot (``make``, in the loop) unless one of ``stamp`` (the
        learner's version) is there already."""
        with self.lock:
            held = self.latest.get(samples)
        if held is not None and held[0] == stamp:
            return
        snap = make()
        with self.lock:
            self.latest[samples] = (stamp, snap)

    def ready(self, samples: bool) -> bytes | None:
        """The latest snapshot's bytes if they are encoded and the snapshot is of the
        learner as the loop last saw it (``current``); None otherwise."""
        with self.lock:
            held = self.latest.get(samples)
            done = self.encoded.get(samples)
            current = self.current
        if held is None or done is None or held[0] != current or done[0] != id(held[1]):
            return None
        return done[1]

    def payload(self, samples: bool, max_bytes: int) -> bytes:
        """The latest snapshot's bytes, encoded once per snapshot (in the outbox)."""
        with self.lock:
            _stamp, snap = self.latest[samples]
            done = self.encoded.get(samples)
        if done is not None and done[0] == id(snap):
            return done[1]
        data = wire.encode_snapshot(snap, samples=samples, max_bytes=max_bytes)
        with self.lock:
            if self.latest[samples][1] is snap:  # id() is only unique while it lives
                self.encoded[samples] = (id(snap), data)
        return data


LATE_TIMEOUT_S = 10.0
"""How long a late result waits for the coordinator to be reachable before it is dropped."""


class _Outgoing(NamedTuple):
    query: zenoh.Query
    key: str
    make: Callable[[], tuple[bytes, zenoh.Encoding]]
    deadline: float
    done: Callable[[], None] | None
    signed: bool


class Outbox:
    """A thread that encodes answers and replies, so the loop never waits on the network."""

    def __init__(
        self,
        session: zenoh.Session,
        late_key: str,
        robot: str,
        coordinator_key: str,
        signer: pki.Identity | None = None,
    ) -> None:
        self.session = session
        self.signer = signer
        """The robot's identity (``--secure``): its gather replies carry its signature."""
        self.late_key = late_key
        self.robot = robot
        self.coordinator_key = coordinator_key
        self.queue: queue.Queue[_Outgoing | None] = queue.Queue()
        self.thread = threading.Thread(target=self._run, name="outbox", daemon=True)
        self.thread.start()

    def send(
        self,
        query: zenoh.Query,
        key: str,
        make: Callable[[], tuple[bytes, zenoh.Encoding]],
        deadline: float = 0.0,
        done: Callable[[], None] | None = None,
        signed: bool = False,
    ) -> None:
        """Reply to ``query`` on ``key`` (the robot's own key: a wildcard query's key names
        no robot) with what ``make`` encodes; ``deadline``: unix time, 0 for none;
        ``done`` is called once the reply (or an error) has gone; ``signed``: the reply
        (and its late put) carries the robot's signature of its payload, if it has an
        identity.

        Unbounded, but bounded by what feeds it: the coordinator's gathers and commands
        (one each a round) and at most ``MAX_TREE_QUERIES`` tree queries, whose replies
        share one snapshot (``TreeGate``)."""
        self.queue.put(_Outgoing(query, key, make, deadline, done, signed))

    def _run(self) -> None:
        while True:
            item = self.queue.get()
            if item is None:
                return
            try:
                self._reply(item)
            finally:
                if item.done is not None:
                    item.done()

    def _reply(self, item: _Outgoing) -> None:
        query, key, make, deadline, _done, signed = item
        try:
            payload, encoding = make()
        except SwarmtreeError as error:
            with query:
                query.reply_err(f"{self.robot}: {error}")
            return
        signature = pki.sign(self.signer, payload) if signed and self.signer else None
        late = deadline > 0 and time.time() > deadline
        try:
            with query:
                # The reply's congestion control is the query's (BLOCK from the coordinator).
                query.reply(key, payload, encoding=encoding, attachment=signature)
        except zenoh.ZError:
            late = deadline > 0  # the query is gone: its querier stopped waiting
        if late and self._coordinator_reachable():
            self.session.put(
                self.late_key,
                payload,
                encoding=encoding,
                attachment=signature,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )

    def _coordinator_reachable(self, timeout: float = LATE_TIMEOUT_S) -> bool:
        """Wait until the coordinator's token answers a liveliness query (a round trip over
        a live link), at most ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            replies = self.session.liveliness().get(self.coordinator_key, timeout=1.0)
            if any(reply.ok is not None for reply in replies):
                return True
            time.sleep(0.1)
        return False

    def close(self, timeout: float = 10.0) -> None:
        """Send what is queued (within ``timeout``), then stop the thread."""
        self.queue.put(None)
        self.thread.join(timeout)


def parameters(query: zenoh.Query) -> dict[str, str]:
    """The query's ``k=v;k2=v2`` parameters."""
    out = {}
    for part in str(query.parameters).split(";"):
        name, _, value = part.partition("=")
        if name:
            out[name] = value
    return out


def _int(params: dict[str, str], name: str, default: int) -> int:
    try:
        return int(params.get(name, default))
    except ValueError:
        raise ConfigError(f"query parameter {name}={params[name]!r} is not an integer") from None


def _float(params: dict[str, str], name: str, default: float) -> float:
    try:
        return float(params.get(name, default))
    except ValueError:
        raise ConfigError(f"query parameter {name}={params[name]!r} is not a number") from None


# ---------------------------------------------------------------- the process


class _Stop:
    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signum

    def requested(self) -> bool:
        return self.signal is not None


def _open_log(conf: RobotConf, robot_episodes: int) -> IO[str] | None:
    """The state folder's episode log, cut back to the checkpoint's episodes."""
    if conf.state_dir is None:
        return None
    path = conf.state_dir / EPISODES
    rows: list[str] = []
    if robot_episodes and path.exists():
        with path.open() as stream:
            rows = stream.read().splitlines()[1 : robot_episodes + 1]
    # Cut into a new file that replaces the old one: rewriting the log in place lost
    # every row of a robot killed mid-rewrite (a chaos soak's r3 restarted at 1276).
    cut = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with cut.open("w", newline="") as out:
        out.write("".join(f"{line}\n" for line in [",".join(COLUMNS), *rows]))
    os.replace(cut, path)
    return path.open("a", newline="")


def main(conf: RobotConf, *, stdout: IO[str] = sys.stdout, stderr: IO[str] = sys.stderr) -> int:
    """Run the robot until SIGINT, SIGTERM, a stop command or its episode budget."""
    stop = _Stop()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, stop)
    identity = None
    if conf.secure is not None:  # checked before anything else: one line naming the problem
        try:
            identity = pki.load_identity(conf.secure, role="robot", id=conf.robot)
        except ConfigError as error:
            print(f"swarmtree agent {conf.robot}: error: {error}", file=stderr)
            return 1
    if conf.controller:
        return _drive(conf, stop, stdout, stderr, identity)
    ckpt = conf.state_dir / CHECKPOINT if conf.state_dir is not None else None
    session: zenoh.Session | None = None
    task: GameTask | None = None
    if conf.game:  # the learner's shape comes from the game: ask its host first
        try:
            session = open_for(conf, identity, conf.login)
        except ConfigError as error:
            print(f"swarmtree agent {conf.robot}: error: {error}", file=stderr)
            return 1
        try:
            task = _game_task(conf, session, stop)
        except ConfigError as error:
            session.close()  # type: ignore[no-untyped-call]
            print(f"swarmtree agent {conf.robot}: error: {error}", file=stderr)
            return 2
    robot = Robot(conf, task=task)
    try:
        if conf.state_dir is not None:
            conf.state_dir.mkdir(parents=True, exist_ok=True)
            if ckpt is not None and ckpt.exists():
                robot.restore(ckpt)
            (conf.state_dir / "config.json").write_text(
                json.dumps(
                    {"robot": asdict(conf) | {"state_dir": str(conf.state_dir)}},
                    indent=2,
                    default=str,
                )
                + "\n"
            )
    except (SwarmtreeError, OSError) as error:
        if session is not None:
            session.close()  # type: ignore[no-untyped-call]
        print(f"swarmtree agent {conf.robot}: error: {error}", file=stderr)
        return 2
    log = _open_log(conf, robot.episode)
    robot.log, robot.writer = log, (csv.writer(log, lineterminator="\n") if log else None)
    if session is None:
        try:
            session = open_for(conf, identity, conf.login)
        except ConfigError as error:
            print(f"swarmtree agent {conf.robot}: error: {error}", file=stderr)
            return 1
    with session:
        code = _serve(conf, robot, session, stop, ckpt, stdout, task, identity)
    if log is not None:
        log.close()
    return code


def _drive(
    conf: RobotConf,
    stop: _Stop,
    stdout: IO[str],
    stderr: IO[str],
    identity: pki.Identity | None = None,
) -> int:
    """A controller robot: drive its player until the game is over, a stop, or the host
    is gone (see the module docstring)."""
    from broker.game import fetch_info

    trial, rid = conf.trial, conf.robot
    try:
        session = open_for(conf, identity, conf.login)
    except ConfigError as error:
        print(f"swarmtree agent {rid}: error: {error}", file=stderr)
        return 1
    with session:
        try:
            info = fetch_info(session, trial, conf.game_timeout, stop.requested)
            driver = make_driver(info, conf.player, rid, conf.controller, conf.run.seed)
        except (ConfigError, ValueError) as error:
            print(f"swarmtree agent {rid}: error: {error}", file=stderr)
            return 2
        inbox = Inbox()
        token = session.liveliness().declare_token(keys.robot_key(trial, rid))
        play_q = session.declare_queryable(keys.play_key(trial, rid), inbox.handler("play"))

        def host_alive() -> bool:
            replies = session.liveliness().get(keys.game_key(trial), timeout=2.0)
            return any(reply.ok is not None for reply in replies)

        print(
            f"swarmtree agent {rid} of trial {trial}: {conf.controller} controller as "
            f"{conf.player} in the hosted game (seed {conf.run.seed}) on "
            f"{', '.join(conf.connect)}",
            file=stdout,
            flush=True,
        )
        try:
            why = driver.run(inbox.queue, stop.requested, host_alive, conf.turn_timeout)
        finally:
            undeclare(play_q, token)
    print(
        f"swarmtree agent {rid}: left after {driver.steps} moves ({why}); "
        f"{driver.gaps} gaps, {driver.refused} turns refused",
        file=stdout,
        flush=True,
    )
    return 1 if why == "the game host is gone" else 0


def _game_task(conf: RobotConf, session: zenoh.Session, stop: _Stop) -> GameTask:
    """The player's task in the game hosted for the trial (``ConfigError`` if there is
    none within ``game_timeout``, or it has no such learning player)."""
    from broker.game import FOOTBALL_ID, fetch_info

    info = fetch_info(session, conf.trial, conf.game_timeout, stop.requested)
    if conf.player not in info.players:
        raise ConfigError(
            f"player {conf.player!r} is not a learning player of the game of trial "
            f"{conf.trial!r}; valid: {', '.join(info.players)}"
        )
    if info.env != FOOTBALL_ID:
        raise ConfigError(
            f"the game of trial {conf.trial!r} is {info.env}, whose players a learner cannot "
            "play: use --controller (e.g. --controller insbot)"
        )
    seed = streams(conf.run.seed)["task"]
    return GameTask(info, conf.player, conf.robot, np.random.default_rng(seed), conf.turn_timeout)


class _Heart:
    """The status heartbeat: published when due, from the learner loop only."""

    def __init__(self, robot: Robot, publisher: Any, period: float) -> None:
        self.robot = robot
        self.publisher = publisher
        self.period = period
        self.seq = 0
        self.next = 0.0

    def beat(self, force: bool = False) -> None:
        now = time.monotonic()
        if force or now >= self.next:
            self.seq += 1
            self.publisher.put(wire.encode_status(self.robot.status(self.seq)))
            self.next = now + self.period

    def left(self) -> float:
        """Seconds to the next heartbeat."""
        return max(0.0, self.next - time.monotonic())


def _serve(
    conf: RobotConf,
    robot: Robot,
    session: zenoh.Session,
    stop: _Stop,
    ckpt: Path | None,
    stdout: IO[str],
    game: GameTask | None = None,
    identity: pki.Identity | None = None,
) -> int:
    trial, rid = conf.trial, conf.robot
    inbox = Inbox(tree_key=keys.tree_key(trial, rid))
    token = session.liveliness().declare_token(keys.robot_key(trial, rid))
    tree_q = session.declare_queryable(keys.tree_key(trial, rid), inbox.handler("tree"))
    gather_q = session.declare_queryable(keys.gather_key(trial, rid), inbox.handler("gather"))
    command_q = session.declare_queryable(keys.command_key(trial, rid), inbox.handler("command"))
    play_q = (
        session.declare_queryable(keys.play_key(trial, rid), inbox.handler("play"))
        if game is not None
        else None
    )
    # Heartbeats may be dropped under congestion (the next one follows within a
    # heartbeat period); blocking the learner loop on one would be worse.
    status_pub = session.declare_publisher(
        keys.status_key(trial, rid),
        encoding=wire.STATUS.encoding,
        congestion_control=zenoh.CongestionControl.DROP,
    )
    heart = _Heart(robot, status_pub, conf.heartbeat)
    if game is not None:
        game.inbox = inbox.queue
        game.beat = heart.beat
        game.stopped = stop.requested
    outbox = Outbox(
        session, keys.result_key(trial, rid), rid, keys.coordinator_key(trial), identity
    )
    notes = _TreeNotes(conf.state_dir, inbox.trees)
    where = f", resumed at episode {robot.resumed_from}" if robot.resumed_from else ""
    playing = f" as {conf.player} in the hosted game" if game is not None else ""
    print(
        f"swarmtree agent {rid} of trial {trial}: {conf.run.name}{playing} on "
        f"{', '.join(conf.connect)}{where}",
        file=stdout,
        flush=True,
    )
    fault, _, value = conf.fault.partition(":")
    hang_after = int(float(value)) if fault == "hang-after" else -1
    slow = float(value) if fault == "slow" else 0.0
    budget = conf.run.episodes
    try:
        while True:
            heart.beat()
            notes.note()
            inbox.trees.current = (robot.version, robot.round, robot.episode)
            if stop.signal is not None or robot.state == "leaving":
                break
            idle = robot.state != "learning" or game is not None
            try:
                if game is not None and game.deferred:
                    kind, query = game.deferred.popleft()
                elif idle:
                    kind, query = inbox.queue.get(timeout=heart.left())
                else:
                    kind, query = inbox.queue.get_nowait()
            except queue.Empty:
                pass
            else:
                if kind == "command" and slow:
                    time.sleep(slow)
                if kind == "play" and game is not None:
                    # a robot waiting at its last round's end holds the game until the result
                    if robot.episode >= budget and robot.state == "learning":
                        robot.state = "leaving"
                        continue
                    if _play(robot, game, query) and robot.state == "learning":
                        _learned(robot, conf, ckpt, heart, slow)
                    continue
                _answer(robot, kind, query, outbox, conf, inbox.trees)
                if kind == "gather" and robot.state == "waiting":
                    heart.beat(force=True)  # a game host may be told to hold by this
                continue
            if robot.state == "waiting" and time.monotonic() > robot.wait_until:
                print(
                    f"swarmtree agent {rid}: no result for round {robot.waiting_for} within "
                    f"{conf.wait_timeout:g} s; learning on alone",
                    file=stdout,
                    flush=True,
                )
                robot.state = "learning"
            if robot.state != "learning" or game is not None:
                continue
            if robot.episode >= budget:
                robot.state = "leaving"
                continue
            if robot.episode == hang_after:
                while not stop.requested():  # the fault: hung in its own code, no heartbeats
                    time.sleep(0.05)
                continue
            _learned(robot, conf, ckpt, heart, slow)
        robot.state = "leaving"
        heart.beat(force=True)
        if ckpt is not None:
            robot.checkpoint(ckpt)
        if robot.log is not None:
            robot.log.flush()
    finally:
        outbox.close()
        undeclare(status_pub, command_q, gather_q, tree_q, token)
        notes.note(force=True)
        if play_q is not None:
            undeclare(play_q)
    print(f"swarmtree agent {rid}: left after {robot.episode} episodes", file=stdout, flush=True)
    return 0


def _learned(robot: Robot, conf: RobotConf, ckpt: Path | None, heart: _Heart, slow: float) -> None:
    """One learning episode and what follows it: a checkpoint when one is due, and at the
    end of a synchronous round the stop (its heartbeat at once, so the coordinator's
    wait and a game host's hold need not wait for the next period)."""
    robot.learn()
    if slow:
        time.sleep(slow)
    if ckpt is not None and robot.episode % conf.checkpoint_every == 0:
        robot.checkpoint(ckpt)
    if robot.at_boundary():
        heart.beat(force=True)


def _play(robot: Robot, game: GameTask, query: zenoh.Query) -> bool:
    """A turn that arrived between episodes: True if it starts an episode (``pending``),
    else it is answered here (a hold while in a round, an acknowledgement otherwise)."""
    conf = robot.conf
    try:
        turn = read_turn(query, conf.trial)
    except SwarmtreeError as error:
        with query:
            query.reply_err(f"{conf.robot}: {error}")
        return False
    part = turn.players.get(conf.player)
    if turn.over:
        game.over = True
    if turn.over or part is None or part.end:
        reply_move(query, conf.trial, conf.robot, conf.player, turn)
        return False
    if robot.state == "waiting":
        reply_move(query, conf.trial, conf.robot, conf.player, turn, hold=True)
        return False
    last_episode, last_step, last_action = game.last
    if robot.state != "learning" or (turn.episode, turn.step) <= (last_episode, last_step):
        again = last_action if (last_episode, last_step) == (turn.episode, turn.step) else -1
        reply_move(query, conf.trial, conf.robot, conf.player, turn, again)
        return False
    game.pending = (query, turn)
    return True


def _answer(
    robot: Robot,
    kind: str,
    query: zenoh.Query,
    outbox: Outbox,
    conf: RobotConf,
    trees: TreeGate | None = None,
) -> None:
    """Handle one query between episodes."""
    if kind == "tree" and trees is not None:
        _answer_tree(robot, query, outbox, conf, trees)
        return
    if kind in ("tree", "gather"):
        try:
            params = parameters(query)
            samples = _int(params, "samples", 1) != 0
            round_, deadline = 0, 0.0
            if kind == "gather":
                round_ = _int(params, "round", 0)
                deadline = _float(params, "deadline", 0.0)
        except ConfigError as error:
            _refuse(query, robot, str(error))
            return
        if kind == "gather":
            why = robot.refuses_round(round_) or _unsigned_gather(query, conf)
            if why:
                _refuse(query, robot, why)
                return
            if conf.fault == f"stop-at-gather:{round_}":
                print(
                    f"swarmtree agent {conf.robot}: fault: stopping itself at {time.time():.6f} "
                    f"with the gather of round {round_} unanswered",
                    flush=True,
                )
                os.kill(os.getpid(), signal.SIGSTOP)
        try:
            snap = robot.snapshot(round_, samples)
        except SwarmtreeError as error:
            _refuse(query, robot, f"cannot describe its learner: {error}")
            return
        limit = conf.max_message_size

        def make_tree() -> tuple[bytes, zenoh.Encoding]:
            data = wire.encode_snapshot(snap, samples=samples, max_bytes=limit)
            return data, wire.SNAPSHOT.encoding

        key = (keys.gather_key if kind == "gather" else keys.tree_key)(conf.trial, conf.robot)
        outbox.send(query, key, make_tree, deadline, signed=kind == "gather")
        if kind == "gather":
            robot.answered(round_)
        return
    payload = query.payload
    body = payload.to_bytes() if payload is not None else b""
    try:
        if conf.secure is not None:
            # The broker lets a broker's identity send anything: obey the coordinator's
            # signature, not the key a command came on.
            attachment = query.attachment
            blob = attachment.to_bytes() if attachment is not None else b""
            try:
                pki.verify(conf.secure, blob, body, role="coordinator")
            except ConfigError as error:
                raise ConfigError(f"not signed by the coordinator: {error}") from None
        command = wire.decode_command(body, trial=conf.trial)
    except SwarmtreeError as error:
        ack = robot.ack(0, False, f"not a command: {error}")
    else:
        if command.kind == "adopt" and conf.fault == f"refuse-adopt:{command.round}":
            ack = robot.ack(command.round, False, "fault: refusing this adopt")
        else:
            ack = robot.command(command)
    data = wire.encode_ack(ack)
    outbox.send(query, keys.command_key(conf.trial, conf.robot), lambda: (data, wire.ACK.encoding))


def gather_selector(query: zenoh.Query) -> bytes:
    """What the coordinator signs of a gather: its selector, ``key?parameters``."""
    return f"{query.key_expr}?{query.parameters}".encode()


def _unsigned_gather(query: zenoh.Query, conf: RobotConf) -> str:
    """Why a secure robot does not take ``query`` for its coordinator's gather ("" if it
    does): its selector must carry the signature of a coordinator's certificate of the CA.

    A gather stops the robot until its round's command (``Robot.answered``), and the
    broker lets a broker's identity send anything (issue 26 item 9): only the
    coordinator's key makes a round.
    """
    if conf.secure is None:
        return ""
    attachment = query.attachment
    blob = attachment.to_bytes() if attachment is not None else b""
    try:
        pki.verify(conf.secure, blob, gather_selector(query), role="coordinator")
    except ConfigError as error:
        return f"a gather not signed by the coordinator: {error}"
    return ""


def _answer_tree(
    robot: Robot, query: zenoh.Query, outbox: Outbox, conf: RobotConf, trees: TreeGate
) -> None:
    """A tree query: the latest snapshot, made at most once per learner version and
    encoded once (``TreeGate``); it sets no round and changes nothing in the robot."""
    try:
        samples = _int(parameters(query), "samples", 1) != 0
        # Between episodes, once per version: many queries cost one copy of the learner.
        stamp = (robot.version, robot.round, robot.episode)
        trees.offer(samples, stamp, lambda: robot.snapshot(0, samples))
    except SwarmtreeError as error:  # ConfigError of a parameter, or the learner's
        trees.release()
        _refuse(
            query,
            robot,
            str(error)
            if isinstance(error, ConfigError)
            else f"cannot describe its learner: {error}",
        )
        return
    limit = conf.max_message_size

    def make_tree() -> tuple[bytes, zenoh.Encoding]:
        return trees.payload(samples, limit), wire.SNAPSHOT.encoding

    outbox.send(query, keys.tree_key(conf.trial, conf.robot), make_tree, done=trees.release)


TREE_NOTE_S = 1.0
"""Seconds between two lines of ``events.jsonl`` counting refused tree queries."""


class _TreeNotes:
    """The robot's ``events.jsonl`` (with a state folder): the tree queries refused, at
    most one line every ``TREE_NOTE_S`` while they are."""

    def __init__(self, folder: Path | None, trees: TreeGate) -> None:
        self.path = folder / "events.jsonl" if folder is not None else None
        self.trees = trees
        self.next = 0.0
        self.total = 0

    def note(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now < self.next:
            return
        self.next = now + TREE_NOTE_S
        n = self.trees.take_refused()
        if not n:
            return
        self.total += n
        if self.path is not None:
            line = {"t": time.time(), "event": "dropped", "queue": "tree queries", "count": n}
            with self.path.open("a") as stream:
                stream.write(json.dumps(line) + "\n")


def _refuse(query: zenoh.Query, robot: Robot, why: str) -> None:
    """An error reply to a tree or gather query, naming the robot first (``"<id>: <why>"``)."""
    with query:
        query.reply_err(f"{robot.conf.robot}: {why}")
