"""A swarmtree wire client that needs only zenoh, msgpack and numpy (docs/wire.md).

Fetches one robot's tree from a running service, checks the envelope and its
checksum, rebuilds the arrays and prints the number of leaves and the root's
split.  It imports nothing of swarmtree: it is what a client in any language
does, written in Python.

    python docs/wire_client.py tcp/127.0.0.1:7447 <trial> <robot>

It checks the envelope only; swarmtree's own decoder (``broker.wire``) checks
every field and restores the learner.  Run ``decode_tree`` only on bytes from
a service you trust.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import zlib
from typing import Any

import msgpack
import numpy as np
import zenoh

FORMAT = "swarmtree.tree"
VERSION = 1
ENCODING = f"application/x-swarmtree+msgpack;{FORMAT}/{VERSION}"
DTYPES = {"<f8", "<i8", "<i4", "<i2", "|i1", "|b1"}
COMPACT = {"|i1", "<i2", "<i4"}  # integer dtypes a compact float64 array is stored as
MAX_MESSAGE = 256 * 2**20


def array(entry: list[Any]) -> np.ndarray:
    """An ``{"__array__": [dtype, shape, bytes(, "<f8")]}`` entry as a numpy array."""
    if len(entry) == 4:  # compact: small integers that decode as float64
        code, shape, data, target = entry
        if target != "<f8" or code not in COMPACT:
            raise ValueError(f"bad compact array entry ({code!r} as {target!r})")
    else:
        code, shape, data = entry
        target = code
    if code not in DTYPES or math.prod(shape) * np.dtype(code).itemsize != len(data):
        raise ValueError(f"bad array entry ({code!r}, shape {shape}, {len(data)} bytes)")
    return np.frombuffer(data, dtype=code).reshape(shape).astype(target)


def arrays(value: Any) -> Any:
    """``value`` with every array entry rebuilt (a snapshot nests a few levels only)."""
    if isinstance(value, dict):
        if set(value) == {"__array__"}:
            return array(value["__array__"])
        return {key: arrays(item) for key, item in value.items()}
    if isinstance(value, list):
        return [arrays(item) for item in value]
    return value


def decode_tree(data: bytes) -> dict[str, Any]:
    """The payload map of a ``swarmtree.tree`` message, its arrays rebuilt."""
    envelope = msgpack.unpackb(data, raw=False)
    if envelope.get("format") != FORMAT or envelope.get("version") != VERSION:
        raise ValueError(f"not a {FORMAT} v{VERSION} message")
    payload = envelope["payload"]
    if hashlib.sha256(payload).hexdigest() != envelope["sha256"]:
        raise ValueError("checksum mismatch: the message is damaged")
    if envelope["compression"] == "zlib":
        payload = zlib.decompress(payload)
    elif envelope["compression"] != "none":
        raise ValueError(f"unknown compression {envelope['compression']!r}")
    snapshot: dict[str, Any] = arrays(msgpack.unpackb(payload, raw=False))
    return snapshot


def describe(snapshot: dict[str, Any]) -> str:
    """One line per tree: its leaves and the root's split (a flat table: its states)."""
    state = snapshot["state"]
    head = f"robot {snapshot['robot']} ({snapshot['learner']}), episode {snapshot['episode']}"
    if state["kind"] == "sarsa":
        return f"{head}: a table of {len(state['keys'])} states"
    lines = [head]
    for tree in [m["tree"] for m in state["members"]] if "members" in state else [state["tree"]]:
        feature = tree["feature"]
        leaves = int(np.count_nonzero(feature < 0))
        if feature[0] < 0:
            lines.append(f"{leaves} leaves; the root is a leaf")
        else:
            name = snapshot["feature_names"][feature[0]]
            lines.append(f"{leaves} leaves; the root splits on {name} <= {tree['threshold'][0]:g}")
    return "\n".join(lines)


def main(endpoint: str, trial: str, robot: str, samples: bool = False) -> int:
    """Fetch ``robot``'s tree through the router at ``endpoint`` and print it; 1 if none came."""
    config = zenoh.Config.from_json5(
        json.dumps(
            {
                "mode": "client",
                "connect": {"endpoints": [endpoint]},
                "scouting": {"multicast": {"enabled": False}},
                "transport": {"link": {"rx": {"max_message_size": MAX_MESSAGE}}},
            }
        )
    )
    selector = f"swarmtree/{trial}/robots/{robot}/tree?samples={int(samples)}"
    with zenoh.open(config) as session:
        for reply in session.get(selector, timeout=10.0):
            if reply.ok is None:
                print(f"error: {reply.err.payload.to_string() if reply.err else '?'}")
                continue
            if str(reply.ok.encoding) != ENCODING:
                print(f"error: encoding {reply.ok.encoding}, not {ENCODING}")
                continue
            print(describe(decode_tree(reply.ok.payload.to_bytes())))
            return 0
    print(f"no tree from robot {robot} of trial {trial}")
    return 1


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("endpoint", help="the router, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("trial")
    parser.add_argument("robot")
    parser.add_argument("--samples", action="store_true", help="fetch the stored samples too")
    args = parser.parse_args()
    raise SystemExit(main(args.endpoint, args.trial, args.robot, args.samples))
