"""Run checkpoints: written atomically, read with every check of the codec.

``save``/``load`` move any state to and from a file; ``run_state``/``load_run``
are the run checkpoint (``learner.ckpt`` in a run folder): the configuration,
the episodes done, the task's generator and the whole learner, from which a
run continues exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoint import decode, encode, rng_from_state, rng_state
from agents.learners import restore
from agents.loop import Learner
from swarmtree.errors import CheckpointError, ConfigError
from swarmtree.files import write_atomic
from swarmtree.run.config import RunConfig

CHECKPOINT = "learner.ckpt"
"""The run checkpoint's file name in a run folder."""


def save(path: Path, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically: temporary file, fsync, rename.

    A crash leaves either the old file or the new one, never half of one.
    """
    write_atomic(path, encode(state))


def load(path: Path) -> dict[str, Any]:
    """Read a checkpoint file; ``CheckpointError`` naming the file if it is not one."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"{path}: no such checkpoint") from None
    except IsADirectoryError:
        raise CheckpointError(f"{path}: a folder without {CHECKPOINT}") from None
    except OSError as error:
        raise CheckpointError(f"{path}: cannot be read ({error.strerror})") from None
    try:
        return decode(data)
    except CheckpointError as error:
        raise CheckpointError(f"{path}: {error}") from None


def run_state(
    config: RunConfig,
    learner: Learner,
    episodes: int,
    feature_names: tuple[str, ...] | list[str],
    action_names: tuple[str, ...] | list[str],
    task_rng: np.random.Generator,
) -> dict[str, Any]:
    """A run checkpoint: configuration, episodes done, task generator, learner."""
    return {
        "kind": "run",
        "config": config.to_dict(),
        "episodes": episodes,
        "feature_names": list(feature_names),
        "action_names": list(action_names),
        "task_rng": rng_state(task_rng),
        "learner": learner.state(),
    }


@dataclass
class Resumed:
    """What ``load_run`` restores."""

    config: RunConfig
    learner: Learner
    task_rng: np.random.Generator
    episodes: int
    feature_names: list[str]
    action_names: list[str]
    path: Path
    extra: dict[str, Any]
    """Other entries of the checkpoint (``class``: how a CLASS result was made)."""


def checkpoint_file(path: Path) -> Path:
    """``path`` itself, or the run checkpoint inside a run folder."""
    return path / CHECKPOINT if path.is_dir() else path


def load_run(path: Path) -> Resumed:
    """Load a run checkpoint (a file, or a run folder holding ``learner.ckpt``)."""
    file = checkpoint_file(path)
    state = load(file)
    if state.get("kind") != "run":
        raise CheckpointError(f"{file} is a checkpoint but not of a run")
    config_dict = state.get("config")
    if not isinstance(config_dict, dict):
        raise CheckpointError(f"{file}: the run configuration is missing")
    try:
        config = RunConfig.from_dict(config_dict)
    except ConfigError as error:
        raise CheckpointError(f"{file}: invalid run configuration ({error})") from None
    learner_state = state.get("learner")
    if not isinstance(learner_state, dict):
        raise CheckpointError(f"{file}: the learner is missing")
    learner = restore(learner_state)
    names: list[list[str]] = []
    for key in ("feature_names", "action_names"):
        value = state.get(key)
        if not (isinstance(value, list) and all(isinstance(x, str) for x in value)):
            raise CheckpointError(f"{file}: {key} must be a list of strings")
        names.append(value)
    episodes = state.get("episodes")
    if type(episodes) is not int or episodes < 0:
        raise CheckpointError(f"{file}: the episode counter must be a non-negative integer")
    known = {"kind", "config", "episodes", "feature_names", "action_names", "task_rng", "learner"}
    return Resumed(
        config,
        learner,
        rng_from_state(state.get("task_rng")),
        episodes,
        names[0],
        names[1],
        file,
        {k: v for k, v in state.items() if k not in known},
    )
