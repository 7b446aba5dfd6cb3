"""The Compact Q-learner as PIC16F877 assembly (gpasm): pure functions, no I/O.

The thesis's robot, Alice, runs Compact Q-learning on a PIC16F877 (thesis sec.
3.4, Table 3.2).  Debian's sdcc has no pic14 port, so ``export.py``'s C cannot
be compiled for it; this module writes the learner by hand in the chip's own
35-instruction set, for the gpasm assembler of gputils and the gpsim simulator:

* ``learner_asm``: ``cq_next`` (the xorshift16 step of ``rng.py``), ``cq_below``
  (``Xorshift16.below``: mask loop, then rejection), ``cq_row`` (the address of a
  state's row), ``cq_select`` (the roulette wheel of ``CompactQ.select``) and
  ``cq_update`` (eq. 3.8 with v of eq. 3.10, saturated to [0, 240], v read
  before the cell changes), with bytewise additions, subtractions, rotates,
  ands and xors only (the PIC has no multiplier; the row of a state is
  ``n_actions - 1`` additions);
* ``program``: a complete program around it, with the initial table, the
  generator's state and the (state, reward, next_state) steps as data in
  program memory (``retlw`` tables).  For each step it runs ``cq_select`` then
  ``cq_update`` between a start and a stop of Timer1 (one count per
  instruction cycle), writes the action to PORTB and keeps the minimum, maximum
  and total of the step's cycles; then it loops at the label ``done`` with the
  Q-table in RAM.

Memory (``cell_address``, ``LEARNER_RAM``, ``DRIVER_RAM``): the learner's 16
bytes of variables are the RAM shared by all banks (0x70..0x7F), so it never
switches banks; the table is in banks 2 and 3 (0x110..0x16F, 0x190..0x1EF),
reached by indirect addressing with IRP set, whole rows per bank (32 rows of 3
per bank: light-search's 60 rows use both); the driver's variables are in bank 0.

Given the same seed, initial table and steps, the program selects the same
actions and ends with the same table as ``CompactQ`` byte for byte
(tests/agents/compact/test_pic.py, in gpsim).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
from numpy.typing import NDArray

from agents.compact.export import pack_steps
from agents.compact.learner import Q_MAX
from swarmtree.errors import ConfigError

PROGRAM_WORDS = 8192
"""Program memory of the PIC16F877 (14-bit words; four pages of 2K)."""

CODE_WORDS = 512
"""Program words kept for the code when sizing the data (it needs about 310, and it
must stay in page 0: after a table read the callers reset PCLATH to 0)."""

TABLE_BANKS = ((0x110, 96), (0x190, 96))
"""(first address, bytes) of the general-purpose RAM of banks 2 and 3, which hold
the table; with IRP set, FSR's 8 bits address both."""

LEARNER_RAM: dict[str, int] = {
    name: 0x70 + i
    for i, name in enumerate(
        (
            "rng_lo",
            "rng_hi",
            "state",
            "action",
            "reward",
            "next",
            "n_lo",
            "n_hi",
            "m1_lo",
            "m1_hi",
            "mask_lo",
            "mask_hi",
            "v_lo",
            "v_hi",
            "tmp",
            "top",
        )
    )
}
"""The learner's variables in the RAM shared by the four banks (0x70..0x7F).
``cq_select`` takes the state in W and returns the action in W; ``cq_update``
reads ``state``, ``action``, ``reward`` (a signed byte) and ``next``."""

_ALIASES = {"q_lo": "n_lo", "q_hi": "n_hi", "vv": "m1_lo", "q1": "mask_lo"}
"""Update's and the wheel's temporaries, in variables that are free by then."""

DRIVER_RAM: dict[str, int] = {
    name: 0x20 + i
    for i, name in enumerate(
        (
            "ptr_lo",
            "ptr_hi",
            "left_lo",
            "left_hi",
            "row_i",
            "cells",
            "over",
            "c_lo",
            "c_hi",
            "min_lo",
            "min_hi",
            "max_lo",
            "max_hi",
            "tot_0",
            "tot_1",
            "tot_2",
            "tot_3",
        )
    )
}
"""The driver's variables in bank 0: the data pointer, the steps left, and the
cycle statistics of one select plus update (``min``, ``max``, 32-bit ``tot``,
little-endian, with the Timer1 start/stop overhead ``over`` already subtracted)."""


def rows_per_bank(n_actions: int) -> int:
    """Whole rows of ``n_actions`` cells in one bank's 96 bytes of table RAM.

    Examples
    --------
    >>> rows_per_bank(3), rows_per_bank(5)
    (32, 19)
    """
    return TABLE_BANKS[0][1] // n_actions


def check_size(n_states: int, n_actions: int) -> None:
    """Raise ``ConfigError`` unless the table fits banks 2 and 3 in whole rows."""
    for name, value in (("n_states", n_states), ("n_actions", n_actions)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ConfigError(f"{name} must be a positive integer, got {value!r}")
    if n_actions > TABLE_BANKS[0][1] or n_states > 2 * rows_per_bank(n_actions):
        raise ConfigError(
            f"a {n_states} x {n_actions} table does not fit the PIC16F877's banks 2 and 3 "
            f"in whole rows (at most {2 * rows_per_bank(n_actions)} states of {n_actions})"
        )


def cell_address(state: int, action: int, n_actions: int) -> int:
    """The RAM address (0x000..0x1FF) of the cell (state, action).

    Examples
    --------
    >>> hex(cell_address(0, 0, 3)), hex(cell_address(31, 2, 3)), hex(cell_address(32, 0, 3))
    ('0x110', '0x16f', '0x190')
    """
    rows = rows_per_bank(n_actions)
    bank, row = divmod(state, rows)
    return TABLE_BANKS[bank][0] + row * n_actions + action


def _labels(prefix: str) -> Iterator[str]:
    i = 0
    while True:
        yield f"{prefix}{i}"
        i += 1


def _less(a: str, b: str, label: str) -> list[str]:
    """Unsigned 16-bit compare: afterwards C is clear exactly when ``a < b``.

    ``a`` and ``b`` name byte pairs ``<a>_lo``, ``<a>_hi``; the high bytes decide
    unless they are equal (no carry juggling, so no 0xFF + 1 trap).
    """
    return [
        f"movf {b}_hi,w",
        f"subwf {a}_hi,w",
        "btfss STATUS,Z",
        f"goto {label}",
        f"movf {b}_lo,w",
        f"subwf {a}_lo,w",
        f"{label}:",
    ]


def learner_asm(n_states: int, n_actions: int, thresholds: tuple[int, int] = (32, 64)) -> str:
    """The learner's subroutines (gpasm syntax), from ``cq_begin`` to ``cq_end``.

    Parameters
    ----------
    n_states, n_actions
        Table size; it must fit banks 2 and 3 (``check_size``).
    thresholds
        Eq. 3.10's thresholds on ``V(y)`` (``v = 1`` from the first, ``2`` from
        the second).  Only for the test's control: anything but (32, 64) is not
        the thesis's learner.
    """
    check_size(n_states, n_actions)
    label = _labels("cq_l")
    rows = rows_per_bank(n_actions)
    low, high = thresholds
    out: list[str] = [
        "; --- Compact Q-learning (thesis sec. 3.3.3), generated by agents/compact/pic.py",
        "cq_begin:",
        "; cq_next: rng ^= rng << 7; rng ^= rng >> 9; rng ^= rng << 8 (agents/compact/rng.py)",
        "cq_next:",
        "rrf rng_hi,w",  # only for C = bit 0 of the high byte
        "rrf rng_lo,w",  # W = high byte of rng << 7, C = bit 0 of the low byte
        "xorwf rng_hi,f",
        "movlw 0x80",
        "btfsc STATUS,C",
        "xorwf rng_lo,f",  # low byte of rng << 7 is (bit 0) << 7
        "bcf STATUS,C",
        "rrf rng_hi,w",  # rng >> 9 is the high byte >> 1
        "xorwf rng_lo,f",
        "movf rng_lo,w",  # rng << 8 is the low byte moved up
        "xorwf rng_hi,f",
        "return",
        "; cq_below: v = 1 + (next() & mask) in [1, n], rejecting (next() & mask) >= n;",
        "; mask the least 2^k - 1 >= n - 1 (Xorshift16.below).  n in n_hi:n_lo, n >= 1.",
        "cq_below:",
        "movf n_lo,w",
        "movwf m1_lo",
        "movf n_hi,w",
        "movwf m1_hi",
        "movlw 1",
        "subwf m1_lo,f",
        "btfss STATUS,C",
        "decf m1_hi,f",
        "clrf mask_lo",
        "clrf mask_hi",
        "cq_mask:",
    ]
    out += _less("mask", "m1", next(label))
    out += [
        "btfsc STATUS,C",
        "goto cq_draw",
        "bsf STATUS,C",  # mask = mask << 1 | 1
        "rlf mask_lo,f",
        "rlf mask_hi,f",
        "goto cq_mask",
        "cq_draw:",
        "call cq_next",
        "movf rng_lo,w",
        "andwf mask_lo,w",
        "movwf v_lo",
        "movf rng_hi,w",
        "andwf mask_hi,w",
        "movwf v_hi",
    ]
    out += _less("v", "n", next(label))
    out += [
        "btfsc STATUS,C",
        "goto cq_draw",
        "incf v_lo,f",
        "btfsc STATUS,Z",
        "incf v_hi,f",
        "return",
        f"; cq_row: FSR (IRP set) = first cell of the row of state W ({rows} rows a bank)",
        "cq_row:",
        "movwf tmp",
        *(["addwf tmp,w"] * (n_actions - 1)),  # W = n_actions * state, additions only
        "movwf FSR",
    ]
    if n_states > rows:
        out += [
            f"movlw {rows}",
            "subwf tmp,w",  # C set when the row is in bank 3
            f"movlw {TABLE_BANKS[0][0] & 0xFF:#04x}",
            "btfsc STATUS,C",
            f"movlw {(TABLE_BANKS[1][0] - rows * n_actions) & 0xFF:#04x}",
        ]
    else:
        out.append(f"movlw {TABLE_BANKS[0][0] & 0xFF:#04x}")
    out += [
        "addwf FSR,f",
        "bsf STATUS,IRP",
        "return",
        "; cq_select: roulette wheel (eq. 3.7); state in W, action out in W.",
        "; r = below(|A| + sum Q); the first i with r <= sum_{k<=i} (Q_k + 1).",
        "cq_select:",
        "call cq_row",
        f"movlw {n_actions}",
        "movwf n_lo",
        "clrf n_hi",
    ]
    for _ in range(n_actions):
        out += ["movf INDF,w", "addwf n_lo,f", "btfsc STATUS,C", "incf n_hi,f", "incf FSR,f"]
    out += [f"movlw {n_actions}", "subwf FSR,f", "call cq_below"]
    # v counts down: before action i it is r - sum_{k<i} (Q_k + 1) >= 1, so
    # r <= sum_{k<=i} (Q_k + 1) exactly when v <= Q_i + 1 (which fits a byte).
    for i in range(n_actions - 1):
        skip = next(label)
        out += [
            "incf INDF,w",
            "movwf q1",
            "movf v_hi,f",
            "btfss STATUS,Z",
            f"goto {skip}",
            "movf v_lo,w",
            "subwf q1,w",  # C set when Q_i + 1 >= v
            "btfsc STATUS,C",
            f"retlw {i}",
            f"{skip}:",
            "movf q1,w",
            "subwf v_lo,f",
            "btfss STATUS,C",
            "decf v_hi,f",
            "incf FSR,f",
        ]
    out += [
        f"retlw {n_actions - 1}",
        "; cq_update: Q(x, a) = sat(Q(x, a) + r + v(y)), eq. 3.8, v of eq. 3.10 from",
        "; V(y) = max_b Q(y, b) read before the cell changes; x, a, r, y in",
        "; state, action, reward (signed byte), next.",
        "cq_update:",
        "movf next,w",
        "call cq_row",
        "clrf top",
    ]
    for _ in range(n_actions):
        out += ["movf top,w", "subwf INDF,w", "btfsc STATUS,C", "addwf top,f", "incf FSR,f"]
    out += [
        "clrf vv",
        f"movlw {low}",
        "subwf top,w",
        "btfsc STATUS,C",
        "incf vv,f",
        f"movlw {high}",
        "subwf top,w",
        "btfsc STATUS,C",
        "incf vv,f",
        "movf state,w",
        "call cq_row",
        "movf action,w",
        "addwf FSR,f",
        "movf INDF,w",  # q = Q + reward + v as a signed 16-bit q_hi:q_lo
        "movwf q_lo",
        "clrf q_hi",
        "movf reward,w",
        "addwf q_lo,f",
        "btfsc STATUS,C",
        "incf q_hi,f",
        "btfsc reward,7",
        "decf q_hi,f",  # sign extension: a negative reward adds 0xFF to the high byte
        "movf vv,w",
        "addwf q_lo,f",
        "btfsc STATUS,C",
        "incf q_hi,f",
        "btfsc q_hi,7",
        "goto cq_zero",
        "movf q_hi,f",
        "btfss STATUS,Z",
        "goto cq_full",
        f"movlw {Q_MAX + 1}",
        "subwf q_lo,w",
        "btfsc STATUS,C",
        "goto cq_full",
        "movf q_lo,w",
        "movwf INDF",
        "return",
        "cq_zero:",
        "clrf INDF",
        "return",
        "cq_full:",
        f"movlw {Q_MAX}",
        "movwf INDF",
        "return",
        "cq_end:",
    ]
    return _format(out)


def _format(lines: Sequence[str]) -> str:
    return "".join(
        f"{line}\n" if line.endswith(":") or line.startswith(";") else f"    {line}\n"
        for line in lines
    )


def _equates() -> str:
    names = {**LEARNER_RAM, **{a: LEARNER_RAM[b] for a, b in _ALIASES.items()}, **DRIVER_RAM}
    return "".join(f"{name:<8} equ {address:#04x}\n" for name, address in names.items())


def program(
    table: NDArray[np.uint8],
    rng_state: int,
    steps: Sequence[tuple[int, int, int]],
    thresholds: tuple[int, int] = (32, 64),
) -> str:
    """A complete PIC16F877 program (gpasm source) replaying ``steps``.

    Parameters
    ----------
    table
        The initial ``(n_states, n_actions)`` table, cells in [0, 240].
    rng_state
        The generator's starting state in [1, 65535] (``CompactQ(seed=s)``
        starts at ``s % 65535 + 1``; after a random table, ``learner.rng.state``).
    steps
        (state, reward, next_state) triples, 3 program words each; with the
        table they must fit ``PROGRAM_WORDS - CODE_WORDS`` words (2,500 steps
        beside light-search's table).
    thresholds
        Passed to ``learner_asm`` (the test's control).

    At the label ``done`` every action has been written to PORTB, the table is at
    ``cell_address`` and the cycle statistics are in ``DRIVER_RAM``.
    """
    n_states, n_actions = table.shape
    check_size(n_states, n_actions)
    if table.size and (int(table.min()) < 0 or int(table.max()) > Q_MAX):
        raise ConfigError(f"table cells must lie in [0, {Q_MAX}]")
    if not isinstance(rng_state, int) or not 1 <= rng_state <= 0xFFFF:
        raise ConfigError(f"rng_state must be an integer in [1, 65535], got {rng_state!r}")
    if not steps:
        raise ConfigError("program needs at least one step")
    for state, _, next_state in steps:
        if not (0 <= state < n_states and 0 <= next_state < n_states):
            raise ConfigError(f"step states must lie in [0, {n_states}), got {state}, {next_state}")
    data = bytes(int(c) for c in table.ravel()) + pack_steps(steps)
    if len(data) > PROGRAM_WORDS - CODE_WORDS:
        raise ConfigError(
            f"{len(steps)} steps and a {table.size}-cell table take {len(data)} program words; "
            f"at most {PROGRAM_WORDS - CODE_WORDS} fit beside the code"
        )
    n = len(steps)
    lines = (data[i : i + 16] for i in range(0, len(data), 16))
    dt = "".join("    dt " + ", ".join(str(b) for b in line) + "\n" for line in lines)
    label = _labels("drv_l")
    driver = [
        "org 0",
        "goto main",
        "org 5",  # past the interrupt vector (interrupts stay off)
        "; fetch: W = data[ptr], ptr += 1.  A computed goto into the retlw table;",
        "; it returns with PCLATH pointing at the data, so the caller clears it.",
        "fetch:",
        "movlw high cq_data",
        "movwf PCLATH",
        "movf ptr_hi,w",
        "addwf PCLATH,f",
        "movlw low cq_data",
        "addwf ptr_lo,w",
        "btfsc STATUS,C",
        "incf PCLATH,f",
        "incf ptr_lo,f",
        "btfsc STATUS,Z",
        "incf ptr_hi,f",
        "movwf PCL",
        "main:",
        "bsf STATUS,RP0",
        "clrf TRISB",  # PORTB: outputs, one write per action
        "bcf STATUS,RP0",
        "clrf T1CON",  # Timer1 stopped, internal clock (Fosc/4), prescaler 1:1
        "clrf ptr_lo",
        "clrf ptr_hi",
        f"movlw {rng_state & 0xFF}",
        "movwf rng_lo",
        f"movlw {rng_state >> 8}",
        "movwf rng_hi",
        "; copy the initial table from program memory, row by row",
        "clrf row_i",
        "copy_row:",
        "movf row_i,w",
        "call cq_row",
        f"movlw {n_actions}",
        "movwf cells",
        "copy_cell:",
        "call fetch",
        "clrf PCLATH",
        "movwf INDF",
        "incf FSR,f",
        "decfsz cells,f",
        "goto copy_cell",
        "incf row_i,f",
        "movf row_i,w",
        f"xorlw {n_states}",
        "btfss STATUS,Z",
        "goto copy_row",
        "; Timer1 counts of an empty start/stop, subtracted from every step",
        "clrf TMR1H",
        "clrf TMR1L",
        "bsf T1CON,TMR1ON",
        "bcf T1CON,TMR1ON",
        "movf TMR1L,w",
        "movwf over",
        "movlw 0xFF",
        "movwf min_lo",
        "movwf min_hi",
        "clrf max_lo",
        "clrf max_hi",
        "clrf tot_0",
        "clrf tot_1",
        "clrf tot_2",
        "clrf tot_3",
        f"movlw {n & 0xFF}",
        "movwf left_lo",
        f"movlw {n >> 8}",
        "movwf left_hi",
        "step:",
        "call fetch",
        "clrf PCLATH",
        "movwf state",
        "call fetch",
        "clrf PCLATH",
        "movwf reward",
        "call fetch",
        "clrf PCLATH",
        "movwf next",
        "clrf TMR1H",
        "clrf TMR1L",
        "bsf T1CON,TMR1ON",
        "timed:",
        "movf state,w",
        "call cq_select",
        "movwf action",
        "call cq_update",
        "untimed:",
        "bcf T1CON,TMR1ON",
        "movf action,w",
        "movwf PORTB",
        "movf TMR1L,w",  # c = TMR1 - over
        "movwf c_lo",
        "movf TMR1H,w",
        "movwf c_hi",
        "movf over,w",
        "subwf c_lo,f",
        "btfss STATUS,C",
        "decf c_hi,f",
    ]
    driver += _less("c", "min", next(label))
    keep_min = next(label)
    driver += [
        "btfsc STATUS,C",
        f"goto {keep_min}",
        "movf c_lo,w",
        "movwf min_lo",
        "movf c_hi,w",
        "movwf min_hi",
        f"{keep_min}:",
    ]
    driver += _less("max", "c", next(label))
    keep_max = next(label)
    end = next(label)
    driver += [
        "btfsc STATUS,C",
        f"goto {keep_max}",
        "movf c_lo,w",
        "movwf max_lo",
        "movf c_hi,w",
        "movwf max_hi",
        f"{keep_max}:",
        "movf c_lo,w",  # tot += c, 32 bits
        "addwf tot_0,f",
        "movf c_hi,w",
        "btfsc STATUS,C",
        "incfsz c_hi,w",  # carry into the high byte; 0xFF + 1 carries on instead
        "addwf tot_1,f",
        "btfss STATUS,C",
        f"goto {end}",
        "incfsz tot_2,f",
        f"goto {end}",
        "incf tot_3,f",
        f"{end}:",
        "movlw 1",  # left -= 1
        "subwf left_lo,f",
        "btfss STATUS,C",
        "decf left_hi,f",
        "movf left_lo,w",
        "iorwf left_hi,w",
        "btfss STATUS,Z",
        "goto step",
        "done:",
        "goto done",
    ]
    return (
        "; PIC16F877 Compact Q-learning replay, generated by agents/compact/pic.py.\n"
        f"; {n_states} x {n_actions} table, generator state {rng_state}, {n} steps.\n"
        "    processor 16f877\n"
        "    #include <p16f877.inc>\n"
        "    radix dec\n"
        "    errorlevel -302\n"
        "    __config _CP_OFF & _WDT_OFF & _XT_OSC & _PWRTE_ON & _BODEN_OFF & _LVP_OFF\n"
        + _equates()
        + _format(driver)
        + learner_asm(n_states, n_actions, thresholds)
        + "; the initial table (row-major), then (state, reward, next_state) per step\n"
        + "cq_data:\n"
        + dt
        + "    end\n"
    )


__all__ = [
    "CODE_WORDS",
    "DRIVER_RAM",
    "LEARNER_RAM",
    "PROGRAM_WORDS",
    "TABLE_BANKS",
    "cell_address",
    "check_size",
    "learner_asm",
    "program",
    "rows_per_bank",
]
