"""Compact Q-learning: an unsigned-byte table, roulette selection, additions only.

The learner of thesis sec. 3.3.3, small enough for the PIC16F877 of the Alice
robot (368 bytes of RAM):

* the Q-table holds unsigned bytes in [0, 240] (sec. 3.5: 240 leaves room to add
  and subtract without overflowing a byte);
* selection is the roulette wheel of eq. 3.7,
  ``P(a_i | x) = (Q(x, a_i) + 1) / (|A| + sum_k Q(x, a_k))``, by its optimised
  procedure: draw ``r`` uniformly in ``[1, |A| + sum_k Q(x, a_k)]`` (``Xorshift16.below``)
  and take the first ``i`` with ``r <= sum_{k<=i} (Q(x, a_k) + 1)``;
* the update is eq. 3.8, ``Q(x, a) <- Q(x, a) + r + v(y)`` saturated to [0, 240],
  with the discount function of eq. 3.10: ``v(y) = 2`` if ``V(y) >= 64``, ``1`` if
  ``32 <= V(y) < 64``, else ``0``, ``V(y) = max_b Q(y, b)`` (eq. 3.3).  ``r`` is
  eq. 3.9's -1, 0, +1, or a weighted sum such as eq. 3.12's ``2 r_sw + r_la``.

``FloatQ`` is the float baseline of sec. 3.7: one-step Q-learning (eq. 3.2) with
Boltzmann selection (eq. 3.1).
"""

from __future__ import annotations

import math
import struct

import numpy as np
from numpy.typing import NDArray

from agents.compact.rng import Xorshift16
from swarmtree.errors import CheckpointError, ConfigError

Q_MAX = 240
"""Largest Q-value (thesis sec. 3.5)."""

INITIAL_MODES = ("fixed", "random")
"""How ``CompactQ`` fills its table (the robot's Start command)."""

MAGIC = b"SWCQ"
"""First bytes of ``CompactQ.save``; then ``>HH`` n_states, n_actions; then the table."""

_HEADER = struct.Struct(">4sHH")


def discount(value: int) -> int:
    """The discount function v of thesis eq. 3.10 for a state value ``V(y)``.

    Examples
    --------
    >>> [discount(v) for v in (0, 31, 32, 63, 64, 240)]
    [0, 0, 1, 1, 2, 2]
    """
    if value >= 64:
        return 2
    if value >= 32:
        return 1
    return 0


def roulette(row: list[int], r: int) -> int:
    """The first action ``i`` with ``r <= sum_{k<=i} (row[k] + 1)`` (pure).

    ``r`` lies in ``[1, len(row) + sum(row)]``; drawn uniformly, action ``i`` is
    returned with the probability of eq. 3.7.

    Examples
    --------
    >>> [roulette([0, 2, 0], r) for r in range(1, 6)]
    [0, 1, 1, 1, 2]
    """
    partial = 0
    for i, q in enumerate(row):
        partial += q + 1
        if r <= partial:
            return i
    raise ConfigError(f"roulette draw {r} exceeds the wheel's total {partial}")


def probabilities(row: NDArray[np.uint8]) -> NDArray[np.float64]:
    """Eq. 3.7's selection probabilities of one table row.

    Examples
    --------
    >>> probabilities(np.array([0, 2, 0], dtype=np.uint8)).tolist()
    [0.2, 0.6, 0.2]
    """
    weights: NDArray[np.float64] = row.astype(np.float64) + 1.0
    result: NDArray[np.float64] = weights / weights.sum()
    return result


def saturate(value: int) -> int:
    """``value`` clipped to [0, 240].

    Examples
    --------
    >>> saturate(-3), saturate(17), saturate(243)
    (0, 17, 240)
    """
    return 0 if value < 0 else Q_MAX if value > Q_MAX else value


def _check_sizes(n_states: int, n_actions: int) -> None:
    for name, value in (("n_states", n_states), ("n_actions", n_actions)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ConfigError(f"{name} must be a positive integer, got {value!r}")
    # The wheel's total |A| + sum Q must fit the 16-bit generator's below().
    if n_actions * (Q_MAX + 1) > 0xFFFF:
        raise ConfigError(f"n_actions must be at most {0xFFFF // (Q_MAX + 1)}, got {n_actions}")


class CompactQ:
    """The Compact Q-learner of thesis sec. 3.3.3 (integer additions only).

    Parameters
    ----------
    n_states, n_actions
        Table size (light-attraction 4 x 3, safe-wandering 15 x 3, light-search 60 x 3).
    seed
        Seed of the learner's own ``Xorshift16`` (state ``seed % 65535 + 1``).
    initial
        ``"fixed"``: every cell is ``init_value``.  ``"random"``: each cell is
        uniform in ``[0, init_value]``, drawn as ``below(init_value + 1) - 1`` in
        row-major order from the learner's generator at construction (so it needs
        ``init_value >= 1``).
    init_value
        The fixed value, or the largest random one; in [0, 240].

    Attributes
    ----------
    table
        The ``(n_states, n_actions)`` uint8 Q-table, values 0..240.
    greedy_mode
        The Stop command: when true, ``select`` returns the greedy action without
        drawing and ``update`` leaves the table unchanged (learning paused).
    rng
        The learner's generator; every draw of ``select`` comes from it.

    Examples
    --------
    >>> q = CompactQ(2, 3, seed=0)
    >>> q.update(0, 1, 1, 1)
    >>> q.table.tolist()
    [[0, 1, 0], [0, 0, 0]]
    >>> CompactQ(2, 3, seed=5).select(0) == CompactQ(2, 3, seed=5).select(0)
    True
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        seed: int = 0,
        initial: str = "fixed",
        init_value: int = 0,
    ) -> None:
        _check_sizes(n_states, n_actions)
        if initial not in INITIAL_MODES:
            raise ConfigError(f"unknown initial {initial!r}; valid: {', '.join(INITIAL_MODES)}")
        if not isinstance(init_value, int) or not 0 <= init_value <= Q_MAX:
            raise ConfigError(f"init_value must be an integer in [0, {Q_MAX}], got {init_value!r}")
        if initial == "random" and init_value == 0:
            raise ConfigError("initial='random' needs init_value >= 1 (the largest initial value)")
        self.n_states = n_states
        self.n_actions = n_actions
        self.rng = Xorshift16(seed)
        self.greedy_mode = False
        self.table: NDArray[np.uint8] = np.full((n_states, n_actions), init_value, dtype=np.uint8)
        if initial == "random":
            flat = [self.rng.below(init_value + 1) - 1 for _ in range(n_states * n_actions)]
            self.table[:] = np.array(flat, dtype=np.uint8).reshape(n_states, n_actions)

    def select(self, state: int) -> int:
        """An action by the roulette wheel of eq. 3.7 (greedy in ``greedy_mode``)."""
        if self.greedy_mode:
            return self.greedy(state)
        row = self.table[state].tolist()
        return roulette(row, self.rng.below(self.n_actions + sum(row)))

    def greedy(self, state: int) -> int:
        """The action of largest Q-value in ``state`` (the lowest index on ties)."""
        return int(np.argmax(self.table[state]))

    def update(self, state: int, action: int, reward: int, next_state: int) -> None:
        """Eq. 3.8: ``Q(x, a) <- sat(Q(x, a) + r + v(y))``, v of eq. 3.10.

        ``v(y)`` is computed from the table before the cell changes (so with
        ``next_state == state`` it sees the old ``Q(x, a)``).  The reward is an
        integer in [-128, 127] (a signed byte in the C export).
        """
        if self.greedy_mode:
            return
        if not -128 <= reward <= 127:
            raise ConfigError(f"reward must be an integer in [-128, 127], got {reward!r}")
        # max() of a short list: a numpy reduction per step costs more than the update.
        v = discount(max(self.table[next_state].tolist()))
        self.table[state, action] = saturate(int(self.table[state, action]) + reward + v)

    def save(self) -> bytes:
        """The table as bytes (the Save command): ``MAGIC``, ``>HH`` sizes, the cells."""
        return _HEADER.pack(MAGIC, self.n_states, self.n_actions) + self.table.tobytes()

    def load(self, data: bytes) -> None:
        """Replace the table by one from ``save`` (the Load command); the generator is kept.

        Raises ``CheckpointError`` (and leaves the table unchanged) for bytes of
        another format, another table size, or a cell above 240.
        """
        if len(data) < _HEADER.size or data[:4] != MAGIC:
            raise CheckpointError("not a compact Q-table: expected bytes from CompactQ.save")
        _, n_states, n_actions = _HEADER.unpack_from(data)
        if (n_states, n_actions) != (self.n_states, self.n_actions):
            raise CheckpointError(
                f"compact Q-table is {n_states} x {n_actions}, "
                f"this learner is {self.n_states} x {self.n_actions}"
            )
        cells = np.frombuffer(data, dtype=np.uint8, offset=_HEADER.size)
        if cells.size != n_states * n_actions:
            raise CheckpointError(
                f"compact Q-table holds {cells.size} cells, expected {n_states * n_actions}"
            )
        if cells.size and int(cells.max()) > Q_MAX:
            raise CheckpointError(f"compact Q-table has a cell above {Q_MAX}")
        self.table = cells.reshape(n_states, n_actions).copy()


class FloatQ:
    """One-step Q-learning with Boltzmann selection, the float baseline of sec. 3.7.

    ``Q(x, a) += alpha (r + gamma max_b Q(y, b) - Q(x, a))`` (eq. 3.2) on a float64
    table starting at zero; ``select`` draws action ``i`` with probability
    ``exp(Q(x, a_i) / T) / sum_k exp(Q(x, a_k) / T)`` (eq. 3.1) from the learner's
    own ``np.random.Generator`` (one ``random()`` per call).

    Parameters
    ----------
    n_states, n_actions
        Table size.
    alpha
        Learning rate in (0, 1] (the thesis's best: 0.1, 0.2, 0.3).
    temperature
        Boltzmann temperature T > 0 (thesis: 0.5).
    gamma
        Discount factor in [0, 1] (thesis: 0.9).
    seed
        Seed of ``np.random.default_rng``.

    Examples
    --------
    >>> q = FloatQ(2, 3, alpha=0.1)
    >>> q.update(0, 1, 1, 1)
    >>> q.table[0].tolist()
    [0.0, 0.1, 0.0]
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        alpha: float,
        temperature: float = 0.5,
        gamma: float = 0.9,
        seed: int = 0,
    ) -> None:
        _check_sizes(n_states, n_actions)
        if not isinstance(alpha, int | float) or not 0.0 < alpha <= 1.0:
            raise ConfigError(f"alpha must lie in (0, 1], got {alpha!r}")
        if not isinstance(temperature, int | float) or not temperature > 0.0:
            raise ConfigError(f"temperature must be positive, got {temperature!r}")
        if not isinstance(gamma, int | float) or not 0.0 <= gamma <= 1.0:
            raise ConfigError(f"gamma must lie in [0, 1], got {gamma!r}")
        self.n_states = n_states
        self.n_actions = n_actions
        self.alpha = float(alpha)
        self.temperature = float(temperature)
        self.gamma = float(gamma)
        self.rng = np.random.default_rng(seed)
        self.greedy_mode = False
        self.table: NDArray[np.float64] = np.zeros((n_states, n_actions))

    def select(self, state: int) -> int:
        """An action by Boltzmann selection (greedy in ``greedy_mode``)."""
        if self.greedy_mode:
            return self.greedy(state)
        row = self.table[state].tolist()
        top = max(row)
        # Subtracting the maximum keeps exp() finite; the distribution is unchanged.
        weights = [math.exp((q - top) / self.temperature) for q in row]
        u = self.rng.random() * sum(weights)
        partial = 0.0
        for i, w in enumerate(weights):
            partial += w
            if u < partial:
                return i
        return len(weights) - 1

    def probabilities(self, state: int) -> NDArray[np.float64]:
        """Eq. 3.1's selection probabilities in ``state``."""
        row = self.table[state]
        weights: NDArray[np.float64] = np.exp((row - row.max()) / self.temperature)
        result: NDArray[np.float64] = weights / weights.sum()
        return result

    def greedy(self, state: int) -> int:
        """The action of largest Q-value in ``state`` (the lowest index on ties)."""
        return int(np.argmax(self.table[state]))

    def update(self, state: int, action: int, reward: float, next_state: int) -> None:
        """Eq. 3.2 (no learning in ``greedy_mode``)."""
        if self.greedy_mode:
            return
        target = reward + self.gamma * max(self.table[next_state].tolist())
        q = float(self.table[state, action])
        self.table[state, action] = q + self.alpha * (target - q)


__all__ = [
    "INITIAL_MODES",
    "Q_MAX",
    "CompactQ",
    "FloatQ",
    "discount",
    "probabilities",
    "roulette",
    "saturate",
]
