"""Read the JSON5 that Zenoh configuration files are written in, into plain Python values.

Zenoh reads JSON5 itself (``zenoh.Config.from_file``), but a ``zenoh.Config``
cannot tell which settings a file set and which are defaults, so merging a
user's file over the service's built configuration needs the file's own
values.  No JSON5 package is a dependency; this module turns the JSON5 that
configuration files use into JSON and hands that to ``json.loads``:
``//`` and ``/* */`` comments, unquoted keys, single-quoted strings, trailing
commas, hexadecimal integers, a leading ``+`` or ``.`` on numbers.  Zenoh
still validates the merged result.

Examples
--------
>>> loads("{mode: 'router', // why\\n listen: {endpoints: ['tcp/127.0.0.1:0',],},}")
{'mode': 'router', 'listen': {'endpoints': ['tcp/127.0.0.1:0']}}
"""

from __future__ import annotations

import json
import re
from typing import Any

from swarmtree.errors import ConfigError

_TOKEN = re.compile(
    r"""
      (?P<space>\s+)
    | (?P<comment>//[^\n]*|/\*.*?\*/)
    | (?P<dstring>"(?:[^"\\\n]|\\.)*")
    | (?P<sstring>'(?:[^'\\\n]|\\.)*')
    | (?P<punct>[{}\[\]:,])
    | (?P<hex>[+-]?0[xX][0-9a-fA-F]+)
    | (?P<number>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    | (?P<word>[A-Za-z_$][A-Za-z0-9_$]*)
    """,
    re.VERBOSE | re.DOTALL,
)
_LITERALS = frozenset({"true", "false", "null", "Infinity", "NaN"})


def _number(text: str) -> str:
    text = text.removeprefix("+")
    sign = "-" if text.startswith("-") else ""
    digits = text.removeprefix("-")
    if digits.startswith("."):
        digits = "0" + digits
    mantissa, e, exponent = digits.partition("e") if "e" in digits else digits.partition("E")
    if mantissa.endswith("."):
        mantissa += "0"
    return sign + mantissa + e + exponent


def _single_quoted(text: str) -> str:
    # Inside '...' a \' is a quote and a bare " must be escaped for JSON.
    body = text[1:-1].replace("\\'", "'")
    return '"' + re.sub(r'(?<!\\)((?:\\\\)*)"', r'\1\\"', body) + '"'


def to_json(text: str) -> str:
    """Translate JSON5 text into equivalent JSON text.

    Raises
    ------
    ConfigError
        On a character that cannot start any JSON5 token (naming line and column).

    Examples
    --------
    >>> to_json("{a: +.5, b: 0x10, /* c */ 'd': 'it\\\\'s \\"x\\"',}")
    '{"a":0.5,"b":16,"d":"it\\'s \\\\"x\\\\""}'
    """
    out: list[str] = []
    pos = 0
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None:
            line = text.count("\n", 0, pos) + 1
            column = pos - (text.rfind("\n", 0, pos) + 1) + 1
            raise ConfigError(
                f"not JSON5 at line {line}, column {column}: {text[pos : pos + 20]!r}"
            )
        pos = match.end()
        kind, token = match.lastgroup, match.group()
        if kind in ("space", "comment"):
            continue
        if kind == "sstring":
            token = _single_quoted(token)
        elif kind == "hex":
            token = str(int(token, 16))
        elif kind == "number":
            token = _number(token)
        elif kind == "word" and token not in _LITERALS:
            token = json.dumps(token)
        elif token in "}]" and out and out[-1] == ",":
            out.pop()  # a trailing comma
        out.append(token)
    return "".join(out)


def loads(text: str) -> Any:
    """Parse JSON5 text into dicts, lists, strings, numbers, booleans and None.

    Raises
    ------
    ConfigError
        If the text is not JSON5 (the message says where).

    Examples
    --------
    >>> loads("[1, 2,]")
    [1, 2]
    >>> loads("{a: }")
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: not JSON5: Expecting value: line 1 column 6 (char 5)
    """
    try:
        return json.loads(to_json(text))
    except json.JSONDecodeError as error:
        # Positions refer to the translated text; the message still says what was wrong.
        raise ConfigError(f"not JSON5: {error}") from None
