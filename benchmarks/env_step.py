"""Benchmark: football steps against Gymnasium Taxi-v4, and flat SARSA's wall time.

Run ``python benchmarks/env_step.py``.  In one process it steps, with the same
pre-drawn random actions:

* Taxi-v4, unwrapped (the anchor);
* football through the pure rules (``rules.play_step`` + ``rules.observe``);
* football through the runner's fast path (``SingleLearnerTask``);
* football through the PettingZoo parallel API;

and prints steps per second with the ratio to Taxi-v4 measured in the same
run, then times flat SARSA for 100,000 static episodes.  Targets: rules at
least as fast as Taxi-v4 per step; the PettingZoo API at least 0.3 times.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from agents.loop import run_episode
from agents.sarsa import Sarsa, SarsaConfig
from env import football_v0
from env.football import rules
from env.football.game import FootballConfig, SingleLearnerTask, parse_opponents


def _taxi(actions: list[int]) -> float:
    env: Any = gym.make("Taxi-v4").unwrapped
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, _, _ = env.step(a)
        if terminated:
            env.reset()
    return time.perf_counter() - t0


def _rules(kinds: tuple[str, ...]) -> Callable[[list[int]], float]:
    def bench(actions: list[int]) -> float:
        rng = np.random.default_rng(0)
        state = rules.sample_start(1, kinds, rng)
        cycles = 0
        t0 = time.perf_counter()
        for a in actions:
            state, goal, _ = rules.play_step(state, (a,), kinds, 0.4, rng)
            rules.observe(state, 0)
            cycles += 1
            if goal or cycles == 1000:
                state = rules.sample_start(1, kinds, rng)
                cycles = 0
        return time.perf_counter() - t0

    return bench


def _task(kinds: tuple[str, ...]) -> Callable[[list[int]], float]:
    def bench(actions: list[int]) -> float:
        task = SingleLearnerTask(FootballConfig(opponents=kinds), seed=0)
        task.reset()
        t0 = time.perf_counter()
        for a in actions:
            _, _, terminated, truncated, _ = task.step(a)
            if terminated or truncated:
                task.reset()
        return time.perf_counter() - t0

    return bench


def _pettingzoo(kinds: tuple[str, ...]) -> Callable[[list[int]], float]:
    def bench(actions: list[int]) -> float:
        env = football_v0.parallel_env(opponents=list(kinds))
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in actions:
            if not env.agents:
                env.reset()
            env.step({"player_0": a})
        return time.perf_counter() - t0

    return bench


def _best_of(bench: Callable[[list[int]], float], actions: list[int], repeats: int) -> float:
    return min(bench(actions) for _ in range(repeats))


def main(steps: int, repeats: int, sarsa_episodes: int) -> None:
    """Print the benchmark tables."""
    actions = np.random.default_rng(1).integers(6, size=steps).tolist()
    taxi = steps / _best_of(_taxi, actions, repeats)
    print(f"Steps per second, {steps:,} random actions, best of {repeats}\n")
    print("| path | opponents | steps/s | ratio to Taxi-v4 | target |")
    print("| --- | --- | ---: | ---: | --- |")
    print(f"| Taxi-v4 (unwrapped) | - | {taxi:,.0f} | 1.00 | anchor |")
    for label, make, target in (
        ("rules (pure)", _rules, 1.0),
        ("SingleLearnerTask", _task, None),
        ("PettingZoo parallel API", _pettingzoo, 0.3),
    ):
        for kind in ("static", "offender", "midfielder", "intelligent"):
            rate = steps / _best_of(make(parse_opponents(kind)), actions, repeats)
            ratio = rate / taxi
            verdict = (
                "-"
                if target is None
                else (f">= {target}: {'met' if ratio >= target else 'MISSED'}")
            )
            print(f"| {label} | {kind} | {rate:,.0f} | {ratio:.2f} | {verdict} |")

    task = SingleLearnerTask(FootballConfig(opponents=("static", "static")), seed=0)
    learner = Sarsa(6, SarsaConfig(), np.random.default_rng(0))
    total = 0
    t0 = time.perf_counter()
    for _ in range(sarsa_episodes):
        total += run_episode(learner, task).actions
    seconds = time.perf_counter() - t0
    print(f"\nFlat SARSA, {sarsa_episodes:,} static episodes (thesis hyper-parameters, seed 0)\n")
    print("| episodes | steps | wall s | steps/s | states |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    print(
        f"| {sarsa_episodes:,} | {total:,} | {seconds:.1f} | {total / seconds:,.0f} | "
        f"{learner.size:,} |"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000, help="steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many repeats")
    parser.add_argument("--sarsa-episodes", type=int, default=100_000)
    args = parser.parse_args()
    main(args.steps, args.repeats, args.sarsa_episodes)
