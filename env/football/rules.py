"""Pure rules of grid football: cells, moves, scripted players, start placement.

Everything here is a function of its arguments: no environment object, no
PettingZoo, no hidden randomness (a ``np.random.Generator`` is passed where a
draw is needed).  The PettingZoo env, the fast single-learner game used by the
experiment runner and the exact solver of ``env.football.optimum`` all call
these same functions, so the three cannot disagree about the rules.

The decisions taken where the thesis (sec. 4.6, 5.4) is ambiguous are listed in
the docstring of ``env.football_v0``; the code below is their one statement.

Players are indexed: learners first (index 0 .. n_learners - 1), then the
scripted players in the order they were configured.  More learners only add
entries to ``State.players``: nothing here assumes there is exactly one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from functools import lru_cache
from typing import NamedTuple

import numpy as np

Cell = tuple[int, int]
"""A field cell ``(x, y)``."""

X_MIN, X_MAX = 1, 7
Y_MIN, Y_MAX = 1, 5
FIELD_CELLS: tuple[Cell, ...] = tuple(
    (x, y) for x in range(X_MIN, X_MAX + 1) for y in range(Y_MIN, Y_MAX + 1)
)

# Goals: a cell id and the cell the ball goes into.
NO_GOAL, LEFT_GOAL, RIGHT_GOAL = 0, 1, 2
GOAL_NAMES = ("", "left", "right")
GOAL_CELLS: dict[Cell, int] = {(0, 3): LEFT_GOAL, (8, 3): RIGHT_GOAL}
GOAL_CELL_OF = {LEFT_GOAL: (0, 3), RIGHT_GOAL: (8, 3)}
LEARNER_TARGET = LEFT_GOAL
INTELLIGENT_TARGET = LEFT_GOAL  # thesis sec. 5.4: "carry it to the left goal"

# Actions.  STAY is internal: static players choose it; learners cannot.
LEFT, RIGHT, UP, DOWN, PICK, PUT, STAY = 0, 1, 2, 3, 4, 5, 6
N_ACTIONS = 6
ACTION_NAMES: tuple[str, ...] = ("Left", "Right", "Up", "Down", "Pick", "Put")
_DELTAS: tuple[Cell, ...] = ((-1, 0), (1, 0), (0, 1), (0, -1))

FREE = -1
"""``State.holder`` when nobody holds the ball."""

STATIC_CELLS: tuple[Cell, ...] = ((2, 2), (2, 4))
OFFENDER_ROWS: tuple[int, ...] = (2, 4)


class State(NamedTuple):
    """Positions of all players and the ball.

    The ball's cell is always stored, also while held (then it equals the
    holder's cell).  After a score the ball lies in the goal cell, free.
    """

    players: tuple[Cell, ...]
    ball: Cell
    holder: int


Distribution = tuple[tuple[int, float], ...]
"""A scripted player's action distribution: ``(action, probability)`` pairs."""


def apply_action(state: State, player: int, action: int) -> tuple[State, int]:
    """Apply one player's action; return the new state and the goal scored.

    Examples
    --------
    >>> s = State(players=((1, 3),), ball=(1, 3), holder=0)
    >>> apply_action(s, 0, LEFT)
    (State(players=((1, 3),), ball=(0, 3), holder=-1), 1)
    >>> apply_action(s, 0, UP)[0]
    State(players=((1, 4),), ball=(1, 4), holder=0)
    >>> apply_action(s, 0, PUT)[0]
    State(players=((1, 3),), ball=(1, 3), holder=-1)
    >>> apply_action(State(((7, 1),), (7, 1), 0), 0, RIGHT)[0]   # wall: drop
    State(players=((7, 1),), ball=(7, 1), holder=-1)
    """
    players, ball, holder = state
    if action >= PICK:
        if action == PICK:
            if holder == FREE and ball == players[player]:
                return State(players, ball, player), NO_GOAL
        elif action == PUT and holder == player:
            return State(players, ball, FREE), NO_GOAL
        return state, NO_GOAL
    x, y = players[player]
    dx, dy = _DELTAS[action]
    target = (x + dx, y + dy)
    holds = holder == player
    if holds:
        goal = GOAL_CELLS.get(target, NO_GOAL)
        if goal:
            return State(players, target, FREE), goal
    if not (X_MIN <= target[0] <= X_MAX and Y_MIN <= target[1] <= Y_MAX) or target in players:
        if holds:
            return State(players, ball, FREE), NO_GOAL
        return state, NO_GOAL
    moved = players[:player] + (target,) + players[player + 1 :]  # noqa: RUF005 (faster)
    return State(moved, target if holds else ball, holder), NO_GOAL


def step_toward(src: Cell, dst: Cell) -> int:
    """The intelligent player's move from ``src`` toward ``dst``.

    It moves along the axis with the larger distance; on a tie it moves along
    y first.  Toward a goal this never steps out of the field: the last move
    is always Left or Right from the goal's row.

    Examples
    --------
    >>> step_toward((3, 3), (0, 3)) == LEFT
    True
    >>> step_toward((1, 4), (0, 3)) == DOWN   # tie: y first
    True
    >>> step_toward((2, 2), (6, 3)) == RIGHT
    True
    >>> step_toward((2, 2), (2, 2)) == STAY
    True
    """
    dx = dst[0] - src[0]
    dy = dst[1] - src[1]
    if dy and abs(dy) >= abs(dx):
        return UP if dy > 0 else DOWN
    if dx:
        return RIGHT if dx > 0 else LEFT
    return STAY


def intelligent_greedy(state: State, player: int) -> int:
    """The intelligent player's action when it does not err.

    Pick when the free ball is on its cell; toward its target goal while it
    holds the ball; otherwise a step toward the ball (toward its holder when
    another player has it).
    """
    players, ball, holder = state
    me = players[player]
    if holder == player:
        return step_toward(me, GOAL_CELL_OF[INTELLIGENT_TARGET])
    if holder == FREE and ball == me:
        return PICK
    return step_toward(me, ball)


@lru_cache(maxsize=64)
def _erring_tables(error: float) -> tuple[Distribution, ...]:
    """For each intended action g: g with 1 - error, each of the 5 others error / 5.

    Thesis sec. 5.4: "with certain probability (here 40%) it selects a *wrong*
    action", so an error never lands on the intended action.

    Examples
    --------
    >>> dict(_erring_tables(0.4)[LEFT])[LEFT], round(dict(_erring_tables(0.4)[LEFT])[PICK], 3)
    (0.6, 0.08)
    """
    tables = []
    for greedy in range(N_ACTIONS):
        probs = [error / (N_ACTIONS - 1)] * N_ACTIONS
        probs[greedy] = 1.0 - error
        tables.append(tuple((a, p) for a, p in enumerate(probs) if p > 0.0))
    return tuple(tables)


def erring_distribution(intended: int, error: float) -> Distribution:
    """The intelligent player's distribution when it intends ``intended`` (one of the six).

    Examples
    --------
    >>> erring_distribution(PICK, 0.0)
    ((4, 1.0),)
    """
    return _erring_tables(error)[intended]


_STAY: Distribution = ((STAY, 1.0),)
_OFFENDER: Distribution = ((LEFT, 0.5), (RIGHT, 0.5))
_MIDFIELDER: Distribution = ((LEFT, 0.25), (RIGHT, 0.25), (UP, 0.25), (DOWN, 0.25))


def _intelligent(state: State, player: int, error: float) -> Distribution:
    # intelligent_greedy never returns STAY: the ball is on its own cell only
    # when it is free there (then it picks) or when it holds the ball.
    return _erring_tables(error)[intelligent_greedy(state, player)]


POLICIES: dict[str, Callable[[State, int, float], Distribution]] = {
    "static": lambda state, player, error: _STAY,
    "offender": lambda state, player, error: _OFFENDER,
    "midfielder": lambda state, player, error: _MIDFIELDER,
    "intelligent": _intelligent,
}
"""Scripted player kinds: ``(state, player, error) -> action distribution``."""

SCRIPTED_KINDS = tuple(POLICIES)


def scripted_distribution(kind: str, state: State, player: int, error: float) -> Distribution:
    """The action distribution of a scripted player of ``kind`` in ``state``.

    ``error`` is the intelligent player's probability of a wrong action (one of
    the five it did not intend, uniformly); the other kinds ignore it.
    """
    policy = POLICIES.get(kind)
    if policy is None:
        raise ValueError(
            f"unknown scripted player kind {kind!r}; valid: {', '.join(SCRIPTED_KINDS)}"
        )
    return policy(state, player, error)


def sample(dist: Distribution, rng: np.random.Generator) -> int:
    """Draw an action from ``dist``; a one-entry distribution draws nothing."""
    if len(dist) == 1:
        return dist[0][0]
    u = rng.random()
    for action, p in dist:
        u -= p
        if u < 0.0:
            return action
    return dist[-1][0]  # u landed on the rounding remainder


class StepResult(NamedTuple):
    """What one game step did: the new state, the goal scored and its scorer."""

    state: State
    goal: int
    scorer: int


def play_step(
    state: State,
    learner_actions: Sequence[int],
    opponents: Sequence[str],
    error: float,
    rng: np.random.Generator,
) -> StepResult:
    """One step: the learners act in index order, then each scripted player.

    Each player sees the positions left by the ones before it.  The step ends
    at the first score (later players do not act).
    """
    for player, action in enumerate(learner_actions):
        state, goal = apply_action(state, player, action)
        if goal:
            return StepResult(state, goal, player)
    player = len(learner_actions)
    for kind in opponents:
        action = sample(POLICIES[kind](state, player, error), rng)
        state, goal = apply_action(state, player, action)
        if goal:
            return StepResult(state, goal, player)
        player += 1
    return StepResult(state, NO_GOAL, FREE)


def observe(state: State, player: int) -> tuple[int, ...]:
    """``player``'s observation: own x, y; ball x, y; holder code; others' x, y.

    Holder code: 0 free, 1 this player, 2 another player.  Other players are
    listed in index order, skipping ``player``.

    Examples
    --------
    >>> observe(State(((4, 2), (2, 2), (2, 4)), (5, 5), FREE), 0)
    (4, 2, 5, 5, 0, 2, 2, 2, 4)
    """
    players, ball, holder = state
    code = 0 if holder == FREE else (1 if holder == player else 2)
    obs = [*players[player], *ball, code]
    for index, cell in enumerate(players):
        if index != player:
            obs += cell
    return tuple(obs)


def observation_names(n_players: int) -> tuple[str, ...]:
    """Feature names of ``observe`` for a game of ``n_players`` players."""
    names = ["x", "y", "ball_x", "ball_y", "holder"]
    for k in range(1, n_players):
        names += [f"opp{k}_x", f"opp{k}_y"]
    return tuple(names)


# ---------------------------------------------------------------- start state

BALL = -2
"""Placement-slot id of the ball."""


def placement_order(n_learners: int, opponents: Sequence[str]) -> tuple[tuple[int, str, int], ...]:
    """Slots in the order they are placed: ``(player or BALL, kind, rank)``.

    Static opponents first, then offenders, then midfielders and intelligent
    players, then the learners, then the ball.  ``rank`` counts players of the
    same kind placed before (it chooses a static cell or an offender row).
    """
    first = n_learners
    slots: list[tuple[int, str, int]] = []
    for group in (("static",), ("offender",), ("midfielder", "intelligent")):
        ranks: dict[str, int] = {}
        for j, kind in enumerate(opponents):
            if kind in group:
                slots.append((first + j, kind, ranks.get(kind, 0)))
                ranks[kind] = ranks.get(kind, 0) + 1
    slots += [(i, "learner", i) for i in range(n_learners)]
    slots.append((BALL, "ball", 0))
    return tuple(slots)


def placement_cells(kind: str, rank: int, occupied: Sequence[Cell]) -> tuple[Cell, ...]:
    """Cells a slot of ``kind`` may take, each equally likely."""
    if kind == "static":
        return (STATIC_CELLS[rank],)
    if kind == "offender":
        row = OFFENDER_ROWS[rank % len(OFFENDER_ROWS)]
        return tuple((x, row) for x in range(X_MIN, X_MAX + 1) if (x, row) not in occupied)
    return tuple(cell for cell in FIELD_CELLS if cell not in occupied)


def _assemble(n_players: int, placed: dict[int, Cell]) -> State:
    return State(tuple(placed[i] for i in range(n_players)), placed[BALL], FREE)


def sample_start(n_learners: int, opponents: Sequence[str], rng: np.random.Generator) -> State:
    """Draw a start state (see ``placement_order`` for the procedure)."""
    placed: dict[int, Cell] = {}
    for slot, kind, rank in placement_order(n_learners, opponents):
        occupied = [c for s, c in placed.items() if s != BALL]
        cells = placement_cells(kind, rank, occupied)
        placed[slot] = cells[int(rng.random() * len(cells))]
    return _assemble(n_learners + len(opponents), placed)


def enumerate_starts(n_learners: int, opponents: Sequence[str]) -> Iterator[tuple[State, float]]:
    """Every start state with its probability under ``sample_start``."""
    slots = placement_order(n_learners, opponents)
    n_players = n_learners + len(opponents)
    stack: list[tuple[int, dict[int, Cell], float]] = [(0, {}, 1.0)]
    while stack:
        depth, placed, prob = stack.pop()
        if depth == len(slots):
            yield _assemble(n_players, placed), prob
            continue
        slot, kind, rank = slots[depth]
        occupied = [c for s, c in placed.items() if s != BALL]
        cells = placement_cells(kind, rank, occupied)
        for cell in reversed(cells):
            stack.append((depth + 1, {**placed, slot: cell}, prob / len(cells)))
