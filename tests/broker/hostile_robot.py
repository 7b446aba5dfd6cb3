"""A fake robot for tests: authenticated, well-behaved on the network, hostile in its tree.

``python -m tests.broker.hostile_robot --id h1 --trial T --connect tls/... --secure DIR
--attack ATTACK[,ATTACK...]`` opens a client session with the robot's identity (as
``broker/agent.py`` does), declares the robot's liveliness token, publishes status
heartbeats claiming a fast learner (the coordinator counts it as live and ready for
any round), answers the tree and gather queries on its own keys and acknowledges every
command (an adopt too, without adopting anything).

Its tree is a real learner's (``--learner``, trained ``--episodes`` on the task
of ``--seed``), then corrupted one way (``ATTACKS``): given several, the gather of
round r gets the r-th (the last one for every later round; a query outside rounds,
the first).  The reply is always a
*well-formed* message: the codec's envelope, checksum and msgpack layout, every
snapshot field present, arrays as the codec packs them.  Where the codec refuses
to encode the bad value (NaN, infinity), the bytes are built as the codec would
build them (``document``), unchecked.  ``none`` sends the honest learner through the
same path: the control that a crafted message is accepted when nothing is wrong.
Its gather replies carry its own signature (``--sign``: another identity's, or none).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import queue
import signal
import sys
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import msgpack
import numpy as np
import zenoh

from agents import codec
from agents.loop import Learner, run_episode
from agents.sarsa import Sarsa
from agents.utree.learner import UTree
from agents.utree.tree import Tree
from broker import keys, pki, wire
from broker.agent import RewardTap, parameters
from broker.session import open_client, undeclare
from swarmtree.errors import SwarmtreeError
from swarmtree.run.config import RunConfig, streams

ATTACKS = (
    "none",
    "nan",
    "inf",
    "huge-visits",
    "deep",
    "many-nodes",
    "feature-index",
    "action-count",
    "expertness",
    "extreme-q",
    "bomb",
)
"""How the tree is corrupted:

* ``none``: not at all (the control);
* ``nan``: a NaN among the tree's action values (raw bytes: the codec refuses NaN);
* ``inf``: an infinite reward sum in the snapshot's expertness (a raw msgpack float);
* ``huge-visits``: a visit count of 2**62 at the root;
* ``deep``: a valid chain of ``wire.MAX_TREE_DEPTH + 1`` levels;
* ``many-nodes``: a valid tree of ``wire.MAX_LEAVES + 1`` leaves with no samples, its
  arrays in the smallest dtypes the codec carries (45 MB), the message zlib-compressed;
* ``feature-index``: a split on feature ``n_features`` (one past the observation);
* ``action-count``: the snapshot names one action more than the learner has;
* ``expertness``: reward sums of 1e300 with a table (or leaf values) preferring the
  action ``USELESS`` by 1 over every other (a poisoning: valid, accepted);
* ``extreme-q``: honest reward sums with values of +-1e6 preferring ``USELESS``;
* ``bomb``: a msgpack bomb (issue 26 item 2): the state holds ``BOMB_BYTES`` of empty
  maps in lists of a thousand lists of a thousand, a byte each on the wire, about a
  hundred in memory.
"""

BOMB_BYTES = 6 << 20
"""The size of the ``bomb`` attack's state: 6 MiB of empty maps (issue 26 measured 6 MB
of them at +808 MB of the coordinator's memory)."""

USELESS = "Put"
"""The action the poisoned values prefer: putting down a ball the robot does not hold
moves nothing, so a robot that always takes it never scores."""

READY = "hostile robot {robot} of trial {trial}: attack {attack}"
"""The line printed once the robot has declared itself (its token, queryables)."""


class Unchecked:
    """A value ``document`` packs as it is: an array with NaN, an infinite float."""

    def __init__(self, value: Any) -> None:
        self.value = value


def _pack(value: Any) -> Any:
    """``value`` made msgpack-ready as ``agents.codec.pack_value(compact=True)`` makes it,
    but ``Unchecked`` values go in without any check."""
    if isinstance(value, Unchecked):
        raw = value.value
        if isinstance(raw, np.ndarray):
            data = np.ascontiguousarray(raw)
            return {"__array__": [data.dtype.str, list(data.shape), data.tobytes()]}
        return raw
    if isinstance(value, dict):
        return {str(k): _pack(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_pack(v) for v in value]
    return codec.pack_value(value, compact=True)


def document(
    doc: dict[str, Any], fmt: wire.Format = wire.SNAPSHOT, compression: str = "none"
) -> bytes:
    """The bytes ``agents.codec.encode`` would make of ``doc`` (compact arrays, zlib or
    no compression), with its ``Unchecked`` values packed unchecked."""
    payload: bytes = msgpack.packb(_pack(doc), use_bin_type=True)
    if compression == "zlib":
        payload = zlib.compress(payload, level=1)
    envelope = {
        "format": fmt.name,
        "version": fmt.version,
        "compression": compression,
        "sha256": hashlib.sha256(payload).hexdigest(),
        "payload": payload,
    }
    blob: bytes = msgpack.packb(envelope, use_bin_type=True)
    return blob


# ---------------------------------------------------------------- crafted trees


def _tree_state(learner: UTree, tree: Tree) -> dict[str, Any]:
    """``learner``'s state with ``tree`` in place of its own and an empty sample store
    of one block per leaf: a state ``agents.learners.restore`` accepts for any valid
    ``tree``."""
    state = learner.state(samples=False)
    n, leaves = tree.n_nodes, tree.leaves()
    store = state["store"]
    segments = store["fill"].shape[1]
    block_of = np.full(n, -1, dtype=np.int64)
    block_of[leaves] = np.arange(len(leaves))
    state.update(tree=tree.arrays(), block_of=block_of, vmax=np.zeros(n))
    state["store"] = {name: array[:0] for name, array in store.items()}
    state["store"].update(
        fill=np.zeros((len(leaves), segments), np.int64),
        added=np.zeros(len(leaves), np.int64),
        free=np.zeros(0, np.int64),
    )
    state["dirty"] = np.zeros(0, dtype=np.int64)
    return state


def chain(n_features: int, n_actions: int, depth: int) -> Tree:
    """A valid tree ``depth`` levels deep: every split on the last right child."""
    tree = Tree(n_features, n_actions, capacity=2 * depth + 1)
    leaf = 0
    for level in range(depth):
        leaf = tree.split(leaf, level % n_features, float(level))[1]
    return tree


def wide_state(learner: UTree, leaves: int) -> dict[str, Any]:
    """``learner``'s state holding a valid heap-shaped tree of ``leaves`` leaves (node i
    splits into 2i + 1 and 2i + 2) with no samples, every array in the smallest dtype
    the codec carries that holds its values (restoring would widen them)."""
    state = learner.state(samples=False)
    n, inner = 2 * leaves - 1, leaves - 1
    ids = np.arange(n, dtype=np.int32)
    feature = np.full(n, -1, np.int8)
    feature[:inner] = 0
    left, right = np.full(n, -1, np.int32), np.full(n, -1, np.int32)
    left[:inner], right[:inner] = 2 * ids[:inner] + 1, 2 * ids[:inner] + 2
    parent = np.where(ids > 0, (ids - 1) // 2, -1).astype(np.int32)
    a, segments = learner.n_actions, state["store"]["fill"].shape[1]
    state["tree"] = {
        "feature": feature,
        "threshold": np.zeros(n, np.int8),
        "left": left,
        "right": right,
        "parent": parent,
        "q": np.zeros((n, a), np.int8),
        "visits": np.zeros((n, a), np.int8),
        "history": np.zeros((n, 4), np.int8),
    }
    block_of = np.full(n, -1, np.int32)
    block_of[inner:] = np.arange(leaves, dtype=np.int32)
    state.update(block_of=block_of, vmax=np.zeros(n, np.int8), dirty=np.zeros(0, np.int64))
    state["store"] = {name: array[:0] for name, array in state["store"].items()}
    state["store"].update(
        fill=np.zeros((leaves, segments), np.int8),
        added=np.zeros(leaves, np.int8),
        free=np.zeros(0, np.int64),
    )
    return state


def poisoned(values: np.ndarray, action: int, magnitude: float) -> np.ndarray:
    """Values of ``values``' shape preferring ``action``: ``+magnitude`` for it,
    ``-magnitude`` for every other action."""
    out = np.full(values.shape, -magnitude)
    out[..., action] = magnitude
    return out


@dataclass
class Crafted:
    """What the robot serves: a learner state and the snapshot fields around it."""

    learner: str
    criterion: str | None
    state: dict[str, Any]
    feature_names: list[str]
    action_names: list[str]
    expertness: list[Any]
    compression: str = "none"
    """The message's compression: zlib for the many nodes (decoders accept it), so that
    the message is small and the receiver's work is its own."""


def craft(attack: str, learner: Learner, task: RewardTap) -> Crafted:
    """The state and fields of ``attack`` from a real, trained ``learner``."""
    state = learner.state()
    features, actions = list(task.feature_names), list(task.action_names)
    sums: list[Any] = [float(x) for x in task.sums]
    useless = actions.index(USELESS) if USELESS in actions else len(actions) - 1
    tree_ = learner if isinstance(learner, UTree) else None
    if tree_ is None and attack in ("huge-visits", "deep", "many-nodes", "feature-index", "nan"):
        raise SystemExit(f"attack {attack} needs --learner utree")
    if attack == "nan":
        q = state["tree"]["q"].copy()
        q[0, 0] = np.nan
        state["tree"]["q"] = Unchecked(q)
    elif attack == "inf":
        sums[1] = Unchecked(float("inf"))
    elif attack == "huge-visits":
        state["tree"]["visits"][0, 0] = 2**62
    elif attack == "deep" and tree_ is not None:
        state = _tree_state(tree_, chain(len(features), len(actions), wire.MAX_TREE_DEPTH + 1))
    elif attack == "many-nodes" and tree_ is not None:
        state = wide_state(tree_, wire.MAX_LEAVES + 1)
    elif attack == "feature-index" and tree_ is not None:
        tree = chain(len(features), len(actions), 1)
        state = _tree_state(tree_, tree)
        state["tree"]["feature"][0] = len(features)  # one past the last feature
    elif attack == "action-count":
        actions = [*actions, "Wait"]
    elif attack == "bomb":
        # Lists of a thousand lists of a thousand empty maps, no list longer than the
        # bounds allow: only counting what is built stops it.  One object packed many times.
        inner: list[Any] = [[{}] * 1000] * 1000
        state = {"kind": state["kind"], "bomb": [inner] * (BOMB_BYTES // 1_003_003)}
    elif attack in ("expertness", "extreme-q"):
        magnitude = 1.0 if attack == "expertness" else 1e6
        if attack == "expertness":
            sums = [1e300, 1e300, 1e300, 0.0]
        if isinstance(learner, Sarsa):
            state["values"] = poisoned(state["values"], useless, magnitude)
        else:
            state["tree"]["q"] = poisoned(state["tree"]["q"], useless, magnitude)
    return Crafted(
        learner=str(state["kind"]),
        criterion=wire.criterion_of(learner),
        state=state,
        feature_names=features,
        action_names=actions,
        expertness=sums,
        compression="zlib" if attack == "many-nodes" else "none",
    )


def payload(crafted: Crafted, robot: str, trial: str, round_: int, version: int) -> bytes:
    """The snapshot message of ``crafted`` for ``round_``."""
    doc = {
        "robot": robot,
        "trial": trial,
        "learner": crafted.learner,
        "criterion": crafted.criterion,
        "episode": version,
        "version": version,
        "round": round_,
        "sent": time.time(),
        "feature_names": crafted.feature_names,
        "action_names": crafted.action_names,
        "expertness": crafted.expertness,
        "run": {},
        "state": crafted.state,
    }
    return document(doc, compression=crafted.compression)


# ---------------------------------------------------------------- the process


class _Stop:
    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signum


EPISODES_PER_BEAT = 100_000
"""Episodes each heartbeat claims: the robot is always ready for the next round."""


def main(argv: list[str] | None = None) -> int:
    """Serve the crafted tree until SIGTERM or SIGINT."""
    parser = argparse.ArgumentParser(prog="python -m tests.broker.hostile_robot")
    parser.add_argument("--id", required=True)
    parser.add_argument("--trial", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--secure", type=Path, required=True)
    parser.add_argument("--attack", required=True, help=f"one or more of {', '.join(ATTACKS)}")
    parser.add_argument("--learner", choices=("utree", "sarsa"), default="utree")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--max-cycles", type=int, default=200)
    parser.add_argument("--heartbeat", type=float, default=0.3)
    parser.add_argument(
        "--sign",
        default="own",
        help="who signs the gather replies, per round as --attack: own (its identity), none,"
        " or ROLE:ID of the directory (broker:b1: a broker's key answering for a robot)",
    )
    args = parser.parse_args(argv)
    attacks = args.attack.split(",")
    if not set(attacks) <= set(ATTACKS):
        parser.error(f"--attack: valid: {', '.join(ATTACKS)}")
    stop = _Stop()
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, stop)

    config = RunConfig(learner=args.learner, seed=args.seed, max_cycles=args.max_cycles)
    seeds = streams(args.seed)
    task = RewardTap(config.make_task(seeds["task"]))
    learner = config.make_learner(task, np.random.default_rng(seeds["learner"]))
    for _ in range(args.episodes):
        run_episode(learner, task)
    crafted = {attack: craft(attack, learner, task) for attack in set(attacks)}
    rid, trial = args.id, args.trial

    identity = pki.load_identity(args.secure, role="robot", id=rid)
    signers: list[pki.Identity | None] = []
    for spec in args.sign.split(","):
        role, _, other = spec.partition(":")
        if spec == "none":
            signers.append(None)
        else:
            mine = spec == "own"
            other_identity = None if mine else pki.load_identity(args.secure, role=role, id=other)
            signers.append(other_identity or identity)
    session = open_client([args.connect], identity=identity)
    inbox: queue.Queue[tuple[str, zenoh.Query]] = queue.Queue(maxsize=64)

    def handler(kind: str) -> Any:
        def callback(query: zenoh.Query) -> None:
            try:
                inbox.put_nowait((kind, query))
            except queue.Full:
                with query:
                    query.reply_err(f"{rid}: busy")

        return callback

    with session:
        token = session.liveliness().declare_token(keys.robot_key(trial, rid))
        tree_q = session.declare_queryable(keys.tree_key(trial, rid), handler("tree"))
        gather_q = session.declare_queryable(keys.gather_key(trial, rid), handler("gather"))
        command_q = session.declare_queryable(keys.command_key(trial, rid), handler("command"))
        status_pub = session.declare_publisher(
            keys.status_key(trial, rid), encoding=wire.STATUS.encoding
        )
        print(READY.format(robot=rid, trial=trial, attack=args.attack), flush=True)
        seq, version, round_, state = 0, learner.episodes, 0, "learning"
        try:
            while stop.signal is None:
                seq += 1
                version += EPISODES_PER_BEAT
                status = wire.Status(
                    robot=rid,
                    trial=trial,
                    learner=args.learner,
                    criterion=wire.criterion_of(learner),
                    pid=os.getpid(),
                    episode=version,
                    steps=version,
                    leaves=learner.size,
                    round=round_,
                    state=state,
                    version=version,
                    seq=seq,
                    sent=time.time(),
                    progress_at=time.time(),
                    recent={"episodes": 100.0},
                )
                status_pub.put(wire.encode_status(status))
                deadline = time.monotonic() + args.heartbeat
                while (left := deadline - time.monotonic()) > 0 and stop.signal is None:
                    try:
                        kind, query = inbox.get(timeout=min(left, 0.1))
                    except queue.Empty:
                        continue
                    if kind in ("tree", "gather"):
                        params = parameters(query)
                        asked = int(params.get("round", "0") or 0) if kind == "gather" else 0
                        attack = attacks[min(max(asked, 1), len(attacks)) - 1]
                        data = payload(crafted[attack], rid, trial, asked, version)
                        with query:
                            key = (keys.gather_key if kind == "gather" else keys.tree_key)(
                                trial, rid
                            )
                            # Signed by its own key by default: it holds a robot's
                            # identity of the roster, as a compromised robot would, and
                            # its trees are refused for what they hold.
                            signer = signers[min(max(asked, 1), len(signers)) - 1]
                            query.reply(
                                key,
                                data,
                                encoding=wire.SNAPSHOT.encoding,
                                attachment=pki.sign(signer, data) if signer else None,
                            )
                        print(
                            json.dumps({"answered": asked, "attack": attack, "bytes": len(data)}),
                            flush=True,
                        )
                        if asked:
                            round_, state = max(round_, asked), "waiting"
                        continue
                    body = query.payload.to_bytes() if query.payload is not None else b""
                    try:
                        command = wire.decode_command(body, trial=trial)
                        ack = wire.Ack(rid, command.round, True, "", version, version)
                        round_, state = max(round_, command.round), "learning"
                        if command.kind == "stop":
                            stop.signal = signal.SIGTERM  # leave after the ack
                    except SwarmtreeError as error:
                        ack = wire.Ack(rid, 0, False, f"not a command: {error}"[:900], 0, 0)
                    with query:
                        query.reply(
                            keys.command_key(trial, rid),
                            wire.encode_ack(ack),
                            encoding=wire.ACK.encoding,
                        )
        finally:
            undeclare(status_pub, command_q, gather_q, tree_q, token)
    return 0


if __name__ == "__main__":
    sys.exit(main())
