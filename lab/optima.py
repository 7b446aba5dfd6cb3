"""Known exact optima, computed once and cached on disk.

Static and offender optima take about a second and are computed when first
asked for; the midfielder optimum takes about a minute and 2 GB, so a run only
reports it once ``swarmtree optimum --opponents midfielder`` has cached it.
The cache key includes a hash of the rules module, so a change to the rules
invalidates every cached figure.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

from env.football import optimum, rules

EXPENSIVE = ("midfielder",)


def cache_path() -> Path:
    """``$SWARMTREE_CACHE_DIR/optima.json`` (default ``~/.cache/swarmtree``)."""
    root = os.environ.get("SWARMTREE_CACHE_DIR") or Path.home() / ".cache" / "swarmtree"
    return Path(root) / "optima.json"


def _key(opponents: tuple[str, ...]) -> str:
    digest = hashlib.sha256(Path(rules.__file__).read_bytes()).hexdigest()[:16]
    return f"{','.join(opponents)}@rules-{digest}"


def _load() -> dict[str, Any]:
    try:
        data = json.loads(cache_path().read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _store(key: str, record: Any) -> None:
    path = cache_path()
    data = _load()
    data[key] = record
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1))
        tmp.replace(path)
    except OSError:
        pass  # a read-only home only costs a recomputation next time


def compute(opponents: tuple[str, ...], **kwargs: Any) -> dict[str, Any]:
    """Solve for ``opponents`` and cache the result; return its record."""
    result = optimum.solve(opponents, **kwargs)
    record = asdict(result)
    del record["policy"]
    record["opponents"] = list(result.opponents)
    record["states"] = list(result.states)
    _store(_key(opponents), record)
    return record


def cached(opponents: tuple[str, ...]) -> dict[str, Any] | None:
    """The cached optimum record of ``opponents``, or None (nothing is computed)."""
    record = _load().get(_key(opponents))
    return record if isinstance(record, dict) else None


def optimum_actions(opponents: tuple[str, ...]) -> float:
    """The optimum's expected actions, from the cache or computed (and cached) now."""
    record = cached(opponents) or compute(opponents)
    return float(record["expected_actions"])


def cached_value(name: str, opponents: tuple[str, ...], compute_value: Any) -> float:
    """A number derived from the optimum (say an exploration floor), computed once.

    ``name`` must say everything the number depends on besides the rules and
    ``opponents`` (which the key includes).
    """
    key = f"{name}:{_key(opponents)}"
    value = _load().get(key)
    if isinstance(value, int | float):
        return float(value)
    value = float(compute_value())
    _store(key, value)
    return value


def football_optimum(opponents: tuple[str, ...]) -> dict[str, Any] | None:
    """The cached optimum record, computing cheap ones; None when not known."""
    if any(kind not in optimum.PASSIVE_KINDS for kind in opponents):
        return None
    record = _load().get(_key(opponents))
    if isinstance(record, dict):
        return record
    if any(kind in EXPENSIVE for kind in opponents):
        return None
    return compute(opponents)
