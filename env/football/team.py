"""Pure rules of team grid football (``football_v1``): layout, moves, passes, rewards, start.

Everything here is a function of its arguments, as in ``env.football.rules``:
no environment object, no PettingZoo, no hidden randomness (a
``np.random.Generator`` is passed where a draw is needed).  The rules are v0's
(``rules.apply_action``, ``rules.step_toward``, the scripted kinds of
``rules.POLICIES``) stated over a field of any size, plus what a team game
adds: the Pass action, a resolution order drawn each step, team-aware
scripted players and team-shared rewards.  The decisions behind them are
listed in the docstring of ``env.football_v1``; the code below is their one
statement.

Players are indexed by slot: ``blue_0 .. blue_{n-1}``, then ``red_0 ..``.  A
game of one blue learner against scripted reds thus has v0's indices (the
learner 0, the scripted players from 1 in their order), and its ``State`` is
v0's ``State`` (``rules.State``, reused here).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from functools import lru_cache
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from env.football import rules
from env.football.game import REWARD_PRESETS, RewardPreset
from env.football.rules import (
    DOWN,
    FREE,
    LEFT,
    LEFT_GOAL,
    NO_GOAL,
    PICK,
    PUT,
    RIGHT,
    RIGHT_GOAL,
    UP,
    Cell,
    Distribution,
    State,
)
from swarmtree.errors import ConfigError

BLUE, RED = 0, 1
TEAM_NAMES = ("blue", "red")
TEAM_TARGETS = (LEFT_GOAL, RIGHT_GOAL)
"""Each team's target goal: blue attacks the left goal, red the right one."""

PASS = 6
STAY = 7
"""Internal: what static players choose (v0's ``rules.STAY`` is 6, which is Pass here)."""
N_ACTIONS = 7
ACTION_NAMES: tuple[str, ...] = (*rules.ACTION_NAMES, "Pass")
_DELTAS: tuple[Cell, ...] = ((-1, 0), (1, 0), (0, 1), (0, -1))  # LEFT, RIGHT, UP, DOWN

MAX_TEAM_SIZE = 4
MIN_FIELD = (rules.X_MAX, rules.Y_MAX)
"""The smallest field, v0's 7 x 5: the start placement needs its room (see ``placement_cells``)."""
ORDERS = ("random", "fixed")
SCRIPTED_KINDS = (*rules.SCRIPTED_KINDS, "intelligent_v0")
"""v0's kinds (``intelligent`` made team-aware) and ``intelligent_v0``, v0's own
intelligent opponent (it carries the ball to the left goal whatever its team)."""

HOLDER_FREE, HOLDER_SELF, HOLDER_MATE, HOLDER_OPPONENT = 0, 1, 2, 3
"""Holder codes of an observation."""


def slot_names(team_size: tuple[int, int]) -> tuple[str, ...]:
    """Slot names in index order.

    Examples
    --------
    >>> slot_names((2, 1))
    ('blue_0', 'blue_1', 'red_0')
    """
    n_blue, n_red = team_size
    return tuple(f"blue_{i}" for i in range(n_blue)) + tuple(f"red_{i}" for i in range(n_red))


@dataclass(frozen=True)
class Layout:
    """Everything the rules need to know about a game besides its state."""

    width: int
    height: int
    goal_row: int
    goals: Mapping[Cell, int]
    """Goal cell -> goal id (``LEFT_GOAL``, ``RIGHT_GOAL``)."""
    goal_cells: tuple[Cell, Cell, Cell]
    """Goal id -> cell (index 0 unused)."""
    cells: tuple[Cell, ...]
    """The field's cells, x-major (v0's ``rules.FIELD_CELLS`` order)."""
    names: tuple[str, ...]
    teams: tuple[int, ...]
    kinds: tuple[str | None, ...]
    """Scripted kind of each player, None for a learning one."""
    learners: tuple[int, ...]
    scripted: tuple[int, ...]
    mates: tuple[tuple[int, ...], ...]
    """Each player's teammates in index order."""
    opponents: tuple[tuple[int, ...], ...]
    """Each player's opponents (all slots of the other team) in index order."""
    targets: tuple[Cell, ...]
    """The goal cell each player carries the ball to when scripted as intelligent."""

    @property
    def n_players(self) -> int:
        """Players on the field, scripted included."""
        return len(self.names)


def make_layout(
    team_size: tuple[int, int], kinds: Sequence[str | None], field: tuple[int, int]
) -> Layout:
    """The layout of a game; ``kinds`` gives each slot's scripted kind or None.

    Arguments are assumed valid (``TeamConfig`` checks them).
    """
    width, height = field
    goal_row = (height + 1) // 2
    left, right = (0, goal_row), (width + 1, goal_row)
    n_blue, n_red = team_size
    teams = (BLUE,) * n_blue + (RED,) * n_red
    players = range(n_blue + n_red)
    kinds = tuple(kinds)
    return Layout(
        width=width,
        height=height,
        goal_row=goal_row,
        goals=MappingProxyType({left: LEFT_GOAL, right: RIGHT_GOAL}),
        goal_cells=((-1, -1), left, right),
        cells=tuple((x, y) for x in range(1, width + 1) for y in range(1, height + 1)),
        names=slot_names(team_size),
        teams=teams,
        kinds=kinds,
        learners=tuple(p for p in players if kinds[p] is None),
        scripted=tuple(p for p in players if kinds[p] is not None),
        mates=tuple(tuple(q for q in players if q != p and teams[q] == teams[p]) for p in players),
        opponents=tuple(tuple(q for q in players if teams[q] != teams[p]) for p in players),
        targets=tuple(
            left if kinds[p] == "intelligent_v0" else (left, right)[teams[p]] for p in players
        ),
    )


@dataclass(frozen=True)
class TeamConfig:
    """Configuration of one team football game (the arguments of ``football_v1``)."""

    team_size: tuple[int, int] = (2, 2)
    """``(n_blue, n_red)``, 1 to 4 players each."""
    scripted: Mapping[str, str] | None = None
    """Slot name -> scripted kind (``SCRIPTED_KINDS``); the other slots learn."""
    field: tuple[int, int] = MIN_FIELD
    """``(width, height)``: width at least 7, odd height at least 5."""
    reward_preset: str = "ch4"
    """Key of ``env.football.game.REWARD_PRESETS``."""
    max_cycles: int = 1000
    """Steps after which the episode is truncated."""
    intelligent_error: float = 0.4
    """Probability that an intelligent player takes a wrong action (uniform over the
    five of v0's six actions other than its intended one)."""
    order: str = "random"
    """``"random"``: a resolution order drawn each step; ``"fixed"``: learners by index,
    then scripted players by index."""
    layout: Layout = dataclass_field(init=False, repr=False, compare=False)
    """Derived from the fields above."""

    def __post_init__(self) -> None:
        team_size = self.team_size
        if (
            not isinstance(team_size, tuple | list)
            or len(team_size) != 2
            or not all(
                isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_TEAM_SIZE
                for n in team_size
            )
        ):
            raise ConfigError(
                f"team_size must be (n_blue, n_red) with 1 to {MAX_TEAM_SIZE} players each, "
                f"got {team_size!r}"
            )
        object.__setattr__(self, "team_size", tuple(team_size))
        size = self.field
        if (
            not isinstance(size, tuple | list)
            or len(size) != 2
            or not all(isinstance(n, int) and not isinstance(n, bool) for n in size)
            or size[0] < MIN_FIELD[0]
            or size[1] < MIN_FIELD[1]
            or size[1] % 2 == 0
        ):
            raise ConfigError(
                f"field must be (width, height) with width >= {MIN_FIELD[0]} and an odd "
                f"height >= {MIN_FIELD[1]}, got {size!r}"
            )
        object.__setattr__(self, "field", tuple(size))
        names = slot_names(self.team_size)
        if self.scripted is not None and not isinstance(self.scripted, Mapping):
            raise ConfigError(
                f"scripted must map slot names to kinds (e.g. {{'red_0': 'intelligent'}}) or be "
                f"None, got {self.scripted!r}"
            )
        scripted = dict(self.scripted or {})
        for slot, kind in scripted.items():
            if slot not in names:
                raise ConfigError(f"unknown slot {slot!r} in scripted; valid: {', '.join(names)}")
            if kind not in SCRIPTED_KINDS:
                raise ConfigError(
                    f"unknown scripted kind {kind!r} for {slot}; valid: {', '.join(SCRIPTED_KINDS)}"
                )
        if len(scripted) == len(names):
            raise ConfigError(
                f"every slot is scripted; at least one of {', '.join(names)} must be learning"
            )
        for team in TEAM_NAMES:
            n_static = sum(
                1 for s, k in scripted.items() if k == "static" and s.startswith(team + "_")
            )
            if n_static > 2:
                raise ConfigError(
                    f"at most 2 static players per team fit their fixed cells; {team} has "
                    f"{n_static}"
                )
        object.__setattr__(self, "scripted", MappingProxyType(scripted))
        if self.reward_preset not in REWARD_PRESETS:
            raise ConfigError(
                f"unknown reward_preset {self.reward_preset!r}; valid: {', '.join(REWARD_PRESETS)}"
            )
        if (
            not isinstance(self.max_cycles, int)
            or isinstance(self.max_cycles, bool)
            or self.max_cycles < 1
        ):
            raise ConfigError(f"max_cycles must be a positive integer, got {self.max_cycles!r}")
        if not (
            isinstance(self.intelligent_error, int | float) and 0.0 <= self.intelligent_error <= 1.0
        ):
            raise ConfigError(
                f"intelligent_error must lie in [0, 1], got {self.intelligent_error!r}"
            )
        if self.order not in ORDERS:
            raise ConfigError(f"unknown order {self.order!r}; valid: {', '.join(ORDERS)}")
        kinds = [scripted.get(name) for name in names]
        object.__setattr__(self, "layout", make_layout(self.team_size, kinds, self.field))

    @property
    def rewards(self) -> RewardPreset:
        """The reward preset."""
        return REWARD_PRESETS[self.reward_preset]


# ---------------------------------------------------------------- actions


def pass_receiver(players: Sequence[Cell], player: int, layout: Layout) -> int:
    """The teammate ``player`` passes to, or ``FREE`` (-1) when the pass does nothing.

    The receiver is the nearest teammate on the passer's row or column (Manhattan
    distance; ties go to the lower index).  A pass to it needs a clear line:
    any other player strictly between them stops it (then nothing happens, even
    if another teammate would be free).

    Examples
    --------
    >>> lay = make_layout((3, 1), [None, None, None, None], (7, 5))
    >>> pass_receiver(((2, 3), (5, 3), (2, 1), (4, 4)), 0, lay)   # (2, 1) is nearer
    2
    >>> pass_receiver(((2, 3), (5, 3), (6, 1), (4, 3)), 0, lay)   # red_0 stands between
    -1
    """
    x, y = players[player]
    best, best_d = FREE, 1 << 30
    for mate in layout.mates[player]:  # index order: a strict < keeps the lower index
        mx, my = players[mate]
        if mx == x:
            d = abs(my - y)
        elif my == y:
            d = abs(mx - x)
        else:
            continue
        if d < best_d:
            best, best_d = mate, d
    if best == FREE:
        return FREE
    bx, by = players[best]
    lo_x, hi_x = min(x, bx), max(x, bx)
    lo_y, hi_y = min(y, by), max(y, by)
    for px, py in players:  # the two ends are not strictly between
        if lo_x <= px <= hi_x and lo_y <= py <= hi_y and (px, py) not in ((x, y), (bx, by)):
            return FREE
    return best


def apply_action(state: State, player: int, action: int, layout: Layout) -> tuple[State, int]:
    """Apply one player's action; return the new state and the goal scored.

    Moves, Pick and Put are v0's (``rules.apply_action``) on a field of any
    size.  Pass (a holder only) hands the ball to ``pass_receiver``'s teammate,
    which then holds it on its cell; otherwise it does nothing, as does
    ``STAY``.

    Examples
    --------
    >>> lay = make_layout((2, 1), [None, None, "static"], (7, 5))
    >>> s = State(((2, 3), (5, 3), (6, 1)), (2, 3), 0)
    >>> apply_action(s, 0, PASS, lay)
    (State(players=((2, 3), (5, 3), (6, 1)), ball=(5, 3), holder=1), 0)
    >>> apply_action(s, 0, LEFT, lay)[0].holder   # the goal is at (0, 3): a plain move
    0
    """
    players, ball, holder = state
    if action >= PICK:
        if action == PICK:
            if holder == FREE and ball == players[player]:
                return State(players, ball, player), NO_GOAL
        elif action == PUT:
            if holder == player:
                return State(players, ball, FREE), NO_GOAL
        elif action == PASS and holder == player:
            receiver = pass_receiver(players, player, layout)
            if receiver != FREE:
                return State(players, players[receiver], receiver), NO_GOAL
        return state, NO_GOAL
    x, y = players[player]
    dx, dy = _DELTAS[action]
    target = (x + dx, y + dy)
    holds = holder == player
    if holds:
        goal = layout.goals.get(target, NO_GOAL)
        if goal:
            return State(players, target, FREE), goal
    if (
        not (1 <= target[0] <= layout.width and 1 <= target[1] <= layout.height)
        or target in players
    ):
        if holds:
            return State(players, ball, FREE), NO_GOAL
        return state, NO_GOAL
    moved = players[:player] + (target,) + players[player + 1 :]  # noqa: RUF005 (faster)
    return State(moved, target if holds else ball, holder), NO_GOAL


# ---------------------------------------------------------------- scripted players


def intelligent_greedy(state: State, player: int, target: Cell) -> int:
    """The intelligent player's action when it does not err.

    Pick when the free ball is on its cell; toward ``target`` (a goal cell)
    while it holds the ball; otherwise a step toward the ball (toward its
    holder, teammate or opponent, when someone has it).  Steps are
    ``rules.step_toward``'s.  It never returns ``rules.STAY``: the ball is on
    its own cell only when free there or held by it.

    Examples
    --------
    >>> s = State(((6, 1), (4, 3)), (4, 3), 1)
    >>> intelligent_greedy(s, 1, (8, 3)) == RIGHT, intelligent_greedy(s, 1, (0, 3)) == LEFT
    (True, True)
    """
    players, ball, holder = state
    me = players[player]
    if holder == player:
        return rules.step_toward(me, target)
    if holder == FREE and ball == me:
        return PICK
    return rules.step_toward(me, ball)


_STAY: Distribution = ((STAY, 1.0),)


def scripted_distribution(
    kind: str, state: State, player: int, layout: Layout, error: float
) -> Distribution:
    """The action distribution of a scripted player of ``kind`` in ``state``.

    Static stays; offender and midfielder are v0's (``rules.POLICIES``); the
    intelligent kinds take ``intelligent_greedy`` toward ``layout.targets`` with
    probability ``1 - error``, else one of the five other of v0's six actions
    (``rules.erring_distribution``).  No kind ever passes.
    """
    if kind == "static":
        return _STAY
    if kind in ("intelligent", "intelligent_v0"):
        intended = intelligent_greedy(state, player, layout.targets[player])
        return rules.erring_distribution(intended, error)
    policy = rules.POLICIES.get(kind)
    if policy is None:
        raise ValueError(
            f"unknown scripted player kind {kind!r}; valid: {', '.join(SCRIPTED_KINDS)}"
        )
    return policy(state, player, error)


# ---------------------------------------------------------------- a step


@lru_cache(maxsize=16)
def _orders(n_players: int) -> tuple[tuple[int, ...], ...]:
    # Every order, so that one uniform draw picks one (at most 8! = 40,320 of them).
    return tuple(itertools.permutations(range(n_players)))


def draw_order(n_players: int, rng: np.random.Generator) -> tuple[int, ...]:
    """A resolution order of ``n_players``, uniform over all orders, from one draw.

    Examples
    --------
    >>> sorted(draw_order(4, np.random.default_rng(0)))
    [0, 1, 2, 3]
    """
    orders = _orders(n_players)
    return orders[int(rng.random() * len(orders))]


def fixed_order(layout: Layout) -> tuple[int, ...]:
    """``order="fixed"``: learning players by index (blue first), then scripted by index."""
    return layout.learners + layout.scripted


class StepResult(NamedTuple):
    """What one step did: the new state, the goal scored, its scorer and the passes made."""

    state: State
    goal: int
    scorer: int
    passes: tuple[tuple[int, int], ...]


def play_step(
    state: State,
    actions: Sequence[int],
    layout: Layout,
    error: float,
    rng: np.random.Generator,
    order: Sequence[int] | None = None,
) -> StepResult:
    """One step: every player acts in turn, in ``order`` or one drawn from ``rng``.

    ``actions`` holds one action per player index; scripted players' entries
    are ignored: each draws its action from ``rng`` when its turn comes,
    seeing the positions left by the players before it.  The step ends at the
    first score (later players do not act).
    """
    if order is None:
        order = draw_order(layout.n_players, rng)
    kinds = layout.kinds
    passes: list[tuple[int, int]] = []
    for player in order:
        kind = kinds[player]
        if kind is None:
            action = actions[player]
        else:
            action = rules.sample(scripted_distribution(kind, state, player, layout, error), rng)
        before = state.holder
        state, goal = apply_action(state, player, action, layout)
        if goal:
            return StepResult(state, goal, player, tuple(passes))
        if action == PASS and before == player and state.holder != player:
            passes.append((player, state.holder))
    return StepResult(state, NO_GOAL, FREE, tuple(passes))


# ---------------------------------------------------------------- rewards


def goal_team(layout: Layout, goal: int, scorer: int) -> int:
    """The team a goal counts for: the scorer's if it is the team's target, else the other.

    An ``intelligent_v0`` player's goals count for its own team in either goal
    (v0: every score by an opponent is the opponent's).

    Examples
    --------
    >>> lay = make_layout((1, 1), [None, None], (7, 5))
    >>> goal_team(lay, LEFT_GOAL, 0), goal_team(lay, RIGHT_GOAL, 0), goal_team(lay, LEFT_GOAL, 1)
    (0, 1, 0)
    """
    team = layout.teams[scorer]
    if goal == TEAM_TARGETS[team] or layout.kinds[scorer] == "intelligent_v0":
        return team
    return 1 - team


def team_rewards(layout: Layout, preset: RewardPreset, goal: int, scorer: int) -> tuple[float, ...]:
    """Every player's reward for a step that scored ``goal`` (``NO_GOAL``: none).

    The team the goal counts for gets ``preset.correct`` (+1) each.  The other
    team gets ``preset.wrong`` (ch4 -1, ch5 -0.1) when one of its own players
    put the ball in (an own goal: its wrong score), and ``preset.opponent``
    (ch4 the step penalty -0.01, ch5 -0.1) when a player of the scoring team
    did, learning or scripted alike.  A step without a goal costs everyone
    ``preset.step``.

    Examples
    --------
    >>> lay = make_layout((1, 1), [None, "intelligent"], (7, 5))
    >>> ch4 = REWARD_PRESETS["ch4"]
    >>> team_rewards(lay, ch4, LEFT_GOAL, 0), team_rewards(lay, ch4, RIGHT_GOAL, 1)
    ((1.0, -0.01), (-0.01, 1.0))
    >>> team_rewards(make_layout((1, 1), [None, None], (7, 5)), ch4, RIGHT_GOAL, 1)
    (-0.01, 1.0)

    References
    ----------
    Thesis sec. 4.6: "+1 reward for correct scores, -1 punishment for wrong
    scores, and -0.01 otherwise"; sec. 5.4: "-0.1 punishment for wrong scores
    or scores by the opponent".
    """
    teams = layout.teams
    if not goal:
        return (preset.step,) * len(teams)
    counted = goal_team(layout, goal, scorer)
    # Thesis sec. 5.4 names "wrong scores" and "scores by the opponent" as two
    # events, so a wrong score is a team's own; sec. 4.6 gives a wrong score -1
    # and everything else -0.01.  A goal by the other team is therefore
    # preset.opponent whoever scored it: whether the scorer learns is not in the
    # thesis's rule, and making it matter (as v1 first did: -0.01 for a scripted
    # scorer, -1 for a learning one) gave the same goal two prices.  This is
    # also v0's rule (env.football.game.learner_reward), so the v0 special case
    # keeps v0's rewards.
    own_goal = teams[scorer] != counted
    conceded = preset.wrong if own_goal else preset.opponent
    return tuple(preset.correct if team == counted else conceded for team in teams)


# ---------------------------------------------------------------- observations


def observe(state: State, player: int, layout: Layout) -> tuple[int, ...]:
    """``player``'s observation: own x, y; ball x, y; holder code; teammates', opponents' x, y.

    Holder code: 0 free, 1 this player, 2 a teammate, 3 an opponent.
    Teammates, then opponents, each in index order (scripted ones included).

    Examples
    --------
    >>> lay = make_layout((2, 1), [None, None, None], (7, 5))
    >>> observe(State(((4, 2), (2, 2), (6, 4)), (6, 4), 2), 1, lay)
    (2, 2, 6, 4, 3, 4, 2, 6, 4)
    """
    players, ball, holder = state
    if holder == FREE:
        code = HOLDER_FREE
    elif holder == player:
        code = HOLDER_SELF
    elif layout.teams[holder] == layout.teams[player]:
        code = HOLDER_MATE
    else:
        code = HOLDER_OPPONENT
    obs = [*players[player], *ball, code]
    for other in layout.mates[player]:
        obs += players[other]
    for other in layout.opponents[player]:
        obs += players[other]
    return tuple(obs)


def observation_names(layout: Layout, player: int) -> tuple[str, ...]:
    """Feature names of ``observe`` for ``player``: ``mateK_*`` then ``oppK_*``, K from 1.

    Examples
    --------
    >>> observation_names(make_layout((2, 1), [None, None, None], (7, 5)), 0)
    ('x', 'y', 'ball_x', 'ball_y', 'holder', 'mate1_x', 'mate1_y', 'opp1_x', 'opp1_y')
    """
    names = ["x", "y", "ball_x", "ball_y", "holder"]
    for k in range(1, len(layout.mates[player]) + 1):
        names += [f"mate{k}_x", f"mate{k}_y"]
    for k in range(1, len(layout.opponents[player]) + 1):
        names += [f"opp{k}_x", f"opp{k}_y"]
    return tuple(names)


def observation_bounds(layout: Layout, player: int) -> tuple[list[int], list[int]]:
    """Lowest and highest value of each feature of ``observe`` (ball x: the goal cells too)."""
    w, h = layout.width, layout.height
    others = len(layout.mates[player]) + len(layout.opponents[player])
    low = [1, 1, 0, 1, HOLDER_FREE] + [1, 1] * others
    high = [w, h, w + 1, h, HOLDER_OPPONENT] + [w, h] * others
    return low, high


# ---------------------------------------------------------------- start state

BALL = rules.BALL
"""Placement-slot id of the ball."""

_GROUPS = (("static",), ("offender",), ("midfielder", "intelligent", "intelligent_v0"))


def placement_order(layout: Layout) -> tuple[tuple[int, str, int], ...]:
    """Slots in the order they are placed: ``(player or BALL, kind, rank)``.

    v0's procedure (``rules.placement_order``) over both teams: static players
    first, then offenders, then midfielders and intelligent players (each
    group in index order), then the learning players in index order, then the
    ball.  ``rank`` counts the team's players of the same kind placed before.
    """
    slots: list[tuple[int, str, int]] = []
    for group in _GROUPS:
        ranks: dict[tuple[int, str], int] = {}
        for player, kind in enumerate(layout.kinds):
            if kind is not None and kind in group:
                key = (layout.teams[player], kind)
                slots.append((player, kind, ranks.get(key, 0)))
                ranks[key] = ranks.get(key, 0) + 1
    slots += [(p, "learner", p) for p in layout.learners]
    slots.append((BALL, "ball", 0))
    return tuple(slots)


def placement_cells(
    layout: Layout, player: int, kind: str, rank: int, occupied: Sequence[Cell]
) -> tuple[Cell, ...]:
    """Cells a slot may take, each equally likely.

    A static player stands in front of the goal its team defends, one column
    in (red x = 2, blue x = width - 1), on the row below (rank 0) or above
    (rank 1) the goal row: v0's (2, 2) and (2, 4).  Offenders go to a free cell
    of those rows (ranks 0, 2 below, 1, 3 above; v0's rows 2 and 4).  Anyone
    else, and the ball, to any cell no player occupies.  On a field of at
    least 7 x 5 these sets are never empty.
    """
    below, above = layout.goal_row - 1, layout.goal_row + 1
    if kind == "static":
        x = 2 if layout.teams[player] == RED else layout.width - 1
        return ((x, (below, above)[rank]),)
    if kind == "offender":
        row = (below, above)[rank % 2]
        return tuple((x, row) for x in range(1, layout.width + 1) if (x, row) not in occupied)
    return tuple(cell for cell in layout.cells if cell not in occupied)


def sample_start(layout: Layout, rng: np.random.Generator) -> State:
    """Draw a start state (``placement_order``; one ``rng.random()`` per slot, as v0)."""
    placed: dict[int, Cell] = {}
    for slot, kind, rank in placement_order(layout):
        occupied = [c for s, c in placed.items() if s != BALL]
        cells = placement_cells(layout, slot, kind, rank, occupied)
        placed[slot] = cells[int(rng.random() * len(cells))]
    return State(tuple(placed[p] for p in range(layout.n_players)), placed[BALL], FREE)


__all__ = [
    "ACTION_NAMES",
    "BLUE",
    "DOWN",
    "LEFT",
    "N_ACTIONS",
    "PASS",
    "PICK",
    "PUT",
    "RED",
    "RIGHT",
    "SCRIPTED_KINDS",
    "STAY",
    "TEAM_NAMES",
    "UP",
    "Layout",
    "StepResult",
    "TeamConfig",
    "apply_action",
    "draw_order",
    "fixed_order",
    "goal_team",
    "make_layout",
    "observation_bounds",
    "observation_names",
    "observe",
    "pass_receiver",
    "play_step",
    "sample_start",
    "scripted_distribution",
    "team_rewards",
]
