"""Benchmark: individual-steps per second of the mixed society, batched against one trial.

Run ``python benchmarks/society.py``.  In one process it steps (dt 0.1 s, after a
warm-up of 30 simulated minutes so that the groups have aggregated, as they are for
most of a 3-hour trial):

* the first anchor: one trial at a time (``B = 1``, what a loop over PettingZoo envs
  does), cockroach-only (16) and mixed (12 + 4 InsBots with the batched controller);
* the second anchor: ``B`` trials stepped together (default 1,000) by the numpy
  reference (``env.society.reference``: whole-array numpy, no compiled kernel);
* ours: the same ``B`` trials with the compiled kernels (``env.society.kernels``).

It prints individual-steps per second (trials x individuals x steps / seconds) and the
ratios to both anchors, then the projected CPU time of the chapter-2
conditions O2-O4 at their default scale (2 pure and 3 mixed conditions of 1,000
trials x 3 h), and that over two cores.  Target: the whole reproduction under 30 minutes on
two cores (issue 12).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from env.society import reference
from env.society.params import SocietyParams
from env.society.sim import Society
from env.society_v0 import make_params
from swarmtree.run.insbot import make_controller

TARGET_MINUTES = 30.0


def rate(trials: int, nc: int, nr: int, steps: int, warm: int, numpy_only: bool = False) -> float:
    """Individual-steps per second of ``trials`` trials of ``nc`` + ``nr`` individuals."""
    params = make_params("dark-bright", 0.1, dataclasses.replace(SocietyParams(), dt=0.1))
    rng = np.random.default_rng(0)
    sim = Society(params, nc, nr, trials, rng)
    if numpy_only:
        reference.use_numpy(sim)
    ctl = make_controller(params, trials * nr, "dark", rng) if nr else None

    def step() -> None:
        wheels = None
        if ctl is not None:
            mask = ctl.needs_ir().reshape(trials, nr)
            wheels = ctl.act(sim.observe(mask).reshape(trials * nr, -1)).reshape(trials, nr, 2)
        sim.step(wheels)

    for _ in range(warm):
        step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return trials * (nc + nr) * steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--warm", type=int, default=18000, help="warm-up steps (30 min)")
    args = parser.parse_args()
    rows = []
    rate(2, 12, 4, 2, 0)  # compile the kernels outside the timings
    for label, nc, nr in (("cockroach-only 16", 16, 0), ("mixed 12 + 4", 12, 4)):
        one = rate(1, nc, nr, args.steps * 10, args.warm)
        numpy_many = rate(args.trials, nc, nr, args.steps, args.warm // 10, numpy_only=True)
        many = rate(args.trials, nc, nr, args.steps, args.warm // 10)
        rows.append((label, one, numpy_many, many))
    b = args.trials
    print(
        f"| group | B = 1 | B = {b}, numpy reference | B = {b}, compiled (ours) "
        "| ours / B = 1 | ours / numpy |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for label, one, numpy_many, many in rows:
        print(
            f"| {label} | {one:,.0f} | {numpy_many:,.0f} | {many:,.0f} | {many / one:.0f}x "
            f"| {many / numpy_many:.1f}x |"
        )
    print("(individual-steps per second)")
    steps3h = 3 * 3600 / 0.1
    pure = 16 * 1000 * steps3h / rows[0][3]
    mixed = 16 * 1000 * steps3h / rows[1][3]
    total = 2 * pure + 3 * mixed
    print()
    print(
        f"projected O2-O4 (2 pure + 3 mixed conditions): {total / 60:.1f} CPU-min; on two "
        f"cores {total / 120:.1f} min (target for the whole reproduction, O1 included: "
        f"{TARGET_MINUTES:.0f} min)"
    )
    print(
        "(the warm-up of the B = 1000 runs is 3 simulated minutes, so their groups are "
        "still forming: the projection is an estimate; the reproduction prints its "
        "real wall time)"
    )


if __name__ == "__main__":
    main()
