"""Drawing a football state as text or as an RGB frame."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from env.football import rules
from env.football.rules import State

Color = tuple[int, int, int]

V0_FIELD = (rules.X_MAX, rules.Y_MAX)
"""``(width, height)`` of v0's field."""
CELL_PX = 24
_GRASS = (34, 139, 34)
_LINE = (20, 90, 20)
_GOAL = (235, 235, 235)
_OUT = (60, 60, 60)
_LEARNER = (30, 90, 230)
_OPPONENT = (220, 40, 40)
_BALL = (250, 220, 0)
TEAM_COLORS: tuple[Color, Color] = (_LEARNER, _OPPONENT)
"""Blue's and red's colours in ``field_rgb`` (v0's learner and opponent colours)."""


def player_letters(n_learners: int, opponents: Sequence[str]) -> tuple[str, ...]:
    """One letter per player: learners ``A``, ``B``, ...; scripted by kind."""
    letters = [chr(ord("A") + i) for i in range(n_learners)]
    letters += [kind[0] for kind in opponents]  # s, o, m, i
    return tuple(letters)


def ansi(state: State, letters: Sequence[str], field: tuple[int, int] = V0_FIELD) -> str:
    """The field as text, top row first; goals as ``[ ]`` at the middle row's ends.

    ``field`` is ``(width, height)`` of a field whose goals lie just outside it
    on the middle row (``env.football.team``); the default is v0's 7 x 5.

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
    width, height = field
    goal_row = (height + 1) // 2
    where = {cell: i for i, cell in enumerate(players)}
    rows = []
    for y in range(height, 0, -1):
        line = []
        for x in range(1, width + 1):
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
        if y == goal_row:
            left = "[o" if ball == (0, goal_row) else "[ "
            right = "o]" if ball == (width + 1, goal_row) else "]"
            rows.append(f"{left}{body}{right}")
        else:
            rows.append(f"  {body}".rstrip())
    return "\n".join(rows)


def rgb(state: State, n_learners: int) -> NDArray[np.uint8]:
    """The field as an ``(7 * CELL_PX, 9 * CELL_PX, 3)`` uint8 frame."""
    colors = [_LEARNER if i < n_learners else _OPPONENT for i in range(len(state.players))]
    return field_rgb(state, colors, V0_FIELD)


def field_rgb(
    state: State, colors: Sequence[Color], field: tuple[int, int] = V0_FIELD
) -> NDArray[np.uint8]:
    """A ``(width, height)`` field as a uint8 frame, player ``i`` drawn in ``colors[i]``.

    The frame is ``((height + 2) * CELL_PX, (width + 2) * CELL_PX, 3)``, the goals
    on the middle row; ``rgb`` is v0's 7 x 5 case.
    """
    width, height = field
    goal_row = (height + 1) // 2
    h, w = (height + 2) * CELL_PX, (width + 2) * CELL_PX
    frame = np.empty((h, w, 3), dtype=np.uint8)
    frame[:] = _OUT

    def box(cell: rules.Cell, color: Color, inset: int = 0) -> None:
        x, y = cell
        top = (height + 1 - y) * CELL_PX
        left = x * CELL_PX
        frame[top + inset : top + CELL_PX - inset, left + inset : left + CELL_PX - inset] = color

    for x in range(1, width + 1):
        for y in range(1, height + 1):
            box((x, y), _LINE)
            box((x, y), _GRASS, inset=1)
    for goal in ((0, goal_row), (width + 1, goal_row)):
        box(goal, _GOAL)
    players, ball, holder = state
    for i, cell in enumerate(players):
        box(cell, colors[i], inset=3)
    box(ball, _BALL, inset=9 if holder == rules.FREE else 8)
    return frame
