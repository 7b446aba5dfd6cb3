"""``alice_v0``: Alice micro-robots learning light-attraction, safe-wandering and
light-search (thesis ch. 3).

Description
-----------
Alice is a 22 x 21 x 20 mm robot with two wheels (up to 40 mm/s) and four IR
proximity sensors (front, front-left, front-right, rear) that also read ambient light
(thesis 3.4).  Every 200 ms (the learning cycle, thesis 3.5) each robot executes one
of three actions at full speed and reads its sensors.  The model is in
``env.alice``: the mazes as data (``mazes``, dimensions chosen and documented there:
the thesis gives none), the proximity reading curve, thresholds and the light model
(``params``, ``sensors``), the kinematics and containment (``sim``), the states and
rewards (``tasks``).  Robots are independent: they neither see nor block each other
(the thesis runs one robot; N robots are N runs in one maze, sharing the lamp).

Agents
------
``robot_0 ... robot_{N-1}`` (default 1).

Action Space
------------
``Discrete(3)``: 0 move-forward (8 mm), 1 turn-right, 2 turn-left (about 46 degrees
in place), each perturbed by 10% wheel noise.

Observation Space
-----------------
``Discrete(n)``: the task's discrete state (``env.alice.tasks``):
light-attraction 4 (the most illuminated side: 0 front, 1 front-left, 2 front-right,
3 rear), safe-wandering 15 (obstacle bits front 1, front-left 2, front-right 4, rear 8;
the all-blocked 15 read as 7), light-search 60 (``4 * obstacle + light``).

Starting State
--------------
Robot ``i`` at the maze's start pose ``i`` (cyclically): the thesis puts the robots
at the same positions at the start of each phase.  The lamp starts at the beginning
of its path and moves along it at 15 mm/s.

Rewards
-------
light-attraction: +1 when faced toward the light (front sensor brightest), else -1
(thesis 3.5).  safe-wandering: eq. 3.11, -1 when hitting (a proximity reading closer
than 0.5 cm), else +1 for a move-forward that moved (one the walls cancelled,
``infos["blocked"]``, is no forward move), else 0.  light-search: eq. 3.12,
``2 r_sw + r_la``.  Computed from the sensors read right after the action.

Episode End
-----------
Truncation after ``duration_s`` simulated seconds (default 1,800 s: the H maze's 30
minutes); no termination.

Infos
-----
``time_s``; ``hit``; ``blocked`` (the move was cancelled at a wall); ``obstacle_bits``
(4 booleans); ``light_side`` (0..3); ``proximity`` (4 readings, 0..255); ``xy``;
``heading``.

Arguments
---------
``task="safe-wandering"|"light-attraction"|"light-search"``, ``maze=None`` (the
task's: ``rectangle`` for light-attraction, ``cross`` otherwise; or ``h``),
``n_robots=1``, ``duration_s=1800.0``, ``params=None`` (an ``AliceParams``),
``trail=600`` (positions kept for the picture), ``render_mode=None|"rgb_array"``.

Version History
---------------
v0: first version (issue 14).  Issue 27: a move-forward cancelled at a wall earns 0
(eq. 3.11's "otherwise"), no longer +1; the name stays v0 (a fix of a defect).

Examples
--------
>>> from env import alice_v0
>>> env = alice_v0.parallel_env(task="light-search")
>>> obs, infos = env.reset(seed=1)
>>> int(env.observation_space("robot_0").n)
60
>>> obs, rewards, terms, truncs, infos = env.step({"robot_0": 0})
>>> rewards["robot_0"] in (-3, -1, 1, 3)
True
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pettingzoo
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from env.alice import render
from env.alice.mazes import get_maze
from env.alice.params import AliceParams
from env.alice.sim import AliceSim, Reading
from env.alice.tasks import N_ACTIONS, get_task, state_and_reward
from env.society.render import write_png
from swarmtree.errors import ConfigError

ENV_ID = "swarmtree/alice-v0"
RENDER_MODES = ("rgb_array",)
Observation = np.int64


# PettingZoo ships no type information: ParallelEnv is Any to mypy.
class AliceEnv(ParallelEnv[str, Observation, int]):  # type: ignore[misc]
    """Alice robots in a maze; see the module docstring."""

    metadata = {  # noqa: RUF012 (PettingZoo reads a class attribute)
        "name": "alice_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 5,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        task: str = "safe-wandering",
        maze: str | None = None,
        n_robots: int = 1,
        duration_s: float = 1800.0,
        params: AliceParams | None = None,
        trail: int = 600,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(
                f"unknown render_mode {render_mode!r}; valid: {', '.join(RENDER_MODES)} or None"
            )
        if not isinstance(n_robots, int) or isinstance(n_robots, bool) or n_robots < 1:
            raise ConfigError(f"n_robots must be an integer >= 1, got {n_robots!r}")
        if not isinstance(duration_s, int | float) or not duration_s > 0:
            raise ConfigError(f"duration_s must be > 0 seconds, got {duration_s!r}")
        if not isinstance(trail, int) or trail < 0:
            raise ConfigError(f"trail must be an integer >= 0, got {trail!r}")
        self.task = get_task(task)
        self.maze = get_maze(self.task.maze if maze is None else maze)
        self.params = params if params is not None else AliceParams()
        self.n_robots = n_robots
        self.max_cycles = max(1, round(duration_s / self.params.dt))
        self.render_mode = render_mode
        self.possible_agents = [f"robot_{i}" for i in range(n_robots)]
        self.agents: list[str] = []
        self._obs_space = {a: spaces.Discrete(self.task.n_states) for a in self.possible_agents}
        self._act_space = {a: spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        self.np_random = np.random.default_rng()
        self.sim: AliceSim | None = None
        self._trail: deque[NDArray[np.float64]] = deque(maxlen=trail)

    def observation_space(self, agent: str) -> spaces.Discrete:
        """The observation space of ``agent`` (the same object on every call)."""
        return self._obs_space[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space of ``agent`` (the same object on every call)."""
        return self._act_space[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Observation], dict[str, dict[str, Any]]]:
        """Put the robots at their start poses; ``seed`` reseeds the env's generator."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.sim = AliceSim(self.params, self.maze, self.n_robots, self.np_random)
        self.agents = list(self.possible_agents)
        self._trail.clear()
        self._trail.append(self.sim.xy.copy())
        reading = self.sim.sense()
        states, _ = state_and_reward(
            self.task,
            np.full(self.n_robots, 1),
            reading.bits,
            reading.hit,
            reading.light_state,
            np.zeros(self.n_robots, dtype=bool),
        )
        return self._split(states), self._infos(reading)

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, Observation],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Run one 200 ms learning cycle with an action for every live robot."""
        if not self.agents or self.sim is None:
            raise RuntimeError("step() called with no live agents; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action given for {', '.join(missing)}; every robot needs one")
        chosen = np.zeros(self.n_robots, dtype=np.int64)
        for i, agent in enumerate(self.possible_agents):
            a = actions[agent]
            if not isinstance(a, int | np.integer) or not 0 <= int(a) < N_ACTIONS:
                raise ValueError(
                    f"invalid action {a!r} for {agent}; valid: 0 move-forward, 1 turn-right, "
                    "2 turn-left"
                )
            chosen[i] = int(a)
        reading = self.sim.step(chosen)
        self._trail.append(self.sim.xy.copy())
        states, rewards = state_and_reward(
            self.task, chosen, reading.bits, reading.hit, reading.light_state, self.sim.blocked
        )
        truncated = self.sim.cycles >= self.max_cycles
        agents = self.agents
        out = (
            self._split(states),
            {a: float(rewards[i]) for i, a in enumerate(agents)},
            dict.fromkeys(agents, False),
            dict.fromkeys(agents, truncated),
            self._infos(reading),
        )
        if truncated:
            self.agents = []
        return out

    def _split(self, states: NDArray[np.int64]) -> dict[str, Observation]:
        return {a: np.int64(states[i]) for i, a in enumerate(self.possible_agents)}

    def _infos(self, reading: Reading) -> dict[str, dict[str, Any]]:
        assert self.sim is not None
        sim = self.sim
        return {
            a: {
                "time_s": round(sim.time, 6),
                "hit": bool(reading.hit[i]),
                "blocked": bool(sim.blocked[i]),
                "obstacle_bits": reading.bits[i].tolist(),
                "light_side": int(reading.light_state[i]),
                "proximity": reading.proximity[i].tolist(),
                "xy": sim.xy[i].tolist(),
                "heading": float(sim.heading[i]),
            }
            for i, a in enumerate(self.possible_agents)
        }

    def render(self) -> NDArray[np.uint8] | None:
        """The top view as an RGB array (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        return self.top_view()

    def top_view(self, pixels: int = 400) -> NDArray[np.uint8]:
        """Draw the maze, the lamp (tasks with light), the robots and their trails."""
        if self.sim is None:
            raise RuntimeError("top_view() called before reset()")
        sim = self.sim
        return render.top_view(
            self.maze,
            sim.xy,
            sim.heading,
            self.params.robot.radius,
            sim.lamp() if self.task.light else None,
            list(self._trail),
            pixels,
        )

    def save_png(self, path: str | Path, pixels: int = 400) -> Path:
        """Write the top view as a PNG file."""
        return write_png(path, self.top_view(pixels))

    def close(self) -> None:
        """Nothing to release."""


def parallel_env(**kwargs: Any) -> AliceEnv:
    """The parallel env; keyword arguments as ``AliceEnv``."""
    return AliceEnv(**kwargs)


def env(**kwargs: Any) -> pettingzoo.AECEnv[str, Observation, int | None]:
    """The AEC form of the env (PettingZoo's order-enforcing conversion)."""
    return parallel_to_aec(parallel_env(**kwargs))


raw_env = env

if ENV_ID not in pettingzoo.parallel_registry:
    pettingzoo.register("parallel", ENV_ID, entry_point="env.alice_v0:parallel_env")
    pettingzoo.register("aec", ENV_ID, entry_point="env.alice_v0:env")
