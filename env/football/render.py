"""Drawing a football state as text or as an RGB frame."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from env.football import rules
from env.football.rules import State

CELL_PX = 24
_GRASS = (34, 139, 34)
_LINE = (20, 90, 20)
_GOAL = (235, 235, 235)
_OUT = (60, 60, 60)
_LEARNER = (30, 90, 230)
_OPPONENT = (220, 40, 40)
_BALL = (250, 220, 0)


def player_letters(n_learners: int, opponents: Sequence[str]) -> tuple[str, ...]:
    """One letter per player: learners ``A``, ``B``, ...; scripted by kind."""
    letters = [chr(ord("A") + i) for i in range(n_learners)]
    letters += [kind[0] for kind in opponents]  # s, o, m, i
    return tuple(letters)


def ansi(state: State, letters: Sequence[str]) -> str:
    """The field as text, y = 5 on top; goals as ``[ ]`` at the row ends.

    A player is its letter, followed by ``*`` when it holds the ball and by
    ``o`` when the free ball lies on its cell; ``o`` alone is a free ball.

    Examples
    --------
    >>> print(ansi(State(((3, 3), (2, 2), (2, 4)), (3, 3), 0), "Ass"))
      . . . . . . .
      . s . . . . .
    [ . . A*. . . . ]
      . s . . . . .
      . . . . . . .
    """
    players, ball, holder = state
    where = {cell: i for i, cell in enumerate(players)}
    rows = []
    for y in range(rules.Y_MAX, rules.Y_MIN - 1, -1):
        line = []
        for x in range(rules.X_MIN, rules.X_MAX + 1):
            cell = (x, y)
            if cell in where:
                i = where[cell]
                mark = (
                    "*" if holder == i else ("o" if holder == rules.FREE and ball == cell else " ")
                )
                line.append(letters[i] + mark)
            elif holder == rules.FREE and ball == cell:
                line.append("o ")
            else:
                line.append(". ")
        body = "".join(line)
        if y == 3:
            left = "[o" if ball == (0, 3) else "[ "
            right = "o]" if ball == (8, 3) else "]"
            rows.append(f"{left}{body}{right}")
        else:
            rows.append(f"  {body}".rstrip())
    return "\n".join(rows)


def rgb(state: State, n_learners: int) -> NDArray[np.uint8]:
    """The field as an ``(7 * CELL_PX, 9 * CELL_PX, 3)`` uint8 frame."""
    h, w = (rules.Y_MAX + 2) * CELL_PX, (rules.X_MAX + 2) * CELL_PX
    frame = np.empty((h, w, 3), dtype=np.uint8)
    frame[:] = _OUT

    def box(cell: rules.Cell, color: tuple[int, int, int], inset: int = 0) -> None:
        x, y = cell
        top = (rules.Y_MAX + 1 - y) * CELL_PX
        left = x * CELL_PX
        frame[top + inset : top + CELL_PX - inset, left + inset : left + CELL_PX - inset] = color

    for cell in rules.FIELD_CELLS:
        box(cell, _LINE)
        box(cell, _GRASS, inset=1)
    for goal in rules.GOAL_CELLS:
        box(goal, _GOAL)
    players, ball, holder = state
    for i, cell in enumerate(players):
        box(cell, _LEARNER if i < n_learners else _OPPONENT, inset=3)
    box(ball, _BALL, inset=9 if holder == rules.FREE else 8)
    return frame
