"""The hosted game's messages: turns, moves and the game description round trip, and
every field is checked on the way in."""

from __future__ import annotations

import hashlib
import math
from typing import Any

import msgpack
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


# ---------------------------------------------------------------- numbers: the society's forms


def readings_turn(**changes: Any) -> wire.Turn:
    fields: dict[str, Any] = {
        "trial": "t1",
        "episode": 1,
        "step": 40,
        "over": False,
        "goal": "",
        "players": {
            "robot_0": wire.PlayerTurn(obs=(0.0, 0.25, 1.0, -1.0), reward=0.0, end=""),
            "robot_1": wire.PlayerTurn(obs=(3.0e-4, 0.1, 1.0, 2.0), reward=0.0, end=""),
        },
    }
    fields.update(changes)
    return wire.Turn(**fields)


def test_a_turn_of_numbers_and_a_move_with_a_vector_round_trip_exactly() -> None:
    readings = np.array([0.1, 1 / 3, 3.9246888e-04, -1.0], dtype=np.float32)
    t = readings_turn(
        players={"robot_0": wire.PlayerTurn(obs=tuple(readings.tolist()), reward=0.0, end="")}
    )
    back = wire.decode_turn(wire.encode_turn(t), trial="t1")
    assert back == t
    # the float32 readings come back bit for bit
    got = np.array(back.players["robot_0"].obs, dtype=np.float32)
    assert got.tobytes() == readings.tobytes()
    wheels = np.array([17.6, -39.99], dtype=np.float32)
    m = move(player="robot_0", action=-1, vector=tuple(float(w) for w in wheels))
    decoded = wire.decode_move(wire.encode_move(m), robot="r0")
    assert decoded == m
    assert np.array(decoded.vector, dtype=np.float32).tobytes() == wheels.tobytes()
    assert readings_turn() == wire.decode_turn(wire.encode_turn(readings_turn()))


def test_integer_turns_and_moves_without_a_vector_have_the_bytes_they_had() -> None:
    doc = {name: getattr(move(), name) for name in wire.MOVE_FIELDS}
    assert wire.encode_move(move()) == codec.encode(
        doc, format="swarmtree.move", version=1, compression="none", compact=True
    )
    t = turn()
    parts = list(t.players.values())
    doc = {
        "trial": t.trial,
        "episode": t.episode,
        "step": t.step,
        "over": t.over,
        "goal": t.goal,
        "players": list(t.players),
        "obs": np.array([p.obs for p in parts], dtype=np.int64),
        "reward": np.array([p.reward for p in parts]),
        "end": [p.end for p in parts],
    }
    assert wire.encode_turn(t) == codec.encode(
        doc, format="swarmtree.turn", version=1, compression="none", compact=True
    )
    assert wire.decode_move(wire.encode_move(move())).vector == ()


def raw(doc: dict[str, Any], fmt: str) -> bytes:
    """A v1 document of ``doc`` built by hand, as a sender other than ``agents.codec``
    could build it (the codec refuses to encode NaN): arrays as ``__array__`` entries."""

    def entry(value: Any) -> Any:
        if isinstance(value, np.ndarray):
            return {"__array__": [value.dtype.str, list(value.shape), value.tobytes()]}
        return value

    payload = msgpack.packb({k: entry(v) for k, v in doc.items()}, use_bin_type=True)
    envelope = {
        "format": fmt,
        "version": 1,
        "compression": "none",
        "sha256": hashlib.sha256(payload).hexdigest(),
        "payload": payload,
    }
    data: bytes = msgpack.packb(envelope, use_bin_type=True)
    return data


def readings_doc(**changes: Any) -> dict[str, Any]:
    doc = turn_doc()
    del doc["obs"]
    doc["readings"] = np.array([[0.5, 1.0, -1.0], [0.0, 0.25, 2.0]])
    doc.update(changes)
    return doc


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"readings": np.array([[0.5, np.nan, 1], [0, 0, 0]])}, "NaN or infinite"),
        ({"readings": np.array([[0.5, np.inf, 1], [0, 0, 0]])}, "NaN or infinite"),
        ({"readings": np.array([[2e9, 0, 1], [0, 0, 0]])}, "readings must be finite numbers"),
        ({"readings": np.zeros((2, 3), dtype=np.int64)}, "readings must be an float64 array"),
        ({"readings": np.zeros((1, 3))}, "readings must be an float64 array of one row"),
        ({"readings": np.zeros((2, 0))}, "readings must be an float64 array of one row"),
        ({"readings": [[0.5, 1.0, -1.0], [0.0, 0.25, 2.0]]}, "readings must be an float64"),
        ({"obs": np.zeros((2, 3), dtype=np.int64)}, "a turn has unknown fields"),
    ],
)
def test_bad_turns_of_numbers_are_refused(changes: dict[str, Any], message: str) -> None:
    assert wire.decode_turn(raw(readings_doc(), "swarmtree.turn"))
    with pytest.raises(WireError, match=message):
        wire.decode_turn(raw(readings_doc(**changes), "swarmtree.turn"))


@pytest.mark.parametrize(
    ("obs", "message"),
    [
        ((0.5, 1), "integers or finite numbers within 1e\\+09, all of one kind"),
        ((1, 0.5), "integers or finite numbers, all of one kind, not 0.5"),
        ((0.5, math.nan), "finite numbers"),
        ((0.5, -math.inf), "finite numbers"),
        ((True, 1), "integers or finite numbers"),
        ((np.float32(0.5),), "integers or finite numbers"),
    ],
)
def test_an_observation_holds_integers_or_finite_numbers_of_one_kind(
    obs: tuple[Any, ...], message: str
) -> None:
    with pytest.raises(WireError, match=message):
        wire.PlayerTurn(obs=obs, reward=0.0, end="")


def test_a_turn_may_not_mix_integer_and_number_observations() -> None:
    players = {
        "blue_0": wire.PlayerTurn(obs=(1, 2), reward=0.0, end=""),
        "robot_0": wire.PlayerTurn(obs=(1.0, 2.0), reward=0.0, end=""),
    }
    with pytest.raises(WireError, match="all be integers or all be numbers"):
        wire.encode_turn(turn(players=players))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"vector": (1.0, math.nan)}, "vector must hold finite numbers"),
        ({"vector": (math.inf, 0.0)}, "vector must hold finite numbers"),
        ({"vector": (2e9, 0.0)}, "vector must hold finite numbers within"),
        ({"vector": ("1", 0.0)}, "vector must hold finite numbers"),
        ({"vector": (0.0,) * 65}, "vector must be a list of at most 64 numbers"),
        ({"vector": (1.0, 2.0), "action": 3}, "a move with a vector has action -1 and no hold"),
        ({"vector": (1.0, 2.0), "hold": True}, "a move with a vector has action -1 and no hold"),
    ],
)
def test_bad_vectors_are_refused(changes: dict[str, Any], message: str) -> None:
    fields = {"action": -1} | changes
    with pytest.raises(WireError, match=message):
        move(**fields)


@pytest.mark.parametrize(
    ("vector", "message"),
    [
        (np.array([1.0, np.nan]), "NaN or infinite"),
        (np.array([1.0, 3e9]), "vector must hold finite numbers within"),
        (np.array([], dtype=np.float64), "vector must be a float64 array of 1 to 64 numbers"),
        (np.zeros(65), "vector must be a float64 array of 1 to 64 numbers"),
        (np.zeros((1, 2)), "vector must be a float64 array"),
        (np.array([1, 2], dtype=np.int64), "vector must be a float64 array"),
        ([1.0, 2.0], "vector must be a float64 array"),
    ],
)
def test_bad_vectors_on_the_wire_are_refused(vector: Any, message: str) -> None:
    doc = {name: getattr(move(), name) for name in wire.MOVE_FIELDS} | {"action": -1}
    good = raw(doc | {"vector": np.array([17.6, -3.0])}, "swarmtree.move")
    assert wire.decode_move(good).vector == (17.6, -3.0)
    with pytest.raises(WireError, match=message):
        wire.decode_move(raw(doc | {"vector": vector}, "swarmtree.move"))
