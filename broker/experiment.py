"""One experiment run: train a learner on a task, evaluate it, save everything.

A run folder holds

* ``config.json``: the resolved configuration, versions and the command line;
* ``episodes.csv``: one row per learning episode (written as the run goes);
* ``summary.json``: test-phase and greedy-evaluation figures, with 95%
  confidence intervals, beside the exact optimum when it is known;
* ``learning_curve.png``: actions per episode and states (or leaves) over the episodes;
* ``learner.ckpt``: the final checkpoint (learner, task generator, run
  configuration), from which ``swarmtree run --resume`` continues and which
  ``swarmtree tree show`` draws.

The protocol is the thesis's (sec. 4.6): the *test phase* is the last
``test_fraction`` of the episodes, during which learning continues; the
greedy evaluation is a separate set of episodes with learning off, on its own
random streams.
"""

from __future__ import annotations

import csv
import json
import math
import platform
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import IO, Any

import numpy as np
from tqdm import tqdm

from agents.checkpoint import CheckpointError, rng_from_state, rng_state
from agents.ensemble import Ensemble
from agents.errors import ConfigError
from agents.learners import restore
from agents.loop import Episode, Learner, Task, greedy_episode, run_episode
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.learner import UTree, UTreeConfig
from broker import checkpoints, optima
from broker.stats import mean_ci
from env.football.game import FootballConfig, SingleLearnerTask, parse_opponents
from env.taxi import TaxiTask, optimal_return

OPPONENT_CHOICES = ("static", "offender", "midfielder", "intelligent")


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
    """Key of ``LEARNERS``."""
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
        if self.learner not in LEARNERS:
            raise ConfigError(f"unknown learner {self.learner!r}; valid: {', '.join(LEARNERS)}")
        if self.episodes < 1:
            raise ConfigError(f"episodes must be at least 1, got {self.episodes}")
        if not 0.0 < self.test_fraction <= 1.0:
            raise ConfigError(f"test_fraction must lie in (0, 1], got {self.test_fraction}")
        if self.greedy_episodes < 0:
            raise ConfigError(f"greedy_episodes must be >= 0, got {self.greedy_episodes}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        object.__setattr__(
            self,
            "members",
            tuple((str(name), None if t is None else float(t)) for name, t in self.members),
        )
        if self.learner == "ensemble":
            if not self.members:
                raise ConfigError("--learner ensemble needs --members, e.g. sands:0.01,smgr:0.1")
            self.member_configs()  # validates the criteria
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
        return tuple(replace(self.utree, criterion=c, threshold=t) for c, t in self.members)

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
            fields["utree"] = UTreeConfig(**fields.get("utree", {}))
            fields["members"] = tuple(tuple(m) for m in fields.get("members", ()))
            return cls(**fields)
        except TypeError as error:
            raise ConfigError(f"invalid run configuration ({error})") from None


def _football_task(config: RunConfig, seed: int) -> Task:
    return SingleLearnerTask(config.football(), seed)


def _taxi_task(config: RunConfig, seed: int) -> Task:
    return TaxiTask(seed)


TASKS: dict[str, Callable[[RunConfig, int], Task]] = {
    "football": _football_task,
    "taxi": _taxi_task,
}


def _sarsa(config: RunConfig, task: Task, rng: np.random.Generator) -> Learner:
    return Sarsa(task.n_actions, config.sarsa, rng)


def _utree(config: RunConfig, task: Task, rng: np.random.Generator) -> Learner:
    return UTree(len(task.feature_names), task.n_actions, config.utree, rng, config.sarsa)


def _ensemble(config: RunConfig, task: Task, rng: np.random.Generator) -> Learner:
    return Ensemble(
        len(task.feature_names), task.n_actions, config.member_configs(), rng, config.sarsa
    )


LEARNERS: dict[str, Callable[[RunConfig, Task, np.random.Generator], Learner]] = {
    "sarsa": _sarsa,
    "utree": _utree,
    "ensemble": _ensemble,
}


def streams(seed: int) -> dict[str, int]:
    """Independent seeds for the run's random streams, derived from ``seed``."""
    names = ("task", "learner", "eval_task", "eval_policy")
    children = np.random.SeedSequence(seed).spawn(len(names))
    return {n: int(c.generate_state(1, np.uint32)[0]) for n, c in zip(names, children, strict=True)}


def optimum_of(config: RunConfig) -> dict[str, Any] | None:
    """The exact optimum for the run's task when known (see ``broker.optima``)."""
    if config.task == "taxi":
        return {"expected_return": optimal_return(), "source": "value iteration on Taxi-v4's P"}
    record = optima.football_optimum(config.football().opponents)
    if record is None:
        return None
    return {
        "expected_actions": record["expected_actions"],
        "source": "value iteration (env.football.optimum)",
    }


def episode_columns(size_name: str) -> tuple[str, ...]:
    """Columns of ``episodes.csv``; ``size_name`` is ``states`` or ``leaves``."""
    return ("episode", "actions", "reward", "outcome", "truncated", size_name, "epsilon")


class EpisodeLog:
    """Per-episode records, kept in memory and streamed to ``episodes.csv``."""

    def __init__(self, stream: IO[str], size_name: str, first: int = 1) -> None:
        self.stream = stream
        self.first = first
        self.writer = csv.writer(stream, lineterminator="\n")
        self.writer.writerow(episode_columns(size_name))
        self.actions: list[int] = []
        self.rewards: list[float] = []
        self.outcomes: list[str] = []
        self.sizes: list[int] = []

    def add(self, episode: Episode, size: int, epsilon: float) -> None:
        """Record one episode."""
        n = len(self.actions) + self.first
        self.actions.append(episode.actions)
        self.rewards.append(episode.reward)
        self.outcomes.append(episode.outcome)
        self.sizes.append(size)
        self.writer.writerow(
            (
                n,
                episode.actions,
                f"{episode.reward:.6g}",
                episode.outcome,
                int(episode.truncated),
                size,
                f"{epsilon:.6g}",
            )
        )
        if n % 1000 == 0:
            self.stream.flush()


@dataclass(frozen=True)
class GiveUp:
    """When a run is not worth finishing (used by sweeps)."""

    after: float = 0.2
    """Fraction of the episodes after which learning must have started."""
    max_actions: float = 900.0
    """...: the last 1,000 episodes must average at most this many actions."""
    max_size: int = 30_000
    """The learner may never hold more states or leaves than this (memory)."""

    def check(self, done: int, total: int, actions: list[int], size: int) -> str:
        """The reason to stop after ``done`` of ``total`` episodes, or ``""``."""
        if size > self.max_size:
            return f"over {self.max_size:,} leaves or states"
        if done == int(self.after * total):
            recent = actions[-1000:]
            if sum(recent) / len(recent) > self.max_actions:
                return f"over {self.max_actions:g} actions per episode after {done:,} episodes"
        return ""


CHECKPOINT = "learner.ckpt"


def run_state(config: RunConfig, learner: Learner, task: Task, episodes: int) -> dict[str, Any]:
    """A run checkpoint: configuration, episodes done, task generator, learner."""
    return {
        "kind": "run",
        "config": config.to_dict(),
        "episodes": episodes,
        "feature_names": list(task.feature_names),
        "action_names": list(task.action_names),
        "task_rng": rng_state(task.np_random),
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


def load_run(path: Path) -> Resumed:
    """Load a run checkpoint (a file, or a run folder holding ``learner.ckpt``)."""
    file = path / CHECKPOINT if path.is_dir() else path
    state = checkpoints.load(file)
    if state.get("kind") != "run":
        raise CheckpointError(f"{file} is a checkpoint but not of a run")
    try:
        config = RunConfig.from_dict(state["config"])
    except (KeyError, ConfigError) as error:
        raise CheckpointError(f"{file}: invalid run configuration ({error})") from None
    learner = restore(state.get("learner") or {})
    names: list[list[str]] = []
    for key in ("feature_names", "action_names"):
        value = state.get(key)
        if not (isinstance(value, list) and all(isinstance(x, str) for x in value)):
            raise CheckpointError(f"{file}: {key} must be a list of strings")
        names.append(value)
    episodes = state.get("episodes")
    if type(episodes) is not int or episodes < 0:
        raise CheckpointError(f"{file}: the episode counter must be a non-negative integer")
    return Resumed(
        config, learner, rng_from_state(state.get("task_rng")), episodes, names[0], names[1], file
    )


def phase_summary(prefix: str, episodes: list[Episode]) -> dict[str, Any]:
    """Mean actions and reward with 95% intervals, outcome counts, score ratio."""
    actions = [e.actions for e in episodes]
    rewards = [e.reward for e in episodes]
    outcomes = [e.outcome for e in episodes]
    a_mean, a_lo, a_hi = mean_ci(actions)
    r_mean, r_lo, r_hi = mean_ci(rewards)
    counts = Counter(o or "none" for o in outcomes)
    conceded = counts.get("opponent_left", 0) + counts.get("opponent_right", 0)
    return {
        f"{prefix}_episodes": len(actions),
        f"{prefix}_actions_mean": a_mean,
        f"{prefix}_actions_ci95": [a_lo, a_hi],
        f"{prefix}_reward_mean": r_mean,
        f"{prefix}_reward_ci95": [r_lo, r_hi],
        f"{prefix}_outcomes": dict(sorted(counts.items())),
        f"{prefix}_score_ratio": counts.get("learner_left", 0) / conceded if conceded else None,
    }


def versions() -> dict[str, str]:
    """Versions of Python and the packages that shape results."""
    found = {"python": platform.python_version()}
    for package in ("swarmtree", "numpy", "pettingzoo", "gymnasium", "scipy"):
        try:
            found[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            found[package] = "not installed"
    return found


def prepare_out_dir(out: Path, force: bool) -> None:
    """Create ``out``; refuse to overwrite a folder that already holds a run."""
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} exists and is not a folder")
    holds_run = (out / "summary.json").exists() or (out / "episodes.csv").exists()
    if holds_run and not force:
        raise FileExistsError(
            f"{out} already holds a run; choose another --out or pass --force to overwrite it"
        )
    out.mkdir(parents=True, exist_ok=True)


@contextmanager
def _progress(total: int, enabled: bool, label: str) -> Iterator[tqdm[Any]]:
    bar = tqdm(
        total=total,
        desc=label,
        unit="ep",
        disable=None if enabled else True,
        mininterval=0.5,
        dynamic_ncols=True,
        file=sys.stderr,
    )
    try:
        yield bar
    finally:
        bar.close()


def train(
    config: RunConfig,
    out: Path,
    *,
    progress: bool = True,
    force: bool = False,
    argv: list[str] | None = None,
    resume: Resumed | None = None,
    checkpoint: bool = True,
    give_up: GiveUp | None = None,
) -> dict[str, Any]:
    """Run ``config``, write the run folder ``out``, return the summary.

    With ``resume``, the saved learner and task generator continue for
    ``config.episodes`` more episodes (numbered on from the checkpoint's).
    A KeyboardInterrupt stops learning after the current episode; what was
    learned so far is still evaluated and saved, marked ``interrupted``.
    ``give_up`` stops runs that do not learn or whose learner outgrows a size
    (sweeps use it to skip thresholds that never learn or explode); the
    summary is then marked ``stopped_early`` with the reason, and has no
    greedy evaluation.
    """
    prepare_out_dir(out, force)
    seeds = streams(config.seed)
    task = TASKS[config.task](config, seeds["task"])
    done_before = 0
    if resume is None:
        learner = LEARNERS[config.learner](config, task, np.random.default_rng(seeds["learner"]))
    else:
        learner, done_before = resume.learner, resume.episodes
        task.np_random = resume.task_rng
    started = datetime.now(UTC).isoformat(timespec="seconds")
    meta = {
        "config": asdict(config),
        "resumed_from": None if resume is None else str(resume.path),
        "first_episode": done_before + 1,
        "seeds": seeds,
        "versions": versions(),
        "command": argv if argv is not None else sys.argv,
        "started": started,
        "feature_names": list(task.feature_names),
    }
    (out / "config.json").write_text(json.dumps(meta, indent=2) + "\n")

    interrupted = stopped_early = False
    stop_reason = ""
    t0 = time.perf_counter()
    with (
        (out / "episodes.csv").open("w", newline="") as stream,
        _progress(config.episodes, progress, config.name) as bar,
    ):
        log = EpisodeLog(stream, learner.size_name, first=done_before + 1)
        try:
            for i in range(config.episodes):
                episode = run_episode(learner, task)
                log.add(episode, learner.size, getattr(learner, "epsilon", math.nan))
                if give_up is not None:
                    stop_reason = give_up.check(i + 1, config.episodes, log.actions, learner.size)
                    if stop_reason:
                        stopped_early = True
                        break
                if (i + 1) % 500 == 0:
                    bar.update(500)
                    recent = log.actions[-500:]
                    bar.set_postfix(
                        actions=f"{sum(recent) / len(recent):.1f}", size=learner.size, refresh=False
                    )
        except KeyboardInterrupt:
            interrupted = True
    train_seconds = time.perf_counter() - t0

    done = len(log.actions)
    if checkpoint:
        checkpoints.save(out / CHECKPOINT, run_state(config, learner, task, done_before + done))
    test_n = max(1, round(done * config.test_fraction)) if done else 0
    summary: dict[str, Any] = {
        "name": config.name,
        "task": config.task,
        "learner": config.learner,
        "opponents": config.opponents if config.task == "football" else None,
        "seed": config.seed,
        "method": config.method,
        "episodes": done,
        "first_episode": done_before + 1,
        "interrupted": interrupted,
        "stopped_early": stopped_early,
        "stop_reason": stop_reason,
        "steps": int(sum(log.actions)),
        "train_seconds": train_seconds,
        "steps_per_second": sum(log.actions) / train_seconds if train_seconds > 0 else None,
        learner.size_name: learner.size,
    }
    if isinstance(learner, UTree):
        summary.update(
            criterion=learner.config.criterion,
            threshold=learner.threshold,
            depth=learner.tree.depth(),
            splits=learner.splits,
        )
    if isinstance(learner, Ensemble):
        summary.update(
            members=[[t.config.criterion, t.threshold] for t in learner.trees],
            member_leaves=[t.size for t in learner.trees],
            leaves_per_tree=learner.size / len(learner.trees),
        )
    episodes = [
        Episode(a, r, o, False)
        for a, r, o in zip(log.actions, log.rewards, log.outcomes, strict=True)
    ]
    summary.update(phase_summary("test", episodes[-test_n:] if test_n else []))
    summary.update(phase_summary("learn", episodes[: done - test_n]))
    summary.update(phase_summary("all", episodes))

    if config.greedy_episodes and done and not stopped_early:
        eval_task = TASKS[config.task](config, seeds["eval_task"])
        eval_rng = np.random.default_rng(seeds["eval_policy"])
        greedy = [
            greedy_episode(learner, eval_task, eval_rng) for _ in range(config.greedy_episodes)
        ]
        summary.update(phase_summary("greedy", greedy))

    best = optimum_of(config)
    summary["optimum"] = best
    if best and "expected_actions" in best and "greedy_actions_mean" in summary:
        summary["greedy_actions_over_optimum"] = (
            summary["greedy_actions_mean"] / best["expected_actions"]
        )
        summary["test_actions_over_optimum"] = (
            summary["test_actions_mean"] / best["expected_actions"]
        )
    if best and "expected_return" in best and "greedy_reward_mean" in summary:
        summary["greedy_return_minus_optimum"] = (
            summary["greedy_reward_mean"] - best["expected_return"]
        )
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    from broker.plots import learning_curve  # matplotlib loads only when a run plots

    learning_curve(
        log.actions,
        log.sizes,
        summary,
        out / "learning_curve.png",
        size_name=learner.size_name,
        first=done_before + 1,
    )
    return summary
