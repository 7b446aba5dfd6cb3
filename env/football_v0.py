"""Grid football (thesis sec. 4.6 and 5.4) as a PettingZoo environment.

## Description
A learning player carries a ball into the left goal of a 7 x 5 field while
scripted opponents get in its way (``static``, ``offender``, ``midfielder``)
or compete for the ball (``intelligent``).  The learning players are the
PettingZoo agents; the scripted players live inside the env.  The game is the
thesis's "simplified football task", close to Dietterich's Taxi.

The rules are those of ``env.football.rules`` (a pure module); this class only
wraps them.  Where the thesis is ambiguous, these are the decisions:

* Field: cells (x, y), x in 1..7, y in 1..5.  Goals are the cells (0, 3) (left)
  and (8, 3) (right); the learner's target is the left goal.
* Ball: free on a cell, or held by one player and moving with it.  A free ball
  never blocks anyone; players may stand on it.
* A step: the learning player acts first, then each scripted player in the
  order given, each seeing the positions left by the ones before.  The step
  ends at the first score (later players do not act).
* Move: the target cell is position + direction.  A holder whose target is a
  goal cell scores there (the ball goes into the goal, the player stays).
  Otherwise a target outside the field or occupied by another player cancels
  the move, and a holder drops the ball, free, on its own cell.  Otherwise the
  mover moves, with the ball if it holds it.
* Pick takes the ball if it is free on the player's cell; Put drops a held
  ball on the player's cell; otherwise both do nothing.
* Scripted players: static never moves; offender picks Left or Right
  uniformly; midfielder Left, Right, Up or Down uniformly; none of these
  picks or puts.  Intelligent: with probability ``intelligent_error`` a
  *wrong* action (thesis 5.4), drawn uniformly from the five actions other
  than its intended one; otherwise its intended (greedy) action: Pick
  when the free ball is on its cell, a step toward its target goal (the left
  goal, as in the thesis) while it holds the ball, else a step toward the
  ball (toward its holder when the learner holds it).  A step moves along the
  axis with the larger distance, along y on a tie: carrying the ball it thus
  reaches the goal's row before the goal's column and never steps out.

## Action Space
``Discrete(6)``: 0 Left (x-1), 1 Right (x+1), 2 Up (y+1), 3 Down (y-1),
4 Pick, 5 Put.

## Observation Space
``Box`` of int64 (integer bounds), features named by ``feature_names``:
``x, y`` (1..7, 1..5) of the learner; ``ball_x, ball_y`` (0..8, 1..5: after a
score the ball lies in the goal cell); ``holder`` (0 free, 1 the learner, 2
another player); then ``oppK_x, oppK_y`` for each scripted player.

## Starting State
Static opponents at (2, 2) and (2, 4); offenders on rows y = 2 and y = 4 (in
that order) with uniform x; midfielders and the intelligent opponent uniform
on distinct free cells; then the learner uniform on a free cell; then the
ball, free, uniform on a cell no player occupies.

## Rewards
``reward_preset="ch4"``: +1 for scoring in the target goal, -1 for scoring in
the other goal, -0.01 on every other step (also a step on which an opponent
scores: ch4 has passive opponents only).  ``"ch5"``: +1 for a correct score,
-0.1 for a wrong score or any score by an opponent, -0.0001 otherwise.

## Episode End
Termination when anyone scores; truncation after ``max_cycles`` steps.
``info`` reports ``goal`` ("left", "right" or None), ``scorer`` (the player's
name or None) and ``cycles``.

## Arguments
``opponents``: ``"static"``, ``"offender"``, ``"midfielder"`` (two passive
opponents), ``"intelligent"`` (one intelligent opponent), or a sequence of
kinds.  ``reward_preset``: ``"ch4"`` (default) or ``"ch5"``.  ``max_cycles``:
default 1000.  ``intelligent_error``: default 0.4.  ``render_mode``:
``"human"`` (prints text), ``"ansi"`` (returns text), ``"rgb_array"``.

## Version History
* v0: initial version.  The intelligent player's error was first drawn from all
  six actions, the intended one included (so it erred 5/6 of ``intelligent_error``);
  since swarmtree 0.2 it always picks one of the other five, as the thesis says.

Examples
--------
>>> from env import football_v0
>>> env = football_v0.parallel_env(opponents="offender")
>>> obs, infos = env.reset(seed=3)
>>> env.feature_names
('x', 'y', 'ball_x', 'ball_y', 'holder', 'opp1_x', 'opp1_y', 'opp2_x', 'opp2_y')
>>> obs, rewards, terms, truncs, infos = env.step({"player_0": 4})
>>> rewards["player_0"]
-0.01
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pettingzoo
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec

from env.football import render, rules
from env.football.game import FootballConfig, FootballGame, parse_opponents
from swarmtree.errors import ConfigError

__all__ = ["ENV_ID", "FootballParallelEnv", "env", "parallel_env", "raw_env"]

ENV_ID = "swarmtree/football-v0"
RENDER_MODES = ("human", "ansi", "rgb_array")

Observation = NDArray[np.int64]


class FootballParallelEnv(ParallelEnv[str, Observation, int]):
    """Grid football with scripted opponents; see the module docstring."""

    metadata = {  # noqa: RUF012 (PettingZoo reads a class attribute)
        "name": "football_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 4,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        opponents: str | Sequence[str] = "static",
        reward_preset: str = "ch4",
        max_cycles: int = 1000,
        render_mode: str | None = None,
        intelligent_error: float = 0.4,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(
                f"unknown render_mode {render_mode!r}; valid: {', '.join(RENDER_MODES)} or None"
            )
        self.config = FootballConfig(
            opponents=parse_opponents(opponents),
            reward_preset=reward_preset,
            max_cycles=max_cycles,
            intelligent_error=intelligent_error,
        )
        self.render_mode = render_mode
        self.game = FootballGame(self.config)
        n = self.config.n_learners
        self.possible_agents = [f"player_{i}" for i in range(n)]
        self.agents: list[str] = []
        self.feature_names = rules.observation_names(self.config.n_players)
        n_opp = len(self.config.opponents)
        low = [rules.X_MIN, rules.Y_MIN, 0, rules.Y_MIN, 0] + [rules.X_MIN, rules.Y_MIN] * n_opp
        high = [rules.X_MAX, rules.Y_MAX, rules.X_MAX + 1, rules.Y_MAX, 2]
        high += [rules.X_MAX, rules.Y_MAX] * n_opp
        self._observation_spaces = {
            a: spaces.Box(
                np.array(low, dtype=np.int64), np.array(high, dtype=np.int64), dtype=np.int64
            )
            for a in self.possible_agents
        }
        self._action_spaces = {a: spaces.Discrete(rules.N_ACTIONS) for a in self.possible_agents}
        self._letters = render.player_letters(n, self.config.opponents)

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of ``agent`` (the same object on every call)."""
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space of ``agent`` (the same object on every call)."""
        return self._action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Observation], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` reseeds the env's generator."""
        if seed is not None:
            self.game.seed(seed)
        observations = self.game.reset()
        self.agents = list(self.possible_agents)
        obs = {
            a: np.array(o, dtype=np.int64) for a, o in zip(self.agents, observations, strict=True)
        }
        infos: dict[str, dict[str, Any]] = {
            a: {"goal": None, "scorer": None, "cycles": 0} for a in self.agents
        }
        if self.render_mode == "human":
            self.render()
        return obs, infos

    def step(
        self, actions: dict[str, int]
    ) -> tuple[
        dict[str, Observation],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Advance one step with an action for every live agent."""
        if not self.agents:
            raise RuntimeError("step() called with no live agents; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action given for {', '.join(missing)}")
        chosen = []
        for agent in self.agents:
            action = int(actions[agent])
            if not 0 <= action < rules.N_ACTIONS:
                raise ValueError(
                    f"invalid action {action} for {agent}; valid: 0..{rules.N_ACTIONS - 1}"
                )
            chosen.append(action)
        t = self.game.step(chosen)
        agents = self.agents
        outcome = self.game.outcome(t.goal, t.scorer)
        outcome["cycles"] = self.game.cycles
        obs = {a: np.array(o, dtype=np.int64) for a, o in zip(agents, t.observations, strict=True)}
        rewards = dict(zip(agents, t.rewards, strict=True))
        terminations = dict.fromkeys(agents, t.terminated)
        truncations = dict.fromkeys(agents, t.truncated)
        infos = {a: dict(outcome) for a in agents}
        if t.terminated or t.truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def render(self) -> str | NDArray[np.uint8] | None:
        """Draw the current state in ``render_mode``."""
        if self.render_mode is None:
            return None
        state = self.game.state
        if self.render_mode == "rgb_array":
            return render.rgb(state, self.config.n_learners)
        text = render.ansi(state, self._letters)
        if self.render_mode == "human":
            print(text + "\n")
            return None
        return text

    def close(self) -> None:
        """Nothing to release."""


def parallel_env(**kwargs: Any) -> FootballParallelEnv:
    """The parallel env; keyword arguments as ``FootballParallelEnv``."""
    return FootballParallelEnv(**kwargs)


def env(**kwargs: Any) -> pettingzoo.AECEnv[str, Observation, int | None]:
    """The AEC form of the env (PettingZoo's order-enforcing conversion)."""
    return parallel_to_aec(parallel_env(**kwargs))


raw_env = env

if ENV_ID not in pettingzoo.parallel_registry:
    pettingzoo.register("parallel", ENV_ID, entry_point="env.football_v0:parallel_env")
    pettingzoo.register("aec", ENV_ID, entry_point="env.football_v0:env")
