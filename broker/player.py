"""A robot's side of a hosted game: the host's turns as a task of the learning loop.

``GameTask`` is a ``agents.loop.Task`` whose ``reset`` and ``step`` do not
simulate anything: ``reset`` takes the turn that started the robot's episode
(the robot's main loop hands it over in ``pending``), ``step`` replies to the
turn it holds with the learner's action and waits for the next turn.  The
learner and the loop (``run_episode``) are the ones of a robot learning alone,
so a robot plays, checkpoints and takes part in rounds in exactly the same way.

While it waits for a turn, whatever else arrives (tree queries, commands) is
kept in ``deferred`` and handled by the main loop after the episode: a tree is
only ever described between episodes.  Heartbeats go on (``beat``).

A robot's episode is not always the host's: a robot that joins (or comes
back) in the middle of the host's episode starts its own episode there; when
a turn of a later host episode arrives (it missed the end of one), or no turn
comes for ``turn_timeout`` seconds, or the host says the game is over, the
robot's episode ends as truncated on its last observation with no reward.
A turn for an older step than the one answered (the host asked again) gets the
same move again, without learning.
"""

from __future__ import annotations

import queue
import time
from collections import deque
from collections.abc import Callable

import numpy as np
import zenoh

from agents.loop import Observation
from broker import keys, wire
from swarmtree.errors import SwarmtreeError

Item = tuple[str, zenoh.Query]
"""An inbox entry: the kind of query (``tree``, ``command``, ``play``) and the query."""


def read_turn(query: zenoh.Query, trial: str) -> wire.Turn:
    """The turn a play query carries (``WireError`` if it is not one)."""
    payload = query.payload
    return wire.decode_turn(payload.to_bytes() if payload is not None else b"", trial=trial)


def reply_move(
    query: zenoh.Query,
    trial: str,
    robot: str,
    player: str,
    turn: wire.Turn,
    action: int = -1,
    hold: bool = False,
) -> None:
    """Answer a play query (on the robot's own play key: the host tells robots apart by it)."""
    move = wire.Move(
        robot=robot, player=player, episode=turn.episode, step=turn.step, action=action, hold=hold
    )
    try:
        with query:
            query.reply(
                keys.play_key(trial, robot), wire.encode_move(move), encoding=wire.MOVE.encoding
            )
    except zenoh.ZError:
        pass  # the host stopped waiting: the step went on without this move


class GameTask:
    """One player's side of the game hosted for a trial (see the module docstring)."""

    def __init__(
        self,
        info: wire.GameInfo,
        player: str,
        robot: str,
        rng: np.random.Generator,
        turn_timeout: float = 30.0,
    ) -> None:
        self.trial = info.trial
        self.player = player
        self.robot = robot
        self.feature_names = info.features[player]
        self.action_names = info.actions
        self.n_actions = len(info.actions)
        self._rng = rng
        self.turn_timeout = turn_timeout
        self.inbox: queue.Queue[Item] | None = None
        """Where the robot's callbacks put their queries (set by the robot)."""
        self.deferred: deque[Item] = deque()
        """Queries that arrived during an episode, for the main loop."""
        self.beat: Callable[[], None] = lambda: None
        """Publishes a heartbeat when one is due (set by the robot)."""
        self.stopped: Callable[[], bool] = lambda: False
        """Whether the robot was told to stop (set by the robot)."""
        self.pending: tuple[zenoh.Query, wire.Turn] | None = None
        """The turn that starts the next episode."""
        self.held: tuple[zenoh.Query, wire.Turn] | None = None
        self.last: tuple[int, int, int] = (0, -1, -1)
        """(episode, step, action) of the last move sent."""
        self.obs: Observation = ()
        self.over = False
        """The host said the game is over."""
        self.gaps = 0
        """Turns that came after steps this robot missed."""
        self.cut = 0
        """Episodes that ended as truncated without the host's last turn."""

    @property
    def np_random(self) -> np.random.Generator:
        """Unused by the game (the host draws everything); kept for checkpoints."""
        return self._rng

    @np_random.setter
    def np_random(self, rng: np.random.Generator) -> None:
        self._rng = rng

    # ------------------------------------------------------------ the task

    def reset(self) -> Observation:
        """The first observation of the robot's episode: the pending turn's."""
        if self.pending is None:
            raise SwarmtreeError("a game episode starts with a turn from the host")
        query, turn = self.pending
        self.pending = None
        self.held = (query, turn)
        self.obs = turn.players[self.player].obs
        return self.obs

    def step(self, action: int) -> tuple[Observation, float, bool, bool, str]:
        """Send ``action`` for the held turn; the next turn's observation and reward."""
        if self.held is not None:
            query, turn = self.held
            self.held = None
            self._reply(query, turn, action)
            episode, step = turn.episode, turn.step
        else:
            episode, step = self.last[0], self.last[1]
        while True:
            item = self._next()
            if item is None:
                self.cut += 1
                return self.obs, 0.0, False, True, ""
            query, turn = item
            if turn.over:
                self.over = True
                reply_move(query, self.trial, self.robot, self.player, turn)
                self.cut += 1
                return self.obs, 0.0, False, True, ""
            part = turn.players.get(self.player)
            if turn.episode == episode and turn.step <= step:
                last_episode, last_step, last_action = self.last
                again = (
                    last_action if (last_episode, last_step) == (turn.episode, turn.step) else -1
                )
                reply_move(query, self.trial, self.robot, self.player, turn, again)
                continue
            if turn.episode != episode or part is None:
                if part is None:
                    reply_move(query, self.trial, self.robot, self.player, turn)
                    continue
                self.pending = (query, turn)  # it starts the robot's next episode
                self.cut += 1
                return self.obs, 0.0, False, True, ""
            if turn.step > step + 1:
                self.gaps += 1
            self.obs = part.obs
            if part.end:
                reply_move(query, self.trial, self.robot, self.player, turn)
                return (
                    part.obs,
                    part.reward,
                    part.end == "terminated",
                    part.end == "truncated",
                    (turn.goal),
                )
            self.held = (query, turn)
            return part.obs, part.reward, False, False, ""

    # ------------------------------------------------------------ plumbing

    def _reply(self, query: zenoh.Query, turn: wire.Turn, action: int) -> None:
        self.last = (turn.episode, turn.step, action)
        reply_move(query, self.trial, self.robot, self.player, turn, action)

    def _next(self) -> tuple[zenoh.Query, wire.Turn] | None:
        """The next play query (others are deferred); None after ``turn_timeout`` or a stop."""
        assert self.inbox is not None
        deadline = time.monotonic() + self.turn_timeout
        while not self.stopped():
            self.beat()
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                kind, query = self.inbox.get(timeout=min(left, 0.25))
            except queue.Empty:
                continue
            if kind != "play":
                self.deferred.append((kind, query))
                continue
            try:
                turn = read_turn(query, self.trial)
            except SwarmtreeError as error:
                with query:
                    query.reply_err(f"{self.robot}: {error}")
                continue
            return query, turn
        return None


__all__ = ["GameTask", "read_turn", "reply_move"]
