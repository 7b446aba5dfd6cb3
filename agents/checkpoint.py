"""Checkpoints: a learner's whole state as one versioned, checksummed msgpack blob.

A checkpoint is an *envelope*

    {"format": "swarmtree.checkpoint", "version": 1, "compression": "zlib",
     "sha256": <hex of the payload bytes>, "payload": <bytes>}

whose payload is zlib-compressed msgpack (sample stores of small integer
features shrink about tenfold): a tree of maps (string keys), lists, strings,
booleans, finite numbers, and numpy arrays packed as raw little-endian bytes
``{"__array__": [dtype, shape, bytes]}`` (about a hundred times faster than
lists, and no pickle anywhere).  ``decode`` checks the envelope, the checksum
and every value it accepts: an unknown dtype, a shape that does not match the
bytes, NaN, a msgpack extension type or a timestamp, a nesting deeper than
``MAX_DEPTH``: each is a ``CheckpointError`` naming what was wrong, never a
silent fresh start.

Random generators are stored through ``rng_state``/``rng_from_state`` (their
128-bit integers as decimal strings: msgpack integers stop at 64 bits).
"""

from __future__ import annotations

import hashlib
import math
import zlib
from typing import Any

import msgpack
import numpy as np
from numpy.typing import NDArray

FORMAT = "swarmtree.checkpoint"
VERSION = 1
MAX_DEPTH = 32
MAX_PAYLOAD = 8 << 30  # refuse to inflate a payload past 8 GiB
DTYPES = ("<f8", "<i8", "<i4", "<i2", "|i1", "|b1")


class CheckpointError(ValueError):
    """A checkpoint that is damaged, foreign, of another version, or invalid."""


# ---------------------------------------------------------------- values


def _pack_value(value: Any, depth: int = 0) -> Any:
    if depth > MAX_DEPTH:
        raise CheckpointError(f"state nests deeper than {MAX_DEPTH} levels")
    if isinstance(value, np.ndarray):
        dtype = value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype
        code = np.dtype(dtype).str
        if code not in DTYPES:
            raise CheckpointError(
                f"array dtype {code} cannot be stored; valid: {', '.join(DTYPES)}"
            )
        data = value.astype(code, order="C", copy=False)  # ascontiguousarray makes 0-d 1-d
        return {"__array__": [code, list(data.shape), data.tobytes()]}
    if isinstance(value, dict):
        return {str(k): _pack_value(v, depth + 1) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_pack_value(v, depth + 1) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise CheckpointError(f"non-finite number {value} in state")
    return value


def _unpack_array(spec: Any) -> NDArray[Any]:
    if not (isinstance(spec, list) and len(spec) == 3):
        raise CheckpointError("an array entry must be [dtype, shape, bytes]")
    code, shape, data = spec
    if code not in DTYPES:
        raise CheckpointError(f"array dtype {code!r} is not one of {', '.join(DTYPES)}")
    if not (isinstance(shape, list) and all(type(n) is int and n >= 0 for n in shape)):
        raise CheckpointError(f"array shape {shape!r} must be a list of non-negative integers")
    if not isinstance(data, bytes):
        raise CheckpointError("array data must be bytes")
    count = math.prod(shape)
    if count * np.dtype(code).itemsize != len(data):
        raise CheckpointError(
            f"array of shape {shape} and dtype {code} cannot hold {len(data)} bytes"
        )
    array = np.frombuffer(data, dtype=code).reshape(shape).copy()
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise CheckpointError("array holds NaN or infinite values")
    return array


def _unpack_value(value: Any, depth: int = 0) -> Any:
    if depth > MAX_DEPTH:
        raise CheckpointError(f"state nests deeper than {MAX_DEPTH} levels")
    if isinstance(value, dict):
        if set(value) == {"__array__"}:
            return _unpack_array(value["__array__"])
        return {k: _unpack_value(v, depth + 1) for k, v in value.items()}
    if isinstance(value, list):
        return [_unpack_value(v, depth + 1) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        raise CheckpointError(f"non-finite number {value} in checkpoint")
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise CheckpointError(f"unexpected value of type {type(value).__name__} in checkpoint")


def _refuse_ext(code: int, data: bytes) -> Any:
    raise CheckpointError(f"msgpack extension type {code} is not part of the format")


def _loads(data: bytes) -> Any:
    try:
        return msgpack.unpackb(
            data,
            raw=False,
            strict_map_key=True,
            ext_hook=_refuse_ext,
            timestamp=0,
        )
    except CheckpointError:
        raise
    except (
        ValueError,
        TypeError,
        msgpack.ExtraData,
        msgpack.FormatError,
        msgpack.StackError,
        RecursionError,
    ) as error:
        raise CheckpointError(f"not a valid msgpack document ({error})") from None


# ---------------------------------------------------------------- envelope


def encode(state: dict[str, Any]) -> bytes:
    """Pack ``state`` (maps, lists, scalars, numpy arrays) into checkpoint bytes."""
    payload = zlib.compress(msgpack.packb(_pack_value(state), use_bin_type=True), level=1)
    envelope = {
        "format": FORMAT,
        "version": VERSION,
        "compression": "zlib",
        "sha256": hashlib.sha256(payload).hexdigest(),
        "payload": payload,
    }
    blob: bytes = msgpack.packb(envelope, use_bin_type=True)
    return blob


def decode(data: bytes) -> dict[str, Any]:
    """Unpack checkpoint bytes; ``CheckpointError`` for anything not a valid checkpoint."""
    envelope = _loads(data)
    if not isinstance(envelope, dict) or envelope.get("format") != FORMAT:
        raise CheckpointError(f"not a swarmtree checkpoint (expected format {FORMAT!r})")
    if envelope.get("version") != VERSION:
        raise CheckpointError(
            f"checkpoint version {envelope.get('version')!r} is not supported (this is {VERSION})"
        )
    payload = envelope.get("payload")
    if not isinstance(payload, bytes):
        raise CheckpointError("checkpoint payload is missing")
    if hashlib.sha256(payload).hexdigest() != envelope.get("sha256"):
        raise CheckpointError("checkpoint is damaged: its checksum does not match its contents")
    if envelope.get("compression") != "zlib":
        raise CheckpointError(f"unknown compression {envelope.get('compression')!r}")
    try:
        inflater = zlib.decompressobj()
        raw = inflater.decompress(payload, MAX_PAYLOAD)
        if inflater.unconsumed_tail:
            raise CheckpointError("checkpoint payload inflates past the size limit")
    except zlib.error as error:
        raise CheckpointError(f"checkpoint payload does not inflate ({error})") from None
    state = _unpack_value(_loads(raw))
    if not isinstance(state, dict):
        raise CheckpointError("checkpoint payload must be a map")
    return state


# ---------------------------------------------------------------- generators


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """A generator's state with its big integers as strings."""
    state = rng.bit_generator.state
    if state.get("bit_generator") != "PCG64":
        raise CheckpointError(f"only PCG64 generators are stored, not {state.get('bit_generator')}")
    inner = state["state"]
    return {
        "bit_generator": "PCG64",
        "state": str(inner["state"]),
        "inc": str(inner["inc"]),
        "has_uint32": int(state["has_uint32"]),
        "uinteger": int(state["uinteger"]),
    }


def rng_from_state(saved: Any) -> np.random.Generator:
    """Rebuild a generator from ``rng_state`` output."""
    try:
        state = {
            "bit_generator": "PCG64",
            "state": {"state": int(saved["state"]), "inc": int(saved["inc"])},
            "has_uint32": int(saved["has_uint32"]),
            "uinteger": int(saved["uinteger"]),
        }
        if saved["bit_generator"] != "PCG64":
            raise ValueError("not PCG64")
        generator = np.random.PCG64()
        generator.state = state  # type: ignore[assignment]
    except (KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f"invalid generator state ({error})") from None
    return np.random.Generator(generator)


def require(state: dict[str, Any], key: str, kind: type | tuple[type, ...]) -> Any:
    """``state[key]``, checked to be of ``kind``; ``CheckpointError`` otherwise."""
    if key not in state:
        raise CheckpointError(f"checkpoint lacks {key!r}")
    value = state[key]
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise CheckpointError(f"checkpoint field {key!r} has the wrong type")
    return value
