"""No module of the product can run code hidden in data: no pickle or its relatives.

Everything swarmtree reads from a file or the network goes through the codec
(``agents.codec``): msgpack with raw arrays, every value validated.  This
scan keeps it so: it parses every module of the packages (docstrings and
comments do not count) and refuses the loaders that execute what they load.
Multiprocessing's own pickling of the lab's job descriptions is not a loader
of received data and is allowed; nothing else is.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("agents", "broker", "env", "lab", "swarmtree")

MODULES = {"pickle", "cPickle", "_pickle", "cloudpickle", "dill", "jsonpickle", "marshal", "shelve"}
"""Modules whose loaders run code from the data."""
BUILTINS = {"eval", "exec"}
"""Builtins that run code from a string."""
YAML_LOADERS = {"load", "load_all", "unsafe_load", "unsafe_load_all", "full_load"}
"""PyYAML functions that can build arbitrary objects (``safe_load`` is fine)."""
PICKLE_READERS = {"read_pickle"}
"""pandas' (and others') pickle readers."""


def _dotted(node: ast.expr) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f"{_dotted(node.value)}.{node.attr}"
    return "?"


def _runs_code(callee: str) -> bool:
    """Whether a call of ``callee`` (a dotted name) runs code or builds objects from data."""
    first, last = callee.split(".")[0], callee.rsplit(".", 1)[-1]
    if callee in BUILTINS or callee in {f"builtins.{b}" for b in BUILTINS}:
        return True
    return (first == "yaml" and last in YAML_LOADERS) or last in PICKLE_READERS


def offences(source: str, name: str = "<source>") -> list[str]:
    """What in ``source`` loads data by running code, as ``name:line: what`` strings."""
    found = []
    for node in ast.walk(ast.parse(source, filename=name)):
        what = None
        if isinstance(node, ast.Import):
            bad = [a.name for a in node.names if a.name.split(".")[0] in MODULES]
            what = f"import {', '.join(bad)}" if bad else None
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in MODULES:
            what = f"from {node.module} import ..."
        elif isinstance(node, ast.Call):
            callee = _dotted(node.func)
            if _runs_code(callee):
                what = f"{callee}()"
            for keyword in node.keywords:
                value = keyword.value
                if keyword.arg == "allow_pickle" and not (
                    isinstance(value, ast.Constant) and value.value is False
                ):
                    what = f"{callee}(allow_pickle=...)"
        if what is not None:
            found.append(f"{name}:{getattr(node, 'lineno', 0)}: {what}")
    return found


def scan(root: Path) -> list[str]:
    """The offences of every module under ``root``'s packages."""
    out = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            out += offences(path.read_text(), str(path.relative_to(root)))
    return out


def test_no_module_loads_data_by_running_code() -> None:
    assert sum(1 for p in PACKAGES for _ in (ROOT / p).rglob("*.py")) > 30
    assert scan(ROOT) == []


@pytest.mark.parametrize(
    "planted",
    [
        "import pickle",
        "import os, pickle as p",
        "from pickle import loads",
        "import marshal",
        "import shelve",
        "import dill",
        "import jsonpickle",
        "from cloudpickle import loads",
        "eval('1 + 1')",
        "exec('x = 1')",
        "import builtins\nbuiltins.eval('1')",
        "import yaml\nyaml.load(open('f'))",
        "import yaml\nyaml.unsafe_load('a: 1')",
        "import numpy as np\nnp.load('f.npy', allow_pickle=True)",
        "import numpy\nflag = True\nnumpy.load('f.npy', allow_pickle=flag)",
        "import pandas as pd\npd.read_pickle('f')",
    ],
)
def test_the_scan_catches_a_planted_loader(planted: str, tmp_path: Path) -> None:
    for package in PACKAGES:
        (tmp_path / package).mkdir()
    (tmp_path / "agents" / "planted.py").write_text(f'"""A module."""\n{planted}\n')
    found = scan(tmp_path)
    assert len(found) == 1 and found[0].startswith("agents/planted.py:"), found


@pytest.mark.parametrize(
    "harmless",
    [
        '"""No pickle anywhere: we never import pickle or call eval()."""',
        "# import pickle would be wrong here",
        "import numpy as np\nnp.load('f.npy')",
        "import numpy as np\nnp.load('f.npy', allow_pickle=False)",
        "import yaml\nyaml.safe_load('a: 1')",
        "model = object()\nmodel.eval = len\nmodel.eval('x')",
        "import json\njson.loads('{}')",
    ],
)
def test_the_scan_lets_harmless_code_pass(harmless: str) -> None:
    assert offences(harmless) == []
