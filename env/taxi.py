"""Gymnasium's ``Taxi-v4`` in the learners' task form: a public cross-check.

The observation is Taxi's state index decoded into its four features
(``taxi_row``, ``taxi_col``, ``passenger``, ``destination``), so tree learners
can split on them.  ``optimal_return`` computes, by value iteration on Taxi's
own transition table ``P``, the optimal mean undiscounted return over the
start distribution: 7.93 in Taxi-v4.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

ENV_ID = "Taxi-v4"
FEATURES = ("taxi_row", "taxi_col", "passenger", "destination")


class TaxiTask:
    """Taxi-v4 (with its 200-step time limit) seen by one learner."""

    feature_names: tuple[str, ...] = FEATURES
    action_names: tuple[str, ...] = ("South", "North", "East", "West", "Pickup", "Dropoff")
    n_actions = 6

    def __init__(self, seed: int | None = None) -> None:
        self.env = gym.make(ENV_ID)
        taxi: Any = self.env.unwrapped
        # The generator reset() would make from ``seed``, without drawing a start.
        taxi.np_random = np.random.default_rng(seed)
        self._decode = taxi.decode

    @property
    def np_random(self) -> np.random.Generator:
        """Taxi's generator (start states)."""
        generator: np.random.Generator = self.env.unwrapped.np_random
        return generator

    @np_random.setter
    def np_random(self, rng: np.random.Generator) -> None:
        self.env.unwrapped.np_random = rng

    def reset(self) -> tuple[int, ...]:
        """Start an episode; return the decoded start state."""
        obs, _ = self.env.reset()
        return tuple(self._decode(int(obs)))

    def step(self, action: int) -> tuple[tuple[int, ...], float, bool, bool, str]:
        """One step; outcome ``"delivered"`` when the passenger is dropped off."""
        obs, reward, terminated, truncated, _ = self.env.step(action)
        outcome = "delivered" if terminated else ""
        return (
            tuple(self._decode(int(obs))),
            float(reward),
            bool(terminated),
            bool(truncated),
            outcome,
        )


def optimal_return(tol: float = 1e-12) -> float:
    """Optimal mean return of Taxi-v4 over its start distribution (undiscounted).

    Examples
    --------
    >>> round(optimal_return(), 2)
    7.93
    """
    taxi: Any = gym.make(ENV_ID).unwrapped
    n_states, n_actions = taxi.observation_space.n, taxi.action_space.n
    # Taxi is deterministic: one (prob, next, reward, done) entry per (s, a).
    nxt = np.zeros((n_states, n_actions), dtype=np.int64)
    rew = np.zeros((n_states, n_actions))
    done = np.zeros((n_states, n_actions), dtype=bool)
    for s in range(n_states):
        for a in range(n_actions):
            ((_, s2, r, d),) = taxi.P[s][a]
            nxt[s, a], rew[s, a], done[s, a] = s2, r, d
    values = np.zeros(n_states)
    for _ in range(10_000):
        new = (rew + np.where(done, 0.0, values[nxt])).max(axis=1)
        if np.max(np.abs(new - values)) < tol:
            values = new
            break
        values = new
    return float(np.dot(taxi.initial_state_distrib, values))
