"""The learning loop: one episode at a time, for any learner on any task.

A *task* is one learner's side of an environment with tuple observations
(``env.football.game.SingleLearnerTask``, ``env.taxi.TaxiTask``).  A *learner*
is driven by three calls per episode: ``begin`` on the first observation,
``step`` after every non-final transition, ``end`` after the final one.
Keeping the loop here, a single episode per call, lets a learner run inside a
process that checkpoints or serves its state between episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np

from agents.observation import Observation

if TYPE_CHECKING:
    from agents.utree.learner import UTree


class Task(Protocol):
    """One learner's view of an environment."""

    feature_names: tuple[str, ...]
    action_names: tuple[str, ...]
    n_actions: int

    @property
    def np_random(self) -> np.random.Generator:
        """The task's generator (start states, other players, noise)."""
        ...

    @np_random.setter
    def np_random(self, rng: np.random.Generator) -> None: ...

    def reset(self) -> Observation:
        """Start an episode; return the first observation."""
        ...

    def step(self, action: int) -> tuple[Observation, float, bool, bool, str]:
        """Return ``(observation, reward, terminated, truncated, outcome)``."""
        ...


class Learner(Protocol):
    """What the loop needs from a learner."""

    def begin(self, obs: Observation) -> int:
        """First observation of an episode; return the first action."""
        ...

    def step(self, reward: float, obs: Observation) -> int:
        """Learn from a non-final transition; return the next action."""
        ...

    def end(self, reward: float, obs: Observation, terminated: bool) -> None:
        """Learn from the final transition and close the episode."""
        ...

    def greedy(self, obs: Observation, rng: np.random.Generator) -> int:
        """The greedy action, without learning or changing any state."""
        ...

    @property
    def size(self) -> int:
        """States (flat learners) or leaves (trees) held."""
        ...

    @property
    def size_name(self) -> str:
        """What ``size`` counts: ``states`` or ``leaves``."""
        ...

    @property
    def epsilon(self) -> float:
        """The current exploration rate."""
        ...

    @property
    def episodes(self) -> int:
        """Learning episodes completed."""
        ...

    @property
    def members(self) -> Sequence[UTree]:
        """The abstraction trees the learner is made of: itself for a U-Tree, its
        members for an ensemble, none for a flat table."""
        ...

    def summary(self) -> dict[str, Any]:
        """Figures of the learner for a run's summary (criterion, depth, ...)."""
        ...

    def state(self, samples: bool = True) -> dict[str, Any]:
        """The whole learner as checkpoint values (between episodes); ``samples=False``
        leaves out the trees' stored samples (their blocks kept, empty)."""
        ...


class Episode(NamedTuple):
    """What one episode produced."""

    actions: int
    reward: float
    outcome: str
    """The task's label of the final step (``""`` when nothing happened)."""
    truncated: bool


def run_episode(learner: Learner, task: Task) -> Episode:
    """Run one learning episode."""
    obs = task.reset()
    action = learner.begin(obs)
    step = task.step
    learn = learner.step
    total = 0.0
    n = 0
    while True:
        obs, reward, terminated, truncated, outcome = step(action)
        n += 1
        total += reward
        if terminated or truncated:
            learner.end(reward, obs, terminated)
            return Episode(n, total, outcome, truncated)
        action = learn(reward, obs)


def greedy_episode(learner: Learner, task: Task, rng: np.random.Generator) -> Episode:
    """Run one episode with the greedy policy; the learner is not changed."""
    obs = task.reset()
    total = 0.0
    n = 0
    while True:
        obs, reward, terminated, truncated, outcome = task.step(learner.greedy(obs, rng))
        n += 1
        total += reward
        if terminated or truncated:
            return Episode(n, total, outcome, truncated)
