"""A hosted game's messages: the host's turns, the players' moves, the game's description.

``Turn`` (game host -> players: one step's observations and rewards, a
``PlayerTurn`` per learning player), ``Move`` (player -> game host: its action
for that step, an index or a vector) and ``GameInfo`` (game host -> anyone:
the players, their features, the actions), each with its encoder and its
decoder, which checks every field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from broker.wire.envelope import (
    GAME,
    MAX_ACTIONS,
    MAX_FEATURES,
    MAX_INT,
    MAX_NAME,
    MAX_PLAYERS,
    MAX_SMALL_MESSAGE,
    MAX_VALUE,
    MAX_VECTOR,
    MOVE,
    TURN,
    _bool,
    _fields,
    _float,
    _int,
    _name,
    _names,
    _plain,
    _show,
    _text,
)
from broker.wire.learners import _document, _encode
from swarmtree.errors import WireError

ENDS = ("", "terminated", "truncated")
"""How a player's turn ends its episode: not at all, by the game's end, by its limit."""


@dataclass(frozen=True)
class PlayerTurn:
    """One player's part of a turn: what its last action led to."""

    obs: tuple[int, ...] | tuple[float, ...]
    """Its observation now: integers (football's features) or finite numbers within
    ``MAX_VALUE`` (the society's sensor readings), all of one kind."""
    reward: float
    """Its reward since its last move was applied (0 on an episode's first turn)."""
    end: str
    """``""`` (the episode goes on: reply with a move), ``"terminated"`` or ``"truncated"``
    (the episode is over; the reply is only an acknowledgement)."""

    def __post_init__(self) -> None:
        obs = self.obs
        if not isinstance(obs, list | tuple) or not 1 <= len(obs) <= MAX_FEATURES:
            raise WireError(f"an observation must be a list of 1 to {MAX_FEATURES} values")
        if type(obs[0]) is float:
            for value in obs:
                if type(value) is not float or not abs(value) <= MAX_VALUE:
                    raise WireError(
                        "an observation holds integers or finite numbers within "
                        f"{MAX_VALUE:g}, all of one kind, not {_show(value)}"
                    )
        else:
            for value in obs:
                if type(value) is not int or not -MAX_INT <= value <= MAX_INT:
                    raise WireError(
                        f"an observation holds integers or finite numbers, all of one kind, "
                        f"not {_show(value)}"
                    )
        object.__setattr__(self, "obs", tuple(obs))
        _float(self.reward, "reward", -math.inf)
        _text(self.end, "end", 16, ENDS)


TURN_FIELDS = ("trial", "episode", "step", "over", "goal", "players", "obs", "reward", "end")
"""The fields of a turn's payload map."""
READINGS_FIELDS = tuple("readings" if name == "obs" else name for name in TURN_FIELDS)
"""The fields of a turn whose observations are numbers: ``readings`` (float64) in
place of ``obs`` (int64), so that a decoder of integer turns refuses it by name."""


@dataclass(frozen=True)
class Turn:
    """The game host's query of one step: every learning player's observation."""

    trial: str
    """The trial (the game) it belongs to."""
    episode: int
    """The host's episode, from 1."""
    step: int
    """The step within the episode, from 0 (the first observation)."""
    over: bool
    """The host has played its last episode: there will be no further turn."""
    goal: str
    """For whom the step's goal counted (a team's name), ``""`` for none."""
    players: dict[str, PlayerTurn]
    """The learning players' turns by player name."""

    def __post_init__(self) -> None:
        _name(self.trial, "trial name")
        _int(self.episode, "episode")
        _int(self.step, "step")
        _bool(self.over, "over")
        if self.goal:
            _name(self.goal, "goal")
        if not isinstance(self.players, dict) or len(self.players) > MAX_PLAYERS:
            raise WireError(f"players must be a map of at most {MAX_PLAYERS} players")
        for name in self.players:
            _name(name, "player")


def encode_turn(turn: Turn, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``turn``: the players' observations as one int64 array (a row per
    player, so every player's observation must have the same length), their rewards as
    one float64 array; ten times fewer values to check on decoding than nested lists.
    Observations of numbers (``float``) travel as one float64 array, ``readings``, in
    place of ``obs``."""
    parts = list(turn.players.values())
    lengths = {len(p.obs) for p in parts}
    if len(lengths) > 1:
        raise WireError(f"a turn's observations must have one length, not {sorted(lengths)}")
    width = lengths.pop() if lengths else 0
    kinds = {type(p.obs[0]) for p in parts}
    if len(kinds) > 1:
        raise WireError("a turn's observations must all be integers or all be numbers")
    readings = kinds == {float}
    doc = {
        "trial": turn.trial,
        "episode": turn.episode,
        "step": turn.step,
        "over": turn.over,
        "goal": turn.goal,
        "players": list(turn.players),
        "readings" if readings else "obs": np.array(
            [p.obs for p in parts], dtype=np.float64 if readings else np.int64
        ).reshape(len(parts), width),
        "reward": np.array([p.reward for p in parts], dtype=np.float64),
        "end": [p.end for p in parts],
    }
    return _encode(doc, TURN, max_bytes)


def decode_turn(
    data: bytes, *, trial: str | None = None, max_bytes: int = MAX_SMALL_MESSAGE
) -> Turn:
    """The turn in ``data``, every field checked; ``trial``: whose it must be."""
    doc = _document(data, TURN, max_bytes)
    field_ = "readings" if "readings" in doc else "obs"
    _fields(doc, READINGS_FIELDS if field_ == "readings" else TURN_FIELDS, "a turn")
    names, obs, reward, end = doc["players"], doc[field_], doc["reward"], doc["end"]
    if not isinstance(names, list) or len(names) > MAX_PLAYERS:
        raise WireError(f"players must be a list of at most {MAX_PLAYERS} names")
    n = len(names)
    dtype = np.float64 if field_ == "readings" else np.int64
    if (
        not isinstance(obs, np.ndarray)
        or obs.dtype != dtype
        or obs.ndim != 2
        or obs.shape[0] != n
        or not (obs.shape[1] >= 1 or n == 0)
        or obs.shape[1] > MAX_FEATURES
    ):
        raise WireError(
            f"{field_} must be an {np.dtype(dtype).name} array of one row of 1 to "
            f"{MAX_FEATURES} values per player"
        )
    if field_ == "readings" and not bool(np.all(np.abs(obs) <= MAX_VALUE)):
        raise WireError(f"readings must be finite numbers within {MAX_VALUE:g}")
    if not isinstance(reward, np.ndarray) or reward.dtype != np.float64 or reward.shape != (n,):
        raise WireError("reward must be a float64 array of one value per player")
    if not isinstance(end, list) or len(end) != n:
        raise WireError("end must be a list of one entry per player")
    if len(set(names)) != n:
        raise WireError("players must be distinct")
    rows = obs.tolist()
    players = {
        name: PlayerTurn(obs=tuple(row), reward=float(r), end=e)
        for name, row, r, e in zip(names, rows, reward.tolist(), end, strict=True)
    }
    turn = Turn(
        **{k: doc[k] for k in ("trial", "episode", "step", "over", "goal")}, players=players
    )
    if trial is not None and turn.trial != trial:
        raise WireError(f"turn of trial {turn.trial!r} came where trial {trial!r} was asked")
    return turn


MOVE_FIELDS = ("robot", "player", "episode", "step", "action", "hold")
"""The fields of a move's payload map (and ``vector``, when the move has one)."""


@dataclass(frozen=True)
class Move:
    """A playing robot's reply to a turn."""

    robot: str
    """The robot's id."""
    player: str
    """The player it plays."""
    episode: int
    """The turn's episode."""
    step: int
    """The turn's step."""
    action: int
    """Its action, or -1 for none (an acknowledgement of a last turn, or a hold, or a
    move whose action is its ``vector``)."""
    hold: bool
    """The robot is in a round (waiting for its result): hold the game for it."""
    vector: tuple[float, ...] = ()
    """A continuous action (the society's left and right wheel speeds in mm/s): 1 to
    ``MAX_VECTOR`` finite numbers within ``MAX_VALUE``, with ``action`` -1 and no hold;
    ``()`` for none (the field is then absent on the wire: a move without a vector has
    the bytes it had before vectors existed).  Its length and range are the game's to
    check (``GameInfo.settings``)."""

    def __post_init__(self) -> None:
        _name(self.robot, "robot id")
        _name(self.player, "player")
        _int(self.episode, "episode")
        _int(self.step, "step")
        _int(self.action, "action", -1, MAX_ACTIONS - 1)
        _bool(self.hold, "hold")
        vector = self.vector
        if not isinstance(vector, list | tuple) or len(vector) > MAX_VECTOR:
            raise WireError(f"vector must be a list of at most {MAX_VECTOR} numbers")
        for value in vector:
            if type(value) not in (int, float) or not abs(value) <= MAX_VALUE:
                raise WireError(
                    f"vector must hold finite numbers within {MAX_VALUE:g}, not {_show(value)}"
                )
        if vector and (self.action != -1 or self.hold):
            raise WireError("a move with a vector has action -1 and no hold")
        object.__setattr__(self, "vector", tuple(float(v) for v in vector))


def encode_move(move: Move, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``move`` (its vector, if any, as a float64 array)."""
    doc: dict[str, Any] = {name: getattr(move, name) for name in MOVE_FIELDS}
    if move.vector:
        doc["vector"] = np.array(move.vector, dtype=np.float64)
    return _encode(doc, MOVE, max_bytes)


def decode_move(
    data: bytes, *, robot: str | None = None, max_bytes: int = MAX_SMALL_MESSAGE
) -> Move:
    """The move in ``data``, every field checked; ``robot``: who must have sent it."""
    doc = _document(data, MOVE, max_bytes)
    _fields(doc, (*MOVE_FIELDS, "vector") if "vector" in doc else MOVE_FIELDS, "a move")
    vector = doc.pop("vector", None)
    if vector is not None:
        if (
            not isinstance(vector, np.ndarray)
            or vector.dtype != np.float64
            or vector.ndim != 1
            or not 1 <= vector.size <= MAX_VECTOR
        ):
            raise WireError(f"vector must be a float64 array of 1 to {MAX_VECTOR} numbers")
        doc["vector"] = tuple(vector.tolist())
    move = Move(**doc)
    if robot is not None and move.robot != robot:
        raise WireError(f"move of robot {move.robot!r} came where robot {robot!r} was asked")
    return move


GAME_FIELDS = ("trial", "env", "players", "teams", "features", "actions", "settings")
"""The fields of a game description's payload map."""


@dataclass(frozen=True)
class GameInfo:
    """What a game host hosts: the learning players, their features, the actions."""

    trial: str
    """The trial (the game)."""
    env: str
    """The environment's id (``swarmtree/football-v1``)."""
    players: tuple[str, ...]
    """The learning players, in the env's order."""
    teams: dict[str, str]
    """Each learning player's team."""
    features: dict[str, tuple[str, ...]]
    """Each learning player's observation feature names."""
    actions: tuple[str, ...]
    """The action names (the same for every player)."""
    settings: dict[str, Any]
    """The env's arguments, as plain values (for the record)."""

    def __post_init__(self) -> None:
        _name(self.trial, "trial name")
        _text(self.env, "env", MAX_NAME)
        players = _names(self.players, "players", MAX_PLAYERS)
        for name in players:
            _name(name, "player")
        object.__setattr__(self, "players", players)
        for what, mapping in (("teams", self.teams), ("features", self.features)):
            if not isinstance(mapping, dict) or set(mapping) != set(players):
                raise WireError(f"{what} must map every player")
        for team in self.teams.values():
            _name(team, "team")
        object.__setattr__(
            self,
            "features",
            {p: _names(f, f"features of {p}", MAX_FEATURES) for p, f in self.features.items()},
        )
        object.__setattr__(self, "actions", _names(self.actions, "actions", MAX_ACTIONS))
        _plain(self.settings, "settings")


def encode_game(info: GameInfo, *, max_bytes: int = MAX_SMALL_MESSAGE) -> bytes:
    """The bytes of ``info``."""
    doc = {name: getattr(info, name) for name in GAME_FIELDS}
    doc["players"] = list(info.players)
    doc["actions"] = list(info.actions)
    doc["features"] = {p: list(f) for p, f in info.features.items()}
    return _encode(doc, GAME, max_bytes)


def decode_game(
    data: bytes, *, trial: str | None = None, max_bytes: int = MAX_SMALL_MESSAGE
) -> GameInfo:
    """The game description in ``data``, every field checked."""
    doc = _document(data, GAME, max_bytes)
    _fields(doc, GAME_FIELDS, "a game description")
    info = GameInfo(**doc)
    if trial is not None and info.trial != trial:
        raise WireError(f"game of trial {info.trial!r} came where trial {trial!r} was asked")
    return info
