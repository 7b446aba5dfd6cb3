"""The probability table of InsBot's behaviour arbitration (thesis sec. 2.4.2), as data.

A decision cell is (position, shelter, neighbour class):

* position: 0 periphery (near the wall), 1 centre;
* shelter: 0 none, 1 bright, 2 dark (centre only: the thesis counts no shelter
  sub-index at the periphery, where there is no shelter);
* neighbour class: the number of cockroaches and/or robots around, 0, 1, 2, 3
  or ">= 4" (class 4).

Each cell gives the probabilities of the three behaviours, in the order (move,
turn, stop): at the periphery wall-following, wall-avoidance, stop; in the
centre obstacle-avoidance forward move, turn-in-place, stop.  Our reading of
the thesis's count "3 x 5 + 3 x 3 x 5 = 15 + 45 = 60 entries": the periphery
holds 5 neighbour classes x 3 behaviours = 15 probabilities, the centre 3
shelters x 5 neighbour classes x 3 behaviours = 45.

Design decision (ours, not the thesis's): every cell also holds ``p_stay``,
the probability that a robot that was stopped stays stopped.  One distribution
per cell cannot give both rates of the cockroach model, joining and leaving an
aggregate: with a stop probability high enough to make robots join under a
shelter, a robot that had just left it would stop again half a second later,
and with one low enough to let them leave, they would not join.  So a robot
that was moving or turning draws from the cell's (move, turn, stop); a robot
that was stopped stays stopped with ``p_stay``, and otherwise picks move or
turn in the ratio of their probabilities (move when both are 0).  The
periphery cells get a ``p_stay`` too, for the same reason.  With ``p_stay``
the table has 60 + 20 numbers.

The table is data: ``save_table`` / ``load_table`` write and read JSON, and
``load_table`` rejects a file of the wrong shape, with probabilities outside
[0, 1], or with a distribution that does not sum to 1 within 1e-6, raising
``TableError`` (a ``ValueError``) that names the problem.  The committed
``table_default.json`` is ``derive_table()`` with its parameters recorded in
the file; ``derive_table`` builds a table from the cockroach model's rates.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.insbot.perception import FloatArray, IntArray
from swarmtree.errors import CodecError

PERIPHERY, CENTRE = 0, 1
"""Positions of a decision cell."""
POSITION_NAMES = ("periphery", "centre")
MOVE, TURN, STOP = 0, 1, 2
"""Behaviour columns of a distribution."""
BEHAVIOUR_NAMES = ("move", "turn", "stop")
NEIGHBOUR_CLASSES = 5
"""Neighbour classes 0, 1, 2, 3, >= 4."""
NEIGHBOUR_NAMES = ("0", "1", "2", "3", ">=4")
SHELTERS = 3
SHELTER_NAMES = ("none", "bright", "dark")
N_CELLS = NEIGHBOUR_CLASSES + SHELTERS * NEIGHBOUR_CLASSES
"""20 cells: 5 at the periphery, then 15 in the centre (shelter-major)."""
FORMAT = "swarmtree-insbot-probability-table"
VERSION = 1
TOLERANCE = 1e-6
"""How far from 1 a distribution's sum may be."""
DEFAULT_TABLE_PATH = Path(__file__).with_name("table_default.json")


class TableError(CodecError):
    """A probability table (a file or arrays) that is not valid; the message says why."""


def _checked(name: str, values: Any, shape: tuple[int, ...], distribution: bool) -> FloatArray:
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise TableError(f"{name} must be an array of numbers of shape {shape}: {error}") from None
    if array.shape != shape:
        raise TableError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)) or np.any(array < 0) or np.any(array > 1):
        bad = np.argwhere(~((array >= 0) & (array <= 1)))[0]
        raise TableError(
            f"{name} holds a value outside [0, 1] at index {tuple(int(i) for i in bad)}: "
            f"{float(array[tuple(bad)])!r}"
        )
    if distribution:
        sums = array.sum(axis=-1)
        off = np.abs(sums - 1.0) > TOLERANCE
        if np.any(off):
            bad = np.argwhere(off)[0]
            raise TableError(
                f"{name} at index {tuple(int(i) for i in bad)} sums to "
                f"{float(sums[tuple(bad)]):.9g}, not 1 (tolerance {TOLERANCE})"
            )
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ProbabilityTable:
    """The behaviour probabilities of every decision cell (read-only arrays).

    Examples
    --------
    >>> t = derive_table()
    >>> t.centre.shape, t.periphery.shape, t.centre_stay.shape, t.periphery_stay.shape
    ((3, 5, 3), (5, 3), (3, 5), (5,))
    >>> bool(t.centre_stay[2, 0] > t.centre_stay[1, 0])   # dark holds longer
    True
    """

    periphery: FloatArray
    """``(5, 3)``: (wall-following, wall-avoidance, stop) per neighbour class."""
    periphery_stay: FloatArray
    """``(5,)``: p_stay of a stopped robot at the periphery, per neighbour class."""
    centre: FloatArray
    """``(3, 5, 3)``: (move, turn, stop) per shelter (none, bright, dark) and class."""
    centre_stay: FloatArray
    """``(3, 5)``: p_stay of a stopped robot in the centre, per shelter and class."""
    parameters: Mapping[str, float] = field(default_factory=dict)
    """Provenance, kept in the file: ``derive_table``'s arguments for a derived table
    (``swap_dark_bright`` adds ``swapped_dark_bright``)."""

    def __post_init__(self) -> None:
        n, s = NEIGHBOUR_CLASSES, SHELTERS
        for name, shape, distribution in (
            ("periphery", (n, 3), True),
            ("periphery_stay", (n,), False),
            ("centre", (s, n, 3), True),
            ("centre_stay", (s, n), False),
        ):
            object.__setattr__(self, name, _checked(name, getattr(self, name), shape, distribution))
        try:
            params = {str(k): float(v) for k, v in dict(self.parameters).items()}
        except (TypeError, ValueError) as error:
            raise TableError(f"parameters must map names to numbers: {error}") from None
        object.__setattr__(self, "parameters", params)

    def flat(self) -> tuple[FloatArray, FloatArray]:
        """``(20, 3)`` distributions and ``(20,)`` p_stay, rows indexed by ``cell_index``."""
        probs = np.concatenate([self.periphery, self.centre.reshape(-1, 3)])
        stay = np.concatenate([self.periphery_stay, self.centre_stay.reshape(-1)])
        return probs, stay

    def lookup(
        self,
        position: NDArray[np.integer],
        shelter: NDArray[np.integer],
        neighbours: NDArray[np.integer],
    ) -> tuple[FloatArray, FloatArray]:
        """``(n, 3)`` distributions and ``(n,)`` p_stay of the cells of ``n`` robots."""
        probs, stay = self.flat()
        cell = cell_index(position, shelter, neighbours)
        return probs[cell], stay[cell]


def cell_index(
    position: NDArray[np.integer], shelter: NDArray[np.integer], neighbours: NDArray[np.integer]
) -> IntArray:
    """Row of ``ProbabilityTable.flat`` of each cell; the shelter is ignored at the periphery.

    Examples
    --------
    >>> cell_index(np.array([0, 0, 1, 1]), np.array([2, 0, 0, 2]), np.array([4, 1, 0, 4])).tolist()
    [4, 1, 5, 19]
    """
    nb = np.clip(neighbours, 0, NEIGHBOUR_CLASSES - 1)
    centre = NEIGHBOUR_CLASSES + shelter * NEIGHBOUR_CLASSES + nb
    rows: IntArray = np.where(position == PERIPHERY, nb, centre).astype(np.int64)
    return rows


def tables_equal(a: ProbabilityTable, b: ProbabilityTable) -> bool:
    """Whether two tables hold the same probabilities (parameters ignored)."""
    return all(
        np.array_equal(getattr(a, name), getattr(b, name))
        for name in ("periphery", "periphery_stay", "centre", "centre_stay")
    )


def swap_dark_bright(table: ProbabilityTable) -> ProbabilityTable:
    """The table of a robot that prefers the bright shelter: dark and bright cells swapped.

    References
    ----------
    Thesis sec. 2.5 ("simply by swapping the entries of their probability tables").
    """
    order = [0, 2, 1]
    return ProbabilityTable(
        periphery=table.periphery,
        periphery_stay=table.periphery_stay,
        centre=table.centre[order],
        centre_stay=table.centre_stay[order],
        parameters={**table.parameters, "swapped_dark_bright": 1.0},
    )


def leaving_rate(theta: float, n: float, lam: float, f: float, capacity: float) -> float:
    """Rate (per second) of leaving an aggregate of ``n`` neighbours (thesis eq. 2.4).

    ``O(n) = theta / (1 + lam * (n / C)**f)``.

    Examples
    --------
    >>> leaving_rate(0.03, 0, 2.0, 2.0, 8.0), leaving_rate(0.03, 8, 2.0, 2.0, 8.0)
    (0.03, 0.01)
    """
    return float(theta / (1.0 + lam * (n / capacity) ** f))


def joining_rate(k: float, n: float, capacity: float) -> float:
    """Rate (per second) of joining under a shelter holding ``n`` (thesis eq. 2.3).

    ``K * (1 - n / C)``, clipped at 0 when the shelter is full.

    Examples
    --------
    >>> joining_rate(0.08, 4, 8.0), joining_rate(0.08, 10, 8.0)
    (0.04, 0.0)
    """
    return max(0.0, k * (1.0 - n / capacity))


def derive_table(
    *,
    theta_bright: float = 0.030,
    theta_dark: float = 0.006,
    theta_open: float = 0.1,
    lam: float = 2.0,
    f: float = 2.0,
    capacity: float = 8.0,
    join_rate: float = 0.08,
    stop_rate_open: float = 0.01,
    turn_rate: float = 0.25,
    wall_leave_rate: float = 0.1,
    decision_s: float = 0.5,
    crowd: float = 4.0,
) -> ProbabilityTable:
    """The probability table of the cockroach aggregation model's rates.

    A rate ``r`` per second becomes the per-decision probability ``1 - exp(-r *
    decision_s)``.  For neighbour class ``n`` (the class "4 or more" taken as ``crowd``
    neighbours):

    * stop under a shelter: ``join_rate * (1 - n / capacity)`` (eq. 2.3); in
      the open centre and at the periphery: ``stop_rate_open``;
    * turn: ``turn_rate`` in the centre, ``wall_leave_rate`` (wall-avoidance) at the
      periphery;
    * move: the rest;
    * ``p_stay = exp(-O(n) * decision_s)`` with ``O(n) = theta / (1 + lam * (n /
      capacity)**f)`` (eq. 2.4), ``theta`` being ``theta_bright``, ``theta_dark``,
      or ``theta_open`` in the open centre and at the periphery.

    Parameters
    ----------
    theta_bright, theta_dark
        Lone leaving rates (per second) under the bright and the dark shelter
        (thesis Table 2.1: 0.030 and 0.006).
    theta_open
        Lone leaving rate of a robot stopped outside the shelters (ours).
    lam, f, capacity
        The aggregation model's lambda, exponent and shelter capacity C (eq. 2.4).
    join_rate
        The join rate K per second under a shelter (eq. 2.3).
    stop_rate_open
        Stop rate per second outside the shelters.
    turn_rate, wall_leave_rate
        Rates per second of turn-in-place in the centre and of wall-avoidance at
        the periphery.
    decision_s
        The arbiter's decision period (thesis: 500 ms).
    crowd
        How many neighbours the class "4 or more" stands for in eqs 2.3-2.4 (at least
        4).  The thesis indexes its table by 0 to 4 or more and says no more; a robot
        under a big group sees at most 4 and would leave it as if it held 5.

    Raises
    ------
    TableError
        When a rate is negative or stop and turn take more than the whole of a cell.

    References
    ----------
    Thesis eqs. 2.3 and 2.4, Table 2.1, sec. 2.4.2 ("Behavior Arbitration").
    """
    params = {
        "theta_bright": theta_bright,
        "theta_dark": theta_dark,
        "theta_open": theta_open,
        "lam": lam,
        "f": f,
        "capacity": capacity,
        "join_rate": join_rate,
        "stop_rate_open": stop_rate_open,
        "turn_rate": turn_rate,
        "wall_leave_rate": wall_leave_rate,
        "decision_s": decision_s,
        "crowd": crowd,
    }
    for name, value in params.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise TableError(f"derive_table: {name} must be a finite number >= 0, got {value!r}")
    if capacity <= 0 or decision_s <= 0:
        raise TableError("derive_table: capacity and decision_s must be > 0")
    if crowd < NEIGHBOUR_CLASSES - 1:
        raise TableError(f"derive_table: crowd must be >= {NEIGHBOUR_CLASSES - 1}, got {crowd!r}")

    def p(rate: float) -> float:
        return 1.0 - math.exp(-rate * decision_s)

    def cell(stop: float, turn: float, where: str) -> list[float]:
        if stop + turn > 1.0 + TOLERANCE:
            raise TableError(f"derive_table: stop {stop:.6g} + turn {turn:.6g} exceed 1 in {where}")
        return [max(0.0, 1.0 - stop - turn), turn, stop]

    def stay(theta: float, n: float) -> float:
        return math.exp(-leaving_rate(theta, n, lam, f, capacity) * decision_s)

    classes = range(NEIGHBOUR_CLASSES)
    counts = [float(n) for n in classes[:-1]] + [crowd]
    periphery = [cell(p(stop_rate_open), p(wall_leave_rate), "the periphery") for _ in classes]
    periphery_stay = [stay(theta_open, counts[n]) for n in classes]
    thetas = (theta_open, theta_bright, theta_dark)
    centre = []
    for s, name in enumerate(SHELTER_NAMES):
        stops = [
            p(stop_rate_open) if s == 0 else p(joining_rate(join_rate, counts[n], capacity))
            for n in classes
        ]
        centre.append([cell(stops[n], p(turn_rate), f"the centre ({name})") for n in classes])
    centre_stay = [[stay(theta, counts[n]) for n in classes] for theta in thetas]
    return ProbabilityTable(
        periphery=np.array(periphery),
        periphery_stay=np.array(periphery_stay),
        centre=np.array(centre),
        centre_stay=np.array(centre_stay),
        parameters=params,
    )


def table_to_dict(table: ProbabilityTable) -> dict[str, Any]:
    """The JSON document of a table."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "behaviours": list(BEHAVIOUR_NAMES),
        "shelters": list(SHELTER_NAMES),
        "neighbours": list(NEIGHBOUR_NAMES),
        "periphery": {
            "probabilities": table.periphery.tolist(),
            "p_stay": table.periphery_stay.tolist(),
        },
        "centre": {
            "probabilities": table.centre.tolist(),
            "p_stay": table.centre_stay.tolist(),
        },
        "parameters": dict(table.parameters),
    }


def table_from_dict(document: Any) -> ProbabilityTable:
    """The table of a JSON document; ``TableError`` naming what is wrong."""
    if not isinstance(document, dict):
        raise TableError(f"a table document must be a JSON object, got {type(document).__name__}")
    if document.get("format") != FORMAT:
        raise TableError(f"format must be {FORMAT!r}, got {document.get('format')!r}")
    if document.get("version") != VERSION:
        raise TableError(f"version must be {VERSION}, got {document.get('version')!r}")
    for key, names in (
        ("behaviours", BEHAVIOUR_NAMES),
        ("shelters", SHELTER_NAMES),
        ("neighbours", NEIGHBOUR_NAMES),
    ):
        if document.get(key) != list(names):
            raise TableError(f"{key} must be {list(names)}, got {document.get(key)!r}")
    parts = {}
    for position in POSITION_NAMES:
        part = document.get(position)
        if not isinstance(part, dict) or set(part) != {"probabilities", "p_stay"}:
            raise TableError(
                f"{position} must be an object with exactly 'probabilities' and 'p_stay'"
            )
        parts[position] = part
    parameters = document.get("parameters", {})
    if not isinstance(parameters, dict):
        raise TableError("parameters must be a JSON object")
    n, s = NEIGHBOUR_CLASSES, SHELTERS
    return ProbabilityTable(
        periphery=_checked(
            "periphery.probabilities", parts["periphery"]["probabilities"], (n, 3), True
        ),
        periphery_stay=_checked("periphery.p_stay", parts["periphery"]["p_stay"], (n,), False),
        centre=_checked("centre.probabilities", parts["centre"]["probabilities"], (s, n, 3), True),
        centre_stay=_checked("centre.p_stay", parts["centre"]["p_stay"], (s, n), False),
        parameters=parameters,
    )


def save_table(table: ProbabilityTable, path: str | Path) -> None:
    """Write ``table`` as JSON to ``path``."""
    text = json.dumps(table_to_dict(table), indent=1)
    # One line per innermost list (a cell's distribution, a row of p_stay).
    text = re.sub(
        r"\[\s+([^\[\]{}]*?)\s+\]",
        lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]",
        text,
    )
    Path(path).write_text(text + "\n")


def load_table(path: str | Path) -> ProbabilityTable:
    """Read a table written by ``save_table``; ``TableError`` for a bad file."""
    try:
        document = json.loads(Path(path).read_text())
    except json.JSONDecodeError as error:
        raise TableError(f"{path}: not JSON: {error}") from None
    except UnicodeDecodeError as error:
        raise TableError(f"{path}: not text: {error}") from None
    try:
        return table_from_dict(document)
    except TableError as error:
        raise TableError(f"{path}: {error}") from None


def load_default_table() -> ProbabilityTable:
    """The committed default table, ``table_default.json`` beside this module."""
    return load_table(DEFAULT_TABLE_PATH)
