"""Learner kinds by name, for checkpoints: ``restore(state)`` rebuilds any of them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from agents.checkpoint import CheckpointError
from agents.ensemble import Ensemble
from agents.loop import Learner
from agents.sarsa import Sarsa
from agents.utree.learner import UTree

KINDS: dict[str, Callable[[dict[str, Any]], Learner]] = {
    "sarsa": Sarsa.from_state,
    "utree": UTree.from_state,
    "ensemble": Ensemble.from_state,
}


def restore(state: dict[str, Any]) -> Learner:
    """The learner saved in ``state`` (its ``kind`` names the class)."""
    kind = state.get("kind")
    if kind not in KINDS:
        raise CheckpointError(f"unknown learner kind {kind!r}; valid: {', '.join(KINDS)}")
    return KINDS[str(kind)](state)
