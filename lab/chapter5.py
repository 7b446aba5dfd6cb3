"""The chapter-5 reproduction: individual trees, ensembles, CLASS (thesis sec. 5.4).

One intelligent opponent (error 0.4), ``ch5`` rewards, epsilon starting at
0.1, 360 samples per leaf (60 per action).  Stages:

1. a threshold sweep for SANDS, SMGR and VAR against the intelligent
   opponent (as in chapter 4, but maximising the test-phase reward), keeping
   *two* thresholds from each best range (a homogeneous pair needs two
   thresholds of one criterion);
2. individual runs: each criterion at both thresholds, every seed;
3. ensembles of two trees: homogeneous pairs (one criterion, its two
   thresholds) and heterogeneous pairs (two criteria, each at its better
   threshold), every seed;
4. CLASS on the same pairs of *individually learned* trees (same seed), each
   result then tested for 30,000 episodes with learning continuing.

The report is written by ``lab.report5``.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from agents.sarsa import SarsaConfig
from agents.utree.learner import UTreeConfig
from lab import report5
from lab.chapter4 import (
    MAIN_GIVE_UP,
    choose_thresholds,
    main_jobs,
    run_sweep,
    scale_of,
    write_scale,
)
from lab.jobs import Job, finished_jobs, run_jobs
from lab.plans import Chapter5Plan
from swarmtree.errors import ConfigError
from swarmtree.run.config import RunConfig

SCALE5 = (
    "episodes",
    "seeds",
    "class_episodes",
    "criteria",
    "sweep_points",
    "sweep_episodes",
    "greedy_episodes",
    "examine",
)
"""Plan fields that decide which runs the chapter-5 reproduction holds."""


def _pair_config(
    plan: Chapter5Plan, members: tuple[tuple[str, float], ...], seed: int
) -> RunConfig:
    return RunConfig(
        opponents="intelligent",
        reward_preset="ch5",
        learner="ensemble",
        members=members,
        episodes=plan.episodes,
        seed=seed,
        greedy_episodes=plan.greedy_episodes,
        sarsa=SarsaConfig(epsilon=0.1),
        utree=UTreeConfig.thesis(examine=plan.examine),
    )


def pairs(
    plan: Chapter5Plan, thresholds: dict[str, list[float]], better: dict[str, float]
) -> list[tuple[str, tuple[tuple[str, float], tuple[str, float]]]]:
    """(label, the two members) of every homogeneous and heterogeneous pair."""
    out = []
    for c in plan.criteria:
        t1, t2 = thresholds[c][0], thresholds[c][-1]
        out.append((f"{c}-{c}", ((c, t1), (c, t2))))
    for c1, c2 in itertools.combinations(plan.criteria, 2):
        out.append((f"{c1}-{c2}", ((c1, better[c1]), (c2, better[c2]))))
    return out


def run_chapter5(plan: Chapter5Plan) -> Path:
    """All four stages and the report; return the report's path."""
    if plan.report_only:
        if not plan.out.is_dir():
            raise ConfigError(f"--report-only: {plan.out} is not a reproduction folder")
    else:
        write_scale(plan.out, scale_of(plan, SCALE5))
    sweep_plan = plan.sweep_plan()
    sweep = run_sweep(sweep_plan)
    saved = plan.out / "thresholds.json"
    if plan.report_only and saved.exists():
        thresholds = with_presets(plan, saved).preset_thresholds
    else:
        thresholds = choose_thresholds(sweep_plan, sweep)["intelligent"]
        saved.write_text(json.dumps({"intelligent": thresholds}, indent=2) + "\n")
    jobs = main_jobs(sweep_plan, {"intelligent": thresholds})
    individual = (
        finished_jobs(jobs) if plan.report_only else run_jobs(jobs, plan.workers, "individual")
    )
    better: dict[str, float] = {}
    for c in plan.criteria:
        by_t: dict[float, list[float]] = {}
        for job, summary in individual:
            if job.method == c and not summary.get("failed") and job.threshold is not None:
                by_t.setdefault(job.threshold, []).append(summary["test_reward_mean"])
        better[c] = max(by_t, key=lambda t: float(np.mean(by_t[t]))) if by_t else thresholds[c][0]
    folder = {(j.method, j.threshold, j.seed): j.out for j, _ in individual}
    config_of = {(j.method, j.threshold, j.seed): j.config for j, _ in individual}
    jobs = []
    for label, members in pairs(plan, thresholds, better):
        for seed in range(plan.seeds):
            config = _pair_config(plan, members, seed)
            jobs.append(
                Job(
                    "ensemble",
                    label,
                    "intelligent",
                    None,
                    seed,
                    config,
                    plan.out / "runs" / "ensemble" / label / f"s{seed}",
                    give_up=MAIN_GIVE_UP,
                )
            )
            (c1, t1), (c2, t2) = members
            first = config_of[(c1, t1, seed)]
            jobs.append(
                Job(
                    "class",
                    label,
                    "intelligent",
                    None,
                    seed,
                    replace(first, episodes=plan.class_episodes),
                    # The config names only the first input: key the folder by both.
                    plan.out / "runs" / "class" / label / f"t{t1:g}-{t2:g}-s{seed}",
                    class_inputs=(folder[(c1, t1, seed)], folder[(c2, t2, seed)]),
                )
            )
    combined = (
        finished_jobs(jobs)
        if plan.report_only
        else run_jobs(jobs, plan.workers, "ensembles and CLASS")
    )
    return report5.write(plan, sweep, thresholds, better, individual, combined)


def with_presets(plan: Chapter5Plan, path: Path) -> Chapter5Plan:
    """``plan`` taking its two thresholds per criterion from an earlier thresholds.json."""
    try:
        data: Any = json.loads(path.read_text())["intelligent"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise ConfigError(f"cannot read thresholds from {path} ({error})") from None
    if not isinstance(data, dict) or not all(
        isinstance(v, list) and len(v) >= 1 and all(isinstance(x, int | float) for x in v)
        for v in data.values()
    ):
        raise ConfigError(f'{path}: expected {{"intelligent": {{criterion: [t1, t2]}}}}')
    return replace(plan, preset_thresholds={k: [float(x) for x in v] for k, v in data.items()})
