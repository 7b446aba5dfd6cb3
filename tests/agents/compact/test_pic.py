"""The hand-written PIC16F877 learner in gpsim: the thesis's program on the thesis's chip.

``agents/compact/pic.py`` writes the program (gpasm syntax); it is assembled with
gpasm and run in gpsim's command-line mode until the label ``done``.  The
actions come from gpsim's log of the writes to PORTB, the Q-table and the
cycle statistics from a ``dump`` of the register file.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from agents.compact.export import TASKS
from agents.compact.learner import CompactQ, discount
from agents.compact.pic import DRIVER_RAM, PROGRAM_WORDS, cell_address, program

TOOLS = {"gpasm": "gputils", "gpsim": "gpsim"}
MISSING = [f"{tool} (Debian package {p})" for tool, p in TOOLS.items() if not shutil.which(tool)]
pytestmark = pytest.mark.skipif(bool(MISSING), reason=f"not found: {', '.join(MISSING)}")

PIC_STEPS = 2_500
"""Steps replayed on the PIC: 7,500 program words beside the code and the table."""

SCRIPT = """\
load prog.cod
log on writes.log
log w portb
{breaks}break e done
run
{reads}dump
quit
"""
"""gpsim's command file: log the PORTB writes, run to ``done``, dump the RAM."""


def random_steps(
    n_states: int, steps: int, seed: int, rewards: tuple[int, int] = (-3, 3)
) -> list[tuple[int, int, int]]:
    g = np.random.default_rng(seed)
    rows = zip(
        g.integers(0, n_states, steps).tolist(),
        g.integers(rewards[0], rewards[1] + 1, steps).tolist(),  # eq. 3.12: 2 r_sw + r_la
        g.integers(0, n_states, steps).tolist(),
        strict=True,
    )
    return list(rows)


def python_run(q: CompactQ, steps: list[tuple[int, int, int]]) -> tuple[list[int], bytes, int, int]:
    """Actions, final table, and how often eq. 3.8 was clipped at 0 and at 240."""
    actions = []
    low = high = 0
    for s, r, y in steps:
        a = q.select(s)
        actions.append(a)
        raw = int(q.table[s, a]) + r + discount(max(q.table[y].tolist()))
        low += raw < 0
        high += raw > 240
        q.update(s, a, r, y)
    return actions, q.table.tobytes(), low, high


def assemble(source: str, where: Path) -> dict[str, int]:
    """gpasm the program; the program words used and the listing's symbol addresses."""
    (where / "prog.asm").write_text(source)
    done = subprocess.run(
        ["gpasm", "prog.asm"], cwd=where, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0 and "Warning" not in done.stdout, done.stdout + done.stderr
    listing = (where / "prog.lst").read_text()
    words = re.search(r"Program Memory Words Used:\s+(\d+)", listing)
    assert words is not None
    symbols = dict(re.findall(r"^(\w+)\s+([0-9A-F]{8})$", listing, re.M))
    return {"words": int(words.group(1))} | {k: int(v, 16) for k, v in symbols.items()}


def simulate(where: Path, breaks: tuple[str, ...] = ()) -> tuple[list[int], dict[int, int], str]:
    """Run prog.cod in gpsim to ``done``: the PORTB writes, the RAM, gpsim's output.

    Each label in ``breaks`` gets a breakpoint, hit once, where the cycle counter
    is printed (``symbol cycles``).
    """
    script = SCRIPT.format(
        breaks="".join(f"break e {b}\n" for b in breaks),
        reads="symbol cycles\nrun\n" * len(breaks),
    )
    (where / "run.stc").write_text(script)
    done = subprocess.run(
        ["gpsim", "-i", "-c", "run.stc"], cwd=where, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    out = done.stdout
    assert re.search(r"pc = 0x[0-9a-f]+", out), out[-2000:]
    ram: dict[int, int] = {}
    for line in re.finditer(r"^([0-9a-f]{4}):((?:\s+(?:[0-9a-f]{2}|--)){16})", out, re.M):
        base = int(line.group(1), 16)
        for i, cell in enumerate(line.group(2).split()):
            if cell != "--":
                ram[base + i] = int(cell, 16)
    writes = re.findall(r"Wrote: 0x([0-9A-F]+) to portb", (where / "writes.log").read_text(), re.I)
    return [int(w, 16) for w in writes], ram, out


def read_table(ram: dict[int, int], n_states: int, n_actions: int) -> bytes:
    return bytes(
        ram[cell_address(s, a, n_actions)] for s in range(n_states) for a in range(n_actions)
    )


def cycle_stats(ram: dict[int, int]) -> tuple[int, int, int]:
    """min, max, total Timer1 cycles of one select plus update (driver's RAM)."""

    def word(name: str, size: int) -> int:
        return sum(ram[DRIVER_RAM[f"{name}{i}"]] << (8 * i) for i in range(size))

    return (
        ram[DRIVER_RAM["min_lo"]] + 256 * ram[DRIVER_RAM["min_hi"]],
        ram[DRIVER_RAM["max_lo"]] + 256 * ram[DRIVER_RAM["max_hi"]],
        word("tot_", 4),
    )


CASES = {
    # task: (initial, init_value, seed, rewards, steps, upper rows' value or None)
    "light-search": ("fixed", 0, 3, (-3, 3), PIC_STEPS, 230),
    "safe-wandering": ("random", 30, 7, (-3, 1), 2_000, None),
    "light-attraction": ("fixed", 120, 2026, (-1, 1), 2_000, None),
}
"""light-search starts with rows 0..29 at 0 and rows 30..59 at 230, so that in a
few thousand steps cells saturate at both 0 and 240."""


def make_learner(task: str, seed: int | None = None) -> CompactQ:
    n_states, n_actions = TASKS[task]
    initial, init_value, case_seed, _, _, upper = CASES[task]
    seed = case_seed if seed is None else seed
    learner = CompactQ(n_states, n_actions, seed=seed, initial=initial, init_value=init_value)
    if upper is not None:
        learner.table[n_states // 2 :] = upper
    return learner


@pytest.mark.slow
@pytest.mark.integration
@pytest.mark.parametrize("task", list(CASES))
def test_pic16f877_matches_python_byte_for_byte(tmp_path: Path, task: str) -> None:
    n_states, n_actions = TASKS[task]
    _, _, seed, rewards, n_steps, _ = CASES[task]
    learner = make_learner(task)
    steps = random_steps(n_states, n_steps, seed=1, rewards=rewards)
    symbols = assemble(program(learner.table, learner.rng.state, steps), tmp_path)
    assert symbols["words"] <= PROGRAM_WORDS
    pic_actions, ram, _ = simulate(tmp_path)
    py_actions, py_table, clipped_low, clipped_high = python_run(learner, steps)
    assert pic_actions == py_actions
    assert read_table(ram, n_states, n_actions) == py_table
    low, high, total = cycle_stats(ram)
    assert 0 < low <= total // n_steps <= high
    # One learning step at 4 MHz (1 us a cycle), against the thesis's 200 ms cycle.
    assert high < 200_000 // 100  # under 1% of it, in fact about 0.6 ms at most
    if task == "light-search":
        # The run saturates cells at both ends of [0, 240].
        assert clipped_low > 0 and clipped_high > 0
        assert 0 in py_table and 240 in py_table
        # Control: one seed off, Python draws other actions on the same steps.
        other = make_learner(task, seed=seed + 1)
        assert python_run(other, steps)[0] != pic_actions


@pytest.mark.slow
@pytest.mark.integration
def test_comparison_has_teeth(tmp_path: Path) -> None:
    """The PIC program with eq. 3.10's threshold 32 moved to 33 ends with another table."""
    n_states, n_actions = TASKS["light-search"]
    learner = make_learner("light-search")
    steps = random_steps(n_states, PIC_STEPS, seed=1)
    start = learner.table.copy(), learner.rng.state
    _, py_table, _, _ = python_run(learner, steps)
    assemble(program(*start, steps, thresholds=(33, 64)), tmp_path)
    _, ram, _ = simulate(tmp_path)
    assert read_table(ram, n_states, n_actions) != py_table


@pytest.mark.slow
@pytest.mark.integration
def test_timer1_counts_agree_with_gpsims_cycle_counter(tmp_path: Path) -> None:
    """One step's Timer1 count (its overhead subtracted) equals gpsim's cycles from
    ``timed`` to ``untimed`` (the call of select, the call of update and two moves)."""
    n_states, n_actions = TASKS["light-search"]
    learner = CompactQ(n_states, n_actions, seed=3)
    assemble(program(learner.table, learner.rng.state, [(5, 1, 7)]), tmp_path)
    _, ram, out = simulate(tmp_path, breaks=("timed", "untimed"))
    t0, t1 = (int(c) for c in re.findall(r"^(?:\*\*gpsim> )?(\d+) = 0x", out, re.M))
    low, high, total = cycle_stats(ram)
    assert low == high == total == t1 - t0
