"""Benchmark: Compact Q-learning steps per second, Python, C and the ATmega328P.

Run ``python benchmarks/compact.py``.  In one process, on the same pre-drawn
light-search steps (60 states x 3 actions, random states, rewards in -3..3 as
eq. 3.12's ``2 r_sw + r_la``), it times one learning step (``select`` then
``update``) of:

* the float baseline ``FloatQ`` (alpha 0.1, T 0.5, gamma 0.9; the anchor);
* the compact learner ``CompactQ`` (thesis eqs 3.7, 3.8, 3.10);
* the exported C (``swarmtree export c``) built with ``cc -O2`` on the host,
  timed inside the program over the steps held in memory;

and, when avr-gcc and simavr are installed, the ATmega328P build: the cycles of
one learning step (Timer1, simavr) and ``avr-size`` of the learner with the
smallest program around it, beside the PIC16F877 of thesis Table 3.2.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.compact.export import AVR_MEMORY_MAIN, TASKS, avr_main, export_c, export_learner
from agents.compact.learner import CompactQ, FloatQ
from tests.agents.compact.test_avr import F_CPU, PIC_RAM, avr_build, avr_size, simulate

BENCH_MAIN = """\
/* Host benchmark: binary (state, reward, next_state) steps on stdin, timed in memory. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "compact.h"

int main(int argc, char **argv)
{
    long repeats = argc > 1 ? atol(argv[1]) : 1;
    size_t cap = 1 << 20, n = 0, got;
    unsigned char *buf = malloc(cap);
    struct timespec t0, t1;
    unsigned long checksum = 0;
    long k;
    size_t i;
    while ((got = fread(buf + n, 1, cap - n, stdin)) > 0) {
        n += got;
        if (n == cap) {
            cap *= 2;
            buf = realloc(buf, cap);
        }
    }
    n -= n % 3;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < repeats; k++) {
        for (i = 0; i < n; i += 3) {
            uint8_t a = cq_select(buf[i]);
            cq_update(buf[i], a, (int8_t)buf[i + 1], buf[i + 2]);
            checksum += a;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%lu %.9f %lu\\n", (unsigned long)(n / 3) * (unsigned long)repeats,
           (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec), checksum);
    return 0;
}
"""


def draw_steps(steps: int, seed: int = 0) -> list[tuple[int, int, int]]:
    g = np.random.default_rng(seed)
    n_states = TASKS["light-search"][0]
    return list(
        zip(
            g.integers(0, n_states, steps).tolist(),
            g.integers(-3, 4, steps).tolist(),
            g.integers(0, n_states, steps).tolist(),
            strict=True,
        )
    )


def python_rate(learner: CompactQ | FloatQ, steps: list[tuple[int, int, int]]) -> float:
    select, update = learner.select, learner.update
    t0 = time.perf_counter()
    for s, r, y in steps:
        update(s, select(s), r, y)
    return len(steps) / (time.perf_counter() - t0)


def c_rate(steps: list[tuple[int, int, int]], repeats: int, where: Path) -> float:
    files = export_learner(CompactQ(60, 3, seed=0))
    files["main.c"] = BENCH_MAIN
    for name, text in files.items():
        (where / name).write_text(text)
    exe = where / "bench"
    subprocess.run(
        ["cc", "-std=c99", "-O2", "-o", str(exe), str(where / "main.c"), str(where / "compact.c")],
        check=True,
        timeout=120,
    )
    data = bytes(b for s, r, y in steps for b in (s, r & 0xFF, y))
    out = subprocess.run(
        [str(exe), str(repeats)], input=data, capture_output=True, check=True, timeout=300
    ).stdout.split()
    return int(out[0]) / float(out[1])


def avr_figures(where: Path) -> None:
    def build(files: dict[str, str], sub: str) -> Path:
        folder = where / sub
        folder.mkdir()
        return avr_build(files, folder)

    print("\nATmega328P (avr-gcc -Os), the learner with the smallest program around it\n")
    print("| task | table | flash bytes (text + data) | RAM bytes (data + bss) | of 368 (PIC) |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for task, (n_states, n_actions) in TASKS.items():
        files = {**export_c(np.zeros((n_states, n_actions), dtype=np.uint8))}
        files["main.c"] = AVR_MEMORY_MAIN
        size = avr_size(build(files, f"mem-{task}"))
        ram = size["ram"]
        print(
            f"| {task} | {n_states} x {n_actions} | {size['flash']} | {ram} "
            f"| {100 * ram / PIC_RAM:.0f}% |"
        )
    elf = build(
        {**export_c(np.zeros((60, 3), dtype=np.uint8))} | {"main.c": AVR_MEMORY_MAIN},
        "functions",
    )
    symbols = subprocess.run(
        ["avr-nm", "--size-sort", "-S", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    code = {m[1]: int(m[0], 16) for m in re.findall(r"\S+ (\S+) [Tt] (cq_\w+)", symbols)}
    total = sum(code.values())
    parts = ", ".join(f"{k} {v}" for k, v in sorted(code.items()))
    print(f"\nLearner code alone: {total} bytes of flash ({parts}).")

    steps = draw_steps(10_000, seed=1)
    files = export_learner(CompactQ(60, 3, seed=3))
    files["main.c"] = avr_main(steps, F_CPU)
    elf = build(files, "replay")
    cycles = next(line for line in simulate(elf) if line.startswith("cycles "))
    low, high, total_cycles, count = (int(v) for v in cycles.split()[1:])
    mean = total_cycles / count
    print(f"\nOne learning step (select + update), light-search, {count:,} steps in simavr\n")
    print("| | cycles | us at 16 MHz | share of the 200 ms cycle |")
    print("| --- | ---: | ---: | ---: |")
    for label, c in (("min", low), ("mean", mean), ("max", high)):
        us = c / (F_CPU / 1e6)
        print(f"| {label} | {c:,.0f} | {us:.1f} | {us / 200_000:.5%} |")


def main(steps: int, repeats: int, c_repeats: int) -> None:
    trace = draw_steps(steps)
    rates: dict[str, float] = {"float": 0.0, "compact": 0.0}
    for _ in range(repeats):  # interleaved, best of repeats: both see the same load
        rates["float"] = max(rates["float"], python_rate(FloatQ(60, 3, alpha=0.1), trace))
        rates["compact"] = max(rates["compact"], python_rate(CompactQ(60, 3), trace))
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"Learning steps per second, light-search (60 x 3), {steps:,} steps, best of {repeats}")
    print(f"(load average at the end of the Python timings: {load}; {os.cpu_count()} cores)\n")
    print("| learner | steps/s | ratio to FloatQ |")
    print("| --- | ---: | ---: |")
    print(f"| FloatQ (Python, Boltzmann, float64) | {rates['float']:,.0f} | 1.00 |")
    ratio = rates["compact"] / rates["float"]
    print(f"| CompactQ (Python) | {rates['compact']:,.0f} | {ratio:.2f} |")
    if shutil.which("cc"):
        with tempfile.TemporaryDirectory() as where:
            rate = max(c_rate(trace, c_repeats, Path(where)) for _ in range(repeats))
        print(f"| compact C, host `cc -O2` | {rate:,.0f} | {rate / rates['float']:.0f} |")
    else:
        print("| compact C, host | cc not found (Debian package gcc) | |")
    if shutil.which("avr-gcc") and shutil.which("simavr"):
        with tempfile.TemporaryDirectory() as where:
            avr_figures(Path(where))
    else:
        print("\nATmega328P: avr-gcc or simavr not found (Debian gcc-avr avr-libc simavr)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000, help="steps per timing")
    parser.add_argument("--repeats", type=int, default=3, help="timings; the best is kept")
    parser.add_argument("--c-repeats", type=int, default=50, help="passes over the steps in C")
    args = parser.parse_args()
    main(args.steps, args.repeats, args.c_repeats)
