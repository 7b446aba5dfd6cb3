"""What determines a run: the task, the learner and its settings, the seed.

``RunConfig`` is the one frozen configuration of a learning run, shared by
``swarmtree run`` (``lab.runner``), the reproductions and the service's robot
processes.  ``TASKS`` maps task names to the loop's tasks; ``make_learner``
builds the configured learner through the registry of ``agents.learners``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from agents.learners import KINDS, build
from agents.loop import Learner, Task
from agents.sarsa import SarsaConfig
from agents.utree.learner import UTreeConfig
from env.football.game import FootballConfig, SingleLearnerTask, parse_opponents
from env.football.rules import SCRIPTED_KINDS
from swarmtree.errors import ConfigError

OPPONENT_CHOICES = SCRIPTED_KINDS
"""Football opponents: two static, offender or midfielder players, or one intelligent."""
MAX_EPISODES = 10**12
"""Most episodes a run may ask for (episode counters are 64-bit in checkpoints)."""


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines a run (a seed reproduces it bit for bit)."""

    task: str = "football"
    """Key of ``TASKS``: ``football`` or ``taxi`` (Gymnasium Taxi-v4)."""
    opponents: str = "static"
    """Football opponents (``env.football.game.parse_opponents``)."""
    reward_preset: str = "ch4"
    """Football rewards: ``ch4`` or ``ch5``."""
    max_cycles: int = 1000
    """Football steps before truncation."""
    intelligent_error: float = 0.4
    """Football: the intelligent opponent's probability of a wrong action."""
    learner: str = "sarsa"
    """Key of ``agents.learners.KINDS``."""
    sarsa: SarsaConfig = field(default_factory=SarsaConfig)
    """SARSA hyper-parameters (also the sampling phase of tree learners)."""
    utree: UTreeConfig = field(default_factory=UTreeConfig)
    """U-Tree hyper-parameters (``learner="utree"``; shared settings of ensemble members)."""
    members: tuple[tuple[str, float | None], ...] = ()
    """Ensemble members as ``(criterion, threshold)`` (``learner="ensemble"``)."""
    episodes: int = 100_000
    """Learning episodes."""
    seed: int = 0
    """Seed of every random stream of the run."""
    test_fraction: float = 0.1
    """Last fraction of the learning episodes reported as the test phase."""
    greedy_episodes: int = 1000
    """Episodes of the separate greedy evaluation (0 to skip)."""

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ConfigError(f"unknown task {self.task!r}; valid: {', '.join(TASKS)}")
        if self.learner not in KINDS:
            raise ConfigError(f"unknown learner {self.learner!r}; valid: {', '.join(KINDS)}")
        if not 1 <= self.episodes <= MAX_EPISODES:
            raise ConfigError(f"episodes must lie in 1..{MAX_EPISODES:,}, got {self.episodes}")
        if not 0.0 < self.test_fraction <= 1.0:
            raise ConfigError(f"test_fraction must lie in (0, 1], got {self.test_fraction}")
        if not 0 <= self.greedy_episodes <= MAX_EPISODES:
            raise ConfigError(
                f"greedy_episodes must lie in 0..{MAX_EPISODES:,}, got {self.greedy_episodes}"
            )
        if not 0 <= self.seed < 2**63:
            raise ConfigError(f"seed must lie in 0..2**63 - 1, got {self.seed}")
        object.__setattr__(
            self,
            "members",
            tuple((str(name), None if t is None else float(t)) for name, t in self.members),
        )
        if self.learner == "ensemble":
            if not self.members:
                raise ConfigError("--learner ensemble needs --members, e.g. sands:0.01,smgr:0.1")
            self.member_configs()  # validates the criteria
        elif self.members:
            raise ConfigError("members go with learner 'ensemble' only")
        if self.task == "football":
            self.football()  # validates the game arguments

    def football(self) -> FootballConfig:
        """The football game configuration."""
        return FootballConfig(
            opponents=parse_opponents(self.opponents),
            reward_preset=self.reward_preset,
            max_cycles=self.max_cycles,
            intelligent_error=self.intelligent_error,
        )

    def member_configs(self) -> tuple[UTreeConfig, ...]:
        """The ensemble members' tree configurations."""
        try:
            return tuple(replace(self.utree, criterion=c, threshold=t) for c, t in self.members)
        except ConfigError as error:
            raise ConfigError(f"ensemble member: {error}") from None

    @property
    def method(self) -> str:
        """The learner with its criteria: ``sarsa``, ``utree-sands``, ``ensemble-sands+var``."""
        if self.learner == "utree":
            return f"utree-{self.utree.criterion}"
        if self.learner == "ensemble":
            return "ensemble-" + "+".join(c for c, _ in self.members)
        return self.learner

    @property
    def name(self) -> str:
        """A short label: ``football-static-sarsa-s0``."""
        where = f"football-{self.opponents}" if self.task == "football" else self.task
        return f"{where}-{self.method}-s{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON, checkpoints)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        """Rebuild from ``to_dict``; ``ConfigError`` for unknown or invalid fields."""
        try:
            fields = dict(data)
            fields["sarsa"] = SarsaConfig(**fields.get("sarsa", {}))
            fields["utree"] = UTreeConfig.from_dict(fields.get("utree", {}))
            fields["members"] = tuple(tuple(m) for m in fields.get("members", ()))
            return cls(**fields)
        except TypeError as error:
            raise ConfigError(f"invalid run configuration ({error})") from None

    def make_task(self, seed: int) -> Task:
        """The task on a generator seeded by ``seed``."""
        return TASKS[self.task](self, seed)

    def make_learner(self, task: Task, rng: np.random.Generator) -> Learner:
        """The configured learner for ``task``, on ``rng``."""
        return build(
            self.learner,
            len(task.feature_names),
            task.n_actions,
            rng,
            self.sarsa,
            self.utree,
            self.member_configs(),
        )


def _football_task(config: RunConfig, seed: int) -> Task:
    return SingleLearnerTask(config.football(), seed)


def _taxi_task(config: RunConfig, seed: int) -> Task:
    from env.taxi import TaxiTask  # Gymnasium: loaded by taxi runs only

    return TaxiTask(seed)


TASKS: dict[str, Callable[[RunConfig, int], Task]] = {
    "football": _football_task,
    "taxi": _taxi_task,
}
"""Task names to ``(config, seed) -> task``."""


def streams(seed: int) -> dict[str, int]:
    """Independent seeds for the run's random streams, derived from ``seed``.

    Examples
    --------
    >>> sorted(streams(0))
    ['eval_policy', 'eval_task', 'learner', 'task']
    """
    names = ("task", "learner", "eval_task", "eval_policy")
    children = np.random.SeedSequence(seed).spawn(len(names))
    return {n: int(c.generate_state(1, np.uint32)[0]) for n, c in zip(names, children, strict=True)}
