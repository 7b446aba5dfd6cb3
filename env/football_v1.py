"""Team grid football: two teams of 1 to 4 players, any of them learning or scripted.

## Description
Blue and red play on v0's field (``env.football_v0``), or a larger one, with
v0's rules plus a Pass action.  Blue attacks the left goal, red the right
goal.  Any slot may be scripted (v0's kinds) instead of learning; the
learning slots are the PettingZoo agents, the scripted players live inside
the env.  The rules are those of ``env.football.team`` (a pure module); this
class only wraps them.  Where the specification is silent, these are the
decisions:

* Slots: ``blue_0 .. blue_{n-1}``, ``red_0 .. red_{m-1}``, indexed in that
  order.  ``possible_agents`` lists the learning slots only; scripted slots
  keep their names in ``infos`` (``scorer``, ``passes``).
* Field: ``field=(width, height)``, cells (x, y) with x in 1..width and y in
  1..height.  The goals are the cells (0, g) (left) and (width + 1, g)
  (right), g = (height + 1) // 2 the middle row; v0's 7 x 5 (goals (0, 3) and
  (8, 3)) is the default and the smallest field allowed (the start placement
  needs its room).
* A step: the actions of all agents are taken at once, then resolved one
  player at a time, each seeing the positions left by the players before it.
  ``order="random"`` (default) draws the order, scripted players included,
  uniformly from all orders each step, with one draw of the env's generator
  before anything else of the step; ``order="fixed"`` takes the learning
  players by index (blue first), then the scripted ones by index, as v0
  does, and draws nothing for the order.  A scripted player draws its action
  (v0's sampling) when its turn comes.  The step ends at the first score:
  later players do not act.
* Move, Pick, Put: v0's rules.  A holder whose target is a goal cell scores
  there (the ball goes into the goal, free; the player stays).  Otherwise a
  target outside the field or occupied by another player cancels the move,
  and a holder drops the ball on its own cell.  A free ball never blocks.
* Pass (holder only): the receiver is the nearest teammate on the holder's
  row or column (Manhattan distance; ties go to the lower index).  If any
  player (of either team) stands strictly between them, the pass does
  nothing, even when another teammate further away would have a clear line.
  Otherwise the receiver holds the ball on its cell from then on (and may
  act with it later in the same step).  Pass without the ball, or with no
  teammate on the row or column, does nothing.  A pass never scores.
* Scripted players: static never moves; offender picks Left or Right
  uniformly; midfielder Left, Right, Up or Down uniformly (v0's kinds, none
  of which picks or puts, though they keep and carry a ball passed to them).
  ``intelligent`` is team-aware: with probability ``intelligent_error`` it
  takes one of the five of v0's six actions other than its intended one,
  uniformly; otherwise its intended action: Pick when the free ball is on its
  cell, a step toward its own team's target goal while it holds the ball,
  else a step toward the ball (toward its holder, teammate or opponent).  A
  step moves along the axis with the larger distance, along y on a tie.  No
  scripted player ever passes.
* ``intelligent_v0``: v0's intelligent opponent exactly (thesis sec. 5.4):
  the same, but it carries the ball to the *left* goal whatever its team,
  and every goal it scores counts for its own team (see Rewards).  v0's
  intelligent player attacks the learner's own goal, which a team-aware red
  cannot do; this kind keeps v0's intelligent task a special case of v1.

## Action Space
``Discrete(7)``: 0 Left (x-1), 1 Right (x+1), 2 Up (y+1), 3 Down (y-1),
4 Pick, 5 Put, 6 Pass (``action_names``).  ``step`` needs an action for
every live agent: a missing one raises ``ValueError`` naming the agents
without one (the caller supplies any default), an action outside 0..6 too.

## Observation Space
``Box`` of int64 with integer bounds, the same object on every call, features
named by ``feature_names(agent)``: ``x, y`` (1..width, 1..height) of the
player; ``ball_x, ball_y`` (0..width + 1, 1..height: after a score the ball
lies in the goal cell); ``holder`` (0 free, 1 the player, 2 a teammate, 3 an
opponent); then ``mateK_x, mateK_y`` for each teammate and ``oppK_x, oppK_y``
for each player of the other team, K from 1, each in index order, scripted
players included.  Every agent's observation has the same length.

## Starting State
v0's placement (``env.football.rules.sample_start``) over both teams, one
draw of the env's generator per slot: first the static players, each in
front of the goal its team defends, one column in (red x = 2, blue
x = width - 1), the team's first on the row below the goal row, its second
on the row above (v0's (2, 2) and (2, 4)); then the offenders, each on a
uniform free cell of those rows (a team's ranks 0 and 2 below, 1 and 3
above: v0's rows 2 and 4); then midfielders and intelligent players, each
uniform on a free cell (every group in index order); then the learning
players in index order, each uniform on a free cell; then the ball, free,
uniform on a cell no player occupies.  Free cells are listed x-major, as in
v0, so one blue learner against two scripted reds of kind static, offender
or midfielder (or one ``intelligent_v0`` red) starts exactly as v0 does from
the same seed.

## Rewards
Per player, shared by its team.  A goal counts for the scorer's team if it
is that team's target goal, for the other team if not (an own goal); a goal
of an ``intelligent_v0`` player counts for its own team in either goal.
Every player of the team it counts for gets +1.  Every player of the other
team gets the thesis's punishment for a wrong score, -1 (``reward_preset=
"ch4"``) or -0.1 (``"ch5"``), if the goal was its own team's (an own goal),
and the reward for a score by the opponent if the scoring team put it in,
whether the scorer learns or is scripted: the step penalty -0.01 in ch4
(thesis sec. 4.6 gives -1 to wrong scores and -0.01 to everything else; its
passive opponents never score), -0.1 in ch5 (sec. 5.4).  On every other
step each player gets the step penalty (ch4 -0.01, ch5 -0.0001).  These are
v0's ``RewardPreset`` values (correct, wrong, opponent, step); with one blue
learner against scripted reds they give exactly v0's rewards.  Under ch4 a
conceded goal thus costs little: ch4 rewards attack, not defence, as in the
thesis; ch5 prices a conceded goal like a wrong score.

## Episode End
Termination for all agents when anyone scores; truncation after
``max_cycles`` steps (terminations and truncations are Python bools).  Then
``agents`` becomes ``[]``.  ``infos[agent]``: ``goal`` ("left", "right" or
None), ``scorer`` (the slot name or None), ``team`` (the team the goal counts
for, "blue", "red" or None), ``passes`` (``(from, to)`` slot names of the
passes made this step, in order) and ``cycles`` (steps so far).

## Arguments
``team_size``: ``(n_blue, n_red)``, 1 to 4 each, default ``(2, 2)``.
``scripted``: slot name -> kind (``static``, ``offender``, ``midfielder``,
``intelligent``, ``intelligent_v0``), at most 2 static per team, at least one
slot learning; default None (all learn).  ``field``: ``(width, height)``,
width >= 7, odd height >= 5, default ``(7, 5)``.  ``reward_preset``:
``"ch4"`` (default) or ``"ch5"``.  ``max_cycles``: default 1000.
``intelligent_error``: default 0.4.  ``order``: ``"random"`` (default) or
``"fixed"``.  ``render_mode``: ``"human"`` (prints text), ``"ansi"``
(returns text: blue upper case, red lower case; learners A, B, C, D by slot
index, scripted players by kind: s, o, m, i), ``"rgb_array"``
(blue and red in two colours).  A bad argument raises
``swarmtree.errors.ConfigError`` naming what is valid.

## v0 as a special case
One blue learner, ``order="fixed"``, against two scripted reds of kind
static, offender or midfielder, or one ``intelligent_v0`` red, on the 7 x 5
field, is v0's game step for step from the same seed: the same states,
draws, rewards and ends, and the same observations except the holder code,
which is 3 (an opponent) where v0 says 2 (another player).  Feature names,
ANSI text and RGB frames are v0's too (tests/env/test_football_v1.py).

## Version History
* v1: initial version.  Against v0: teams of learning and scripted players,
  the Pass action, a resolution order drawn each step, team-shared rewards,
  larger fields, the ``intelligent`` kind made team-aware (v0's kept as
  ``intelligent_v0``), slot names ``blue_0 ..`` instead of ``player_0``, and
  ``feature_names`` a method of the agent.
* v1, issue 27: a goal the other team scores costs ``opponent`` (ch4 -0.01)
  whoever scored it.  Before, it cost ``opponent`` when a scripted player
  scored and ``wrong`` (ch4 -1) when a learning one did; ch5 rewards are
  unchanged (both are -0.1 there).  The name stays v1: the change is a
  fix of an inconsistency, and the v0 special case is unaffected.

Examples
--------
>>> from env import football_v1
>>> env = football_v1.parallel_env(scripted={"red_1": "intelligent"})
>>> env.possible_agents
['blue_0', 'blue_1', 'red_0']
>>> obs, infos = env.reset(seed=3)
>>> env.feature_names("red_0")[4:]
('holder', 'mate1_x', 'mate1_y', 'opp1_x', 'opp1_y', 'opp2_x', 'opp2_y')
>>> obs, rewards, terms, truncs, infos = env.step({"blue_0": 4, "blue_1": 6, "red_0": 0})
>>> rewards
{'blue_0': -0.01, 'blue_1': -0.01, 'red_0': -0.01}
>>> sorted(infos["red_0"])
['cycles', 'goal', 'passes', 'scorer', 'team']
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pettingzoo
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec

from env.football import render, rules, team
from env.football.rules import State
from env.football.team import TeamConfig
from swarmtree.errors import ConfigError

__all__ = [
    "ENV_ID",
    "N_ACTIONS",
    "PASS",
    "FootballTeamEnv",
    "env",
    "parallel_env",
    "raw_env",
]

ENV_ID = "swarmtree/football-v1"
RENDER_MODES = ("human", "ansi", "rgb_array")
N_ACTIONS = team.N_ACTIONS
PASS = team.PASS

Observation = NDArray[np.int64]

_KIND_LETTERS = {
    "static": "s",
    "offender": "o",
    "midfielder": "m",
    "intelligent": "i",
    "intelligent_v0": "i",
}


def player_letters(layout: team.Layout) -> tuple[str, ...]:
    """ANSI letters: learners A..D by slot index, scripted by kind; red in lower case."""
    letters = []
    for player, kind in enumerate(layout.kinds):
        index = int(layout.names[player].rsplit("_", 1)[1])
        letter = chr(ord("A") + index) if kind is None else _KIND_LETTERS[kind].upper()
        letters.append(letter.lower() if layout.teams[player] == team.RED else letter)
    return tuple(letters)


# PettingZoo ships no type information: ParallelEnv is Any to mypy.
class FootballTeamEnv(ParallelEnv[str, Observation, int]):  # type: ignore[misc]
    """Team grid football; see the module docstring."""

    metadata = {  # noqa: RUF012 (PettingZoo reads a class attribute)
        "name": "football_v1",
        "render_modes": list(RENDER_MODES),
        "render_fps": 4,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        team_size: tuple[int, int] = (2, 2),
        scripted: Mapping[str, str] | None = None,
        field: tuple[int, int] = (7, 5),
        reward_preset: str = "ch4",
        max_cycles: int = 1000,
        intelligent_error: float = 0.4,
        order: str = "random",
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(
                f"unknown render_mode {render_mode!r}; valid: {', '.join(RENDER_MODES)} or None"
            )
        self.config = TeamConfig(
            team_size=team_size,
            scripted=scripted,
            field=field,
            reward_preset=reward_preset,
            max_cycles=max_cycles,
            intelligent_error=intelligent_error,
            order=order,
        )
        self.render_mode = render_mode
        self.layout = layout = self.config.layout
        self._preset = self.config.rewards
        self._order = team.fixed_order(layout) if order == "fixed" else None
        self.np_random = np.random.default_rng()
        self.state: State | None = None
        """The current game state (after ``reset``); tests may set it."""
        self.cycles = 0
        self.possible_agents = [layout.names[p] for p in layout.learners]
        self.agents: list[str] = []
        self._players = dict(zip(self.possible_agents, layout.learners, strict=True))
        self.action_names: tuple[str, ...] = team.ACTION_NAMES
        self._feature_names = {
            name: team.observation_names(layout, p) for p, name in enumerate(layout.names)
        }
        self._observation_spaces = {}
        for agent, player in self._players.items():
            low, high = team.observation_bounds(layout, player)
            self._observation_spaces[agent] = spaces.Box(
                np.array(low, dtype=np.int64), np.array(high, dtype=np.int64), dtype=np.int64
            )
        self._action_spaces = {a: spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        self._idle = [-1] * layout.n_players
        self._letters = player_letters(layout)

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of ``agent`` (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space of ``agent`` (the same object on every call)."""
        return self._action_spaces[agent]

    def feature_names(self, agent: str) -> tuple[str, ...]:
        """Names of the features of ``agent``'s observation (any slot, scripted too)."""
        try:
            return self._feature_names[agent]
        except KeyError:
            raise ValueError(
                f"unknown player {agent!r}; valid: {', '.join(self.layout.names)}"
            ) from None

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Observation], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` reseeds the env's generator."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.state = state = team.sample_start(self.layout, self.np_random)
        self.cycles = 0
        self.agents = list(self.possible_agents)
        layout = self.layout
        obs = {
            a: np.array(team.observe(state, p, layout), dtype=np.int64)
            for a, p in self._players.items()
        }
        infos: dict[str, dict[str, Any]] = {
            a: {"goal": None, "scorer": None, "team": None, "passes": [], "cycles": 0}
            for a in self.agents
        }
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(
        self, actions: Mapping[str, int]
    ) -> tuple[
        dict[str, Observation],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Advance one step with an action for every live agent."""
        if not self.agents or self.state is None:
            raise RuntimeError("step() called with no live agents; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(
                f"no action given for {', '.join(missing)}; every live agent needs one "
                f"(0..{N_ACTIONS - 1})"
            )
        chosen = list(self._idle)
        players = self._players
        for agent in self.agents:
            action = int(actions[agent])
            if not 0 <= action < N_ACTIONS:
                raise ValueError(f"invalid action {action} for {agent}; valid: 0..{N_ACTIONS - 1}")
            chosen[players[agent]] = action
        layout = self.layout
        config = self.config
        state, goal, scorer, passes = team.play_step(
            self.state, chosen, layout, config.intelligent_error, self.np_random, self._order
        )
        self.state = state
        self.cycles += 1
        terminated = goal != rules.NO_GOAL
        truncated = not terminated and self.cycles >= config.max_cycles
        agents = self.agents
        obs = {a: np.array(team.observe(state, players[a], layout), dtype=np.int64) for a in agents}
        rewards_by_player = team.team_rewards(layout, self._preset, goal, scorer)
        rewards = {a: rewards_by_player[players[a]] for a in agents}
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        names = layout.names
        if goal:
            outcome: dict[str, Any] = {
                "goal": rules.GOAL_NAMES[goal],
                "scorer": names[scorer],
                "team": team.TEAM_NAMES[team.goal_team(layout, goal, scorer)],
            }
        else:
            outcome = {"goal": None, "scorer": None, "team": None}
        cycles = self.cycles
        infos = {
            a: {
                **outcome,
                "passes": [(names[i], names[j]) for i, j in passes],
                "cycles": cycles,
            }
            for a in agents
        }
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def render(self) -> str | NDArray[np.uint8] | None:
        """Draw the current state in ``render_mode``."""
        if self.render_mode is None:
            return None
        if self.state is None:
            raise RuntimeError("render() called before reset()")
        size = self.config.field
        if self.render_mode == "rgb_array":
            colors = [render.TEAM_COLORS[t] for t in self.layout.teams]
            return render.field_rgb(self.state, colors, size)
        text = render.ansi(self.state, self._letters, size)
        if self.render_mode == "human":
            print(text + "\n")
            return None
        return text

    def close(self) -> None:
        """Nothing to release."""


def parallel_env(**kwargs: Any) -> FootballTeamEnv:
    """The parallel env; keyword arguments as ``FootballTeamEnv``."""
    return FootballTeamEnv(**kwargs)


def env(**kwargs: Any) -> pettingzoo.AECEnv[str, Observation, int | None]:
    """The AEC form of the env (PettingZoo's order-enforcing conversion)."""
    return parallel_to_aec(parallel_env(**kwargs))


raw_env = env

if ENV_ID not in pettingzoo.parallel_registry:
    pettingzoo.register("parallel", ENV_ID, entry_point="env.football_v1:parallel_env")
    pettingzoo.register("aec", ENV_ID, entry_point="env.football_v1:env")
