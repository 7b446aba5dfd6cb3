"""A seeded football game over the pure rules: the fast path for learners.

``FootballGame`` holds one game's state and random generator and advances it a
step at a time, returning plain tuples.  The PettingZoo env wraps it; the
experiment runner uses it directly through ``SingleLearnerTask`` to skip the
dictionaries and arrays of the PettingZoo API on the hot loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from env.football import rules
from env.football.rules import State
from swarmtree.errors import ConfigError


@dataclass(frozen=True)
class RewardPreset:
    """Rewards to a learner for the outcomes of one step (thesis sec. 4.6, 5.4)."""

    correct: float
    """The learner scored in its target goal."""
    wrong: float
    """The learner scored in the other goal."""
    opponent: float
    """Another player scored (in either goal)."""
    step: float
    """Any step without a score."""


REWARD_PRESETS: dict[str, RewardPreset] = {
    # ch4 names no opponent-score reward (passive opponents never score): a
    # step on which another player scores costs the step penalty.
    "ch4": RewardPreset(correct=1.0, wrong=-1.0, opponent=-0.01, step=-0.01),
    "ch5": RewardPreset(correct=1.0, wrong=-0.1, opponent=-0.1, step=-0.0001),
}


def parse_opponents(value: str | Sequence[str]) -> tuple[str, ...]:
    """Expand an ``opponents`` argument into one kind per scripted player.

    ``"static"``, ``"offender"`` and ``"midfielder"`` mean two such players;
    ``"intelligent"`` means one; a sequence lists the kinds one by one.

    Examples
    --------
    >>> parse_opponents("offender")
    ('offender', 'offender')
    >>> parse_opponents("intelligent")
    ('intelligent',)
    >>> parse_opponents(["static", "midfielder"])
    ('static', 'midfielder')
    """
    if isinstance(value, str):
        if value not in rules.SCRIPTED_KINDS:
            raise ConfigError(
                f"unknown opponents {value!r}; valid: {', '.join(rules.SCRIPTED_KINDS)} "
                "or a sequence of them"
            )
        return (value,) if value == "intelligent" else (value, value)
    kinds = tuple(value)
    for kind in kinds:
        if kind not in rules.SCRIPTED_KINDS:
            raise ConfigError(
                f"unknown opponent kind {kind!r}; valid: {', '.join(rules.SCRIPTED_KINDS)}"
            )
    return kinds


@dataclass(frozen=True)
class FootballConfig:
    """Configuration of one football game."""

    opponents: tuple[str, ...] = ("static", "static")
    """One kind per scripted player (see ``parse_opponents``)."""
    reward_preset: str = "ch4"
    """Key of ``REWARD_PRESETS``."""
    max_cycles: int = 1000
    """Steps after which the episode is truncated."""
    intelligent_error: float = 0.4
    """Probability that an intelligent player takes a wrong action (uniform over the
    five actions other than its intended one, thesis sec. 5.4)."""
    n_learners: int = field(default=1, repr=False)
    """Learning players (the PettingZoo agents); one for now."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "opponents", parse_opponents(self.opponents))
        if self.reward_preset not in REWARD_PRESETS:
            raise ConfigError(
                f"unknown reward_preset {self.reward_preset!r}; valid: {', '.join(REWARD_PRESETS)}"
            )
        if not isinstance(self.max_cycles, int) or self.max_cycles < 1:
            raise ConfigError(f"max_cycles must be a positive integer, got {self.max_cycles!r}")
        if not 0.0 <= self.intelligent_error <= 1.0:
            raise ConfigError(
                f"intelligent_error must lie in [0, 1], got {self.intelligent_error!r}"
            )
        if self.opponents.count("static") > len(rules.STATIC_CELLS):
            raise ConfigError(
                f"at most {len(rules.STATIC_CELLS)} static opponents fit their fixed cells "
                f"{rules.STATIC_CELLS}"
            )
        if self.n_learners != 1:
            raise ConfigError("football_v0 has exactly one learning player (n_learners=1)")

    @property
    def n_players(self) -> int:
        """Learners plus scripted players."""
        return self.n_learners + len(self.opponents)

    @property
    def rewards(self) -> RewardPreset:
        """The reward preset."""
        return REWARD_PRESETS[self.reward_preset]


def learner_reward(preset: RewardPreset, goal: int, scorer: int, player: int) -> float:
    """The reward of learner ``player`` for a step that scored ``goal``.

    Examples
    --------
    >>> ch5 = REWARD_PRESETS["ch5"]
    >>> learner_reward(ch5, rules.LEFT_GOAL, 0, 0), learner_reward(ch5, rules.LEFT_GOAL, 1, 0)
    (1.0, -0.1)
    >>> learner_reward(ch5, rules.NO_GOAL, -1, 0)
    -0.0001
    """
    if not goal:
        return preset.step
    if scorer != player:
        return preset.opponent
    return preset.correct if goal == rules.LEARNER_TARGET else preset.wrong


class Transition(NamedTuple):
    """One step as seen by the learners."""

    observations: tuple[tuple[int, ...], ...]
    rewards: tuple[float, ...]
    terminated: bool
    truncated: bool
    goal: int
    scorer: int


class FootballGame:
    """One football game: state, step counter and its own random generator.

    Parameters
    ----------
    config
        The game's configuration.
    seed
        Seed of the game's generator (placement and scripted players).
    """

    def __init__(self, config: FootballConfig, seed: int | None = None) -> None:
        self.config = config
        self._preset = config.rewards
        self.np_random = np.random.default_rng(seed)
        self._state: State | None = None
        self.cycles = 0
        self.done = True

    @property
    def state(self) -> State:
        """The current state (after the first ``reset``)."""
        if self._state is None:
            raise RuntimeError("the game has no state before its first reset()")
        return self._state

    def seed(self, seed: int | None) -> None:
        """Replace the generator by a fresh one from ``seed``."""
        self.np_random = np.random.default_rng(seed)

    def reset(self) -> tuple[tuple[int, ...], ...]:
        """Start a new episode; return each learner's observation."""
        config = self.config
        state = rules.sample_start(config.n_learners, config.opponents, self.np_random)
        self._state = state
        self.cycles = 0
        self.done = False
        return tuple(rules.observe(state, i) for i in range(config.n_learners))

    def step(self, actions: Sequence[int]) -> Transition:
        """Advance one step with one action per learner."""
        if self.done:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        config = self.config
        state, goal, scorer = rules.play_step(
            self.state, actions, config.opponents, config.intelligent_error, self.np_random
        )
        self._state = state
        self.cycles += 1
        terminated = goal != rules.NO_GOAL
        truncated = not terminated and self.cycles >= config.max_cycles
        self.done = terminated or truncated
        learners = range(config.n_learners)
        preset = self._preset
        return Transition(
            tuple([rules.observe(state, i) for i in learners]),
            tuple([learner_reward(preset, goal, scorer, i) for i in learners]),
            terminated,
            truncated,
            goal,
            scorer,
        )

    def outcome(self, goal: int, scorer: int) -> dict[str, Any]:
        """Info entries for a step: ``goal`` (name or None), ``scorer`` (name or None)."""
        if not goal:
            return {"goal": None, "scorer": None}
        return {"goal": rules.GOAL_NAMES[goal], "scorer": self.player_name(scorer)}

    def player_name(self, index: int) -> str:
        """``player_i`` for learners, ``<kind>_j`` for scripted players."""
        n = self.config.n_learners
        if index < n:
            return f"player_{index}"
        return f"{self.config.opponents[index - n]}_{index - n}"


OUTCOMES = ("learner_left", "learner_right", "opponent_left", "opponent_right")
"""Labels of a scoring step: who scored (the learner or another player), where."""


def outcome_label(goal: int, scorer: int, player: int = 0) -> str:
    """``OUTCOMES`` label of a step, ``""`` when nobody scored.

    Examples
    --------
    >>> outcome_label(rules.LEFT_GOAL, 0), outcome_label(rules.RIGHT_GOAL, 2)
    ('learner_left', 'opponent_right')
    """
    if not goal:
        return ""
    who = "learner" if scorer == player else "opponent"
    return f"{who}_{rules.GOAL_NAMES[goal]}"


class SingleLearnerTask:
    """The game from one learner's side, in the form the learning loop uses.

    ``reset()`` returns an observation tuple; ``step(action)`` returns
    ``(observation, reward, terminated, truncated, outcome)`` where outcome is
    an ``OUTCOMES`` label or ``""``.
    """

    def __init__(self, config: FootballConfig, seed: int | None = None) -> None:
        self.game = FootballGame(config, seed)
        self.feature_names = rules.observation_names(config.n_players)
        self.action_names = rules.ACTION_NAMES
        self.n_actions = rules.N_ACTIONS

    @property
    def np_random(self) -> np.random.Generator:
        """The game's generator (checkpoints save and restore its state)."""
        return self.game.np_random

    @np_random.setter
    def np_random(self, rng: np.random.Generator) -> None:
        self.game.np_random = rng

    def reset(self) -> tuple[int, ...]:
        """Start an episode; return the learner's observation."""
        return self.game.reset()[0]

    def step(self, action: int) -> tuple[tuple[int, ...], float, bool, bool, str]:
        """One step with the learner's ``action``."""
        t = self.game.step((action,))
        outcome = outcome_label(t.goal, t.scorer) if t.goal else ""
        return t.observations[0], t.rewards[0], t.terminated, t.truncated, outcome
