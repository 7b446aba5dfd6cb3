"""CLASS on two learned runs: the combined learner, saved as a run checkpoint.

``swarmtree class`` and the chapter-5 reproduction both call ``combine_runs``:
it runs ``agents.classtree.pipeline.run_class`` on two run checkpoints holding
one U-Tree each and returns the run state of the result, which continues with
the first run's configuration (``swarmtree run --resume``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from agents.classtree.pipeline import run_class
from agents.utree.learner import UTree
from swarmtree.errors import ConfigError
from swarmtree.run.checkpoints import Resumed, run_state


@dataclass(frozen=True)
class Combined:
    """The run state of a CLASS result and the leaves after every stage."""

    state: dict[str, Any]
    stages: dict[str, int]
    reduction: float
    """Percentage of the merged leaves that pruning removed (thesis Table 5.2)."""


def one_tree(run: Resumed) -> UTree:
    """The run's U-Tree; ``ConfigError`` when the run holds another learner."""
    members = run.learner.members
    if not isinstance(run.learner, UTree) or len(members) != 1:
        raise ConfigError(f"{run.path} holds a {run.config.learner} learner, not one tree")
    return run.learner


def combine_runs(
    first: Resumed,
    second: Resumed,
    *,
    expertness: str = "absolute",
    weighting: str = "all",
    factor: str = "similarity",
    seed: int = 0,
) -> Combined:
    """CLASS on the trees of two runs over the same features."""
    t1, t2 = one_tree(first), one_tree(second)
    if first.feature_names != second.feature_names:
        raise ConfigError(
            f"the trees see different features: {first.feature_names} and {second.feature_names}"
        )
    result = run_class(t1, t2, expertness=expertness, weighting=weighting, factor=factor, seed=seed)
    state = run_state(
        first.config,
        result.learner,
        first.episodes,
        first.feature_names,
        first.action_names,
        first.task_rng,
    )
    state["class"] = {
        "inputs": [str(first.path), str(second.path)],
        "stages": result.stages,
        "expertness": expertness,
        "weighting": weighting,
        "balance": factor,
    }
    return Combined(state, result.stages, result.reduction)
