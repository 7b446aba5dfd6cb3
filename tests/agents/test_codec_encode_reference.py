"""The codec's encoder (issue 25: memoryviews, not copies; fractions settled early) against
the encoder as it was, kept here as the reference: the same bytes for every document."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from agents import codec
from swarmtree.errors import CodecError


def reference_compact_form(array: np.ndarray) -> np.ndarray | None:
    """``codec.compact_form`` before issue 25."""
    if array.size == 0:
        return None
    low, high = float(array.min()), float(array.max())
    for code in codec.COMPACT_DTYPES:
        limits = np.iinfo(np.dtype(code))
        if limits.min <= low and high <= limits.max:
            small = array.astype(code)
            back = small.astype(np.float64)
            exact = np.array_equal(
                back.view(np.int64), np.asarray(array, np.float64).view(np.int64)
            )
            return small if exact else None
    return None


def reference_pack(value: Any, compact: bool) -> Any:
    """``codec.pack_value`` before issue 25 (arrays' bytes by ``tobytes``)."""
    if isinstance(value, np.ndarray):
        dtype = value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype
        code = np.dtype(dtype).str
        if code not in codec.DTYPES:
            raise CodecError(f"array dtype {code} cannot be stored")
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise CodecError("array holds NaN or infinite values")
        data = value.astype(code, order="C", copy=False)
        if compact and code == codec.COMPACT_TARGET:
            small = reference_compact_form(data)
            if small is not None:
                entry = [small.dtype.str, list(data.shape), small.tobytes(), codec.COMPACT_TARGET]
                return {"__array__": entry}
        return {"__array__": [code, list(data.shape), data.tobytes()]}
    if isinstance(value, dict):
        return {str(k): reference_pack(v, compact) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [reference_pack(v, compact) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise CodecError(f"non-finite number {value}")
    return value


def reference_encode(value: dict[str, Any], compact: bool) -> bytes:
    import hashlib

    import msgpack

    payload = msgpack.packb(reference_pack(value, compact), use_bin_type=True)
    envelope = {
        "format": "demo",
        "version": 1,
        "compression": "none",
        "sha256": hashlib.sha256(payload).hexdigest(),
        "payload": payload,
    }
    blob: bytes = msgpack.packb(envelope, use_bin_type=True)
    return blob


values = st.one_of(
    st.floats(-1e6, 1e6).map(lambda x: float(round(x))),  # integral: compacted
    st.floats(-3e9, 3e9),  # beyond int32 at times
    st.sampled_from([0.0, -0.0, 0.5, -128.0, 127.0, 32767.0, 2.0**31, -(2.0**31)]),
)
float_arrays = hnp.arrays(
    np.float64, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=70), elements=values
)
other_arrays = hnp.arrays(
    st.sampled_from([np.int64, np.int32, np.int16, np.int8, np.bool_, np.dtype(">f8")]),
    hnp.array_shapes(min_dims=0, max_dims=2, min_side=0, max_side=20),
)
arrays = st.one_of(
    float_arrays,
    float_arrays.map(lambda a: a.T),  # not C-contiguous
    float_arrays.map(lambda a: a[::2] if a.ndim else a),  # strided
    other_arrays.filter(lambda a: a.dtype.kind != "f" or bool(np.all(np.isfinite(a)))),
)
documents = st.dictionaries(
    st.text(min_size=1, max_size=4),
    st.one_of(
        arrays, st.lists(arrays, max_size=3), st.integers(-(2**63), 2**63 - 1), st.text(max_size=5)
    ),
    max_size=5,
)


@settings(max_examples=200, deadline=None)
@given(doc=documents, compact=st.booleans())
def test_the_encoder_makes_the_bytes_the_reference_makes(
    doc: dict[str, Any], compact: bool
) -> None:
    got = codec.encode(doc, format="demo", version=1, compression="none", compact=compact)
    assert got == reference_encode(doc, compact)


@settings(max_examples=150, deadline=None)
@given(array=float_arrays)
def test_compact_form_is_the_reference_compact_form(array: np.ndarray) -> None:
    got, want = codec.compact_form(array), reference_compact_form(array)
    assert (got is None) == (want is None)
    if got is not None and want is not None:
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
