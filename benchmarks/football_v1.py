"""Benchmark: football_v1 player-steps per second against football_v0's step rate.

Run ``python benchmarks/football_v1.py``.  In one process it steps, through
the PettingZoo parallel API, with pre-drawn random actions and a reset at
every episode end:

* football_v0 with its default two static opponents (the anchor: one learner,
  so a step is one player-step);
* football_v1 at 1v1, 2v2 and 3v3, every slot learning, random resolution
  order (the default);

and prints steps and player-steps (steps times learning players) per second,
with the ratio of v1's player-steps to v0's steps measured in the same run.
Target: at least 0.5.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from env import football_v0, football_v1

TARGET = 0.5


def _v0(actions: NDArray[np.int64]) -> float:
    env = football_v0.parallel_env()
    env.reset(seed=0)
    column = actions[:, 0].tolist()
    t0 = time.perf_counter()
    for a in column:
        if not env.agents:
            env.reset()
        env.step({"player_0": a})
    return time.perf_counter() - t0


def _v1(team_size: tuple[int, int]) -> Callable[[NDArray[np.int64]], float]:
    def bench(actions: NDArray[np.int64]) -> float:
        env = football_v1.parallel_env(team_size=team_size)
        env.reset(seed=0)
        agents = env.possible_agents
        rows = actions[:, : len(agents)].tolist()
        t0 = time.perf_counter()
        for row in rows:
            if not env.agents:
                env.reset()
            env.step(dict(zip(agents, row, strict=True)))
        return time.perf_counter() - t0

    return bench


def _best_of(
    bench: Callable[[NDArray[np.int64]], float], actions: NDArray[np.int64], repeats: int
) -> float:
    return min(bench(actions) for _ in range(repeats))


def main(steps: int, repeats: int) -> None:
    """Print the benchmark table."""
    # v0 draws from its six actions, v1 from its seven: each its own random player.
    v0_actions = np.random.default_rng(1).integers(6, size=(steps, 1))
    v1_actions = np.random.default_rng(1).integers(7, size=(steps, 6))
    v0 = steps / _best_of(_v0, v0_actions, repeats)
    print(f"Steps per second, PettingZoo parallel API, {steps:,} random steps, best of {repeats}\n")
    print("| env | players | steps/s | player-steps/s | ratio to v0 steps/s | target |")
    print("| --- | --- | ---: | ---: | ---: | --- |")
    print(
        f"| football_v0 (static) | 1 learner, 2 scripted | {v0:,.0f} | {v0:,.0f} | 1.00 | anchor |"
    )
    for n in (1, 2, 3):
        rate = steps / _best_of(_v1((n, n)), v1_actions, repeats)
        player_rate = rate * 2 * n
        ratio = player_rate / v0
        verdict = f">= {TARGET}: {'met' if ratio >= TARGET else 'MISSED'}"
        print(
            f"| football_v1 | {n}v{n}, all learning | {rate:,.0f} | {player_rate:,.0f} | "
            f"{ratio:.2f} | {verdict} |"
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000, help="steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many repeats")
    args = parser.parse_args()
    main(args.steps, args.repeats)
