"""Benchmark: U-Tree criteria, steps and whole runs, each beside its anchor.

Run ``python benchmarks/utree.py`` from the repository root.  In one process:

1. each criterion's fast evaluation against its brute-force version (the
   slow obvious formulas of ``tests/agents/utree/test_criteria.py``) on one
   leaf of m = 60, 360 and 3,600 samples, nine features, integer-valued and
   continuous; the ratio, and the growth exponent of each between the sizes;
2. the cost of one U-Tree step (leaf lookup, SARSA update, storing the
   sample) against one flat SARSA step, replaying the same midfielder
   transitions through trained learners;
3. wall time per 100,000 midfielder episodes for each method (thresholds from
   ``docs/results/chapter4/thresholds.json`` when present, else the defaults).

Target: a U-Tree step at most 3 times a SARSA step.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import itertools

from agents.loop import run_episode
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.criteria import CRITERIA, CriterionParams
from agents.utree.learner import UTree, UTreeConfig
from agents.utree.reference import SLOW, candidate_splits
from env.football.game import FootballConfig, SingleLearnerTask

ROOT = Path(__file__).resolve().parent.parent


def _leaf(m: int, integer: bool, rng: np.random.Generator) -> tuple[Any, ...]:
    x = rng.integers(1, 8, size=(m, 9)).astype(float) if integer else rng.normal(size=(m, 9))
    actions = rng.integers(0, 6, size=m)
    values = rng.normal(0.5, 0.2, size=m)
    return x, actions, values, CriterionParams(n_actions=6), np.zeros(6)


def _time(fn: Any, min_seconds: float = 0.3) -> float:
    fn()
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_seconds:
            return elapsed / n


def _brute(name: str, leaf: tuple[Any, ...]) -> None:
    x, actions, values, params, fallback = leaf
    for _, _, _, left in candidate_splits(x, params.min_side):
        SLOW[name](actions, values, left, params, fallback)


def criteria_table(sizes: list[int], brute_limit: float) -> None:
    """Fast against brute force for every criterion, size and feature type."""
    print("## Criteria: fast against brute force, one leaf, 9 features\n")
    print("| criterion | features | m | fast ms | brute-force ms | ratio |")
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    growth: dict[tuple[str, str], list[tuple[int, float, float]]] = {}
    rng = np.random.default_rng(0)
    for integer in (True, False):
        kind = "integer" if integer else "continuous"
        for m in sizes:
            leaf = _leaf(m, integer, rng)
            for name in ("ks", "igr", "sands", "smgr", "var"):
                score = CRITERIA[name].score
                fast = _time(lambda score=score, leaf=leaf: score(*leaf))
                n_candidates = sum(1 for _ in candidate_splits(leaf[0], 10))
                # Brute force is timed on a sample of candidates when it would run too long.
                start = time.perf_counter()
                x, actions, values, params, fallback = leaf
                done = 0
                for _, _, _, left in candidate_splits(x, params.min_side):
                    SLOW[name](actions, values, left, params, fallback)
                    done += 1
                    if time.perf_counter() - start > brute_limit:
                        break
                brute = (time.perf_counter() - start) / done * n_candidates
                growth.setdefault((name, kind), []).append((m, fast, brute))
                print(
                    f"| {name} | {kind} | {m:,} | {fast * 1e3:.2f} | {brute * 1e3:,.1f} | "
                    f"{brute / fast:,.0f} |"
                )
    print("\nGrowth exponents (time ~ m^k) between consecutive sizes:\n")
    print("| criterion | features | fast k | brute-force k |")
    print("| --- | --- | --- | --- |")
    for (name, kind), rows in growth.items():
        fk, bk = [], []
        for (m1, f1, b1), (m2, f2, b2) in itertools.pairwise(rows):
            fk.append(f"{math.log(f2 / f1) / math.log(m2 / m1):.2f}")
            bk.append(f"{math.log(b2 / b1) / math.log(m2 / m1):.2f}")
        print(f"| {name} | {kind} | {', '.join(fk)} | {', '.join(bk)} |")
    print()


Episode = tuple[tuple[int, ...], list[tuple[float, tuple[int, ...], bool, bool]]]


def _trajectory(n: int) -> list[Episode]:
    """About ``n`` midfielder transitions of a random policy, episode by episode."""
    task = SingleLearnerTask(FootballConfig(opponents=("midfielder", "midfielder")), seed=5)
    rng = np.random.default_rng(6)
    episodes: list[Episode] = []
    total = 0
    while total < n:
        first, steps = task.reset(), []
        while True:
            obs, reward, term, trunc, _ = task.step(int(rng.integers(6)))
            steps.append((reward, obs, term, trunc))
            if term or trunc:
                break
        episodes.append((first, steps))
        total += len(steps)
    return episodes


def _replay(learner: Any, episodes: list[Episode]) -> float:
    """Seconds per step of feeding the recorded transitions to ``learner``."""
    n = 0
    start = time.perf_counter()
    for first, steps in episodes:
        learner.begin(first)
        for reward, obs, _term, _trunc in steps[:-1]:
            learner.step(reward, obs)
        reward, obs, term, _ = steps[-1]
        learner.end(reward, obs, term)
        n += len(steps)
    return (time.perf_counter() - start) / n


MAX_TRAIN_LEAVES = 10_000


def step_table(train_episodes: int) -> None:
    """One learner step, U-Tree against SARSA, on the same midfielder transitions."""
    print(
        f"## One learner step (trained {train_episodes:,} midfielder episodes first, "
        f"or until {MAX_TRAIN_LEAVES:,} leaves)\n"
    )
    steps = _trajectory(200_000)
    task = SingleLearnerTask(FootballConfig(opponents=("midfielder", "midfielder")), seed=1)
    sarsa = Sarsa(6, SarsaConfig(), np.random.default_rng(0))
    for _ in range(train_episodes):
        run_episode(sarsa, task)
    anchor = _replay(sarsa, steps)
    print("| learner | size | us per step | ratio to SARSA | target |")
    print("| --- | ---: | ---: | ---: | --- |")
    print(f"| SARSA | {sarsa.size:,} states | {anchor * 1e6:.2f} | 1.00 | anchor |")
    for criterion in ("sands", "ks"):
        tree = UTree(9, 6, UTreeConfig(criterion=criterion), np.random.default_rng(0))
        for _ in range(train_episodes):
            run_episode(tree, task)
            if tree.size >= MAX_TRAIN_LEAVES:  # KS explodes against midfielders
                break
        tree.config = UTreeConfig(criterion=criterion, process_every=10**9)  # steps only
        cost = _replay(tree, steps)
        verdict = "met" if cost <= 3 * anchor else "MISSED"
        print(
            f"| U-Tree ({criterion}) | {tree.size:,} leaves, depth {tree.tree.depth()} | "
            f"{cost * 1e6:.2f} | {cost / anchor:.2f} | <= 3: {verdict} |"
        )
    print()


def run_table(episodes: int) -> None:
    """Wall time per 100,000 midfielder episodes of every method."""
    path = ROOT / "docs" / "results" / "chapter4" / "thresholds.json"
    chosen = json.loads(path.read_text())["midfielder"] if path.exists() else {}
    print(f"## Wall time, {episodes:,} midfielder episodes per method (scaled to 100,000)\n")
    print("| method | threshold | minutes per 100k episodes | leaves / states | steps |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for method in ("sarsa", "ks", "igr", "uks", "uigr", "sands", "smgr", "var"):
        task = SingleLearnerTask(FootballConfig(opponents=("midfielder", "midfielder")), seed=3)
        rng = np.random.default_rng(4)
        threshold = None
        if method == "sarsa":
            learner: Any = Sarsa(6, SarsaConfig(), rng)
        else:
            threshold = chosen.get(method, [None])[0]
            learner = UTree(9, 6, UTreeConfig(criterion=method, threshold=threshold), rng)
        start = time.perf_counter()
        steps = sum(run_episode(learner, task).actions for _ in range(episodes))
        minutes = (time.perf_counter() - start) / 60 * 100_000 / episodes
        shown = "-" if method == "sarsa" else f"{learner.threshold:g}"
        print(f"| {method} | {shown} | {minutes:.1f} | {learner.size:,} | {steps:,} |")
    print()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="60,360,3600", help="leaf sizes for the criteria")
    parser.add_argument(
        "--brute-seconds",
        type=float,
        default=20.0,
        help="time budget of one brute-force measurement (then extrapolated)",
    )
    parser.add_argument("--train-episodes", type=int, default=20_000)
    parser.add_argument("--run-episodes", type=int, default=100_000)
    parser.add_argument(
        "--skip", default="", help="comma-separated parts to skip: criteria,steps,runs"
    )
    args = parser.parse_args()
    skip = set(args.skip.split(","))
    if "criteria" not in skip:
        criteria_table([int(s) for s in args.sizes.split(",")], args.brute_seconds)
    if "steps" not in skip:
        step_table(args.train_episodes)
    if "runs" not in skip:
        run_table(args.run_episodes)
