"""The coordinator: rounds that gather the robots' trees, combine them and push the result.

A round r has four stages, each timed in its ``rounds.jsonl`` line:

1. **wait**: until every live robot has done ``round_episodes`` more episodes
   (read from their heartbeats) or ``deadline`` seconds pass.  Robots whose
   token went away are *lost* (or *left*, when their last heartbeat said they
   were leaving); robots whose heartbeats stopped are *stalled*; robots short of
   their episodes at the deadline are *late*.  The others take part.  With
   ``team`` (a hosted game), only the robots whose heartbeat names that team
   count at all: the other team's robots are neither waited for nor asked.
2. **gather**: one query of each participant's gather key (``keys.gather_key``,
   which the broker lets only the coordinator ask), all sent at once, tagged
   with the round, sent with ``BLOCK`` (the replies take the query's congestion
   control), until every participant has answered or the timeout (a robot that
   is not taking part, even a hung one, is not asked).  Each reply is
   checked: it must come from the gather key of the robot asked, for this round,
   with a version newer than the last one accepted from that robot; anything
   else is rejected and counted (``stale_rejected``), as is a late result a
   robot puts after its query was gone.  A participant's error reply (its tree
   too large to send, say) is kept in ``rejected`` and it is missing as
   ``error``.  Below ``quorum`` no result is made and the robots keep their
   trees.
3. **combine**: ``class`` (CLASS folded over the trees in robot-id order,
   ``agents.combine.class_round``: every robot adopts the one result), ``wss``
   (weighted strategy sharing over flat tables or same-shaped trees: robot i
   adopts its own row), or ``none`` (the control: gather only).
4. **push**: an adopt command to every participant whose tree was accepted
   (``resume`` in mode none, and for every participant asked whose tree was not:
   it may be waiting for the round's result), request/reply with
   acknowledgements.

The coordinator's state (the next round, the versions accepted, a push in
flight) is checkpointed in ``OUT/coordinator.json`` before and after every
push, and the commands of a push in flight in ``OUT/pending/``: restarted, it
finishes that push (robots acknowledge a repeated adopt without applying it
again) and goes on with the next round; a round is never applied twice nor
logged twice (the rounds in ``rounds.jsonl`` count as logged and done, even if
the checkpoint was not saved after the line was written).  When its own link to
the router is down it does not take the vanished tokens for dead robots (a robot
is lost only when a liveliness query over a live link no longer finds its token):
it pauses, waits for the clients to come back, and redoes the stage it was in.
Events are stamped with the time their sample arrived, not the time the round
loop got to them; a loss with the time a liveliness query confirmed it (a few
milliseconds later).

The zenoh callbacks only hand their samples to the round loop, and a robot that
floods (a bug, or a hostile robot with a valid certificate: the broker lets it
publish on its own keys only) costs the coordinator bounded memory and little
time.  Heartbeats and late results pass a token bucket per robot and kind
(``broker.ratelimit``: ``rate_limit`` a second, bursts of ``rate_burst``); the
excess is dropped in the callback, before its payload is read, and counted.
A heartbeat over ``wire.MAX_SMALL_MESSAGE`` is dropped there too, before its payload is
copied.  What passes goes into a queue of at most ``queue_size`` messages and
``queue_bytes`` bytes, beyond which messages are dropped and counted as well (per robot
and reason: ``dropped`` lines in ``events.jsonl`` at each round's end).  Every command
pushed is signed with the coordinator's identity (``--secure``: ``pki.sign``, the
query's attachment), which a secure robot checks before it obeys.  A round's line in
``rounds.jsonl`` gives the messages dropped since the round before (``dropped``: robot to count);
``events.jsonl`` says once when a robot starts being limited (``rate_limited``,
``messages``: the kind) and when it has kept below its rate again (``rate_limit_over``,
with the count), and once a round that the queue was full (``queue_full``).  An
honest robot's heartbeats (two a second) never reach the limit.  Liveliness
changes are coalesced per token instead of queued: the loop sees each token's latest
state since it last looked (a robot flapping its token costs one entry however fast it
flaps, and ``token_flapping`` in ``events.jsonl`` counts its changes once a round), and
confirms the vanished ones all at once, with one liveliness query and one link settle
per drain.  The loop applies them and the heartbeats in the order their samples
arrived, only what was there when it looked (a stream faster than the loop cannot hold
it in ``drain``).
"""

from __future__ import annotations

import hashlib
import json
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import IO, Any, TypeVar

import numpy as np
import zenoh

from agents.combine import check_robust, class_round, same_structure, wss_tables, wss_trees
from agents.learners import restore
from agents.loop import Learner
from agents.sarsa import Sarsa
from agents.sharing import EXPERTNESS, TRIM, WEIGHTINGS, expertness, fewest_robust
from agents.utree.learner import UTree
from broker import acl, keys, pki, wire
from broker.config import DEFAULT_LEASE_MS, DEFAULT_MAX_MESSAGE_SIZE, check_security
from broker.ratelimit import RateLimiter
from broker.session import open_for, undeclare
from broker.usrpwd import Login
from swarmtree.errors import ConfigError, SwarmtreeError
from swarmtree.files import write_atomic

_T = TypeVar("_T")

LINK_SETTLE_S = 0.2
"""How long the robots' vanished tokens wait for the router link to change before they are
declared lost (``Coordinator._confirm_gone``, once per drain for all of them): a killed
robot is lost 0.2 s later, a killed router is not taken for the loss of every robot."""

MAX_TOKEN_KEYS = 4096
"""Most distinct token keys waiting for the loop; a change of another key beyond them is
ignored (only a plain broker lets a client declare tokens of other robots' keys)."""

FLAPPING = 20
"""Token changes of one robot between two rounds beyond which ``events.jsonl`` says it is
flapping (a restart is two)."""

MODES = ("class", "wss", "none")
"""What a round does with the trees it gathers."""

DEFAULT_ID = "coordinator"
"""The coordinator's id in a PKI directory unless told otherwise (``--id``): its
certificate is ``coordinator-coordinator.pem``."""


@dataclass(frozen=True)
class CoordinatorConf:
    """Everything the coordinator needs (the CLI builds it from flags)."""

    trial: str
    """The trial whose robots it coordinates."""
    out: Path
    """Folder of ``rounds.jsonl``, ``events.jsonl`` and the checkpoint."""
    mode: str = "class"
    """``class``, ``wss`` or ``none`` (see the module docstring)."""
    rounds: int = 10
    """Rounds to run."""
    round_episodes: int = 1000
    """Episodes every robot does between two rounds."""
    quorum: int = 1
    """Fewest trees a round combines; below it the round makes no result."""
    deadline: float = 600.0
    """Seconds a round waits for its episodes before it closes with the robots ready."""
    expect: int = 0
    """Robots to wait for before the first round (0: start with whoever is there)."""
    start_timeout: float = 60.0
    """Seconds to wait for ``expect`` robots."""
    gather_timeout: float = 60.0
    """Seconds the gather query waits for the trees."""
    push_timeout: float = 60.0
    """Seconds an adopt command waits for its acknowledgement."""
    stall_after: float = 3.0
    """A robot whose last heartbeat is older than this is stalled."""
    outage_timeout: float = 120.0
    """Longest pause for a router outage before the coordinator gives up."""
    reconnect_grace: float = 15.0
    """After an outage, seconds the robots live before it have to re-declare their
    tokens before they count as lost (clients reconnect 1 to 3.5 s after the router
    returns on an idle machine, later on a loaded one)."""
    expertness: str = "absolute"
    """Expertness measure of weighted strategy sharing (``agents.sharing.EXPERTNESS``)."""
    weighting: str = "all"
    """Weighting of weighted strategy sharing (``agents.sharing.WEIGHTINGS``)."""
    alpha: float = 0.5
    """``experts`` weighting: how much a robot takes from more expert ones."""
    robust: str = ""
    """Mode ``wss`` only: ``median`` or ``trimmed`` makes every robot adopt the
    coordinate-wise median (or trimmed mean) of the tables or leaf values, ignoring
    expertness, so that one robot inflating its reward sums or sending extreme values
    cannot take the whole share (``agents.combine.wss_tables``); ``""``: weighted
    strategy sharing by ``weighting``.  It needs a ``quorum`` of at least
    ``agents.sharing.fewest_robust`` (3 for the median, 4 trimmed): over fewer tables
    one liar is not bounded."""
    factor: str = "similarity"
    """CLASS balance factor."""
    team: str = ""
    """Coordinate only the robots playing for this team in a hosted game (their heartbeat
    names it, or with ``roster`` the roster's binding of their player); empty: every robot
    of the trial."""
    roster: Path | None = None
    """With ``team``: the trial's roster (``broker.acl``), whose player bindings say which
    robots play for the team, instead of what a robot's heartbeat declares."""
    stop_robots: bool = False
    """Send every robot a stop command after the last round."""
    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    lease_ms: int = DEFAULT_LEASE_MS
    max_message_size: int = DEFAULT_MAX_MESSAGE_SIZE
    config_file: Path | None = None
    secure: Path | None = None
    """A PKI directory (``broker.pki``) holding the CA's ``ca.pem`` and the coordinator's
    ``coordinator-<secure_id>.key`` and ``.pem``: connect to a secure broker over mutual
    TLS, its ``connect`` endpoints all ``tls/``.  None: a plain broker, ``tcp/`` endpoints."""
    secure_id: str = DEFAULT_ID
    """The coordinator's id in ``secure`` (the common name the broker's roster grants)."""
    login: Login | None = None
    """The coordinator's user name and password file for a broker run with ``--users``
    (``broker.usrpwd``); the password is read when the session opens, never stored here."""
    rate_limit: float = 20.0
    """Messages a second each robot may send of each kind the coordinator listens to
    (heartbeats, late results); the excess is dropped unread and counted (``dropped`` in
    ``rounds.jsonl``).  Keep it well above the robots' heartbeat rate (2 a second by
    default).  0: no limit (test only: a flood then fills the queue)."""
    rate_burst: float = 40.0
    """Messages of one kind a robot may send at once above ``rate_limit`` (the size of its
    token bucket)."""
    queue_size: int = 10000
    """Most heartbeats and late results waiting for the round loop; more are dropped and
    counted (the robots' liveliness events have their own queue and are never dropped).
    0: unbounded (test only)."""
    queue_bytes: int = 16 << 20
    """Most bytes of heartbeats waiting for the round loop (16 MiB: 256 heartbeats of the
    64 KiB limit, thousands of honest ones); more are dropped and counted.  A heartbeat
    over ``wire.MAX_SMALL_MESSAGE`` is dropped in the callback, before it is copied."""
    fault: str = ""
    """Test only: ``gather-drop`` sends the gather with ``CongestionControl.DROP`` (its
    replies then may be dropped on a full queue)."""

    def __post_init__(self) -> None:
        keys.check_name(self.trial, "trial name")
        # Validate first: tuple() of a string would make a tuple of characters.
        object.__setattr__(
            self, "connect", tuple(check_security(self.connect, secure=self.secure is not None))
        )
        keys.check_name(self.secure_id, "coordinator id")
        if self.secure is not None:
            object.__setattr__(self, "secure", Path(self.secure))
        if self.team:
            keys.check_name(self.team, "team")
        if self.fault not in ("", "gather-drop"):
            raise ConfigError(f"unknown fault {self.fault!r}; valid: gather-drop")
        if self.mode not in MODES:
            raise ConfigError(f"unknown mode {self.mode!r}; valid: {', '.join(MODES)}")
        if self.expertness not in EXPERTNESS:
            raise ConfigError(
                f"unknown expertness {self.expertness!r}; valid: {', '.join(EXPERTNESS)}"
            )
        if self.weighting not in WEIGHTINGS:
            raise ConfigError(
                f"unknown weighting {self.weighting!r}; valid: {', '.join(WEIGHTINGS)}"
            )
        check_robust(self.robust)
        if self.robust and self.mode != "wss":
            raise ConfigError(
                f"robust {self.robust!r} combines the tables of mode wss, not {self.mode}"
            )
        for name in ("rounds", "round_episodes", "quorum"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")
        # A round combines at least quorum tables; below fewest_robust one liar moves the
        # robust value as far as it likes (a median of two is their mean), silently.
        if self.robust and self.quorum < (fewest := fewest_robust(self.robust, TRIM)):
            raise ConfigError(
                f"--robust {self.robust} needs --quorum {fewest} or more, not {self.quorum}: "
                f"over fewer tables one liar moves the {self.robust} as far as it likes"
            )
        for name in ("deadline", "gather_timeout", "push_timeout", "stall_after"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)}")
        if not (self.rate_limit == 0 or self.rate_limit >= 1):
            raise ConfigError(
                f"rate_limit must be 0 (no limit) or at least 1 a second, got {self.rate_limit}"
            )
        if not self.rate_burst >= 1:
            raise ConfigError(f"rate_burst must be at least 1, got {self.rate_burst}")
        if self.queue_size < 0:
            raise ConfigError(f"queue_size must be 0 (unbounded) or more, got {self.queue_size}")
        if self.queue_bytes < wire.MAX_SMALL_MESSAGE:
            raise ConfigError(
                f"queue_bytes must be at least one heartbeat's limit, {wire.MAX_SMALL_MESSAGE:,}"
                f" bytes, got {self.queue_bytes:,}"
            )


@dataclass
class Seen:
    """What the coordinator knows of one robot."""

    live: bool = False
    status: wire.Status | None = None
    heard: float = 0.0
    """Monotonic time of its last heartbeat."""
    base: int = 0
    """Its episode count when the current round began."""


@dataclass
class State:
    """The coordinator's checkpointed state."""

    trial: str
    mode: str
    next_round: int = 1
    versions: dict[str, int] = field(default_factory=dict)
    pending: dict[str, Any] | None = None
    logged: list[int] = field(default_factory=list)

    def to_json(self) -> str:
        """The state as JSON text."""
        return json.dumps(self.__dict__, indent=1, sort_keys=True) + "\n"


class Stop:
    """SIGINT/SIGTERM: finish the stage in progress, then stop."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signum


class Coordinator:
    """The round loop over one session (``main`` opens it)."""

    def __init__(self, conf: CoordinatorConf, session: zenoh.Session, log: IO[str]) -> None:
        self.conf = conf
        self.session = session
        self.log = log
        self.robots: dict[str, Seen] = {}
        self.refused: set[str] = set()
        """The robots that refused the last push's adopt (and were sent a resume)."""
        self.events: queue.Queue[tuple[str, Any, float]] = queue.Queue(conf.queue_size)
        """Heartbeats and late results, bounded (``listen``)."""
        self.tokens: dict[str, tuple[bool, frozenset[str], float]] = {}
        """Liveliness: each token's latest change (present, the router link then, when),
        coalesced per key under ``hand_lock``: a robot flapping its token costs one entry,
        and the loop confirms a loss once per drain, not once per change."""
        self.token_changes: dict[str, int] = {}
        """Token changes per robot key since the last round (``token_flapping``)."""
        self.arrived = threading.Event()
        """Set by the callbacks when they queue something (``drain`` waits on it)."""
        self.limiter: RateLimiter[tuple[str, str]] | None = (
            RateLimiter(conf.rate_limit, conf.rate_burst) if conf.rate_limit > 0 else None
        )
        self.overflow: dict[tuple[str, str], int] = {}
        """Messages dropped in the callbacks per (robot, why: ``queue full``, ``too large``,
        ``token keys``), since the last round."""
        self.queued_bytes = 0
        """Bytes of the heartbeats in ``events`` (at most ``conf.queue_bytes``)."""
        self.full_noted = False
        """Whether the overflow of this round is in ``events.jsonl``."""
        self.hand_lock = threading.Lock()
        """Held by the callbacks (zenoh runs them on several threads) and the loop around
        ``limiter`` and ``overflow``."""
        self.resync_due = False
        """A token vanished across a router change: rebuild the live set at the next stage."""
        self.stale = 0
        self.stop = Stop()
        self.paused_s = 0.0
        self.signer: pki.Identity | None = None
        """The coordinator's identity (``--secure``): every command is signed with it
        (``pki.sign``, the query's attachment), and a secure robot obeys no other."""
        self.released: dict[str, int] = {}
        """Robot -> the version at which this coordinator last gathered it or told it to go
        on: a robot waiting with a newer version stopped at a round's end since."""
        self.teams: dict[str, str] | None = (
            {r: p.rpartition("_")[0] for p, r in acl.read_roster(conf.roster).players().items()}
            if conf.roster is not None
            else None
        )
        """Robot -> its team by the roster (``roster``), or None: their heartbeats say."""
        self.state = self._load_state()

    # ------------------------------------------------------------ files

    @property
    def state_file(self) -> Path:
        return self.conf.out / "coordinator.json"

    def _load_state(self) -> State:
        try:
            data = json.loads(self.state_file.read_text())
        except FileNotFoundError:
            data = {"trial": self.conf.trial, "mode": self.conf.mode}
        except (OSError, ValueError) as error:
            raise ConfigError(f"{self.state_file} cannot be read ({error})") from None
        if (data.get("trial"), data.get("mode")) != (self.conf.trial, self.conf.mode):
            raise ConfigError(
                f"{self.state_file} belongs to trial {data.get('trial')!r} in mode "
                f"{data.get('mode')!r}, not {self.conf.trial!r} in {self.conf.mode!r}: "
                "use another --out"
            )
        state = State(**data)
        done = self._logged_rounds()
        state.logged = sorted(set(state.logged) | done)
        if done:  # a round whose line was written is finished, push and all
            state.next_round = max(state.next_round, max(done) + 1)
            if state.pending is not None and int(state.pending["round"]) in done:
                state.pending = None
        return state

    def _logged_rounds(self) -> set[int]:
        """The rounds ``rounds.jsonl`` holds a line for."""
        try:
            text = (self.conf.out / "rounds.jsonl").read_text()
        except FileNotFoundError:
            return set()
        except OSError as error:
            raise ConfigError(
                f"{self.conf.out / 'rounds.jsonl'} cannot be read ({error})"
            ) from None
        done = set()
        for row in text.splitlines():
            try:
                r = json.loads(row).get("round")
            except (ValueError, AttributeError):
                continue  # a line cut short by a kill
            if type(r) is int:
                done.add(r)
        return done

    def save(self) -> None:
        """Checkpoint the state atomically."""
        write_atomic(self.state_file, self.state.to_json().encode())

    def event(self, kind: str, t: float | None = None, **fields: Any) -> None:
        """Append one line to ``events.jsonl``; ``t``: when it happened (unix time, now
        by default)."""
        line = {"t": time.time() if t is None else t, "event": kind, **fields}
        with (self.conf.out / "events.jsonl").open("a") as stream:
            stream.write(json.dumps(line) + "\n")

    def say(self, text: str) -> None:
        print(text, file=self.log, flush=True)

    # ------------------------------------------------------------ listening

    def listen(self) -> list[Any]:
        """Declare the subscribers whose callbacks feed ``events`` and ``tokens`` (kept
        alive by the list)."""
        trial = self.conf.trial

        def status(sample: zenoh.Sample) -> None:
            self.hand_over("status", sample)

        def token(sample: zenoh.Sample) -> None:
            # Whether the link was up when the token went: a router outage removes every
            # token, and the loop may get to the event only after the link is back.
            alive = sample.kind == zenoh.SampleKind.PUT
            key = str(sample.key_expr)
            change = (alive, self.link(), time.time())
            with self.hand_lock:
                if key not in self.tokens and len(self.tokens) >= MAX_TOKEN_KEYS:
                    # A session declaring ever new keys (the ACL stops it when secure).
                    chunks = key.split("/")
                    self._dropped(chunks[3] if len(chunks) > 3 else "", "token keys")
                    return
                self.tokens[key] = change
                self.token_changes[key] = self.token_changes.get(key, 0) + 1
            self.arrived.set()

        def late(sample: zenoh.Sample) -> None:
            self.hand_over("late", sample)

        return [
            self.session.declare_subscriber(keys.all_statuses(trial), status),
            self.session.liveliness().declare_subscriber(
                keys.all_robots(trial), token, history=True
            ),
            self.session.declare_subscriber(keys.all_results(trial), late),
            self.session.liveliness().declare_token(keys.coordinator_key(trial)),
        ]

    def hand_over(self, kind: str, sample: zenoh.Sample) -> None:
        """The callback of a heartbeat (``status``) or a late result (``late``): queue it
        for the loop, or drop it, its payload uncopied, when its robot is over its rate, a
        heartbeat is over its size limit, or the queue is full in count or in bytes
        (counted per robot either way)."""
        t = time.time()
        key = str(sample.key_expr)
        chunks = key.split("/")  # swarmtree/<trial>/robots/<id>/<kind>: checked by _apply
        robot = chunks[3] if len(chunks) > 3 else ""
        # A late result's tree is not read: the loop only counts it.
        size = len(sample.payload) if kind == "status" else 0
        with self.hand_lock:
            if self.limiter is not None and not self.limiter.allow((robot, kind), t):
                return
            if size > wire.MAX_SMALL_MESSAGE:  # decode_status would refuse it anyway
                self._dropped(robot, "too large")
                return
            if self.queued_bytes + size > self.conf.queue_bytes:
                self._dropped(robot, "queue full")
                return
            self.queued_bytes += size
        data = (key, sample.payload.to_bytes()) if kind == "status" else (key,)
        try:
            self.events.put_nowait((kind, data, t))
        except queue.Full:
            with self.hand_lock:
                self.queued_bytes -= size
                self._dropped(robot, "queue full")
            return
        self.arrived.set()

    def _dropped(self, robot: str, why: str) -> None:
        """Count one message dropped in a callback (``hand_lock`` held)."""
        self.overflow[robot, why] = self.overflow.get((robot, why), 0) + 1

    def _take_events(self) -> list[tuple[str, Any, float]]:
        """The heartbeats and late results queued now, their bytes released."""
        taken = _take(self.events)
        size = sum(len(data[1]) for kind, data, _t in taken if kind == "status")
        with self.hand_lock:
            self.queued_bytes -= size
        return taken

    def drain(self, timeout: float = 0.0) -> None:
        """Apply the events that arrived (waiting up to ``timeout`` for the first), in the
        order they arrived: only those queued when it looks, so that messages coming faster
        than the loop applies them cannot hold it here."""
        self.arrived.clear()  # before looking: what comes after sets it again
        items = self._take_tokens() + self._take_events()
        if not items and timeout > 0 and self.arrived.wait(timeout):
            self.arrived.clear()
            items = self._take_tokens() + self._take_events()
        items.sort(key=lambda item: item[2])  # stable: each queue is in order already
        gone = self._confirm_gone(items)
        for kind, data, t in items:
            if kind == "token" and not data[1]:
                data = (data[0], False, data[0] in gone)
            self._apply(kind, data, t)
        self._note_drops()

    def _take_tokens(self) -> list[tuple[str, Any, float]]:
        """The latest change of every token that changed since the last look, as events."""
        with self.hand_lock:
            changes, self.tokens = self.tokens, {}
        return [("token", (key, alive, link), t) for key, (alive, link, t) in changes.items()]

    def _confirm_gone(self, items: list[tuple[str, Any, float]]) -> set[str]:
        """The keys among the vanished tokens of ``items`` whose robot was live and whose
        token is really gone: one liveliness query for all of them, over a link that has
        not changed since (see ``LINK_SETTLE_S``), whatever the number of changes."""
        suspects: dict[str, frozenset[str]] = {}
        for kind, data, _t in items:
            if kind != "token" or data[1] or not data[2]:
                continue
            with suppress(ConfigError):
                parts = keys.parse_key(data[0])
                seen = self.robots.get(parts.robot or "")
                if parts.trial == self.conf.trial and seen is not None and seen.live:
                    suspects[data[0]] = data[2]
        if not suspects:
            return set()
        present = self._present_keys(timeout=1.0)
        unseen = {key: link for key, link in suspects.items() if key not in present}
        if not unseen:
            return set()
        # A dying router's deletions, and its empty answer, can come before the session
        # sees the link close (50 ms once under load): give the link that long to change.
        settle = time.monotonic() + LINK_SETTLE_S
        now = self.link()
        while now in unseen.values() and time.monotonic() < settle:
            time.sleep(0.01)
            now = self.link()
        gone = set()
        for key, link in unseen.items():
            if now and now != link:
                # Linked to another (restarted) router, where the robot may not have
                # re-declared yet: rebuild the live set after the outage instead.
                self.resync_due = True
            elif now:
                gone.add(key)
        return gone

    def _note_drops(self) -> None:
        """Log the spells of rate limiting that began or ended, once each, and a full
        queue once a round."""
        limiter = self.limiter
        with self.hand_lock:
            started = limiter.take_started() if limiter is not None else []
            ended = limiter.take_ended() if limiter is not None else []
            full = any(why == "queue full" for _robot, why in self.overflow)
        for (robot, kind), t in started:
            self.event("rate_limited", t, robot=robot, messages=kind, rate=self.conf.rate_limit)
            self.say(
                f"  robot {robot} rate-limited: its {kind} messages beyond "
                f"{self.conf.rate_limit:g} a second are dropped"
            )
        for (robot, kind), t, dropped in ended:
            self.event("rate_limit_over", t, robot=robot, messages=kind, dropped=dropped)
        if full and not self.full_noted:
            self.full_noted = True
            self.event("queue_full", size=self.conf.queue_size)
            self.say(f"  event queue full ({self.conf.queue_size}): messages dropped")

    def take_dropped(self) -> dict[str, int]:
        """The messages dropped per robot (over its rate, too large, or on a full queue)
        since the last call: the round line's ``dropped``; ``events.jsonl`` gets a
        ``dropped`` line per robot and reason with the count."""
        with self.hand_lock:
            limited = self.limiter.take_dropped() if self.limiter is not None else {}
            overflow, self.overflow = self.overflow, {}
            changes, self.token_changes = self.token_changes, {}
        self.full_noted = False
        for key, n in sorted(changes.items()):
            if n > FLAPPING:  # coalesced to one change a drain: said here, once a round
                self.event("token_flapping", key=key, changes=n)
        dropped: dict[str, int] = {}
        for (robot, why), n in sorted(overflow.items()):
            self.event("dropped", robot=robot, why=why, count=n)
            dropped[robot] = dropped.get(robot, 0) + n
        for (robot, _kind), n in limited.items():
            dropped[robot] = dropped.get(robot, 0) + n
        return dict(sorted(dropped.items()))

    def _apply(self, kind: str, data: Any, t: float) -> None:
        key = data[0]
        try:
            parts = keys.parse_key(key)
        except ConfigError:
            return
        if parts.robot is None or parts.trial != self.conf.trial:
            return
        seen = self.robots.setdefault(parts.robot, Seen())
        if kind == "token":
            alive, gone = bool(data[1]), bool(data[2])
            if alive and not seen.live:
                seen.live = True
                seen.heard = time.monotonic()
                self.event("joined", t, robot=parts.robot)
            elif not alive and seen.live and gone:
                seen.live = False
                leaving = seen.status is not None and seen.status.state == "leaving"
                self.event("left" if leaving else "lost", robot=parts.robot)
                self.say(f"  robot {parts.robot} {'left' if leaving else 'lost'}")
            return
        if kind == "status":
            try:
                status = wire.decode_status(data[1], robot=parts.robot, trial=self.conf.trial)
            except SwarmtreeError:
                return
            seen.status, seen.heard = status, time.monotonic()
            return
        if kind == "late":
            self.stale += 1
            self.event("stale", t, robot=parts.robot, why="late result put after its query closed")

    def link(self) -> frozenset[str]:
        """The ids of the routers this session is linked to now (empty: no link)."""
        try:
            return frozenset(str(zid) for zid in self.session.info.routers_zid())
        except zenoh.ZError:
            return frozenset()

    def connected(self) -> bool:
        """Whether this session has a router link now."""
        return bool(self.link())

    def live(self) -> list[str]:
        """Robots whose token is present (of the team, with ``team``: known from a
        heartbeat)."""
        return sorted(r for r, s in self.robots.items() if s.live and self.ours(s))

    def ours(self, seen: Seen) -> bool:
        """Whether a robot is one this coordinator coordinates: any robot of the trial, or
        with ``team`` one whose heartbeat names that team."""
        team = self.conf.team
        if not team:
            return True
        if self.teams is not None:  # the roster's binding, not the robot's word
            return seen.status is not None and self.teams.get(seen.status.robot) == team
        return seen.status is not None and seen.status.team == team

    def stalled(self, robot: str) -> bool:
        """Whether the robot's heartbeats stopped (a hung robot keeps its token)."""
        return time.monotonic() - self.robots[robot].heard > self.conf.stall_after

    @contextmanager
    def outage_guard(self) -> Iterator[None]:
        """Wait out a router outage before the block runs (pause, do not declare deaths)."""
        if not self.connected():
            started = time.monotonic()
            self.say("  router unreachable: pausing until the clients reconnect")
            self.event("paused", why="router unreachable")
            while not self.connected():
                if time.monotonic() - started > self.conf.outage_timeout:
                    raise ConfigError(
                        f"the router stayed unreachable for {self.conf.outage_timeout:g} s"
                    )
                time.sleep(0.1)
            # Tokens come back as the clients re-declare them: rebuild the live set.
            time.sleep(max(1.0, 2 * self.conf.lease_ms / 1000))
            self._resync()
            self.paused_s += time.monotonic() - started
            self.event("resumed", after_s=round(time.monotonic() - started, 3))
        elif self.resync_due:  # the router changed between two stages, unnoticed here
            self._resync()
        yield

    def _present(self) -> set[str]:
        """Robots whose token a liveliness query finds now."""
        present = set()
        for key in self._present_keys(timeout=5.0):
            with suppress(ConfigError):
                robot = keys.parse_key(key).robot
                if robot is not None:
                    present.add(robot)
        return present

    def _present_keys(self, timeout: float) -> set[str]:
        """The keys of the robots' tokens a liveliness query finds now."""
        replies = self.session.liveliness().get(keys.all_robots(self.conf.trial), timeout=timeout)
        return {str(reply.ok.key_expr) for reply in replies if reply.ok is not None}

    def _resync(self) -> None:
        """Rebuild the live set after an outage: a robot live before it is lost only if its
        token has not come back within ``reconnect_grace``."""
        self.resync_due = False
        expected = {r for r, s in self.robots.items() if s.live}
        deadline = time.monotonic() + self.conf.reconnect_grace
        present = self._present()
        while not expected <= present and time.monotonic() < deadline and self.connected():
            time.sleep(0.2)
            present = self._present()
        for robot, seen in self.robots.items():
            if seen.live and robot not in present:
                seen.live = False
                self.event("lost", robot=robot)
            seen.heard = time.monotonic()  # heartbeats resume with the link
        for robot in present:
            seen = self.robots.setdefault(robot, Seen())
            seen.live = True

    # ------------------------------------------------------------ rounds

    def run(self) -> int:
        """Every round from the checkpoint's next one on; the exit code."""
        conf = self.conf
        self.drain(timeout=0.2)
        if self.state.pending is not None:
            self.finish_push()
        self._wait_for_robots()
        while self.state.next_round <= conf.rounds and self.stop.signal is None:
            self.one_round(self.state.next_round)
        if conf.stop_robots:
            self.stop_all()
        return 0 if self.stop.signal is None else 128 + self.stop.signal

    def _wait_for_robots(self) -> None:
        deadline = time.monotonic() + self.conf.start_timeout
        while len(self.live()) < self.conf.expect and time.monotonic() < deadline:
            self.drain(timeout=0.1)
        if len(self.live()) < self.conf.expect:
            self.say(
                f"  only {len(self.live())} of {self.conf.expect} robots after "
                f"{self.conf.start_timeout:g} s; starting with them"
            )

    def one_round(self, r: int) -> None:
        """One round: wait, gather, combine, push, log."""
        conf = self.conf
        line: dict[str, Any] = {"round": r, "mode": conf.mode, "started": time.time()}
        self.paused_s = 0.0
        stale_before = self.stale
        t0 = time.monotonic()
        participants, missing = self.wait_stage()
        if self.stop.signal is not None:
            return  # stopped while waiting: the round did not happen (a restart redoes it)
        line["wait_s"] = time.monotonic() - t0
        if len(participants) < conf.quorum:
            # Robots of synchronous rounds stopped at the round's end and wait for it:
            # they go on with their own trees now rather than at their wait timeout.
            waiting = [p for p in participants if self._waiting(p)]
            if waiting:
                self.push(r, {p: self._resume(r) for p in waiting})
            for p in waiting:
                beat = self.robots[p].status
                if beat is not None:
                    self.released[p] = beat.version
            self._close(r, line, "quorum_lost", participants, missing, {}, stale_before)
            return
        t1 = time.monotonic()
        snaps, rejected, refused = self.gather(r, participants)
        self.released.update({p: snap.version for p, snap in snaps.items()})
        self.drain()  # a robot lost during the gather is lost, not late
        for robot in participants:
            if robot in snaps:
                continue
            if not self.robots[robot].live:
                missing[robot] = "lost"
            else:
                missing[robot] = "error" if robot in refused else "late"
        line["gather_s"] = time.monotonic() - t1
        line["rejected"] = rejected
        # Asked, no tree accepted: it may be waiting for this round's result.
        resume = {p: self._resume(r) for p in participants if missing.get(p) in ("late", "error")}
        if len(snaps) < conf.quorum:
            self.push(r, {p: self._resume(r) for p in snaps} | resume)
            self._close(r, line, "quorum_lost", sorted(snaps), missing, snaps, stale_before)
            return
        t2 = time.monotonic()
        try:
            commands, digest, extra = self.combine(r, snaps)
        except SwarmtreeError as error:
            self.push(r, {p: self._resume(r) for p in snaps} | resume)
            line["error"] = str(error)
            self._close(r, line, "combine_failed", sorted(snaps), missing, snaps, stale_before)
            return
        line["combine_s"] = time.monotonic() - t2
        line["digest"] = digest
        line.update(extra)
        line["leaves_before"] = {p: s.state_size for p, s in snaps.items()}
        line["episodes"] = {p: s.episode for p, s in snaps.items()}
        t3 = time.monotonic()
        for robot, snap in snaps.items():
            self.state.versions[robot] = snap.version
        self.state.pending = {
            "round": r,
            "robots": sorted(commands | resume),
            "participants": sorted(snaps),
            "missing": missing,
            "line": line,
        }
        self._write_pending(r, commands | resume)
        self.save()
        acked = self.push(r, commands | resume)
        missing.update(
            {p: "refused" if p in self.refused else "no ack" for p in commands if p not in acked}
        )
        line["push_s"] = time.monotonic() - t3
        status = "merged" if conf.mode != "none" else "gathered"
        self._close(r, line, status, sorted(snaps), missing, snaps, stale_before)

    def wait_stage(self) -> tuple[list[str], dict[str, str]]:
        """Until every live robot has done its episodes, or the deadline."""
        conf = self.conf
        with self.outage_guard():
            self.drain()
        for robot in self.live():
            seen = self.robots[robot]
            seen.base = seen.status.episode if seen.status is not None else 0
        deadline = time.monotonic() + conf.deadline
        flagged: set[str] = set()
        while time.monotonic() < deadline and self.stop.signal is None:
            with self.outage_guard():
                self.drain(timeout=0.05)
            ready = [r for r in self.live() if self._done(r)]
            pending = [r for r in self.live() if r not in ready and not self.stalled(r)]
            for robot in set(self.live()) - set(ready) - set(pending) - flagged:
                flagged.add(robot)  # noticed now: the event says when
                self.event("stalled", robot=robot)
            if not pending and ready:
                break
        missing: dict[str, str] = {}
        participants = []
        for robot, seen in sorted(self.robots.items()):
            if not self.ours(seen):
                continue
            if not seen.live:
                if seen.status is not None and seen.status.state == "leaving":
                    missing[robot] = "left"
                elif robot in self.state.versions or seen.status is not None:
                    missing[robot] = "lost"
                continue
            if self.stalled(robot):
                missing[robot] = "stalled"
                if robot not in flagged:
                    self.event("stalled", robot=robot)
            elif not self._done(robot):
                missing[robot] = "late"
            else:
                participants.append(robot)
        return participants, missing

    def _waiting(self, robot: str) -> bool:
        status = self.robots[robot].status
        return status is not None and status.state == "waiting"

    def _done(self, robot: str) -> bool:
        seen = self.robots[robot]
        status = seen.status
        if status is None:
            return False
        if status.episode >= seen.base + self.conf.round_episodes:
            return True
        # A robot of synchronous rounds stopped at its round's end with learning this
        # coordinator has not gathered yet: it was late for the last round and waits for
        # that round's result, which will never come; it takes part in this one instead
        # (its stale heartbeat from before an adopt has the version already gathered).
        return status.state == "waiting" and status.version > self.released.get(robot, -1)

    def gather(
        self, r: int, participants: list[str]
    ) -> tuple[dict[str, wire.Snapshot], dict[str, str], set[str]]:
        """One gather query per participant (``keys.gather_key``), all sent at once: the
        accepted snapshots, what was rejected and why, and the participants that answered
        with an error."""
        conf = self.conf
        samples = 0 if conf.mode == "none" else 1

        def decode(asked: str, reply: zenoh.Reply) -> tuple[str, zenoh.Reply, Any]:
            # Called as each reply comes, so that decoding one overlaps the transfer of the
            # others (the decode was most of the gather: issue 25).  The result: a
            # snapshot, the text of why it was refused, or None for an error reply.
            if reply.ok is None:
                return asked, reply, None
            key = str(reply.ok.key_expr)
            try:
                parts = keys.parse_key(key)
                if parts.kind != "gather" or parts.robot != asked:
                    raise ConfigError(f"a reply on {key}, not the gather key of {asked}")
                payload = reply.ok.payload.to_bytes()
                if conf.secure is not None:
                    self._check_signed(asked, reply.ok.attachment, payload)
                return (
                    asked,
                    reply,
                    wire.decode_snapshot(
                        payload,
                        robot=parts.robot,
                        trial=conf.trial,
                        max_bytes=conf.max_message_size,
                    ),
                )
            except (SwarmtreeError, MemoryError) as error:
                # The codec's bounds refuse a bomb before it is built; a MemoryError still
                # (a large honest tree on a machine short of memory) costs one robot's
                # tree, not the coordinator.
                return asked, reply, str(error) or "too large to decode here (out of memory)"

        while True:
            with self.outage_guard():
                deadline = time.time() + conf.gather_timeout
                selectors = {
                    p: f"{keys.gather_key(conf.trial, p)}?round={r};samples={samples};"
                    f"deadline={deadline:.3f}"
                    for p in participants
                }
                signed = (
                    {p: pki.sign(self.signer, sel.encode()) for p, sel in selectors.items()}
                    if self.signer is not None
                    else {}
                )
                decoded = self._ask(selectors, conf.gather_timeout, decode, signed)
            if self.connected():
                break  # else the router went away during the gather: ask again after it
        accepted: dict[str, wire.Snapshot] = {}
        rejected: dict[str, str] = {}
        refused: set[str] = set()
        for asked, reply, snap in decoded:
            if snap is None:
                # Only the asked robot's queryable gets its gather (the broker lets no one
                # else declare it), and a robot names itself first; an error without its
                # name is Zenoh's own ("Timeout" when the get ends unanswered): late.
                why = _error_of(reply, asked)
                if why is not None:
                    refused.add(asked)
                    rejected[asked] = f"answered with an error: {why}"
                continue
            if isinstance(snap, str):
                assert reply.ok is not None
                rejected[str(reply.ok.key_expr)] = snap
                continue
            why = self._stale(snap, r, participants)
            if why:
                self.stale += 1
                rejected[snap.robot] = why
                self.event("stale", robot=snap.robot, why=why)
                continue
            accepted[snap.robot] = snap
        # by robot id, not by arrival: the round's records and the CLASS fold then do not
        # depend on which reply came first
        return dict(sorted(accepted.items())), dict(sorted(rejected.items())), refused

    def _check_signed(self, robot: str, attachment: zenoh.ZBytes | None, payload: bytes) -> None:
        """That ``payload`` carries the signature of ``robot``'s certificate (a secure
        robot signs its gather replies): a broker's identity may declare any queryable
        and answer for any robot (issue 26 item 9).  ``ConfigError`` says why not."""
        assert self.conf.secure is not None
        blob = attachment.to_bytes() if attachment is not None else b""
        try:
            info = pki.verify(self.conf.secure, blob, payload, role="robot")
        except ConfigError as error:
            raise ConfigError(f"a tree not signed by robot {robot}: {error}") from None
        if info.id != robot:
            raise ConfigError(f"a tree signed by robot {info.id}, not by {robot}")

    def _ask(
        self,
        selectors: dict[str, str],
        timeout: float,
        each: Callable[[str, zenoh.Reply], _T],
        attachments: dict[str, bytes] | None = None,
    ) -> list[_T]:
        """``each`` (robot asked, reply) of the replies to one get per robot (``selectors``:
        robot -> selector, sent with ``attachments[robot]`` if any), as they come, until
        every robot has answered, every get is done, or ``timeout`` passes."""
        replies: queue.Queue[tuple[str, zenoh.Reply | None]] = queue.Queue()
        congestion = (
            zenoh.CongestionControl.DROP
            if self.conf.fault == "gather-drop"
            else zenoh.CongestionControl.BLOCK
        )

        def handler(robot: str) -> zenoh.handlers.Callback[zenoh.Reply]:
            def reply(answer: zenoh.Reply) -> None:
                replies.put((robot, answer))

            def done() -> None:
                replies.put((robot, None))

            return zenoh.handlers.Callback(reply, done)

        for robot, selector in selectors.items():
            self.session.get(
                selector,
                handler(robot),
                timeout=timeout,
                attachment=(attachments or {}).get(robot),
                congestion_control=congestion,
                # Each reply as it comes: the default consolidation holds them back until
                # the queryable is done.
                consolidation=zenoh.ConsolidationMode.NONE,
            )
        waiting = set(selectors)
        got: list[_T] = []
        deadline = time.monotonic() + timeout + 1.0  # the queries' own end comes first
        while waiting and (left := deadline - time.monotonic()) > 0:
            try:
                robot, reply = replies.get(timeout=left)
            except queue.Empty:
                break
            if reply is None:
                waiting.discard(robot)  # its get is finished
                continue
            got.append(each(robot, reply))
            waiting.discard(robot)
        return got

    def _stale(self, snap: wire.Snapshot, r: int, participants: list[str]) -> str:
        if snap.round != r:
            return f"answers round {snap.round}, not {r}"
        if snap.version <= self.state.versions.get(snap.robot, -1):
            return (
                f"version {snap.version} is not newer than the {self.state.versions[snap.robot]} "
                "accepted before"
            )
        if snap.robot not in participants:
            return "not taking part in this round"
        return ""

    def combine(
        self, r: int, snaps: dict[str, wire.Snapshot]
    ) -> tuple[dict[str, wire.Command], str, dict[str, Any]]:
        """The adopt (or resume) command of every participant, the result's digest,
        and figures for the log."""
        conf = self.conf
        order = sorted(snaps)
        if conf.mode == "none":
            return {p: self._resume(r) for p in order}, "", {}
        learners = [restore(snaps[p].state) for p in order]
        extra: dict[str, Any] = {}
        if conf.mode == "class":
            trees = [t for t in learners if isinstance(t, UTree)]
            if len(trees) != len(learners):
                raise ConfigError("mode class combines U-Tree robots only")
            if len(trees) < 2:
                raise ConfigError(f"CLASS combines at least two trees, got {len(trees)}")
            result = class_round(
                trees,
                expertness=conf.expertness,
                weighting=conf.weighting,
                factor=conf.factor,
                seed=r,
            )
            extra["class_stages"] = result.stages
            shared: list[Learner] = [result.learner] * len(order)
        else:
            tables = [t for t in learners if isinstance(t, Sarsa)]
            trees = [t for t in learners if isinstance(t, UTree)]
            if len(tables) == len(learners):
                e = [
                    float(expertness(conf.expertness, np.array(snaps[p].expertness))[0])
                    for p in order
                ]
                shared = list(
                    wss_tables(
                        tables, e, weighting=conf.weighting, alpha=conf.alpha, robust=conf.robust
                    )
                )
                extra["expertness"] = dict(zip(order, e, strict=True))
            elif len(trees) == len(learners):
                if not same_structure(trees):
                    raise ConfigError(
                        "mode wss needs trees of one structure (the robots' trees differ); "
                        "use mode class, or flat SARSA robots"
                    )
                shared = list(
                    wss_trees(
                        trees,
                        measure=conf.expertness,
                        weighting=conf.weighting,
                        alpha=conf.alpha,
                        robust=conf.robust,
                    )
                )
            else:
                raise ConfigError("mode wss needs robots of one kind: all SARSA or all U-Tree")
            if conf.robust:
                extra["robust"] = conf.robust
        digests: dict[str, str] = {}
        commands: dict[str, wire.Command] = {}
        made: dict[int, tuple[dict[str, Any], str]] = {}
        for robot, learner in zip(order, shared, strict=True):
            if id(learner) not in made:  # class mode: one result for every robot
                state = learner.state()
                made[id(learner)] = (state, wire.digest_of(state))
            state, digests[robot] = made[id(learner)]
            commands[robot] = wire.Command(
                kind="adopt",
                round=r,
                trial=conf.trial,
                sent=time.time(),
                state=state,
                mode=conf.mode,
                digest=digests[robot],
            )
        unique = sorted(set(digests.values()))
        digest = (
            unique[0] if len(unique) == 1 else hashlib.sha256("".join(unique).encode()).hexdigest()
        )
        extra["leaves_after"] = {p: t.size for p, t in zip(order, shared, strict=True)}
        return commands, digest, extra

    def _resume(self, r: int) -> wire.Command:
        return wire.Command(kind="resume", round=r, trial=self.conf.trial, sent=time.time())

    def _write_pending(self, r: int, commands: dict[str, wire.Command]) -> None:
        folder = self.conf.out / "pending"
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("*.cmd"):
            old.unlink()
        for robot, command in commands.items():
            write_atomic(folder / f"{robot}.cmd", wire.encode_command(command))

    def push(self, r: int, commands: dict[str, wire.Command]) -> set[str]:
        """Send every command and collect the acknowledgements; the robots that acked.

        A robot that refuses an ``adopt`` (its ack says why: ``refused`` in
        ``events.jsonl``) is sent a ``resume`` of the round at once: it waits for its
        round's command and would answer no gather again otherwise.  It is not among
        the robots returned; ``self.refused`` names it.
        """
        conf = self.conf
        payloads = {p: wire.encode_command(c) for p, c in commands.items()}
        acked: set[str] = set()
        refused: set[str] = set()
        todo = dict(payloads)
        for _attempt in range(3):
            with self.outage_guard():
                handlers = {
                    p: self.session.get(
                        keys.command_key(conf.trial, p),
                        payload=data,
                        encoding=wire.COMMAND.encoding,
                        attachment=pki.sign(self.signer, data) if self.signer else None,
                        timeout=conf.push_timeout,
                        congestion_control=zenoh.CongestionControl.BLOCK,
                    )
                    for p, data in todo.items()
                }
                for robot, handler in handlers.items():
                    for reply in handler:
                        if reply.ok is None:
                            continue
                        try:
                            ack = wire.decode_ack(reply.ok.payload.to_bytes(), robot=robot)
                        except SwarmtreeError:
                            continue
                        if ack.ok:
                            acked.add(robot)
                        else:
                            refused.add(robot)
                            self.event("refused", robot=robot, round=r, reason=ack.reason)
            todo = {
                p: d
                for p, d in todo.items()
                if p not in acked | refused and self.robots.get(p, Seen()).live
            }
            if not todo or self.connected():
                break
        adopts = sorted(p for p in refused - acked if commands[p].kind == "adopt")
        if adopts:
            self.push(r, {p: self._resume(r) for p in adopts})
        self.refused = set(adopts)
        return acked

    def finish_push(self) -> None:
        """After a restart: send the push that was in flight, then log its round."""
        pending = self.state.pending
        assert pending is not None
        r = int(pending["round"])
        folder = self.conf.out / "pending"
        commands = {}
        for robot in pending["robots"]:
            try:
                commands[robot] = wire.decode_command(
                    (folder / f"{robot}.cmd").read_bytes(), trial=self.conf.trial
                )
            except (OSError, SwarmtreeError):
                continue
        self.say(f"round {r}: finishing the push that was in flight when the coordinator stopped")
        self.event("recovered", round=r)
        self._wait_for_robots()
        time.sleep(0.5)
        self.drain(timeout=0.2)
        acked = self.push(r, commands)
        line = dict(pending["line"])
        participants = list(pending.get("participants", sorted(commands)))
        missing = dict(pending.get("missing", {}))
        missing.update({p: "no ack" for p in participants if p in commands and p not in acked})
        line["recovered"] = True
        status = "merged" if self.conf.mode != "none" else "gathered"
        self._close(r, line, status, participants, missing, {}, self.stale)

    def _close(
        self,
        r: int,
        line: dict[str, Any],
        status: str,
        participants: list[str],
        missing: dict[str, str],
        snaps: dict[str, wire.Snapshot],
        stale_before: int,
    ) -> None:
        line.update(
            status=status,
            participants=participants,
            missing=missing,
            stale_rejected=self.stale - stale_before,
            paused_s=self.paused_s,
            dropped=self.take_dropped(),
        )
        if snaps:
            line["leaves_before"] = {p: s.state_size for p, s in snaps.items()}
            line["episodes"] = {p: s.episode for p, s in snaps.items()}
        line.setdefault("leaves_after", line.get("leaves_before", {}))
        line["finished"] = time.time()
        if r not in self.state.logged:
            with (self.conf.out / "rounds.jsonl").open("a") as stream:
                stream.write(json.dumps(line, default=_plain) + "\n")
            self.state.logged.append(r)
        self.state.pending = None
        self.state.next_round = r + 1
        self.save()
        rejected = line.get("rejected", {})
        gone = ", ".join(
            f"{p} {why}" + (f": {_why(p, rejected)}" if _why(p, rejected) else "")
            for p, why in sorted(missing.items())
        )
        self.say(
            f"round {r}/{self.conf.rounds}: {status}, {len(participants)} robots"
            + (f" ({gone})" if gone else "")
            + f", wait {line.get('wait_s', 0):.1f} s, gather {line.get('gather_s', 0):.2f} s, "
            f"combine {line.get('combine_s', 0):.2f} s, push {line.get('push_s', 0):.2f} s"
        )

    def stop_all(self) -> None:
        """A stop command to every live robot."""
        r = self.state.next_round
        commands = {
            p: wire.Command(kind="stop", round=r, trial=self.conf.trial, sent=time.time())
            for p in self.live()
        }
        self.push(r, commands)


def _take(items: queue.Queue[_T]) -> list[_T]:
    """What ``items`` holds now, in order (not what comes while it takes)."""
    taken: list[_T] = []
    for _ in range(items.qsize()):
        try:
            taken.append(items.get_nowait())
        except queue.Empty:
            break
    return taken


def _error_of(reply: zenoh.Reply, robot: str) -> str | None:
    """Why ``robot`` answered with an error (the text after the ``"<id>: "`` robots start
    an error with), or None for an error that does not name it (Zenoh's own)."""
    err = reply.err
    text = err.payload.to_string() if err is not None else ""
    head = f"{robot}: "
    return text[len(head) :] if text.startswith(head) else None


def _why(robot: str, rejected: dict[str, str]) -> str:
    """Why ``robot``'s answer was rejected in a round (``rejected`` is keyed by robot, or by
    the reply's key when the reply could not be read), or ""."""
    if robot in rejected:
        return rejected[robot]
    for key, why in rejected.items():
        with suppress(ConfigError):
            if keys.parse_key(key).robot == robot:
                return why
    return ""


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def main(
    conf: CoordinatorConf, *, stdout: IO[str] = sys.stdout, stderr: IO[str] = sys.stderr
) -> int:
    """Run the rounds; exit 0 when they are done, 1 when the broker cannot be reached."""
    try:
        conf.out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f"swarmtree coordinator: error: --out {conf.out}: {error.strerror}", file=stderr)
        return 2
    try:
        identity = None
        if conf.secure is not None:  # checked first: one line naming the problem
            identity = pki.load_identity(conf.secure, role="coordinator", id=conf.secure_id)
        session = open_for(conf, identity, conf.login)
    except ConfigError as error:
        print(f"swarmtree coordinator: error: {error}", file=stderr)
        return 1
    with session:
        try:
            coordinator = Coordinator(conf, session, stdout)
            coordinator.signer = identity
        except SwarmtreeError as error:
            print(f"swarmtree coordinator: error: {error}", file=stderr)
            return 2
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, coordinator.stop)
        declared = coordinator.listen()
        try:
            return coordinator.run()
        except SwarmtreeError as error:
            print(f"swarmtree coordinator: error: {error}", file=stderr)
            return 1
        finally:
            undeclare(*declared)
