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

A robot can also play with a fixed controller instead of a learner (``Driver``,
``swarmtree agent --controller insbot``): the InsBot controller of thesis ch. 2
(``agents.insbot``) driving one body of the hosted mixed society.  It answers each
turn with the controller's two wheel speeds for its body's readings, learns nothing,
keeps no tree and no checkpoint, and leaves when the host says the game is over.
Its controller is the one the lab runs in-process (``swarmtree.run.insbot.make_controller``,
``n = 1``) with a generator seeded from the robot's seed and its body's index K
(``controller_rng``), so a hosted trial in which no move was missed follows exactly
the trajectory of the same trial played in one process with those controllers.
"""

from __future__ import annotations

import queue
import time
from collections import deque
from collections.abc import Callable
from typing import Protocol

import numpy as np
import zenoh
from numpy.typing import NDArray

from agents.observation import Observation
from broker import keys, wire
from swarmtree.errors import ConfigError, SwarmtreeError, WireError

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
    vector: tuple[float, ...] = (),
) -> None:
    """Answer a play query (on the robot's own play key: the host tells robots apart by it)."""
    move = wire.Move(
        robot=robot,
        player=player,
        episode=turn.episode,
        step=turn.step,
        action=action,
        hold=hold,
        vector=vector,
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
        self.obs = discrete(turn.players[self.player].obs)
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
            self.obs = discrete(part.obs)
            if part.end:
                reply_move(query, self.trial, self.robot, self.player, turn)
                return (
                    self.obs,
                    part.reward,
                    part.end == "terminated",
                    part.end == "truncated",
                    (turn.goal),
                )
            self.held = (query, turn)
            return self.obs, part.reward, False, False, ""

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


def discrete(obs: tuple[int, ...] | tuple[float, ...]) -> Observation:
    """A learner's observation: a turn's integers (``WireError`` for numbers, which a
    game for controllers sends; ``wire.PlayerTurn`` holds one kind only)."""
    if type(obs[0]) is not int:
        raise WireError("this game's observations are numbers: play it with --controller")
    return obs  # type: ignore[return-value]


# ---------------------------------------------------------------- controllers


class Controller(Protocol):
    """What a driver needs of a controller (``agents.insbot.InsBotController``)."""

    def act(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """Actions ``(n, d)`` for observations ``(n, features)``."""
        ...

    def reset(self) -> None:
        """Start a new trial."""
        ...


def controller_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of the controller of body ``index`` for a robot given ``seed``.

    Examples
    --------
    >>> float(controller_rng(0, 1).random()) == float(controller_rng(0, 1).random())
    True
    >>> float(controller_rng(0, 1).random()) == float(controller_rng(0, 2).random())
    False
    """
    return np.random.default_rng([seed, index])


def insbot_controller(info: wire.GameInfo, player: str, seed: int) -> Controller:
    """The InsBot controller of ``player``'s body: the lab's (``lab.chapter2``), for one
    robot, calibrated in the game's arena, seeded by ``controller_rng(seed, K)``."""
    from env.society_v0 import make_params
    from swarmtree.run.insbot import make_controller

    shelters, dt = info.settings.get("shelters"), info.settings.get("dt")
    if not isinstance(shelters, str) or not isinstance(dt, int | float):
        raise ConfigError(f"the game of trial {info.trial!r} names no shelters and dt")
    params = make_params(shelters, float(dt))
    controller: Controller = make_controller(
        params, 1, "dark", controller_rng(seed, info.players.index(player))
    )
    return controller


CONTROLLERS: dict[str, tuple[str, Callable[[wire.GameInfo, str, int], Controller]]] = {
    "insbot": ("swarmtree/society-v0", insbot_controller),  # env.society_v0.ENV_ID
}
"""Each controller a robot can play with: the game it drives and how it is made."""


def make_driver(info: wire.GameInfo, player: str, robot: str, controller: str, seed: int) -> Driver:
    """A driver of ``player`` in the game ``info`` describes (``ConfigError`` if the
    controller does not drive that game, or the player is not one of it)."""
    if controller not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller!r}; valid: {', '.join(CONTROLLERS)}")
    env, make = CONTROLLERS[controller]
    if info.env != env:
        raise ConfigError(
            f"the {controller} controller drives {env}, not the {info.env} game of trial "
            f"{info.trial!r}"
        )
    if player not in info.players:
        raise ConfigError(
            f"player {player!r} is not a player of the game of trial {info.trial!r}; "
            f"valid: {', '.join(info.players)}"
        )
    return Driver(info, player, robot, make(info, player, seed))


class Driver:
    """A controller's side of a hosted game (see the module docstring).

    ``run`` answers every turn for ``player`` with the controller's action as a move's
    vector: a turn asked again gets the same move again, one for an older step an
    acknowledgement; a turn of a new episode (a new trial) resets the controller.
    """

    def __init__(
        self, info: wire.GameInfo, player: str, robot: str, controller: Controller
    ) -> None:
        self.trial = info.trial
        self.player = player
        self.robot = robot
        self.controller = controller
        self.width = len(info.features[player])
        self.last: tuple[int, int] = (0, -1)
        """(episode, step) of the last move sent."""
        self.vector: tuple[float, ...] = ()
        """The last move's vector."""
        self.steps = 0
        """Moves sent (turns answered with an action)."""
        self.gaps = 0
        """Turns that came after steps this robot missed."""
        self.refused = 0
        """Turns refused (undecodable, or readings of the wrong length)."""
        self.over = False
        """The host said the game is over."""

    def answer(self, query: zenoh.Query) -> None:
        """Answer one play query."""
        try:
            turn = read_turn(query, self.trial)
        except SwarmtreeError as error:
            self.refused += 1
            with query:
                query.reply_err(f"{self.robot}: {error}")
            return
        part = turn.players.get(self.player)
        if turn.over or part is None or part.end:
            self.over = self.over or turn.over
            reply_move(query, self.trial, self.robot, self.player, turn)
            return
        now = (turn.episode, turn.step)
        if now <= self.last:
            again = self.vector if now == self.last else ()
            reply_move(query, self.trial, self.robot, self.player, turn, vector=again)
            return
        if len(part.obs) != self.width or type(part.obs[0]) is not float:
            self.refused += 1
            with query:
                query.reply_err(f"{self.robot}: readings must be {self.width} numbers")
            return
        if turn.episode != self.last[0]:
            if self.last[0]:
                self.controller.reset()  # a new trial
        elif turn.step > self.last[1] + 1:
            self.gaps += 1
        wheels = self.controller.act(np.asarray(part.obs, dtype=np.float32)[None, :])[0]
        self.vector = tuple(float(w) for w in wheels)
        self.last = now
        self.steps += 1
        reply_move(query, self.trial, self.robot, self.player, turn, vector=self.vector)

    def run(
        self,
        inbox: queue.Queue[Item],
        stopped: Callable[[], bool],
        host_alive: Callable[[], bool],
        turn_timeout: float,
    ) -> str:
        """Answer turns until the game is over, a stop, or the host is gone (no turn for
        ``turn_timeout`` seconds and no host token); why it ended."""
        heard = time.monotonic()
        while not stopped():
            try:
                kind, query = inbox.get(timeout=0.25)
            except queue.Empty:
                if time.monotonic() - heard > turn_timeout:
                    if not host_alive():
                        return "the game host is gone"
                    heard = time.monotonic()
                continue
            heard = time.monotonic()
            if kind != "play":
                with query:
                    query.reply_err(f"{self.robot}: a controller robot answers turns only")
                continue
            self.answer(query)
            if self.over:
                return "the game is over"
        return "stopped"


__all__ = [
    "CONTROLLERS",
    "Driver",
    "GameTask",
    "controller_rng",
    "discrete",
    "insbot_controller",
    "make_driver",
    "read_turn",
    "reply_move",
]
