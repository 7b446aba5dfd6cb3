"""Flat tabular SARSA with decaying epsilon-greedy (thesis sec. 4.6).

The baseline of the thesis's Tables 4.3 and 4.4: one action-value row per
visited observation, updated on-policy,

    Q(s, a) += alpha * (r + gamma * Q(s', a') - Q(s, a)),

with ``r`` alone as the target on termination; on truncation the target still
bootstraps from the next state (the episode was cut, not ended).  Epsilon is
multiplied by ``epsilon_decay`` after every episode (or, with
``epsilon_decay_per="step"``, after every step).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from agents.checkpoint import require, rng_from_state, rng_state
from agents.observation import Observation
from agents.policy import epsilon_greedy, greedy
from agents.table import StateTable
from swarmtree.errors import CheckpointError, ConfigError

DECAY_UNITS = ("episode", "step")
"""What epsilon's decay counts (``SarsaConfig.epsilon_decay_per``)."""


@dataclass(frozen=True)
class SarsaConfig:
    """Hyper-parameters of SARSA (defaults: thesis sec. 4.6)."""

    alpha: float = 0.1
    """Learning rate."""
    gamma: float = 0.95
    """Discount factor."""
    epsilon: float = 0.2
    """Initial exploration rate."""
    epsilon_decay: float = 0.99999
    """Factor applied to epsilon after each episode (or step, see ``epsilon_decay_per``)."""
    epsilon_decay_per: str = "episode"
    """When epsilon decays, one of ``DECAY_UNITS``: after every ``"episode"`` (the
    thesis's text: "decayed by 0.99999 after each episode") or after every
    ``"step"`` (every action taken; a reading under which the thesis's
    test-phase figures could lie below the exploration floor of the per-episode
    rule, docs/results/README.md)."""

    def __post_init__(self) -> None:
        if self.epsilon_decay_per not in DECAY_UNITS:
            raise ConfigError(
                f"unknown epsilon_decay_per {self.epsilon_decay_per!r}; "
                f"valid: {', '.join(DECAY_UNITS)}"
            )
        for name, low, high in (
            ("alpha", 0.0, 1.0),
            ("gamma", 0.0, 1.0),
            ("epsilon", 0.0, 1.0),
            ("epsilon_decay", 0.0, 1.0),
        ):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not low <= value <= high:
                raise ConfigError(f"{name} must lie in [{low}, {high}], got {value!r}")
        if self.alpha == 0.0:
            raise ConfigError("alpha must be positive, got 0")


class Sarsa:
    """Tabular SARSA over the visited observations.

    Parameters
    ----------
    n_actions
        Size of the action set.
    config
        Hyper-parameters.
    rng
        The learner's own generator (exploration and tie-breaking).
    """

    size_name = "states"

    def __init__(self, n_actions: int, config: SarsaConfig, rng: np.random.Generator) -> None:
        self.n_actions = n_actions
        self.config = config
        self.rng = rng
        self.table = StateTable(n_actions)
        self.epsilon = config.epsilon
        self.episodes = 0
        self._row = 0
        self._action = 0
        self._step_decay = config.epsilon_decay if config.epsilon_decay_per == "step" else 1.0

    @property
    def size(self) -> int:
        """Visited states."""
        return len(self.table)

    @property
    def members(self) -> tuple[()]:
        """A flat table has no abstraction tree."""
        return ()

    def summary(self) -> dict[str, Any]:
        """Figures for a run's summary: the table's size."""
        return {"states": self.size}

    def _choose(self, row: int) -> int:
        return epsilon_greedy(self.table.q[row].tolist(), self.epsilon, self.rng)

    def begin(self, obs: Observation) -> int:
        """First observation of an episode; return the first action."""
        self._row = self.table.row(obs)
        self._action = self._choose(self._row)
        return self._action

    def step(self, reward: float, obs: Observation) -> int:
        """SARSA update of the last transition; return the next action."""
        row = self.table.row(obs)
        action = self._choose(row)
        q = self.table.q  # after row(): the array may have grown
        cfg = self.config
        old = q[self._row, self._action]
        q[self._row, self._action] = old + cfg.alpha * (reward + cfg.gamma * q[row, action] - old)
        self._row, self._action = row, action
        self.epsilon *= self._step_decay
        return action

    def end(self, reward: float, obs: Observation, terminated: bool) -> None:
        """Update from the final transition; decay epsilon (once: per episode, or for
        the episode's last step)."""
        target = reward
        if not terminated:
            row = self.table.row(obs)
            target += self.config.gamma * self.table.q[row, self._choose(row)]
        q = self.table.q
        old = q[self._row, self._action]
        q[self._row, self._action] = old + self.config.alpha * (target - old)
        self.epsilon *= self.config.epsilon_decay
        self.episodes += 1

    def greedy(self, obs: Observation, rng: np.random.Generator) -> int:
        """Greedy action; an unvisited observation gets a uniformly random one."""
        row = self.table.find(obs)
        if row is None:
            return int(rng.random() * self.n_actions)
        return greedy(self.table.q[row].tolist(), rng)

    def state(self, samples: bool = True) -> dict[str, Any]:
        """The whole learner as checkpoint values (between episodes); a table holds no
        samples, so ``samples`` changes nothing."""
        keys = self.table.keys()
        width = len(keys[0]) if keys else 0  # type: ignore[arg-type]
        return {
            "kind": "sarsa",
            "n_actions": self.n_actions,
            "config": asdict(self.config),
            "keys": np.array(keys, dtype=np.int64).reshape(len(keys), width),
            "values": self.table.values().copy(),
            "epsilon": self.epsilon,
            "episodes": self.episodes,
            "rng": rng_state(self.rng),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Sarsa:
        """Rebuild a learner from ``state()``; ``CheckpointError`` if it is invalid."""
        try:
            config = SarsaConfig(**require(state, "config", dict))
        except (TypeError, ConfigError) as error:
            raise CheckpointError(f"invalid SARSA configuration ({error})") from None
        n_actions = require(state, "n_actions", int)
        keys = require(state, "keys", np.ndarray)
        values = require(state, "values", np.ndarray)
        if n_actions < 1 or keys.ndim != 2 or values.ndim != 2:
            raise CheckpointError("SARSA table arrays have the wrong dimensions")
        rng = rng_from_state(require(state, "rng", dict))
        try:
            learner = cls(n_actions, config, rng)
        except (ValueError, MemoryError) as error:  # sizes numpy cannot allocate
            raise CheckpointError(f"invalid SARSA table ({error})") from None
        try:
            learner.table.load([tuple(k) for k in keys.tolist()], values.astype(np.float64))
        except ValueError as error:
            raise CheckpointError(f"invalid SARSA table ({error})") from None
        learner.epsilon = float(require(state, "epsilon", (float, int)))
        learner.episodes = require(state, "episodes", int)
        return learner
