"""What the reproductions of chapters 4 and 5 run: their plans.

``Chapter4Plan`` (``lab.chapter4``: every method against every opponent, the
threshold sweep, the main runs) and ``Chapter5Plan`` (``lab.chapter5``:
individual trees, ensembles and CLASS against the intelligent opponent, built on
the chapter-4 machinery through ``Chapter5Plan.sweep_plan``).  Their own module,
below the reproductions and their reports, which all read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from swarmtree.errors import ConfigError

METHODS = ("sarsa", "ks", "igr", "uks", "uigr", "sands", "smgr", "var")
OPPONENTS = ("static", "offender", "midfielder")


@dataclass(frozen=True)
class Chapter4Plan:
    """What ``chapter4`` runs."""

    out: Path
    """Output folder (runs, CSV, report)."""
    episodes: int = 100_000
    """Episodes per main run (thesis: 100,000)."""
    seeds: int = 3
    """Seeds per (method, opponent, threshold) in the main runs (thesis: 30)."""
    thresholds: int = 1
    """Thresholds per criterion taken from the best range (thesis: 10)."""
    opponents: tuple[str, ...] = OPPONENTS
    methods: tuple[str, ...] = METHODS
    workers: int = 2
    """Processes running runs in parallel."""
    sweep_points: int = 5
    """Grid points per criterion and opponent in the sweep."""
    sweep_episodes: int | None = None
    """Episodes per sweep run (default: ``episodes``)."""
    sweep_seed: int = 1000
    """Seed of the sweep runs (kept apart from the main seeds 0, 1, ...)."""
    tolerance: float = 0.02
    """Relative distance from the best test-phase actions that counts as 'best range'."""
    preset_thresholds: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    """Thresholds per opponent and criterion that skip the sweep (from a thresholds.json)."""
    greedy_episodes: int = 1000
    keep_checkpoints: bool = False
    report_only: bool = False
    """Write the report from the main runs finished so far; run nothing new."""
    reward_preset: str = "ch4"
    """Rewards of every run (chapter 5: ``ch5``)."""
    epsilon: float = 0.2
    """Initial exploration rate (chapter 5: 0.1)."""
    epsilon_decay_per: str = "episode"
    """Epsilon decays after every ``episode`` (thesis) or every ``step``."""
    examine: str = "all"
    """The leaves a processing phase examines (``UTreeConfig.examine``): ``all``
    (thesis) or ``changed`` (only leaves that gained samples, the code before issue 9)."""
    compare_with: Path | None = None
    """An earlier reproduction's ``runs.csv``: the report adds its runs beside these
    (section *Before and after*)."""
    sweep_metric: str = "actions"
    """What the sweep minimises: test-phase ``actions`` per episode (chapter 4,
    where every episode ends with the learner's score or the step limit) or
    minus the test-phase ``reward`` (chapter 5, where short episodes can mean
    the opponent scoring fast)."""

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ConfigError(f"unknown methods {', '.join(bad)}; valid: {', '.join(METHODS)}")
        bad = [o for o in self.opponents if o not in (*OPPONENTS, "intelligent")]
        if bad:
            raise ConfigError(
                f"unknown opponents {', '.join(bad)}; valid: {', '.join(OPPONENTS)}, intelligent"
            )
        if self.sweep_metric not in ("actions", "reward"):
            raise ConfigError(f"sweep_metric {self.sweep_metric!r}; valid: actions, reward")
        for name in ("episodes", "seeds", "thresholds", "workers", "sweep_points"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")


CRITERIA5 = ("sands", "smgr", "var")


@dataclass(frozen=True)
class Chapter5Plan:
    """What ``chapter5`` runs."""

    out: Path
    episodes: int = 100_000
    """Learning episodes of individual and ensemble runs."""
    seeds: int = 3
    workers: int = 2
    sweep_points: int = 5
    sweep_episodes: int | None = None
    class_episodes: int = 30_000
    """Test episodes of each CLASS tree (thesis: 30,000)."""
    criteria: tuple[str, ...] = CRITERIA5
    greedy_episodes: int = 1000
    preset_thresholds: dict[str, list[float]] = field(default_factory=dict)
    """Two thresholds per criterion that skip the sweep."""
    examine: str = "all"
    """The leaves a processing phase examines: ``all`` (thesis) or ``changed``."""
    report_only: bool = False
    """Write the report from the runs finished so far; start no individual,
    ensemble or CLASS run (the sweep must be complete)."""
    compare_with: Path | None = None
    """An earlier reproduction's ``runs.csv``: the report adds its runs beside these
    (section *Before and after*)."""

    def __post_init__(self) -> None:
        bad = [c for c in self.criteria if c not in CRITERIA5]
        if bad:
            raise ConfigError(f"unknown criteria {', '.join(bad)}; valid: {', '.join(CRITERIA5)}")
        if len(self.criteria) < 2:
            raise ConfigError("chapter 5 pairs criteria: give at least two")

    def sweep_plan(self) -> Chapter4Plan:
        """The chapter-4 machinery set to the chapter-5 protocol."""
        return Chapter4Plan(
            out=self.out,
            episodes=self.episodes,
            seeds=self.seeds,
            thresholds=2,
            opponents=("intelligent",),
            methods=self.criteria,
            workers=self.workers,
            sweep_points=self.sweep_points,
            sweep_episodes=self.sweep_episodes,
            preset_thresholds={"intelligent": dict(self.preset_thresholds)},
            greedy_episodes=self.greedy_episodes,
            keep_checkpoints=True,
            reward_preset="ch5",
            epsilon=0.1,
            sweep_metric="reward",
            examine=self.examine,
            report_only=self.report_only,
        )
