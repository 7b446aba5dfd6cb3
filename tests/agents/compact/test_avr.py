"""The exported C learner on an 8-bit micro-controller: the ATmega328P in simavr.

Built with ``avr-gcc -mmcu=atmega328p -Os`` and run in ``simavr``; the steps are
compiled into flash (3 bytes each, so ``AVR_STEPS`` fit beside the program in
32 KB) and the actions, the final Q-table and the cycle counts come back over
the simulated UART0, which simavr prints on stderr.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from agents.compact.export import (
    AVR_MEMORY_MAIN,
    TASKS,
    avr_main,
    export_c,
    export_learner,
    row_expression,
)
from agents.compact.learner import CompactQ

TOOLS = {
    "avr-gcc": "gcc-avr and avr-libc",
    "avr-size": "binutils-avr",
    "avr-objdump": "binutils-avr",
    "simavr": "simavr",
}
MISSING = [f"{tool} (Debian package {p})" for tool, p in TOOLS.items() if not shutil.which(tool)]
pytestmark = pytest.mark.skipif(bool(MISSING), reason=f"not found: {', '.join(MISSING)}")

AVR_STEPS = 10_000
"""Steps replayed on the AVR: 30,000 bytes of flash beside the ~1.4 KB program."""
F_CPU = 16_000_000
AVR_GCC: tuple[str, ...] = (
    "avr-gcc",
    "-mmcu=atmega328p",
    "-Os",
    "-std=gnu99",
    f"-DF_CPU={F_CPU}UL",
)
AVR_GCC += ("-Wall", "-Wextra", "-Werror")
PIC_RAM = 368
"""Data memory of the thesis's PIC16F877 (bytes, thesis sec. 3.4)."""


def avr_build(files: dict[str, str], where: Path) -> Path:
    for name, text in files.items():
        (where / name).write_text(text)
    elf = where / "prog.elf"
    sources = [str(where / n) for n in files if n.endswith(".c")]
    subprocess.run(
        [*AVR_GCC, "-o", str(elf), *sources],
        check=True,
        timeout=120,
    )
    return elf


def avr_size(elf: Path) -> dict[str, int]:
    out = subprocess.run(
        ["avr-size", str(elf)], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    text, data, bss = (int(v) for v in out.splitlines()[1].split()[:3])
    return {"text": text, "data": data, "bss": bss, "flash": text + data, "ram": data + bss}


def uart_lines(stderr: str) -> list[str]:
    """The UART output in simavr's log: green chunks of at most 256 characters, a
    newline shown as '.' (the program sends no '.' of its own)."""
    chunks = re.findall(r"\x1b\[32m(.*?)\n\x1b\[0m", stderr, flags=re.S)
    return "".join(chunks).split(".")


def simulate(elf: Path) -> list[str]:
    done = subprocess.run(
        ["simavr", "-m", "atmega328p", "-f", str(F_CPU), str(elf)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    lines = uart_lines(done.stderr)
    assert "done" in lines, done.stderr[-2000:]
    return lines


def random_steps(n_states: int, steps: int, seed: int) -> list[tuple[int, int, int]]:
    g = np.random.default_rng(seed)
    rows = zip(
        g.integers(0, n_states, steps).tolist(),
        g.integers(-3, 4, steps).tolist(),  # eq. 3.12: 2 r_sw + r_la
        g.integers(0, n_states, steps).tolist(),
        strict=True,
    )
    return list(rows)


def python_run(q: CompactQ, steps: list[tuple[int, int, int]]) -> tuple[str, str]:
    actions = []
    for s, r, y in steps:
        a = q.select(s)
        actions.append(str(a))
        q.update(s, a, r, y)
    return "".join(actions), q.table.tobytes().hex()


@pytest.mark.slow
@pytest.mark.integration
def test_atmega328p_matches_python_byte_for_byte(tmp_path: Path) -> None:
    n_states, n_actions = TASKS["light-search"]
    learner = CompactQ(n_states, n_actions, seed=3)
    steps = random_steps(n_states, AVR_STEPS, seed=1)
    files = export_learner(learner)
    files["main.c"] = avr_main(steps, F_CPU)
    elf = avr_build(files, tmp_path)
    size = avr_size(elf)
    assert size["flash"] <= 32 * 1024
    lines = simulate(elf)
    table_at = next(i for i, line in enumerate(lines) if line.startswith("table "))
    avr_actions = "".join(lines[:table_at])
    py_actions, py_table = python_run(learner, steps)
    assert len(avr_actions) == AVR_STEPS
    assert avr_actions == py_actions
    assert lines[table_at].removeprefix("table ") == py_table
    low, high, total, count = (int(v) for v in lines[table_at + 1].split()[1:])
    assert count == AVR_STEPS and 0 < low <= total // count <= high
    # One learning step in microseconds at 16 MHz, against the thesis's 200 ms cycle.
    assert high < 0.2 * F_CPU / 100  # under 1% of the cycle (2 ms), in fact ~40 us
    # Control: one seed off, Python draws other actions on the same steps.
    assert python_run(CompactQ(n_states, n_actions, seed=4), steps)[0] != avr_actions


def arithmetic_in_learner(files: dict[str, str], where: Path) -> list[str]:
    """The learner's functions (cq_*) that multiply or call a multiply/divide helper."""
    listing = subprocess.run(
        ["avr-objdump", "-d", str(avr_build(files, where))],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    functions = re.findall(r"^[0-9a-f]+ <(cq_\w+)>:\n(.*?)(?:\n\n|\Z)", listing, re.M | re.S)
    assert {"cq_select", "cq_update", "cq_below", "cq_rng_next"} <= {n for n, _ in functions}
    return [
        name
        for name, body in functions
        if re.search(r"\t(f?mul\w*)\s", body) or re.search(r"__(u?div|u?mod|mul)", body)
    ]


def test_learning_code_uses_no_multiply_or_divide_instruction(tmp_path: Path) -> None:
    files = {**export_c(np.zeros((60, 3), dtype=np.uint8)), "main.c": AVR_MEMORY_MAIN}
    (tmp_path / "ours").mkdir()
    assert arithmetic_in_learner(files, tmp_path / "ours") == []
    # Control: the row written as state * CQ_N_ACTIONS compiles to MUL, and is found.
    row = "return " + row_expression(3) + ";"
    assert row in files["compact.c"]
    files["compact.c"] = files["compact.c"].replace(row, "return (uint16_t)(state * 3u);")
    (tmp_path / "mul").mkdir()
    assert arithmetic_in_learner(files, tmp_path / "mul") != []


@pytest.mark.parametrize("task", list(TASKS))
def test_learner_fits_the_pic16f877_ram(tmp_path: Path, task: str) -> None:
    n_states, n_actions = TASKS[task]
    files = {**export_c(np.zeros((n_states, n_actions), dtype=np.uint8)), "main.c": AVR_MEMORY_MAIN}
    size = avr_size(avr_build(files, tmp_path))
    # Table, generator state and the stop flag are the whole static RAM.
    assert size["ram"] == n_states * n_actions + 3
    assert size["ram"] < PIC_RAM and size["flash"] < 1024
