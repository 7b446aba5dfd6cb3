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
import shutil
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from types import FrameType
from typing import IO, Any

import numpy as np

from agents.loop import Episode, greedy_episode, run_episode
from env.taxi import optimal_return
from lab import optima
from lab.stats import mean_ci
from swarmtree.errors import CheckpointError, ConfigError
from swarmtree.progress import Progress
from swarmtree.run.checkpoints import CHECKPOINT, Resumed, run_state, save
from swarmtree.run.config import RunConfig, streams

RUN_FILES = ("config.json", "episodes.csv", "summary.json", "learning_curve.png", CHECKPOINT)
"""What a run writes into its folder (beside ``tree*.dot`` from ``tree show``)."""


def optimum_of(config: RunConfig) -> dict[str, Any] | None:
    """The exact optimum for the run's task when known (see ``lab.optima``)."""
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

    def __init__(
        self, stream: IO[str], size_name: str, first: int = 1, prior: Prior | None = None
    ) -> None:
        self.stream = stream
        self.first = first
        self.writer = csv.writer(stream, lineterminator="\n")
        if prior is None:
            self.writer.writerow(episode_columns(size_name))
        # the episodes of an interrupted part this run continues (already in the file)
        self.actions: list[int] = [] if prior is None else list(prior.actions)
        self.rewards: list[float] = [] if prior is None else list(prior.rewards)
        self.outcomes: list[str] = [] if prior is None else list(prior.outcomes)
        self.sizes: list[int] = [] if prior is None else list(prior.sizes)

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
class Prior:
    """The interrupted part of a run that ``train(..., continue_interrupted=True)`` goes on
    from: its learner and task generator at the interrupt, and its episodes."""

    resumed: Resumed
    actions: list[int]
    rewards: list[float]
    outcomes: list[str]
    sizes: list[int]
    seconds: float


def interrupted_part(config: RunConfig, out: Path) -> Prior | None:
    """The interrupted run of ``config`` in ``out``, if it can be continued exactly.

    That needs the same configuration, a checkpoint holding the episode log (written on
    every interrupt, before the interrupted run's evaluation, which a job runner may cut
    short), and ``episodes.csv`` with one row per episode of it.  Anything else returns
    ``None`` (the run starts over).
    """
    from swarmtree.run.checkpoints import load_run

    try:
        meta = json.loads((out / "config.json").read_text())
        same = RunConfig.from_dict(meta["config"]) == config
    except (OSError, ValueError, KeyError, TypeError, ConfigError):
        return None
    if not same or meta.get("resumed_from"):
        return None
    try:
        resumed = load_run(out)
    except (OSError, CheckpointError):
        return None
    log = resumed.extra.get("log")
    n = resumed.episodes
    if resumed.config != config or not isinstance(log, dict) or not 0 < n < config.episodes:
        return None
    try:
        with (out / "episodes.csv").open(newline="") as f:
            rows = sum(1 for _ in f) - 1
        prior = Prior(
            resumed,
            [int(a) for a in log["actions"]],
            [float(r) for r in log["rewards"]],
            [str(o) for o in log["outcomes"]],
            [int(z) for z in log["sizes"]],
            float(log["seconds"]),
        )
    except (OSError, KeyError, TypeError, ValueError):
        return None
    lengths = {len(prior.actions), len(prior.rewards), len(prior.outcomes), len(prior.sizes)}
    return prior if lengths == {n} and rows == n else None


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
    """Create ``out``; refuse to overwrite a folder that already holds a run.

    With ``force`` the files of the earlier run (``RUN_FILES`` and DOT files)
    are removed first, so nothing stale is left beside the new run.
    """
    if str(out) == "":
        raise ConfigError("--out must name a folder, not be empty")
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"--out {out} exists and is not a folder")
    holds_run = (out / "summary.json").exists() or (out / "episodes.csv").exists()
    if holds_run and not force:
        raise FileExistsError(
            f"{out} already holds a run; choose another --out or pass --force to overwrite it"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
        if holds_run:
            for name in RUN_FILES:
                (out / name).unlink(missing_ok=True)
            for dot in out.glob("tree*.dot"):
                dot.unlink()
            shutil.rmtree(out / "figures", ignore_errors=True)
    except OSError as error:
        raise ConfigError(f"--out {out}: cannot write there ({error.strerror})") from None


class Interrupts:
    """SIGINT and SIGTERM, deferred: the loop asks ``requested`` between episodes.

    An interrupt that lands in the middle of an episode would leave a learner
    that cannot be checkpointed (a U-Tree holds the episode's samples until it
    ends), so the handlers only record the signal; the run finishes the episode
    it is in, then stops and saves.  Outside the main thread (where handlers
    cannot be installed) nothing is deferred.
    """

    def __init__(self) -> None:
        self.signal: int | None = None
        self._saved: dict[int, Any] = {}

    @property
    def requested(self) -> bool:
        """Whether an interrupt has arrived."""
        return self.signal is not None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signal is None:
            print(
                f"\n{signal.Signals(signum).name}: stopping after the current episode",
                file=sys.stderr,
                flush=True,
            )
        self.signal = signum

    @contextmanager
    def deferred(self) -> Iterator[Interrupts]:
        """Install the handlers for the duration of the block."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        for number in (signal.SIGINT, signal.SIGTERM):
            self._saved[number] = signal.signal(number, self._handle)
        try:
            yield self
        finally:
            for saved, handler in self._saved.items():
                signal.signal(saved, handler)

    @property
    def exit_code(self) -> int:
        """128 + the signal number (130 for SIGINT), 0 without an interrupt."""
        return 0 if self.signal is None else 128 + self.signal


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
    interrupts: Interrupts | None = None,
    continue_interrupted: bool = False,
) -> dict[str, Any]:
    """Run ``config``, write the run folder ``out``, return the summary.

    With ``continue_interrupted``, a run of the same configuration that was interrupted
    in ``out`` goes on from its checkpoint to ``config.episodes`` in all, as if it had
    never stopped (the same episodes, learner and summary; ``interrupted_part``);
    without such a run it starts from scratch.

    With ``resume``, the saved learner and task generator continue for
    ``config.episodes`` more episodes (numbered on from the checkpoint's).
    SIGINT or SIGTERM stops learning after the current episode; what was
    learned so far is still evaluated and saved, marked ``interrupted`` (the
    summary's ``signal`` names which).  ``give_up`` stops runs that do not
    learn or whose learner outgrows a size (sweeps use it to skip thresholds
    that never learn or explode); the summary is then marked ``stopped_early``
    with the reason, and has no greedy evaluation.
    """
    prior = interrupted_part(config, out) if continue_interrupted and resume is None else None
    continued: list[dict[str, Any]] = []
    if prior is None:
        prepare_out_dir(out, force)
    else:
        continued = json.loads((out / "config.json").read_text()).get("continued", [])
        (out / "summary.json").unlink(missing_ok=True)
    seeds = streams(config.seed)
    task = config.make_task(seeds["task"])
    done_before = 0
    if prior is not None:
        learner = prior.resumed.learner
        task.np_random = prior.resumed.task_rng
    elif resume is None:
        learner = config.make_learner(task, np.random.default_rng(seeds["learner"]))
    else:
        learner, done_before = resume.learner, resume.episodes
        task.np_random = resume.task_rng
    started = datetime.now(UTC).isoformat(timespec="seconds")
    already = 0 if prior is None else len(prior.actions)
    if prior is not None:
        continued.append({"after_episode": already, "at": started})
    meta: dict[str, Any] = {
        "config": asdict(config),
        "resumed_from": None if resume is None else str(resume.path),
        "first_episode": done_before + 1,
        "seeds": seeds,
        "versions": versions(),
        "command": argv if argv is not None else sys.argv,
        "started": started,
        "feature_names": list(task.feature_names),
    }
    if continued:
        meta["continued"] = continued
    (out / "config.json").write_text(json.dumps(meta, indent=2) + "\n")

    stops = interrupts or Interrupts()
    stopped_early = False
    stop_reason = ""
    t0 = time.perf_counter()
    # Signals stay deferred until the checkpoint is saved: a SIGTERM right after the
    # last episode (a job runner stopping its workers) must not lose the run so far.
    with stops.deferred():
        with (
            (out / "episodes.csv").open("w" if prior is None else "a", newline="") as stream,
            Progress(config.episodes, config.name, "ep", enabled=progress) as bar,
        ):
            log = EpisodeLog(stream, learner.size_name, first=done_before + 1, prior=prior)
            for i in range(already, config.episodes):
                episode = run_episode(learner, task)
                log.add(episode, learner.size, learner.epsilon)
                if give_up is not None:
                    stop_reason = give_up.check(i + 1, config.episodes, log.actions, learner.size)
                    if stop_reason:
                        stopped_early = True
                        break
                bar.update(i + 1, actions=f"{_recent_mean(log.actions):.1f}", size=learner.size)
                if stops.requested:
                    break
        train_seconds = time.perf_counter() - t0 + (0.0 if prior is None else prior.seconds)
        interrupted = stops.requested

        done = len(log.actions)
        if checkpoint or interrupted:
            # an interrupted run always keeps what continuing it needs
            state = run_state(
                config,
                learner,
                done_before + done,
                task.feature_names,
                task.action_names,
                task.np_random,
            )
            if interrupted and resume is None:
                state["log"] = {
                    "actions": np.array(log.actions, dtype=np.int64),
                    "rewards": np.array(log.rewards, dtype=np.float64),
                    "outcomes": list(log.outcomes),
                    "sizes": np.array(log.sizes, dtype=np.int64),
                    "seconds": train_seconds,
                }
            save(out / CHECKPOINT, state)
        else:
            (out / CHECKPOINT).unlink(missing_ok=True)  # an interrupted part's, now stale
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
        "signal": signal.Signals(stops.signal).name if stops.signal is not None else None,
        "stopped_early": stopped_early,
        "stop_reason": stop_reason,
        "steps": int(sum(log.actions)),
        "train_seconds": train_seconds,
        "steps_per_second": sum(log.actions) / train_seconds if train_seconds > 0 else None,
        learner.size_name: learner.size,
    }
    summary.update(learner.summary())
    episodes = [
        Episode(a, r, o, False)
        for a, r, o in zip(log.actions, log.rewards, log.outcomes, strict=True)
    ]
    summary.update(phase_summary("test", episodes[-test_n:] if test_n else []))
    summary.update(phase_summary("learn", episodes[: done - test_n]))
    summary.update(phase_summary("all", episodes))

    if config.greedy_episodes and done and not stopped_early:
        eval_task = config.make_task(seeds["eval_task"])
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

    from lab.plots import learning_curve  # matplotlib loads only when a run plots

    learning_curve(
        log.actions,
        log.sizes,
        summary,
        out / "learning_curve.png",
        size_name=learner.size_name,
        first=done_before + 1,
    )
    return summary


def _recent_mean(actions: list[int], window: int = 100) -> float:
    recent = actions[-window:]
    return sum(recent) / len(recent) if recent else math.nan


def read_summary(path: Path) -> dict[str, Any]:
    """The ``summary.json`` of a run folder; ``ConfigError`` if there is none."""
    file = path / "summary.json" if path.is_dir() else path
    try:
        data = json.loads(file.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: not a run folder (no summary.json)") from None
    except (OSError, ValueError) as error:
        raise ConfigError(f"{file}: cannot be read as a run summary ({error})") from None
    if not isinstance(data, dict) or "name" not in data:
        raise ConfigError(f"{file}: not a run summary")
    return data


def format_summary(summary: dict[str, Any], out: Path) -> str:
    """A few lines for the terminal; summary.json holds everything."""

    def ci(key: str) -> str:
        lo, hi = summary[key + "_ci95"]
        return f"{summary[key + '_mean']:.3f} [{lo:.3f}, {hi:.3f}]"

    size = "leaves" if "leaves" in summary else "states"
    lines = [
        f"{summary['name']}: {summary['episodes']} episodes, {summary['steps']} steps "
        f"in {summary['train_seconds']:.1f} s, {summary[size]} {size}"
    ]
    if summary["interrupted"]:
        lines.append("  INTERRUPTED: results cover the episodes completed")
    if summary.get("stopped_early"):
        lines.append(f"  STOPPED EARLY: {summary.get('stop_reason', '')}")
    if summary.get("test_episodes"):
        lines.append(
            f"  test phase ({summary['test_episodes']} ep.): actions {ci('test_actions')}, "
            f"reward {ci('test_reward')}"
        )
    if "greedy_actions_mean" in summary:
        lines.append(
            f"  greedy ({summary['greedy_episodes']} ep.):    actions {ci('greedy_actions')}, "
            f"reward {ci('greedy_reward')}"
        )
    best = summary.get("optimum") or {}
    if "expected_actions" in best:
        ratio = summary.get("greedy_actions_over_optimum")
        extra = f" (greedy / optimum = {ratio:.4f})" if ratio is not None else ""
        lines.append(f"  optimum: {best['expected_actions']:.4f} actions{extra}")
    if "expected_return" in best:
        lines.append(f"  optimum: mean return {best['expected_return']:.4f}")
    lines.append(f"  saved in {out}/")
    return "\n".join(lines)
