"""One error hierarchy (issue 9): every exception the code base defines for bad input
derives from ``swarmtree.errors.SwarmtreeError``, so one ``except`` catches them all."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

from swarmtree.errors import SwarmtreeError

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("agents", "env", "lab", "broker", "swarmtree")
CONTROL_FLOW = {"lab.jobs.JobsInterrupted", "lab.chaos._Interrupted"}
"""Raised to stop work, not about bad input."""


def defined_exceptions() -> list[str]:
    """``module.Class`` of every class whose name ends in Error or Exception, or that
    names such a base, in the packages' source."""
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(path.read_text(), filename=str(path))
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            for node in tree.body:
                if not isinstance(node, ast.ClassDef):
                    continue
                bases = [ast.unparse(b) for b in node.bases]
                if node.name.endswith(("Error", "Exception", "Interrupted")) or any(
                    b.endswith(("Error", "Exception")) for b in bases
                ):
                    found.append(f"{module}.{node.name}")
    return found


def test_every_error_derives_from_swarmtree_error() -> None:
    found = defined_exceptions()
    assert "env.football.optimum.OptimumError" in found and len(found) >= 10
    outside = []
    for name in found:
        module, cls = name.rsplit(".", 1)
        obj = getattr(importlib.import_module(module), cls)
        assert issubclass(obj, BaseException), name
        if name not in CONTROL_FLOW and not issubclass(obj, SwarmtreeError):
            outside.append(name)
    assert outside == []
