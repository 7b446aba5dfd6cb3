"""The chapter-4 reproduction: U-Tree splitting criteria on grid football.

It follows thesis sec. 4.6: every method against every opponent
kind, 100,000 episodes per run, the last 10% the test phase with learning
continuing.  Confidence thresholds come from a sweep, as in the thesis: each
criterion is first run on a log-spaced grid of thresholds (one seed); the
*best range* is the run of neighbouring grid points whose test-phase actions
lie within ``tolerance`` of the best; it is divided into ``thresholds``
equal regions (in log space) whose centres are the thresholds of the main
runs, each run with every seed.

Every run is an ordinary run folder under ``OUT/runs`` (``lab.jobs``); a run
whose folder already holds a summary of the same configuration is not
repeated, and an interrupted run continues from its checkpoint, so an interrupted
reproduction continues where it stopped.  The report is written
by ``lab.report4``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.sarsa import SarsaConfig
from agents.utree.criteria import CRITERIA
from agents.utree.learner import UTreeConfig
from lab import report4
from lab.jobs import Job, finished_jobs, job_dir, run_jobs
from lab.plans import Chapter4Plan
from lab.runner import GiveUp
from swarmtree.errors import ConfigError
from swarmtree.run.config import RunConfig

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
    examine: str = "all",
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
        utree=UTreeConfig.thesis(criterion=method, threshold=threshold, examine=examine),
    )


def sweep_grid(method: str, points: int) -> list[float]:
    """Log-spaced thresholds over the method's sweep range, rounded to 3 digits."""
    lo, hi = SWEEP_RANGES[method]
    grid = np.geomspace(lo, hi, points) if points > 1 else np.array([math.sqrt(lo * hi)])
    return [float(f"{t:.3g}") for t in grid]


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
                    plan.examine,
                )
                jobs.append(
                    Job(
                        "sweep",
                        method,
                        opponent,
                        t,
                        plan.sweep_seed,
                        config,
                        job_dir(plan.out, "sweep", method, opponent, t, plan.sweep_seed),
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
                job_dir(plan.out, "sweep", method, opponent, t, first.seed),
                give_up=GIVE_UP,
            )
        )
    return extra


def run_sweep(plan: Chapter4Plan) -> list[tuple[Job, dict[str, Any]]]:
    """The sweep, extended past an edge of the grid (up to ``MAX_EXTENSIONS`` times).

    With ``plan.report_only`` nothing runs: the sweep's finished runs are read,
    and ``ConfigError`` says so when some are missing.
    """
    sweep = _sweep_stage(plan, sweep_jobs(plan), "sweep")
    for _ in range(MAX_EXTENSIONS):
        extra = _edge_jobs(plan, sweep)
        if not extra:
            break
        sweep += _sweep_stage(plan, extra, "sweep (edges)")
    return sweep


def _sweep_stage(
    plan: Chapter4Plan, jobs: list[Job], label: str
) -> list[tuple[Job, dict[str, Any]]]:
    if not plan.report_only:
        return run_jobs(jobs, plan.workers, label)
    found = finished_jobs(jobs)
    missing = [job for job, summary in found if summary.get("not_run")]
    if missing:
        raise ConfigError(
            f"--report-only: the sweep in {plan.out} is incomplete ({len(found) - len(missing)} "
            f"of {len(found)} runs of this stage finished, e.g. {missing[0].out} is missing); "
            "run without --report-only to finish it, or check the scale flags"
        )
    return found


PLAN_FILE = "plan.json"
"""The scale of a reproduction, written into its folder when it starts."""
SCALE = (
    "episodes",
    "seeds",
    "thresholds",
    "opponents",
    "methods",
    "sweep_points",
    "sweep_episodes",
    "epsilon_decay_per",
    "examine",
    "greedy_episodes",
    "sweep_seed",
)
"""Plan fields that decide which runs a reproduction holds (most have flags)."""
GROWABLE_SCALE = ("seeds",)
"""Scale fields a rerun may raise: runs are one folder per seed, and the thresholds come
from the sweep, so more seeds leave the finished runs as they are (chapter 5 has none:
its heterogeneous pairs take each criterion's better threshold over every seed)."""
REQUIRED_SCALE = ("episodes", "seeds")
"""Scale fields ``--report-only`` must be told when a folder has no ``plan.json``."""


def scale_of(plan: Any, fields: Sequence[str] = SCALE) -> dict[str, Any]:
    """The plan's scale as JSON values."""
    return {f: norm_json(getattr(plan, f)) for f in fields}


def read_scale(out: Path) -> dict[str, Any] | None:
    """The scale saved in ``out/plan.json``, or None when there is none."""
    try:
        data = json.loads((out / PLAN_FILE).read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as error:
        raise ConfigError(f"{out / PLAN_FILE} cannot be read ({error})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{out / PLAN_FILE} is not a reproduction plan")
    return data


def resolve_scale(
    out: Path,
    given: dict[str, Any],
    report_only: bool,
    defaults: dict[str, Any],
    required: Sequence[str] = REQUIRED_SCALE,
    growable: Sequence[str] = (),
) -> dict[str, Any]:
    """The scale to use: ``given`` flags over ``defaults``, checked against ``out``'s plan.

    A new reproduction (or one continued with the same flags) records its scale.
    ``--report-only`` never starts a run, so it must know the scale of the runs
    in ``out``: from ``plan.json``, or, for a folder written before plan.json
    existed, from the flags, of which ``required`` must be given.  Flags that
    contradict ``plan.json`` are refused either way (a rerun at another scale
    would overwrite the runs), except that a run (not ``--report-only``) may
    raise a ``growable`` count: chapter 4's ``seeds``, whose runs are one
    folder per seed that more seeds leave as they are.
    """

    def flag(name: str) -> str:
        return "--" + name.replace("_", "-")

    if report_only and not out.is_dir():
        raise ConfigError(f"--report-only: {out} is not a reproduction folder")
    saved = read_scale(out)
    if saved is not None:
        grown = {
            k: given[k]
            for k in growable
            if not report_only
            and isinstance(given.get(k), int)
            and isinstance(saved.get(k), int)
            and given[k] > saved[k]
        }
        clash = [
            k
            for k, v in given.items()
            if k in saved and k not in grown and norm_json(v) != saved[k]
        ]
        if clash:
            details = ", ".join(
                f"{flag(k)} {saved[k]} there, {norm_json(given[k])} here" for k in clash
            )
            raise ConfigError(
                f"{out} holds a reproduction at another scale ({details}); "
                "choose another --out or repeat its flags"
            )
        return {**defaults, **{k: saved[k] for k in defaults if k in saved}, **grown}
    if report_only:
        missing = [k for k in required if k not in given]
        if missing:
            raise ConfigError(
                f"--report-only: {out} has no {PLAN_FILE}, so give the scale of the runs it "
                f"holds: {', '.join(flag(k) for k in missing)} (and any other flags they ran with)"
            )
    return {**defaults, **given}


def write_scale(out: Path, scale: dict[str, Any]) -> None:
    """Record ``scale`` in ``out/plan.json``."""
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps({k: norm_json(v) for k, v in scale.items()}, indent=2)
    (out / PLAN_FILE).write_text(text + "\n")


def norm_json(value: Any) -> Any:
    """Tuples as lists (what JSON gives back)."""
    return list(value) if isinstance(value, tuple) else value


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
                        plan.examine,
                    )
                    jobs.append(
                        Job(
                            "main",
                            method,
                            opponent,
                            t,
                            seed,
                            config,
                            job_dir(plan.out, "main", method, opponent, t, seed),
                            checkpoint=plan.keep_checkpoints,
                            give_up=None if method == "sarsa" else MAIN_GIVE_UP,
                        )
                    )
    return jobs


def run_chapter4(plan: Chapter4Plan) -> Path:
    """Sweep, choose thresholds, run, and write the report; return the report's path.

    With ``plan.report_only`` no run starts: the sweep and the thresholds are
    read from the folder (``thresholds.json``, what the main runs used).
    """
    if plan.report_only:
        if not plan.out.is_dir():
            raise ConfigError(f"--report-only: {plan.out} is not a reproduction folder")
    else:
        write_scale(plan.out, scale_of(plan))
    sweep = run_sweep(plan)
    saved = plan.out / "thresholds.json"
    if plan.report_only and saved.exists():
        thresholds = with_presets(plan, saved).preset_thresholds
    else:
        thresholds = choose_thresholds(plan, sweep)
        saved.write_text(json.dumps(thresholds, indent=2) + "\n")
    jobs = main_jobs(plan, thresholds)
    runs = finished_jobs(jobs) if plan.report_only else run_jobs(jobs, plan.workers, "runs")
    return report4.write(plan, sweep, thresholds, runs)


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
