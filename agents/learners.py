"""Learner kinds by name: how to build each one, and how to restore it from a checkpoint.

``build(kind, ...)`` makes a fresh learner from frozen configurations;
``restore(state)`` rebuilds any learner from its ``state()`` (the state's
``kind`` names it).  Both read the one registry ``KINDS``, so a kind that can
be built can be restored.

Examples
--------
>>> import numpy as np
>>> learner = build("utree", 2, 3, np.random.default_rng(0))
>>> learner.size_name, type(restore(learner.state())).__name__
('leaves', 'UTree')
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.ensemble import Ensemble
from agents.loop import Learner
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.learner import UTree, UTreeConfig
from swarmtree.errors import CheckpointError, ConfigError


@dataclass(frozen=True)
class Kind:
    """One learner kind: its builder and its restorer."""

    build: Callable[
        [int, int, np.random.Generator, SarsaConfig, UTreeConfig, Sequence[UTreeConfig]], Learner
    ]
    """``(n_features, n_actions, rng, sarsa, utree, members) -> learner``."""
    restore: Callable[[dict[str, Any]], Learner]
    """``state -> learner`` (``CheckpointError`` when the state is invalid)."""
    help: str
    """One line for ``--help``."""


def _sarsa(
    n_features: int,
    n_actions: int,
    rng: np.random.Generator,
    sarsa: SarsaConfig,
    utree: UTreeConfig,
    members: Sequence[UTreeConfig],
) -> Learner:
    return Sarsa(n_actions, sarsa, rng)


def _utree(
    n_features: int,
    n_actions: int,
    rng: np.random.Generator,
    sarsa: SarsaConfig,
    utree: UTreeConfig,
    members: Sequence[UTreeConfig],
) -> Learner:
    return UTree(n_features, n_actions, utree, rng, sarsa)


def _ensemble(
    n_features: int,
    n_actions: int,
    rng: np.random.Generator,
    sarsa: SarsaConfig,
    utree: UTreeConfig,
    members: Sequence[UTreeConfig],
) -> Learner:
    if not members:
        raise ConfigError("an ensemble needs members, e.g. sands:0.01,smgr:0.1")
    return Ensemble(n_features, n_actions, members, rng, sarsa)


KINDS: dict[str, Kind] = {
    "sarsa": Kind(_sarsa, Sarsa.from_state, "flat tabular SARSA over the visited observations"),
    "utree": Kind(_utree, UTree.from_state, "a U-Tree (state abstraction) with one criterion"),
    "ensemble": Kind(
        _ensemble, Ensemble.from_state, "several U-Trees learning together and voting"
    ),
}


def build(
    kind: str,
    n_features: int,
    n_actions: int,
    rng: np.random.Generator,
    sarsa: SarsaConfig | None = None,
    utree: UTreeConfig | None = None,
    members: Sequence[UTreeConfig] = (),
) -> Learner:
    """A fresh learner of ``kind``; ``ConfigError`` naming the valid kinds."""
    if kind not in KINDS:
        raise ConfigError(f"unknown learner {kind!r}; valid: {', '.join(KINDS)}")
    return KINDS[kind].build(
        n_features, n_actions, rng, sarsa or SarsaConfig(), utree or UTreeConfig(), members
    )


def restore(state: dict[str, Any]) -> Learner:
    """The learner saved in ``state`` (its ``kind`` names the class)."""
    kind = state.get("kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise CheckpointError(f"unknown learner kind {kind!r}; valid: {', '.join(KINDS)}")
    return KINDS[kind].restore(state)
