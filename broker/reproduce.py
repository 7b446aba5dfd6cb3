"""Reproductions of the thesis's experiments: many runs on several processes.

``chapter4`` follows thesis sec. 4.6: every method against every opponent
kind, 100,000 episodes per run, the last 10% the test phase with learning
continuing.  Confidence thresholds come from a sweep, as in the thesis: each
criterion is first run on a log-spaced grid of thresholds (one seed); the
*best range* is the run of neighbouring grid points whose test-phase actions
lie within ``tolerance`` of the best; it is divided into ``thresholds``
equal regions (in log space) whose centres are the thresholds of the main
runs, each run with every seed.

Every run is an ordinary run folder under ``OUT/runs``; a run whose folder
already holds a summary of the same configuration is not repeated, so an
interrupted reproduction continues where it stopped.  The report is written
by ``broker.report4``.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from agents.errors import ConfigError
from agents.sarsa import SarsaConfig
from agents.utree.criteria import CRITERIA
from agents.utree.learner import UTreeConfig
from broker.experiment import GiveUp, Resumed, RunConfig, load_run, run_state, train

METHODS = ("sarsa", "ks", "igr", "uks", "uigr", "sands", "smgr", "var")
OPPONENTS = ("static", "offender", "midfielder")

# Log-spaced sweep ranges, set from the score scales measured on football leaves
# (docs/results/chapter4.md, "Threshold sweep").
SWEEP_RANGES: dict[str, tuple[float, float]] = {
    "ks": (0.1, 4.0),
    "uks": (0.1, 4.0),
    "igr": (0.003, 0.8),
    "uigr": (0.003, 0.8),
    "sands": (0.003, 0.1),
    "smgr": (0.02, 1.0),
    "var": (0.001, 0.05),
}
GIVE_UP = GiveUp(after=0.2, max_actions=900.0, max_size=30_000)
"""Sweep runs stop when still averaging over 900 actions after 20% of their episodes,
or when their tree outgrows 30,000 leaves (20 times the thesis's largest)."""
MAX_EXTENSIONS = 3
"""Rounds of sweep points added beyond an edge where the best lies on it, or between
an exploding and a non-starting neighbour where every point failed."""
MAIN_GIVE_UP = GiveUp(after=1.0, max_actions=math.inf, max_size=60_000)
"""Main U-Tree runs stop only when their tree passes 60,000 leaves (memory).  Flat
SARSA runs never stop: its table of visited states (about 3 million against
midfielders) is the anchor and fits in memory."""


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


@dataclass(frozen=True)
class Job:
    """One run of a reproduction."""

    stage: str  # "sweep" or "main"
    method: str
    opponent: str
    threshold: float | None
    seed: int
    config: RunConfig
    out: Path
    checkpoint: bool = False
    give_up: GiveUp | None = None
    class_inputs: tuple[Path, Path] | None = None
    """Run folders to combine by CLASS first; the run then continues the result."""

    @property
    def cost(self) -> float:
        """Rough relative cost, to start the longest runs first."""
        base = {"static": 1.0, "offender": 1.5, "midfielder": 3.0}.get(self.opponent, 2.0)
        if self.config.learner == "ensemble":
            base *= len(self.config.members)
        if self.method in ("ks", "uks"):
            base *= 2.5
        if self.method == "sarsa":
            base *= 0.3 if self.opponent == "static" else 4.0
        return base * self.config.episodes


def run_config(
    method: str,
    opponent: str,
    threshold: float | None,
    seed: int,
    episodes: int,
    greedy_episodes: int,
    reward_preset: str = "ch4",
    epsilon: float = 0.2,
    epsilon_decay_per: str = "episode",
) -> RunConfig:
    """The run configuration of a method in the thesis's protocol (ch. 4 by default)."""
    sarsa = SarsaConfig(epsilon=epsilon, epsilon_decay_per=epsilon_decay_per)
    if method == "sarsa":
        return RunConfig(
            opponents=opponent,
            learner="sarsa",
            episodes=episodes,
            seed=seed,
            greedy_episodes=greedy_episodes,
            reward_preset=reward_preset,
            sarsa=sarsa,
        )
    return RunConfig(
        opponents=opponent,
        learner="utree",
        episodes=episodes,
        seed=seed,
        greedy_episodes=greedy_episodes,
        reward_preset=reward_preset,
        sarsa=sarsa,
        utree=UTreeConfig(criterion=method, threshold=threshold),
    )


def sweep_grid(method: str, points: int) -> list[float]:
    """Log-spaced thresholds over the method's sweep range, rounded to 3 digits."""
    lo, hi = SWEEP_RANGES[method]
    grid = np.geomspace(lo, hi, points) if points > 1 else np.array([math.sqrt(lo * hi)])
    return [float(f"{t:.3g}") for t in grid]


def _job_dir(
    root: Path, stage: str, method: str, opponent: str, threshold: float | None, seed: int
) -> Path:
    label = "none" if threshold is None else f"{threshold:g}"
    return root / "runs" / stage / opponent / method / f"t{label}-s{seed}"


def _completed(job: Job) -> dict[str, Any] | None:
    try:
        meta = json.loads((job.out / "config.json").read_text())
        summary = json.loads((job.out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    try:
        same = RunConfig.from_dict(meta["config"]) == job.config
    except (KeyError, TypeError, ConfigError):
        return None
    if not same or summary.get("interrupted"):
        return None
    return dict(summary)


def run_job(job: Job) -> dict[str, Any]:
    """Run one job (or read its earlier result); return its summary."""
    done = _completed(job)
    if done is not None:
        return done
    resume = None
    stages: dict[str, Any] = {}
    if job.class_inputs is not None:
        resume, stages = _class_start(job)
    summary = train(
        job.config,
        job.out,
        progress=False,
        force=True,
        argv=["swarmtree", "reproduce"],
        checkpoint=job.checkpoint,
        give_up=job.give_up,
        resume=resume,
    )
    if stages:
        summary["class"] = stages
        (job.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _class_start(job: Job) -> tuple[Resumed, dict[str, Any]]:
    """CLASS on the job's two input runs, saved in its folder; the run to resume."""
    from agents.classtree.pipeline import run_class
    from agents.utree.learner import UTree
    from broker import checkpoints

    assert job.class_inputs is not None
    job.out.mkdir(parents=True, exist_ok=True)
    path = job.out / "class.ckpt"
    first, second = (load_run(p) for p in job.class_inputs)
    assert isinstance(first.learner, UTree) and isinstance(second.learner, UTree)
    result = run_class(first.learner, second.learner, seed=job.seed)
    stages = {**result.stages, "reduction": result.reduction}

    class _Task:
        feature_names = tuple(first.feature_names)
        action_names = tuple(first.action_names)
        np_random = first.task_rng

    state = run_state(first.config, result.learner, _Task(), first.episodes)  # type: ignore[arg-type]
    state["class"] = stages
    checkpoints.save(path, state)
    return load_run(path), stages


def _job_main(job: Job) -> None:
    """Body of a job's own process: run it; on an exception leave ``<folder>.error.txt``."""
    try:
        run_job(job)
    except BaseException as error:  # the parent records the failure from the file
        _error_file(job).parent.mkdir(parents=True, exist_ok=True)
        _error_file(job).write_text(f"{type(error).__name__}: {error}\n")
        raise


def _error_file(job: Job) -> Path:
    return job.out.with_name(job.out.name + ".error.txt")


def _failure(job: Job, exitcode: int | None) -> dict[str, Any]:
    error = _error_file(job)
    reason = error.read_text().strip() if error.exists() else f"process exit code {exitcode}"
    if exitcode is not None and exitcode < 0:
        reason += f" (killed by signal {-exitcode}; out of memory?)"
    return no_result(reason)


def no_result(reason: str, not_run: bool = False) -> dict[str, Any]:
    """The summary of a run that produced none: it failed, or (``not_run``) never started."""
    return {
        "failed": True,
        "not_run": not_run,
        "error": reason,
        "stopped_early": True,
        "test_actions_mean": math.nan,
        "episodes": 0,
    }


def run_jobs(jobs: Sequence[Job], workers: int, label: str) -> list[tuple[Job, dict[str, Any]]]:
    """Run ``jobs`` on ``workers`` processes, longest first; results in job order.

    Every job runs in a process of its own, so one that crashes or is killed
    (say, for memory) is recorded as failed and the others go on.  With one
    worker, jobs run in this process and errors propagate.
    """
    results: dict[int, dict[str, Any]] = {}
    pending = []
    for i, job in enumerate(jobs):
        done = _completed(job)
        if done is not None:
            results[i] = done
        else:
            pending.append(i)
    pending.sort(key=lambda i: -jobs[i].cost)
    bar = tqdm(total=len(jobs), initial=len(results), desc=label, unit="run", dynamic_ncols=True)
    try:
        if workers == 1:
            for i in pending:
                results[i] = run_job(jobs[i])
                bar.update(1)
        else:
            context = multiprocessing.get_context("fork")
            running: dict[int, multiprocessing.process.BaseProcess] = {}
            while pending or running:
                while pending and len(running) < workers:
                    i = pending.pop(0)
                    started = context.Process(target=_job_main, args=(jobs[i],), daemon=False)
                    started.start()
                    running[i] = started
                wait([p.sentinel for p in running.values()])
                for i, process in list(running.items()):
                    if process.exitcode is None:
                        continue
                    process.join()
                    del running[i]
                    done = _completed(jobs[i])
                    results[i] = done if done is not None else _failure(jobs[i], process.exitcode)
                    bar.update(1)
    finally:
        bar.close()
    return [(job, results[i]) for i, job in enumerate(jobs)]


def best_range(
    points: Sequence[tuple[float, float]], tolerance: float
) -> tuple[float, float, float]:
    """From ``(threshold, test actions)`` sweep points: ``(low, high, best)``.

    The best range is the run of neighbouring grid points around the best
    whose actions lie within ``tolerance`` (relative) of the best.

    Examples
    --------
    >>> best_range([(1.0, 12.0), (2.0, 11.1), (4.0, 11.0), (8.0, 11.5)], 0.02)
    (2.0, 4.0, 4.0)
    """
    ordered = sorted(points)
    scores = [s for _, s in ordered]
    i = int(np.argmin(scores))
    limit = scores[i] + tolerance * abs(scores[i])
    lo = hi = i
    while lo > 0 and scores[lo - 1] <= limit:
        lo -= 1
    while hi < len(ordered) - 1 and scores[hi + 1] <= limit:
        hi += 1
    return ordered[lo][0], ordered[hi][0], ordered[i][0]


def range_thresholds(
    low: float, high: float, best: float, count: int, grid: Sequence[float]
) -> list[float]:
    """``count`` thresholds: centres of equal log-space regions of ``[low, high]``.

    A range of a single grid point is widened to half a grid step on each
    side.  One threshold is the best grid point itself.

    Examples
    --------
    >>> range_thresholds(1.0, 4.0, 2.0, 2, [1.0, 2.0, 4.0])
    [1.41, 2.83]
    >>> range_thresholds(2.0, 2.0, 2.0, 1, [1.0, 2.0, 4.0])
    [2.0]
    """
    if count == 1:
        return [best]
    lo, hi = math.log(low), math.log(high)
    if hi - lo < 1e-12:
        step = (math.log(grid[-1]) - math.log(grid[0])) / max(len(grid) - 1, 1)
        lo, hi = lo - step / 2, hi + step / 2
    edges = np.linspace(lo, hi, count + 1)
    centres = np.exp((edges[:-1] + edges[1:]) / 2)
    return [float(f"{t:.3g}") for t in centres]


def sweep_jobs(plan: Chapter4Plan) -> list[Job]:
    """The sweep's runs for every criterion and opponent not given preset thresholds."""
    episodes = plan.sweep_episodes or plan.episodes
    jobs = []
    for opponent in plan.opponents:
        for method in plan.methods:
            if method == "sarsa" or method in plan.preset_thresholds.get(opponent, {}):
                continue
            for t in sweep_grid(method, plan.sweep_points):
                config = run_config(
                    method,
                    opponent,
                    t,
                    plan.sweep_seed,
                    episodes,
                    plan.greedy_episodes,
                    plan.reward_preset,
                    plan.epsilon,
                    plan.epsilon_decay_per,
                )
                jobs.append(
                    Job(
                        "sweep",
                        method,
                        opponent,
                        t,
                        plan.sweep_seed,
                        config,
                        _job_dir(plan.out, "sweep", method, opponent, t, plan.sweep_seed),
                        give_up=GIVE_UP,
                    )
                )
    return jobs


def sweep_score(summary: dict[str, Any], metric: str = "actions") -> float:
    """A sweep point's score, smaller being better: test-phase actions, or minus the
    test-phase reward; a stopped run never wins."""
    if summary.get("stopped_early"):
        return math.inf
    return _raw_score(summary, metric)


def _raw_score(summary: dict[str, Any], metric: str) -> float:
    if metric == "reward":
        return -float(summary.get("test_reward_mean", -math.inf))
    return float(summary.get("test_actions_mean", math.inf))


def _exploded(summary: dict[str, Any]) -> bool:
    return "leaves or states" in str(summary.get("stop_reason", ""))


def _edge_jobs(plan: Chapter4Plan, sweep: list[tuple[Job, dict[str, Any]]]) -> list[Job]:
    """New sweep points where the sweep is not yet conclusive.

    Beyond the edge when the best point lies on an edge; and, when every
    point stopped, between the largest threshold whose tree exploded and the
    next one (which then never started to learn), at their geometric mean.
    """
    groups: dict[tuple[str, str], list[tuple[Job, dict[str, Any]]]] = {}
    for job, summary in sweep:
        groups.setdefault((job.opponent, job.method), []).append((job, summary))
    extra = []
    for (opponent, method), items in groups.items():
        items.sort(key=lambda x: x[0].threshold or 0.0)
        scores = [sweep_score(s, plan.sweep_metric) for _, s in items]
        grid = [j.threshold or 0.0 for j, _ in items]
        if len(grid) < 2:
            continue
        if all(math.isinf(x) for x in scores):
            exploded = [k for k, (_, s) in enumerate(items) if _exploded(s)]
            if not exploded or exploded[-1] == len(items) - 1:
                continue
            k = exploded[-1]
            t = math.sqrt(grid[k] * grid[k + 1])
            if grid[k + 1] / grid[k] < 1.05:  # bisected enough
                continue
        else:
            i = int(np.argmin(scores))
            ratio = grid[1] / grid[0]
            if i == 0:
                t = grid[0] / ratio
            elif i == len(grid) - 1:
                t = grid[-1] * ratio
            else:
                continue
        t = float(f"{t:.3g}")
        if t in grid:
            continue
        first = items[0][0]
        config = replace(first.config, utree=replace(first.config.utree, threshold=t))
        extra.append(
            Job(
                "sweep",
                method,
                opponent,
                t,
                first.seed,
                config,
                _job_dir(plan.out, "sweep", method, opponent, t, first.seed),
                give_up=GIVE_UP,
            )
        )
    return extra


def run_sweep(plan: Chapter4Plan) -> list[tuple[Job, dict[str, Any]]]:
    """The sweep, extended past an edge of the grid (up to ``MAX_EXTENSIONS`` times)."""
    sweep = run_jobs(sweep_jobs(plan), plan.workers, "sweep")
    for _ in range(MAX_EXTENSIONS):
        extra = _edge_jobs(plan, sweep)
        if not extra:
            break
        sweep += run_jobs(extra, plan.workers, "sweep (edges)")
    return sweep


def choose_thresholds(
    plan: Chapter4Plan, sweep: Sequence[tuple[Job, dict[str, Any]]]
) -> dict[str, dict[str, list[float]]]:
    """Thresholds per opponent and criterion: presets, else from the sweep."""
    points: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for job, summary in sweep:
        assert job.threshold is not None
        points.setdefault((job.opponent, job.method), []).append(
            (job.threshold, sweep_score(summary, plan.sweep_metric))
        )
    chosen: dict[str, dict[str, list[float]]] = {}
    for opponent in plan.opponents:
        for method in plan.methods:
            if method == "sarsa":
                continue
            preset = plan.preset_thresholds.get(opponent, {}).get(method)
            if preset:
                chosen.setdefault(opponent, {})[method] = list(preset)
                continue
            scored = points[(opponent, method)]
            if all(math.isinf(x) for _, x in scored):
                # Nothing learned to the end: keep the point that got furthest before stopping.
                scored = [
                    (job.threshold or 0.0, _raw_score(summary, plan.sweep_metric))
                    for job, summary in sweep
                    if (job.opponent, job.method) == (opponent, method)
                ]
            low, high, best = best_range(scored, plan.tolerance)
            grid = sorted(t for t, _ in scored)
            chosen.setdefault(opponent, {})[method] = range_thresholds(
                low, high, best, plan.thresholds, grid
            )
    return chosen


def main_jobs(plan: Chapter4Plan, thresholds: dict[str, dict[str, list[float]]]) -> list[Job]:
    """Every (method, opponent, threshold, seed) run of the main stage."""
    jobs = []
    for opponent in plan.opponents:
        for method in plan.methods:
            levels: list[float | None] = (
                [None] if method == "sarsa" else list(thresholds[opponent][method])
            )
            for t in levels:
                for seed in range(plan.seeds):
                    config = run_config(
                        method,
                        opponent,
                        t,
                        seed,
                        plan.episodes,
                        plan.greedy_episodes,
                        plan.reward_preset,
                        plan.epsilon,
                        plan.epsilon_decay_per,
                    )
                    jobs.append(
                        Job(
                            "main",
                            method,
                            opponent,
                            t,
                            seed,
                            config,
                            _job_dir(plan.out, "main", method, opponent, t, seed),
                            checkpoint=plan.keep_checkpoints,
                            give_up=None if method == "sarsa" else MAIN_GIVE_UP,
                        )
                    )
    return jobs


def run_chapter4(plan: Chapter4Plan) -> Path:
    """Sweep, choose thresholds, run, and write the report; return the report's path."""
    from broker import report4

    plan.out.mkdir(parents=True, exist_ok=True)
    sweep = run_sweep(plan)
    thresholds = choose_thresholds(plan, sweep)
    (plan.out / "thresholds.json").write_text(json.dumps(thresholds, indent=2) + "\n")
    jobs = main_jobs(plan, thresholds)
    runs = finished_jobs(jobs) if plan.report_only else run_jobs(jobs, plan.workers, "runs")
    return report4.write(plan, sweep, thresholds, runs)


def finished_jobs(jobs: Sequence[Job]) -> list[tuple[Job, dict[str, Any]]]:
    """Each job with its summary if it has finished, else marked as not run."""
    not_run = no_result("not run (report written with --report-only)", not_run=True)
    return [(job, _completed(job) or dict(not_run)) for job in jobs]


def default_workers() -> int:
    """One process per core."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)


def with_presets(plan: Chapter4Plan, path: Path) -> Chapter4Plan:
    """``plan`` taking its thresholds from a ``thresholds.json`` of an earlier reproduction."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ConfigError(f"cannot read thresholds from {path} ({error})") from None
    ok = isinstance(data, dict) and all(
        isinstance(v, dict)
        and all(
            isinstance(t, list)
            and t
            and all(isinstance(x, int | float) and math.isfinite(x) for x in t)
            for t in v.values()
        )
        for v in data.values()
    )
    if not ok:
        raise ConfigError(f"{path}: expected {{opponent: {{criterion: [thresholds]}}}}")
    unknown = [m for v in data.values() for m in v if m not in CRITERIA]
    if unknown:
        raise ConfigError(f"{path}: unknown criteria {', '.join(unknown)}")
    return replace(plan, preset_thresholds=data)
