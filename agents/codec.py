"""The swarmtree document codec: versioned, checksummed msgpack with raw numpy arrays.

A document is an *envelope*

    {"format": <name>, "version": <int>, "compression": "zlib" | "none",
     "sha256": <hex of the payload bytes>, "payload": <bytes>}

whose payload is msgpack (zlib-compressed or not) of a tree of maps (string
keys), lists, strings, booleans, integers, finite floats, None, and numpy
arrays packed as raw little-endian bytes ``{"__array__": [dtype, shape,
bytes]}``: about a hundred times faster than lists of numbers, and no pickle
anywhere.  Checkpoints (``agents.checkpoint``) and the service's wire format
(``broker.wire``) are two formats of this codec.

*Compact arrays* (``encode(..., compact=True)``): a float64 array whose
values are all integers that an int8, int16 or int32 holds (the observations
of the football task, which dominate a tree's samples) is stored as the
smallest of those with a fourth element naming the dtype to decode it as,
``{"__array__": [stored dtype, shape, bytes, "<f8"]}``.  Only an exact round
trip is compacted, bit for bit: an array holding -0.0 (which no integer
represents) stays float64.  Without ``compact`` every entry has three
elements, as documents always had; a decoder accepts both.

``decode`` trusts nothing: it checks the envelope, the format name and
version, the checksum, the size limits, and every value it accepts.  An
unknown dtype, a shape that does not match its bytes, NaN or infinity, a
msgpack extension type or timestamp, a map key that is not a string, a nesting
deeper than ``MAX_DEPTH``: each raises the caller's ``CodecError`` subclass
naming what was wrong.  msgpack itself decodes all of those without complaint.

Decoding is bounded before it allocates (``Bounds``, which a caller scales to the kind
of document it expects): msgpack refuses a map, list, string or bytes field longer than
its limit when it reads the length, and the maps and lists built are counted as they are
built, so that a document of a million nested empty maps (a few bytes each on the wire,
a hundred in memory) is refused after ``Bounds.containers`` of them instead of being
built whole and checked afterwards.  A ``MemoryError`` while decoding is refused the same
way: bad input never takes the process down.

Examples
--------
>>> blob = encode({"q": np.arange(3.0), "name": "a"}, format="demo", version=1)
>>> decode(blob, format="demo", version=1)["q"].tolist()
[0.0, 1.0, 2.0]
>>> decode(blob, format="tree", version=1)
Traceback (most recent call last):
...
swarmtree.errors.CodecError: not a tree (its format is 'demo', not 'tree')
"""

from __future__ import annotations

import hashlib
import math
import zlib
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np
from numpy.typing import NDArray

from swarmtree.errors import CodecError

MAX_DEPTH = 32
"""Deepest nesting of maps and lists a document may have (trees are arrays, not nests)."""
MAX_PAYLOAD = 8 << 30
"""Default limit on a payload's size once inflated: 8 GiB (a checkpoint's bound)."""
MAX_DIMENSION = 1 << 40
"""Largest length of one array dimension."""
DTYPES = ("<f8", "<i8", "<i4", "<i2", "|i1", "|b1")
"""Array dtypes a document may carry (little-endian float64, integers, booleans)."""
COMPACT_DTYPES = ("|i1", "<i2", "<i4")
"""Integer dtypes a compact float64 array may be stored as, smallest first."""
COMPACT_TARGET = "<f8"
"""The dtype a compact array entry decodes to (its fourth element)."""
COMPRESSIONS = ("zlib", "none")


@dataclass(frozen=True)
class Bounds:
    """How much msgpack may build of one document's payload before it is checked.

    The defaults are those of a local file (a checkpoint): generous.  A receiver of
    network messages passes limits scaled to what a message of its kind can hold (for
    the service's, ``broker.wire.learners.BOUNDS``).  Memory taken by a refused document
    is then at most about ``containers`` small objects and ``items`` references.
    """

    containers: int = 1 << 22
    """Most maps and lists, all levels together."""
    items: int = 1 << 26
    """Most entries of maps and lists together."""
    map_len: int = 1 << 16
    """Most entries in one map."""
    array_len: int = 1 << 24
    """Most elements in one list."""
    str_len: int = 1 << 24
    """Longest string, in bytes."""

    def __post_init__(self) -> None:
        for name in ("containers", "items", "map_len", "array_len", "str_len"):
            if getattr(self, name) < 1:
                raise ValueError(f"Bounds.{name} must be at least 1, got {getattr(self, name)}")


ENVELOPE_BOUNDS = Bounds(containers=2, items=16, map_len=8, array_len=8, str_len=256)
"""The envelope: one map of five short fields and the payload's bytes (a little more, so
that what is not an envelope is refused as such)."""


class _Count:
    """The hooks msgpack calls with every map and list it builds, counting them against
    ``bounds`` and stopping the decode (``error``) the moment one is exceeded."""

    def __init__(self, bounds: Bounds, error: type[CodecError], what: str) -> None:
        self.bounds, self.error, self.what = bounds, error, what
        self.containers = 0
        self.items = 0

    def _count(self, n: int) -> None:
        self.containers += 1
        self.items += n
        bounds = self.bounds
        if self.containers > bounds.containers:
            raise self.error(
                f"{self.what} holds more than {bounds.containers:,} maps and lists"
                " (refused before it was built whole)"
            )
        if self.items > bounds.items:
            raise self.error(
                f"{self.what} holds more than {bounds.items:,} entries of maps and lists"
                " (refused before it was built whole)"
            )

    def map(self, value: dict[Any, Any]) -> dict[Any, Any]:
        self._count(len(value))
        return value

    def list(self, value: list[Any]) -> list[Any]:
        self._count(len(value))
        return value


# ---------------------------------------------------------------- values


def compact_form(array: NDArray[np.float64]) -> NDArray[np.signedinteger[Any]] | None:
    """``array`` as the smallest integer dtype of ``COMPACT_DTYPES`` that holds it bit for
    bit, or None when none does (a fraction, a value beyond int32, -0.0, an empty array).

    Examples
    --------
    >>> compact_form(np.array([0.0, 7.0, -128.0])).dtype.str
    '|i1'
    >>> compact_form(np.array([1.0, 40000.0])).dtype.str
    '<i4'
    >>> [compact_form(np.array(v)) for v in ([0.5], [2.0**31], [-0.0], [])]
    [None, None, None, None]
    """
    if array.size == 0:
        return None
    # A fraction among the first values settles it without a pass over the whole array
    # (action values, thresholds k + 0.5): no integer dtype holds it.
    head = array.reshape(-1)[:64]
    if np.any(head != np.trunc(head)):
        return None
    low, high = float(array.min()), float(array.max())
    for code in COMPACT_DTYPES:
        limits = np.iinfo(np.dtype(code))
        if limits.min <= low and high <= limits.max:
            small: NDArray[np.signedinteger[Any]] = array.astype(code)
            # Bitwise, not ==: -0.0 == 0 but would come back as +0.0.
            back = small.astype(np.float64)
            exact = np.array_equal(
                back.view(np.int64), np.asarray(array, np.float64).view(np.int64)
            )
            return small if exact else None
    return None


def _raw(array: NDArray[Any]) -> bytes | memoryview:
    """The bytes of a C-contiguous array for msgpack, which packs a memoryview as the
    bytes it shows: no copy (``tobytes`` is one, of every array of every message)."""
    if array.size == 0:
        return b""  # a memoryview cannot be cast with a zero in its shape
    return memoryview(array.reshape(-1)).cast("B")  # type: ignore[arg-type]  # numpy stubs


def pack_value(
    value: Any, error: type[CodecError] = CodecError, depth: int = 0, compact: bool = False
) -> Any:
    """``value`` with its numpy arrays and scalars made msgpack-ready; refuses NaN.

    ``compact`` stores integral float64 arrays as small integers (``compact_form``).
    An array's bytes are a memoryview of it (or of its converted copy): pack the result
    before changing the arrays.
    """
    if depth > MAX_DEPTH:
        raise error(f"value nests deeper than {MAX_DEPTH} levels")
    if isinstance(value, np.ndarray):
        dtype = value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype
        code = np.dtype(dtype).str
        if code not in DTYPES:
            raise error(f"array dtype {code} cannot be stored; valid: {', '.join(DTYPES)}")
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise error("array holds NaN or infinite values")
        data = value.astype(code, order="C", copy=False)  # ascontiguousarray makes 0-d 1-d
        if compact and code == COMPACT_TARGET:
            small = compact_form(data)
            if small is not None:
                entry = [small.dtype.str, list(data.shape), _raw(small), COMPACT_TARGET]
                return {"__array__": entry}
        return {"__array__": [code, list(data.shape), _raw(data)]}
    if isinstance(value, dict):
        return {str(k): pack_value(v, error, depth + 1, compact) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [pack_value(v, error, depth + 1, compact) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        raise error(f"non-finite number {value}")
    return value


def unpack_array(
    spec: Any, error: type[CodecError] = CodecError, copy: bool = True
) -> NDArray[Any]:
    """The array of a ``[dtype, shape, bytes]`` or compact ``[dtype, shape, bytes, "<f8"]``
    entry, every part checked.

    Without ``copy`` a plain entry's array is a read-only view of its bytes (no copy);
    a compact entry's is always a new array, converted.
    """
    if not (isinstance(spec, list) and len(spec) in (3, 4)):
        raise error("an array entry must be [dtype, shape, bytes] or [dtype, shape, bytes, '<f8']")
    code, shape, data = spec[:3]
    compact = len(spec) == 4
    if compact and not (spec[3] == COMPACT_TARGET and code in COMPACT_DTYPES):
        raise error(
            f"a compact array entry stores one of {', '.join(COMPACT_DTYPES)} decoded as"
            f" {COMPACT_TARGET}, not {code!r} as {spec[3]!r}"
        )
    if code not in DTYPES:
        raise error(f"array dtype {code!r} is not one of {', '.join(DTYPES)}")
    if not (isinstance(shape, list) and all(type(n) is int and n >= 0 for n in shape)):
        raise error(f"array shape {shape!r} must be a list of non-negative integers")
    if len(shape) > MAX_DEPTH:
        raise error(f"array has {len(shape)} dimensions, more than {MAX_DEPTH}")
    if any(n > MAX_DIMENSION for n in shape):
        # numpy refuses such shapes even with a zero-size dimension beside them
        raise error(f"array shape {shape} has a dimension over {MAX_DIMENSION:,}")
    if not isinstance(data, bytes):
        raise error("array data must be bytes")
    count = math.prod(shape)
    if count * np.dtype(code).itemsize != len(data):
        raise error(f"array of shape {shape} and dtype {code} cannot hold {len(data)} bytes")
    stored = np.frombuffer(data, dtype=code).reshape(shape)
    array = stored  # a view of the bytes: read-only
    if compact:
        array = stored.astype(COMPACT_TARGET)
    elif copy:
        array = stored.copy()
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise error("array holds NaN or infinite values")
    return array


def unpack_value(
    value: Any, error: type[CodecError] = CodecError, depth: int = 0, copy: bool = True
) -> Any:
    """A decoded msgpack value with its array entries rebuilt, every value checked
    (``copy``: as ``unpack_array``)."""
    if depth > MAX_DEPTH:
        raise error(f"document nests deeper than {MAX_DEPTH} levels")
    if isinstance(value, dict):
        if set(value) == {"__array__"}:
            return unpack_array(value["__array__"], error, copy)
        if not all(isinstance(k, str) for k in value):
            raise error("map keys must be strings")  # msgpack's strict_map_key lets bytes in
        return {k: unpack_value(v, error, depth + 1, copy) for k, v in value.items()}
    if isinstance(value, list):
        return [unpack_value(v, error, depth + 1, copy) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        raise error(f"non-finite number {value} in the document")
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise error(f"unexpected value of type {type(value).__name__} in the document")


def _loads(
    data: bytes, error: type[CodecError], bounds: Bounds = Bounds(), what: str = "document"
) -> Any:
    def refuse_ext(code: int, payload: bytes) -> Any:
        raise error(f"msgpack extension type {code} is not part of the format")

    count = _Count(bounds, error, what)
    try:
        return msgpack.unpackb(
            data,
            raw=False,
            strict_map_key=True,
            ext_hook=refuse_ext,
            timestamp=0,
            # Each refused at its length, before msgpack allocates for it.
            max_map_len=bounds.map_len,
            max_array_len=bounds.array_len,
            max_str_len=bounds.str_len,
            max_bin_len=len(data),
            object_hook=count.map,
            list_hook=count.list,
        )
    except CodecError:
        raise
    except MemoryError:
        # Bounds keep a document well below this; a process short of memory still
        # refuses one message rather than dying of it.
        raise error(f"{what} of {len(data):,} bytes is too large to decode here") from None
    except (
        ValueError,
        TypeError,
        msgpack.ExtraData,
        msgpack.FormatError,
        msgpack.StackError,
        RecursionError,
    ) as exc:
        detail = str(exc) or type(exc).__name__  # StackError (too deep) has no message
        raise error(f"not a valid msgpack document ({detail})") from None


# ---------------------------------------------------------------- envelope


def encode(
    value: dict[str, Any],
    *,
    format: str,
    version: int,
    compression: str = "zlib",
    compact: bool = False,
    error: type[CodecError] = CodecError,
) -> bytes:
    """Pack ``value`` (maps, lists, scalars, numpy arrays) into a document of ``format``.

    ``compact`` stores integral float64 arrays as small integers (``compact_form``);
    without it the bytes are those of every earlier version of the codec.

    Examples
    --------
    >>> obs = np.array([[3.0, 0.0], [7.0, 1.0]])
    >>> blob = encode({"obs": obs}, format="demo", version=1, compact=True)
    >>> back = decode(blob, format="demo", version=1)["obs"]
    >>> back.dtype.str, bool(np.array_equal(back, obs))
    ('<f8', True)
    """
    if compression not in COMPRESSIONS:
        raise error(f"unknown compression {compression!r}; valid: {', '.join(COMPRESSIONS)}")
    payload: bytes = msgpack.packb(pack_value(value, error, compact=compact), use_bin_type=True)
    if compression == "zlib":
        payload = zlib.compress(payload, level=1)
    envelope = {
        "format": format,
        "version": version,
        "compression": compression,
        "sha256": hashlib.sha256(payload).hexdigest(),
    }
    # The envelope's map as msgpack packs it, the payload last: its head packed, then the
    # payload joined once (packing the whole map copied the payload twice more).
    if len(payload) >= 1 << 32:
        raise error(f"a payload of {len(payload):,} bytes is more than msgpack's 4 GiB")
    head = bytearray(msgpack.packb(envelope, use_bin_type=True))
    head[0] += 1  # one more entry: a fixmap of 4 becomes one of 5
    head += msgpack.packb("payload") + _bin_header(len(payload))
    return bytes(head) + payload


def _bin_header(size: int) -> bytes:
    """The msgpack head of a bin of ``size`` bytes, the smallest that holds it (as msgpack's
    own packer chooses).

    Examples
    --------
    >>> all(_bin_header(n) + bytes(n) == msgpack.packb(bytes(n)) for n in (0, 255, 256, 70000))
    True
    """
    if size < 1 << 8:
        return b"\xc4" + size.to_bytes(1, "big")
    if size < 1 << 16:
        return b"\xc5" + size.to_bytes(2, "big")
    return b"\xc6" + size.to_bytes(4, "big")


def decode(
    data: bytes,
    *,
    format: str,
    version: int,
    error: type[CodecError] = CodecError,
    max_payload: int = MAX_PAYLOAD,
    label: str | None = None,
    bounds: Bounds = Bounds(),
    copy: bool = True,
) -> dict[str, Any]:
    """Unpack a document of ``format`` and ``version``; ``error`` for anything else.

    ``label`` names the document in messages (default: ``format``); ``bounds`` limits
    what msgpack builds of its payload before it is checked (``Bounds``).  Without
    ``copy`` the arrays not stored compact are read-only views of the document's bytes:
    for a reader that copies what it keeps (a learner restored from them does).
    """
    what = label or format
    if not isinstance(data, bytes | bytearray | memoryview):
        raise error(f"a document is bytes, not {type(data).__name__}")
    if len(data) > max_payload + 1024:
        raise error(f"document of {len(data):,} bytes exceeds the limit of {max_payload:,}")
    envelope = _loads(bytes(data), error, ENVELOPE_BOUNDS, f"{what} envelope")
    if not isinstance(envelope, dict):
        raise error(f"not a {what} (no envelope)")
    if envelope.get("format") != format:
        raise error(f"not a {what} (its format is {envelope.get('format')!r}, not {format!r})")
    if envelope.get("version") != version:
        raise error(
            f"{what} version {envelope.get('version')!r} is not supported (this is {version})"
        )
    payload = envelope.get("payload")
    if not isinstance(payload, bytes):
        raise error(f"{what} payload is missing")
    if hashlib.sha256(payload).hexdigest() != envelope.get("sha256"):
        raise error(f"{what} is damaged: its checksum does not match its contents")
    compression = envelope.get("compression")
    if compression == "zlib":
        try:
            inflater = zlib.decompressobj()
            payload = inflater.decompress(payload, max_payload)
            if inflater.unconsumed_tail:
                raise error(f"{what} payload inflates past the limit of {max_payload:,} bytes")
        except zlib.error as exc:
            raise error(f"{what} payload does not inflate ({exc})") from None
    elif compression != "none":
        raise error(f"unknown compression {compression!r}; valid: {', '.join(COMPRESSIONS)}")
    state = unpack_value(_loads(payload, error, bounds, what), error, copy=copy)
    if not isinstance(state, dict):
        raise error(f"{what} payload must be a map")
    return state
