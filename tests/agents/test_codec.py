"""The document codec's compact arrays: exact round trips, and refusal of malformed entries."""

from __future__ import annotations

import hashlib
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from agents import codec
from swarmtree.errors import CodecError

FORMAT = "demo"


def encode(value: dict[str, Any], **options: Any) -> bytes:
    return codec.encode(value, format=FORMAT, version=1, **options)


def decode(data: bytes) -> dict[str, Any]:
    return codec.decode(data, format=FORMAT, version=1)


def entries(data: bytes) -> dict[str, list[Any]]:
    """The raw array entries of a document's top-level map, by key."""
    envelope = msgpack.unpackb(data, raw=False)
    payload = envelope["payload"]
    if envelope["compression"] == "zlib":
        import zlib

        payload = zlib.decompress(payload)
    return {k: v["__array__"] for k, v in msgpack.unpackb(payload, raw=False).items()}


def wrapped(entry: list[Any]) -> bytes:
    """A valid envelope (right checksum) around ``{"x": {"__array__": entry}}``."""
    payload = msgpack.packb({"x": {"__array__": entry}}, use_bin_type=True)
    return msgpack.packb(
        {
            "format": FORMAT,
            "version": 1,
            "compression": "none",
            "sha256": hashlib.sha256(payload).hexdigest(),
            "payload": payload,
        },
        use_bin_type=True,
    )


def bitwise_equal(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize(
    ("values", "stored"),
    [
        ([0.0, 1.0, 127.0, -128.0], "|i1"),
        ([0.0, 128.0], "<i2"),
        ([-129.0, 5.0], "<i2"),
        ([32767.0, -32768.0], "<i2"),
        ([32768.0], "<i4"),
        ([2.0**31 - 1, -(2.0**31)], "<i4"),
    ],
)
def test_integral_floats_are_stored_as_the_smallest_integer_dtype(
    values: list[float], stored: str
) -> None:
    array = np.array(values)
    data = encode({"x": array}, compact=True)
    entry = entries(data)["x"]
    assert entry[0] == stored and entry[3] == "<f8" and len(entry) == 4
    assert bitwise_equal(decode(data)["x"], array)


@pytest.mark.parametrize(
    "values",
    [
        [0.5, 1.0],  # a fraction
        [2.0**31],  # beyond int32
        [-(2.0**31) - 1],
        [1e300, 0.0],  # large
        [-0.0, 1.0],  # -0.0 has no integer form: it must not come back as +0.0
        [-0.0],
        [],
    ],
)
def test_other_floats_stay_float64(values: list[float]) -> None:
    array = np.array(values, dtype=np.float64)
    data = encode({"x": array}, compact=True)
    entry = entries(data)["x"]
    assert entry[0] == "<f8" and len(entry) == 3
    assert bitwise_equal(decode(data)["x"], array)


def test_minus_zero_keeps_its_sign() -> None:
    back = decode(encode({"x": np.array([-0.0, 0.0])}, compact=True))["x"]
    assert np.signbit(back).tolist() == [True, False]


def test_only_float64_arrays_are_compacted() -> None:
    value = {
        "i8": np.arange(4, dtype=np.int64),
        "i4": np.arange(4, dtype=np.int32),
        "b": np.array([True, False]),
        "f": np.arange(4.0),
    }
    raw = entries(encode(value, compact=True))
    assert [len(raw[k]) for k in ("i8", "i4", "b", "f")] == [3, 3, 3, 4]


def test_without_compact_the_bytes_are_those_of_the_codec_before_it() -> None:
    state = {
        "kind": "demo",
        "obs": np.array([[1.0, 2.0], [3.0, -0.0]]),
        "ints": np.arange(5, dtype=np.int32),
        "flag": np.array([True, False]),
        "x": 0.5,
        "n": [1, "a", None, True],
        "big": np.array([1e300, 2.0**40]),
    }
    data = encode(state, compression="none")
    # The digest of the codec's output before compact arrays existed.
    assert hashlib.sha256(data).hexdigest() == (
        "2b6b12d61af846d4a5458f863a18db52329e415e5288cb2890e62943d4355e70"
    )
    assert encode(state) == encode(state, compact=False)


@settings(max_examples=200, deadline=None)
@given(
    array=hnp.arrays(
        np.float64,
        hnp.array_shapes(min_dims=0, max_dims=3, max_side=6),
        elements=st.one_of(
            st.integers(-(2**33), 2**33).map(float),
            st.sampled_from([0.0, -0.0, 0.5, -1.5, 1e300, -1e-300]),
        ),
    ),
    compression=st.sampled_from(["none", "zlib"]),
)
def test_compact_round_trip_is_exact(array: np.ndarray, compression: str) -> None:
    back = decode(encode({"x": array}, compact=True, compression=compression))["x"]
    assert bitwise_equal(back, array)


def test_compact_arrays_are_smaller() -> None:
    obs = np.random.default_rng(0).integers(0, 10, size=(1000, 9)).astype(np.float64)
    plain = encode({"obs": obs}, compression="none")
    compact = encode({"obs": obs}, compression="none", compact=True)
    assert len(compact) < len(plain) / 7


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        (["|i1", [2], b"\x01\x02", "<f4"], "compact array entry"),
        (["|i1", [2], b"\x01\x02", "<i8"], "compact array entry"),
        (["<f8", [1], bytes(8), "<f8"], "compact array entry"),
        (["<i8", [1], bytes(8), "<f8"], "compact array entry"),
        (["|b1", [1], b"\x01", "<f8"], "compact array entry"),
        (["|i1", [2], b"\x01\x02", None], "compact array entry"),
        (["|i1", [2], b"\x01\x02", b"<f8"], "compact array entry"),
        ([["|i1"], [2], b"\x01\x02", "<f8"], "compact array entry"),
        (["|i1", [3], b"\x01\x02", "<f8"], "cannot hold 2 bytes"),
        (["<i2", [-1], b"", "<f8"], "non-negative"),
        (["<i4", [2**40, 2**40], b"\x00" * 4, "<f8"], "cannot hold"),
        (["|i1", [2], "ab", "<f8"], "must be bytes"),
        (["|i1", [1], b"\x01", "<f8", "<f8"], "must be"),
        (["|i1", [1]], "must be"),
        (["<f8", [0, 2**62], b""], "a dimension over"),  # numpy refuses the shape itself
    ],
)
def test_malformed_array_entries_are_refused(entry: list[Any], message: str) -> None:
    with pytest.raises(CodecError, match=message):
        decode(wrapped(entry))


def test_a_well_formed_compact_entry_decodes_as_float64() -> None:
    back = decode(wrapped(["<i2", [2], np.array([-3, 300], "<i2").tobytes(), "<f8"]))["x"]
    assert back.dtype == np.float64 and back.tolist() == [-3.0, 300.0]


def test_map_keys_must_be_strings() -> None:
    payload = msgpack.packb({b"x": 1}, use_bin_type=True)
    data = msgpack.packb(
        {
            "format": FORMAT,
            "version": 1,
            "compression": "none",
            "sha256": hashlib.sha256(payload).hexdigest(),
            "payload": payload,
        },
        use_bin_type=True,
    )
    with pytest.raises(CodecError, match="keys must be strings"):
        decode(data)


@pytest.mark.parametrize(
    ("value", "bounds", "message"),
    [
        ({"bomb": [[{}] * 1000] * 100}, codec.Bounds(containers=5000), "more than 5,000 maps"),
        ({"bomb": [[0] * 1000] * 100}, codec.Bounds(items=50_000), "more than 50,000 entries"),
        ({"long": list(range(2000))}, codec.Bounds(array_len=1000), "exceeds max_array_len"),
        ({"wide": {str(i): i for i in range(300)}}, codec.Bounds(map_len=256), "max_map_len"),
        ({"text": "x" * 5000}, codec.Bounds(str_len=4096), "max_str_len"),
    ],
    ids=["containers", "items", "array", "map", "string"],
)
def test_decoding_stops_at_the_bounds_of_its_kind(
    value: dict[str, Any], bounds: codec.Bounds, message: str
) -> None:
    """Issue 26 item 2: a document beyond its bounds is refused while msgpack builds it
    (its own limits at a length, the hooks' count of maps and lists), with the caller's
    error; within the defaults the same document decodes."""
    data = encode(value, compression="none")
    with pytest.raises(CodecError, match=message):
        codec.decode(data, format=FORMAT, version=1, bounds=bounds)
    assert decode(data).keys() == value.keys()


def test_a_memory_error_while_decoding_is_a_refusal(monkeypatch: pytest.MonkeyPatch) -> None:
    def short_of_memory(*args: Any, **kwargs: Any) -> Any:
        raise MemoryError

    data = encode({"q": np.arange(3.0)})
    monkeypatch.setattr(codec.msgpack, "unpackb", short_of_memory)
    with pytest.raises(CodecError, match="too large to decode here"):
        decode(data)
