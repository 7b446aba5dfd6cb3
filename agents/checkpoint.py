"""Checkpoints: a learner's whole state as one ``swarmtree.checkpoint`` document.

The document is the codec's (``agents.codec``): a versioned, checksummed
envelope around zlib-compressed msgpack with numpy arrays as raw bytes (sample
stores of small integer features shrink about tenfold), every value validated
when read.  A damaged or foreign checkpoint is a ``CheckpointError`` naming
what was wrong, never a silent fresh start.

Random generators are stored through ``rng_state``/``rng_from_state`` (their
128-bit integers as decimal strings: msgpack integers stop at 64 bits).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents import codec
from swarmtree.errors import CheckpointError

FORMAT = "swarmtree.checkpoint"
VERSION = 1

__all__ = ["FORMAT", "VERSION", "decode", "encode", "require", "rng_from_state", "rng_state"]


def encode(state: dict[str, Any]) -> bytes:
    """Pack ``state`` (maps, lists, scalars, numpy arrays) into checkpoint bytes.

    Integral float arrays (observations of grid tasks) are stored as small integers
    (``codec.compact_form``, exact): a 4,500-leaf U-Tree with its samples packs 3 times
    faster and a third smaller than as raw float64 (0.25 s and 1.6 MB against 0.71 s
    and 2.4 MB, measured on a loaded 2-core VM); the decoder reads both forms.
    """
    return codec.encode(state, format=FORMAT, version=VERSION, error=CheckpointError, compact=True)


def decode(data: bytes) -> dict[str, Any]:
    """Unpack checkpoint bytes; ``CheckpointError`` for anything not a valid checkpoint."""
    return codec.decode(
        data, format=FORMAT, version=VERSION, error=CheckpointError, label="swarmtree checkpoint"
    )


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
    except (KeyError, TypeError, ValueError, OverflowError) as error:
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
