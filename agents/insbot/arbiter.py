"""The behaviour arbiter of InsBot (thesis sec. 2.4.2, Fig. 2.10): a probabilistic state machine.

States: random-decision, moving, turning, stopped.  A robot in random-decision
draws a behaviour from its decision cell of the probability table
(``agents.insbot.table``) and enters moving, turning or stopped; it returns to
random-decision after ``decision_cycles`` reactive cycles (thesis: 500 ms = 10
cycles of 50 ms), and earlier in two cases (thesis: "terminate the currently
running behavior, earlier than usual"):

* a robot moving in the centre that reaches the periphery re-decides in the
  cycle it perceives the wall;
* a turn ends as soon as its angle is done (the arbiter integrates the rotation
  the controller commands).

Our reading for turns: a turn lasts until its angle is done, even beyond the
decision period.  At the env's wheel limit of 40 mm/s InsBot turns at most 2.67
rad/s, about 76 degrees per 500 ms, so a turn of up to 180 degrees (thesis: the
angle "drawn from a pre-specified angle range") would otherwise be cut short.

Random-decision is instantaneous: it is only ever seen before the first
decision; a robot leaves it in the same cycle.  Each decision, a robot that was
stopped stays stopped with the cell's ``p_stay``, otherwise it picks move or
turn in the ratio of their probabilities; any other robot draws from the
cell's (move, turn, stop) (the design decision described in
``agents.insbot.table``).

Turn angles: in the centre, uniform in the configured range with a random
direction; at the periphery (wall-avoidance), the angle that puts the wall
behind the robot (``escape_angle``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from agents.insbot.perception import SIDE_X, SIDE_Y, BoolArray, FloatArray, IntArray
from agents.insbot.table import CENTRE, MOVE, PERIPHERY, STOP, TURN, ProbabilityTable, cell_index
from swarmtree.errors import ConfigError

RANDOM_DECISION, MOVING, TURNING, STOPPED = 0, 1, 2, 3
"""States of the machine; a behaviour ``b`` (``MOVE``, ``TURN``, ``STOP``) leads to ``b + 1``."""
STATE_NAMES = ("random-decision", "moving", "turning", "stopped")
ANGLE_EPS = 1e-9
"""A turn within this many radians of its angle is done."""


def choose(
    probs: NDArray[np.floating],
    p_stay: NDArray[np.floating],
    was_stopped: BoolArray,
    u: NDArray[np.floating],
    v: NDArray[np.floating],
) -> IntArray:
    """The behaviour (``MOVE``, ``TURN``, ``STOP``) of ``m`` deciding robots.

    Parameters
    ----------
    probs
        ``(m, 3)`` (move, turn, stop) of each robot's cell.
    p_stay
        ``(m,)`` probability that a stopped robot stays stopped.
    was_stopped
        ``(m,)`` whether the robot was stopped.
    u, v
        ``(m,)`` uniform draws in [0, 1): ``u`` picks the behaviour (or whether a
        stopped robot stays), ``v`` picks move or turn for a stopped robot that
        leaves.

    Examples
    --------
    >>> probs = np.array([[0.2, 0.3, 0.5]] * 4)
    >>> choose(probs, np.full(4, 0.9), np.array([False, False, True, True]),
    ...        np.array([0.1, 0.4, 0.5, 0.95]), np.array([0.0, 0.0, 0.0, 0.5])).tolist()
    [0, 1, 2, 1]
    """
    move, turn = probs[:, MOVE], probs[:, TURN]
    fresh = np.where(u < move, MOVE, np.where(u < move + turn, TURN, STOP))
    either = move + turn
    resumed = np.where((v * either < move) | (either <= 0), MOVE, TURN)
    return np.where(was_stopped, np.where(u < p_stay, STOP, resumed), fresh).astype(np.int64)


def escape_angle(wall: NDArray[np.floating]) -> FloatArray:
    """Signed turn (radians, counter-clockwise positive) that puts the wall behind the robot.

    Parameters
    ----------
    wall
        ``(m, 4)`` wall readings per side (0 where no wall); the wall's direction is
        their sum along the sides' normals.  No wall at all: half a turn.

    Examples
    --------
    >>> walls = np.array([[0, 1.0, 0, 0], [0, 0, 0, 1.0], [0, 1.0, 1.0, 0], [1.0, 0, 0, 0]])
    >>> np.degrees(escape_angle(walls)).round(6).tolist()    # right, left, right-back, front
    [90.0, -90.0, 45.0, -180.0]
    """
    wx, wy = wall @ SIDE_X, wall @ SIDE_Y
    angle = np.arctan2(-wy, -wx) - np.pi / 2
    wrapped = (angle + np.pi) % (2 * np.pi) - np.pi
    return np.where((wx == 0) & (wy == 0), np.pi, wrapped)


class Arbiter:
    """The state machines of ``n`` robots.

    Parameters
    ----------
    table
        The probability table.
    n
        Number of robots.
    rng
        Source of every random draw.
    decision_cycles
        Reactive cycles per decision (thesis: 10).
    turn_range
        ``(low, high)`` turn-in-place angles in radians, drawn uniformly.
    max_turn_cycles
        A safety bound: a turn that has not reached its angle after this many cycles
        (the commanded behaviours do not rotate the robot) ends all the same.

    References
    ----------
    Thesis sec. 2.4.2, "Behavior Arbitration", and Fig. 2.10.
    """

    def __init__(
        self,
        table: ProbabilityTable,
        n: int,
        rng: np.random.Generator,
        *,
        decision_cycles: int = 10,
        turn_range: tuple[float, float] = (np.pi / 6, np.pi),
        max_turn_cycles: int = 100,
    ) -> None:
        if decision_cycles < 1 or max_turn_cycles < 1:
            raise ConfigError(
                f"decision_cycles and max_turn_cycles must be >= 1, got "
                f"{decision_cycles!r}, {max_turn_cycles!r}"
            )
        if not 0.0 <= turn_range[0] <= turn_range[1]:
            raise ConfigError(f"turn_range needs 0 <= low <= high, got {turn_range!r}")
        self.n = n
        self.rng = rng
        self.decision_cycles = decision_cycles
        self.turn_range = turn_range
        self.max_turn_cycles = max_turn_cycles
        self.probs, self.p_stay = table.flat()
        self.state: IntArray = np.zeros(n, dtype=np.int64)
        """State per robot (``RANDOM_DECISION`` .. ``STOPPED``)."""
        self.remaining: IntArray = np.zeros(n, dtype=np.int64)
        """Cycles left before the next decision (moving and stopped robots)."""
        self.target: FloatArray = np.zeros(n)
        """Signed angle (radians, counter-clockwise positive) of the current turn."""
        self.turned: FloatArray = np.zeros(n)
        """Rotation commanded since the current turn began."""
        self.cell: IntArray = np.zeros((n, 3), dtype=np.int64)
        """(position, shelter, neighbour class) of each robot's last decision."""
        self.decisions: IntArray = np.zeros(n, dtype=np.int64)
        """Decisions taken per robot since the reset."""
        self.reset()

    def reset(self) -> None:
        """Every robot back to random-decision, nothing decided."""
        self.state.fill(RANDOM_DECISION)
        self.remaining.fill(0)
        self.target.fill(0.0)
        self.turned.fill(0.0)
        self.cell.fill(0)
        self.cell[:, 0] = CENTRE
        self.decisions.fill(0)

    def due(self, periphery: BoolArray) -> BoolArray:
        """``(n,)``: the robots that decide this cycle (time up, turn done, wall reached)."""
        turning = self.state == TURNING
        done = turning & (
            (np.abs(self.turned) >= np.abs(self.target) - ANGLE_EPS)
            | (self.decision_cycles - self.remaining >= self.max_turn_cycles)
        )
        wall = (self.state == MOVING) & (self.cell[:, 0] == CENTRE) & periphery
        due: BoolArray = done | wall | (~turning & (self.remaining <= 0))
        return due

    def step(
        self,
        periphery: BoolArray,
        shelter: NDArray[np.integer],
        neighbours: NDArray[np.integer],
        escape: Callable[[IntArray], FloatArray],
    ) -> IntArray:
        """Take this cycle's decisions; returns the rows of the robots that decided.

        Parameters
        ----------
        periphery
            ``(n,)`` whether each robot is near the wall.
        shelter
            ``(n,)`` shelter type (0 none, 1 bright, 2 dark).
        neighbours
            ``(n,)`` neighbour counts (classes above 4 count as ">= 4").
        escape
            Maps the rows of robots that chose wall-avoidance to their turn angles.
        """
        rows = np.flatnonzero(self.due(periphery))
        m = rows.size
        if m == 0:
            return rows
        position = np.where(periphery[rows], PERIPHERY, CENTRE)
        nb = np.minimum(neighbours[rows], 4)
        cell = cell_index(position, shelter[rows], nb)
        draws = self.rng.random((4, m))
        behaviour = choose(
            self.probs[cell],
            self.p_stay[cell],
            self.state[rows] == STOPPED,
            draws[0],
            draws[1],
        )
        low, high = self.turn_range
        angle = (low + (high - low) * draws[2]) * np.where(draws[3] < 0.5, 1.0, -1.0)
        avoid = (behaviour == TURN) & (position == PERIPHERY)
        if np.any(avoid):
            angle[avoid] = escape(rows[avoid])
        self.state[rows] = behaviour + 1
        self.remaining[rows] = self.decision_cycles
        self.target[rows] = np.where(behaviour == TURN, angle, 0.0)
        self.turned[rows] = 0.0
        self.cell[rows, 0] = position
        self.cell[rows, 1] = shelter[rows]
        self.cell[rows, 2] = nb
        self.decisions[rows] += 1
        return rows

    def turn_left(self) -> FloatArray:
        """``(n,)`` rotation (radians, unsigned) each robot's current turn still needs."""
        left: FloatArray = np.maximum(np.abs(self.target) - np.abs(self.turned), 0.0)
        return left

    def advance(self, rotation: NDArray[np.floating]) -> None:
        """End a cycle: add the commanded ``rotation`` ``(n,)`` (radians) and count down."""
        self.turned += rotation
        self.remaining -= 1
