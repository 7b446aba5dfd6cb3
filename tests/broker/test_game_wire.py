"""The hosted game's messages: turns, moves and the game description round trip, and
every field is checked on the way in."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from agents import codec
from broker import keys, wire
from swarmtree.errors import WireError


def turn(**changes: Any) -> wire.Turn:
    fields: dict[str, Any] = {
        "trial": "t1",
        "episode": 3,
        "step": 17,
        "over": False,
        "goal": "",
        "players": {
            "blue_0": wire.PlayerTurn(obs=(1, 2, 3, 4, 0), reward=-0.01, end=""),
            "blue_1": wire.PlayerTurn(obs=(5, 2, 3, 4, 2), reward=1.0, end="terminated"),
        },
    }
    fields.update(changes)
    return wire.Turn(**fields)


def move(**changes: Any) -> wire.Move:
    fields: dict[str, Any] = {
        "robot": "r0",
        "player": "blue_0",
        "episode": 3,
        "step": 17,
        "action": 6,
        "hold": False,
    }
    fields.update(changes)
    return wire.Move(**fields)


def test_turns_moves_and_games_round_trip() -> None:
    t = turn()
    data = wire.encode_turn(t)
    assert len(data) < 400
    assert wire.decode_turn(data, trial="t1") == t
    m = move()
    assert wire.decode_move(wire.encode_move(m), robot="r0") == m
    info = wire.GameInfo(
        trial="t1",
        env="swarmtree/football-v1",
        players=("blue_0", "red_0"),
        teams={"blue_0": "blue", "red_0": "red"},
        features={"blue_0": ("x", "y"), "red_0": ("x", "y")},
        actions=("Left", "Right"),
        settings={"team_size": [1, 1]},
    )
    assert wire.decode_game(wire.encode_game(info), trial="t1") == info


def test_the_sender_must_be_the_one_asked() -> None:
    with pytest.raises(WireError, match="move of robot 'r0' came where robot 'r9'"):
        wire.decode_move(wire.encode_move(move()), robot="r9")
    with pytest.raises(WireError, match="turn of trial 't1' came where trial 'x'"):
        wire.decode_turn(wire.encode_turn(turn()), trial="x")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"action": 1024}, "action must be an integer in -1..1,023"),
        ({"action": -2}, "action must be an integer in -1"),
        ({"hold": 1}, "hold must be true or false"),
        ({"player": "blue/0"}, "player 'blue/0' is not valid"),
        ({"step": -1}, "step must be an integer"),
    ],
)
def test_bad_moves_are_refused(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(WireError, match=message):
        move(**changes)
    doc = {name: getattr(move(), name) for name in wire.MOVE_FIELDS} | changes
    with pytest.raises(WireError, match=message):
        wire.decode_move(codec.encode(doc, format="swarmtree.move", version=1))


def turn_doc(**changes: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "trial": "t1",
        "episode": 1,
        "step": 0,
        "over": False,
        "goal": "",
        "players": ["blue_0", "blue_1"],
        "obs": np.array([[1, 2, 3], [4, 5, 6]], dtype=np.int64),
        "reward": np.array([0.0, -0.01]),
        "end": ["", ""],
    }
    doc.update(changes)
    return doc


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"obs": np.zeros((2, 0), dtype=np.int64)}, "obs must be an int64 array of one row"),
        ({"obs": np.zeros((1, 3), dtype=np.int64)}, "obs must be an int64 array of one row"),
        ({"obs": np.zeros((2, 3))}, "obs must be an int64 array"),
        ({"obs": [[1, 2, 3], [4, 5, 6]]}, "obs must be an int64 array"),
        ({"reward": np.array([0.0])}, "reward must be a float64 array of one value per"),
        ({"reward": np.array([0, 1], dtype=np.int64)}, "reward must be a float64 array"),
        ({"end": ["", "won"]}, "end 'won' is not one of"),
        ({"end": [""]}, "end must be a list of one entry per player"),
        ({"players": ["blue_0", "blue_0"]}, "players must be distinct"),
        ({"players": ["blue/0", "blue_1"]}, "player 'blue/0' is not valid"),
        ({"episode": -1}, "episode must be an integer"),
    ],
)
def test_bad_turns_are_refused(changes: dict[str, Any], message: str) -> None:
    assert wire.decode_turn(codec.encode(turn_doc(), format="swarmtree.turn", version=1))
    with pytest.raises(WireError, match=message):
        wire.decode_turn(codec.encode(turn_doc(**changes), format="swarmtree.turn", version=1))


def test_a_turn_lacking_a_field_is_refused() -> None:
    doc = turn_doc()
    del doc["end"]
    with pytest.raises(WireError, match="a turn lacks end"):
        wire.decode_turn(codec.encode(doc, format="swarmtree.turn", version=1))


def test_a_move_is_not_a_turn() -> None:
    with pytest.raises(WireError):
        wire.decode_turn(wire.encode_move(move()))


def test_game_keys() -> None:
    assert keys.play_key("t1", "r0") == "swarmtree/t1/robots/r0/play"
    assert keys.parse_key("swarmtree/t1/robots/r0/play") == keys.KeyParts("t1", "r0", "play")
    assert keys.parse_key("swarmtree/t1/game/info") == keys.KeyParts("t1", None, "game_info")
    assert keys.parse_key("swarmtree/t1/game") == keys.KeyParts("t1", None, "game")
