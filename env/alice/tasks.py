"""States and rewards of the three learning tasks of thesis ch. 3.

Actions (all three tasks): 0 move-forward, 1 turn-right, 2 turn-left (thesis 3.5).

- ``light-attraction`` (3.5): 4 states, the most illuminated side (0 front, 1
  front-left, 2 front-right, 3 rear); reward +1 when faced toward the light (the front
  sensor is the most illuminated), else -1.
- ``safe-wandering`` (3.6): 15 states from four obstacle bits (bit 0 front, 1
  front-left, 2 front-right, 3 rear); the all-blocked code 15 is dropped: "no
  situation where obstacles surround the robot from all sides occurs", and where the
  simulation produces it anyway it is read as 7 (front, front-left and front-right
  blocked), the state in which the rear bit matters least.  Reward eq. 3.11: -1 when
  hitting a wall, else +1 for a forward move that was made (one cancelled at a wall,
  ``AliceSim.blocked``, is no forward move), else 0.
- ``light-search`` (3.8): the 60-state product ``4 * obstacle_state + light_state``
  and reward eq. 3.12, ``2 r_sw + r_la``.

Rewards are computed from the sensors read after the action, "immediately after
execution of actions" (thesis 3.6).

References
----------
Thesis eqs 3.11 and 3.12; sections 3.5, 3.6, 3.8.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from swarmtree.errors import ConfigError

I64 = NDArray[np.int64]

FORWARD, TURN_RIGHT, TURN_LEFT = 0, 1, 2
ACTION_NAMES = ("move-forward", "turn-right", "turn-left")
N_ACTIONS = 3
LIGHT_SIDES = ("front", "front-left", "front-right", "rear")
ALL_BLOCKED, ALL_BLOCKED_AS = 15, 7


@dataclass(frozen=True)
class Task:
    """A task's name, state count, default maze and whether it uses the lamp."""

    name: str
    n_states: int
    maze: str
    """The thesis's maze for the task."""
    light: bool
    obstacles: bool
    reward_range: tuple[int, int]
    """Lowest and highest reward of one cycle."""


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("light-attraction", 4, "rectangle", True, False, (-1, 1)),
        Task("safe-wandering", 15, "cross", False, True, (-1, 1)),
        Task("light-search", 60, "cross", True, True, (-3, 3)),
    )
}


def get_task(name: str) -> Task:
    """The task called ``name``; a ``ConfigError`` names the valid ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise ConfigError(f"unknown task {name!r}; valid: {', '.join(TASKS)}") from None


def obstacle_state(bits: NDArray[np.bool_]) -> I64:
    """The safe-wandering state (0..14) of obstacle bits ``(..., 4)``.

    Examples
    --------
    >>> obstacle_state(np.array([[0, 0, 0, 0], [1, 0, 0, 0], [1, 1, 1, 0], [1, 1, 1, 1]]))
    array([0, 1, 7, 7])
    """
    b = np.asarray(bits, dtype=np.int64)
    code = b[..., 0] + 2 * b[..., 1] + 4 * b[..., 2] + 8 * b[..., 3]
    out: I64 = np.where(code == ALL_BLOCKED, ALL_BLOCKED_AS, code)
    return out


def light_state(light: NDArray[np.float64]) -> I64:
    """The light-attraction state (0..3): the most illuminated sensor (first on ties)."""
    out: I64 = np.argmax(light, axis=-1).astype(np.int64)
    return out


def product_state(obstacle: I64, light: I64) -> I64:
    """The light-search state (0..59) of an obstacle and a light state (thesis 3.8).

    Examples
    --------
    >>> product_state(np.array([0, 14]), np.array([3, 3])).tolist()
    [3, 59]
    """
    out: I64 = 4 * np.asarray(obstacle, dtype=np.int64) + np.asarray(light, dtype=np.int64)
    return out


def reward_safe_wandering(action: I64, hit: NDArray[np.bool_], blocked: NDArray[np.bool_]) -> I64:
    """Eq. 3.11: -1 when hitting a wall, else +1 for a forward move, else 0.

    ``blocked`` marks moves the walls cancelled (``AliceSim.blocked``): a
    move-forward that did not move is no forward move, so it earns 0 (or -1
    if it hit).

    Examples
    --------
    >>> a, h = np.array([0, 0, 1, 2, 0]), np.array([False, True, False, True, False])
    >>> reward_safe_wandering(a, h, np.array([False, False, False, False, True]))
    array([ 1, -1,  0, -1,  0])

    References
    ----------
    Thesis eq. 3.11: "1 forward move, -1 hitting the walls, 0 otherwise".
    """
    # A cancelled move earned +1 until issue 27: the robot then learnt that
    # pressing forward against a wall (closer than the radius, farther than the
    # 0.5 cm hit distance) pays like wandering, which eq. 3.11 does not say.
    forward = (np.asarray(action) == FORWARD) & ~np.asarray(blocked, dtype=bool)
    out: I64 = np.where(hit, -1, np.where(forward, 1, 0)).astype(np.int64)
    return out


def reward_light_attraction(light: I64) -> I64:
    """+1 when faced toward the light (state ``front``), else -1 (thesis 3.5)."""
    out: I64 = np.where(np.asarray(light) == 0, 1, -1).astype(np.int64)
    return out


def reward_light_search(
    action: I64, hit: NDArray[np.bool_], blocked: NDArray[np.bool_], light: I64
) -> I64:
    """Eq. 3.12: ``2 r_sw + r_la`` (``blocked`` as in ``reward_safe_wandering``).

    Examples
    --------
    >>> a = np.array([0, 0, 1, 1, 0, 0]); h = np.array([0, 0, 0, 0, 1, 1], dtype=bool)
    >>> reward_light_search(a, h, np.zeros(6, dtype=bool), np.array([0, 1, 0, 1, 0, 1])).tolist()
    [3, 1, 1, -1, -1, -3]
    """
    r_sw = reward_safe_wandering(action, hit, blocked)
    out: I64 = 2 * r_sw + reward_light_attraction(light)
    return out


def state_and_reward(
    task: Task,
    action: I64,
    bits: NDArray[np.bool_],
    hit: NDArray[np.bool_],
    light: I64,
    blocked: NDArray[np.bool_],
) -> tuple[I64, I64]:
    """The task's state and reward after ``action`` from the sensors read after it.

    ``blocked`` marks the moves the walls cancelled (``AliceSim.blocked``).
    """
    if task.name == "light-attraction":
        return light.astype(np.int64), reward_light_attraction(light)
    obstacle = obstacle_state(bits)
    if task.name == "safe-wandering":
        return obstacle, reward_safe_wandering(action, hit, blocked)
    return product_state(obstacle, light), reward_light_search(action, hit, blocked, light)
