"""The exported C learner against CompactQ on the host: 100,000 steps, byte for byte."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from agents.compact.export import TASKS, export_c, export_learner, row_expression
from agents.compact.learner import Q_MAX, CompactQ, discount
from swarmtree.cli import main as cli_main

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(
    CC is None, reason="cc not found: install a C compiler (Debian package gcc)"
)
STEPS = 100_000


def random_steps(n_states: int, low: int, high: int, steps: int, seed: int) -> np.ndarray:
    """Seeded (state, reward, next_state) triples, rewards in [low, high]."""
    g = np.random.default_rng(seed)
    return np.stack(
        [
            g.integers(0, n_states, steps),
            g.integers(low, high + 1, steps),
            g.integers(0, n_states, steps),
        ],
        axis=1,
    )


def python_run(q: CompactQ, steps: np.ndarray) -> tuple[list[int], str, tuple[int, int]]:
    """Actions, the final table in hex, and how many updates saturated (at 240, at 0)."""
    actions = []
    top = bottom = 0
    for s, r, y in steps.tolist():
        a = q.select(s)
        actions.append(a)
        raw = int(q.table[s, a]) + r + discount(int(q.table[y].max()))
        top += raw > Q_MAX
        bottom += raw < 0
        q.update(s, a, r, y)
    return actions, q.table.tobytes().hex(), (top, bottom)


def build(files: dict[str, str], where: Path) -> Path:
    for name, text in files.items():
        (where / name).write_text(text)
    exe = where / "learner"
    assert CC is not None
    subprocess.run(
        [CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-o", str(exe)]
        + [str(where / name) for name in files if name.endswith(".c")],
        check=True,
        timeout=120,
    )
    return exe


def c_run(exe: Path, steps: np.ndarray) -> tuple[list[int], str]:
    text = "\n".join(f"{s} {r} {y}" for s, r, y in steps.tolist()) + "\n"
    done = subprocess.run([exe], input=text, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    *actions, table = done.stdout.splitlines()
    assert table.startswith("table ")
    return [int(a) for a in actions], table.removeprefix("table ")


@needs_cc
@pytest.mark.slow
@pytest.mark.parametrize(
    ("task", "seed", "initial", "init_value", "rewards", "saturates"),
    [
        ("light-search", 0, "fixed", 0, (-3, 3), (True, True)),  # eq. 3.12: 2 r_sw + r_la
        ("safe-wandering", 7, "random", 30, (-3, 1), (False, True)),
        ("light-attraction", 2026, "fixed", 120, (-1, 1), (True, False)),
    ],
)
def test_host_c_matches_python_byte_for_byte(
    tmp_path: Path,
    task: str,
    seed: int,
    initial: str,
    init_value: int,
    rewards: tuple[int, int],
    saturates: tuple[bool, bool],
) -> None:
    n_states, n_actions = TASKS[task]
    learner = CompactQ(n_states, n_actions, seed, initial, init_value)
    exe = build(export_learner(learner), tmp_path)
    steps = random_steps(n_states, *rewards, STEPS, seed=seed + 1)
    c_actions, c_table = c_run(exe, steps)
    py_actions, py_table, (top, bottom) = python_run(learner, steps)
    assert len(c_actions) == STEPS
    assert c_actions == py_actions
    assert c_table == py_table
    # The runs exercise saturation: at 240 (all tasks but safe-wandering's
    # punishing rewards) and at 0 (light-search and safe-wandering).
    assert (top > 0, bottom > 0) == saturates
    # Control: a learner one seed off selects differently on the same steps.
    other, _, _ = python_run(CompactQ(n_states, n_actions, seed + 1, initial, init_value), steps)
    assert other != c_actions


@needs_cc
def test_stopped_c_learner_is_greedy_and_frozen(tmp_path: Path) -> None:
    table = np.array([[0, 5, 5], [9, 0, 1]], dtype=np.uint8)
    files = export_c(table, rng_state=77)
    files["main.c"] = files["main.c"].replace(
        "    while (scanf", "    cq_greedy_mode = 1;\n    while (scanf"
    )
    exe = build(files, tmp_path)
    steps = np.array([[0, 1, 1], [1, -1, 0], [0, 1, 0]])
    actions, after = c_run(exe, steps)
    assert actions == [1, 0, 1] and after == table.tobytes().hex()


def strip_comments(c: str) -> str:
    return re.sub(r"/\*.*?\*/", "", c, flags=re.DOTALL)


def test_learning_code_has_no_multiplication_or_division() -> None:
    code = strip_comments(export_c(np.zeros((60, 3), dtype=np.uint8))["compact.c"])
    assert "cq_select" in code and "cq_update" in code and "cq_below" in code
    assert not re.search(r"[*/%]", code), "a multiplication, division or modulo in compact.c"
    assert not re.search(r"\bfloat\b|\bdouble\b", code)


def test_row_expression_is_the_product() -> None:
    for n_actions in range(1, 256):
        expr = row_expression(n_actions, "s")
        python = expr.replace("(uint16_t)", "")
        for s in (0, 1, 59, 255):
            assert eval(python, {"s": s}) == s * n_actions  # our own text


def test_cli_writes_the_task_and_keeps_existing_files(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    assert cli_main(["export", "c", "--task", "safe-wandering", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["compact.c", "compact.h", "main.c"]
    header = (out / "compact.h").read_text()
    assert "#define CQ_N_STATES 15" in header and "#define CQ_N_ACTIONS 3" in header
    assert "#define CQ_TABLE_SIZE 45" in header
    with pytest.raises(SystemExit) as stop:
        cli_main(["export", "c", "--task", "light-search", "--out", str(out)])
    assert stop.value.code == 2
    assert "#define CQ_N_STATES 15" in (out / "compact.h").read_text()
    args = ["export", "c", "--task", "light-search", "--out", str(out), "--force", "--seed", "5"]
    assert cli_main(args) == 0
    assert "#define CQ_N_STATES 60" in (out / "compact.h").read_text()
    assert "cq_rng_state = 6u;" in (out / "compact.c").read_text()  # 5 % 65535 + 1


@needs_cc
def test_control_a_broken_discount_in_c_is_caught(tmp_path: Path) -> None:
    """The comparison has teeth: C with eq. 3.10's 32 threshold moved to 33 differs."""
    learner = CompactQ(60, 3, seed=0)
    files = export_learner(learner)
    assert "top >= 32" in files["compact.c"]
    files["compact.c"] = files["compact.c"].replace("top >= 32", "top >= 33")
    steps = random_steps(60, -3, 3, 10_000, seed=1)
    _, c_table = c_run(build(files, tmp_path), steps)
    _, py_table, _ = python_run(learner, steps)
    assert c_table != py_table
