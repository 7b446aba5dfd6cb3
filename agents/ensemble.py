"""Ensembles of abstraction trees (thesis sec. 5.3.1).

One agent learns k U-Trees in parallel from the same episodes, each with its
own splitting criterion and threshold.  It acts by sampling from the average
of the trees' epsilon-greedy action distributions, and every transition
updates every tree (each tree's SARSA target uses the action the ensemble
chose).  The greedy action averages the trees' greedy distributions: a
majority vote, ties at random.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from agents.checkpoint import require, rng_from_state, rng_state
from agents.observation import Observation
from agents.policy import greedy
from agents.sarsa import SarsaConfig
from agents.utree.criteria import CRITERIA
from agents.utree.learner import UTree, UTreeConfig
from swarmtree.errors import CheckpointError, ConfigError


def parse_members(text: str, base: UTreeConfig | None = None) -> tuple[UTreeConfig, ...]:
    """``"sands:0.01,smgr"`` -> one tree configuration per member.

    A member is ``criterion`` or ``criterion:threshold``; the other settings
    come from ``base``.

    Examples
    --------
    >>> [(m.criterion, m.threshold) for m in parse_members("sands:0.01,var")]
    [('sands', 0.01), ('var', None)]
    """
    base = base or UTreeConfig()
    members = []
    for part in text.split(","):
        name, _, value = part.strip().partition(":")
        if name not in CRITERIA:
            raise ConfigError(
                f"unknown ensemble member {name!r}; valid criteria: {', '.join(CRITERIA)}"
            )
        try:
            threshold = float(value) if value else None
        except ValueError:
            raise ConfigError(
                f"member {part.strip()!r}: threshold {value!r} is not a number"
            ) from None
        members.append(replace(base, criterion=name, threshold=threshold))
    if not members:
        raise ConfigError("an ensemble needs at least one member")
    return tuple(members)


class Ensemble:
    """k U-Trees learning together and voting by averaged action distributions.

    Parameters
    ----------
    n_features, n_actions
        Observation width and action-set size.
    members
        One tree configuration per member.
    rng
        The ensemble's generator: action sampling, and the members' generators.
    sarsa
        The sampling phase shared by all members.
    """

    size_name = "leaves"

    def __init__(
        self,
        n_features: int,
        n_actions: int,
        members: Sequence[UTreeConfig],
        rng: np.random.Generator,
        sarsa: SarsaConfig | None = None,
    ) -> None:
        if not members:
            raise ConfigError("an ensemble needs at least one member")
        self.n_actions = n_actions
        self.rng = rng
        seeds = rng.integers(2**63, size=len(members))
        self.trees = [
            UTree(n_features, n_actions, config, np.random.default_rng(int(seed)), sarsa)
            for config, seed in zip(members, seeds, strict=True)
        ]

    @property
    def size(self) -> int:
        """Leaves of all trees together."""
        return sum(t.size for t in self.trees)

    @property
    def epsilon(self) -> float:
        """The members' (common) exploration rate."""
        return self.trees[0].epsilon

    @property
    def episodes(self) -> int:
        """Learning episodes completed (every member learns from each)."""
        return self.trees[0].episodes

    @property
    def members(self) -> list[UTree]:
        """The member trees."""
        return self.trees

    def summary(self) -> dict[str, Any]:
        """Figures for a run's summary: leaves in all, per member, per tree."""
        return {
            "leaves": self.size,
            "members": [[t.config.criterion, t.threshold] for t in self.trees],
            "member_leaves": [t.size for t in self.trees],
            "leaves_per_tree": self.size / len(self.trees),
        }

    def _choose(self, leaves: Sequence[int]) -> int:
        mixed = [0.0] * self.n_actions
        for tree, leaf in zip(self.trees, leaves, strict=True):
            for a, p in enumerate(tree.policy(leaf)):
                mixed[a] += p
        u = self.rng.random() * sum(mixed)
        for a, p in enumerate(mixed):
            u -= p
            if u < 0.0:
                return a
        return self.n_actions - 1

    def begin(self, obs: Observation) -> int:
        """First observation of an episode; return the first action."""
        leaves = [t.locate(obs) for t in self.trees]
        action = self._choose(leaves)
        for tree, leaf in zip(self.trees, leaves, strict=True):
            tree.start(obs, leaf, action)
        return action

    def step(self, reward: float, obs: Observation) -> int:
        """Update every tree with the transition; return the ensemble's next action."""
        leaves = [t.locate(obs) for t in self.trees]
        action = self._choose(leaves)
        for tree, leaf in zip(self.trees, leaves, strict=True):
            tree.update(reward, obs, leaf, action)
        return action

    def end(self, reward: float, obs: Observation, terminated: bool) -> None:
        """Close the episode in every tree."""
        if terminated:
            for tree in self.trees:
                tree.finish(reward, obs, True, 0, 0)
            return
        leaves = [t.locate(obs) for t in self.trees]
        action = self._choose(leaves)
        for tree, leaf in zip(self.trees, leaves, strict=True):
            tree.finish(reward, obs, False, leaf, action)

    def greedy(self, obs: Observation, rng: np.random.Generator) -> int:
        """Majority vote of the trees' greedy actions (ties at random)."""
        votes = [0.0] * self.n_actions
        for tree in self.trees:
            for a, p in enumerate(tree.policy(tree.locate(obs), epsilon=0.0)):
                votes[a] += p
        return greedy(votes, rng)

    def state(self, samples: bool = True) -> dict[str, Any]:
        """The whole ensemble as checkpoint values (between episodes); ``samples=False``
        leaves every tree's sample store empty."""
        return {
            "kind": "ensemble",
            "members": [t.state(samples) for t in self.trees],
            "rng": rng_state(self.rng),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Ensemble:
        """Rebuild an ensemble from ``state()``; ``CheckpointError`` if it is invalid."""
        members = require(state, "members", list)
        if not members or not all(isinstance(m, dict) for m in members):
            raise CheckpointError("an ensemble checkpoint needs a list of member states")
        trees = [UTree.from_state(m) for m in members]
        shapes = {(t.n_features, t.n_actions) for t in trees}
        if len(shapes) != 1:
            raise CheckpointError("ensemble members disagree on features or actions")
        ensemble = cls.__new__(cls)
        ensemble.n_actions = trees[0].n_actions
        ensemble.rng = rng_from_state(require(state, "rng", dict))
        ensemble.trees = trees
        return ensemble


def member_labels(members: Sequence[UTreeConfig]) -> str:
    """``sands+smgr``: the members' criteria, for run names."""
    return "+".join(m.criterion for m in members)


__all__ = ["Ensemble", "member_labels", "parse_members"]
