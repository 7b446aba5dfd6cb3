"""``society_v0``: InsBots among cockroaches choosing a shelter (thesis ch. 2).

Description
-----------
A round arena 1 m across with a wall and two circular shelters 15 cm across
(identical, or one dark and one bright; positions, sizes and darkness are
configurable through ``env.society.params``).  The light under a shelter rises from its
centre to its border, so near the borders both shelters read as bright (thesis 2.4.1).
Cockroaches (*Periplaneta americana*) live inside the env: a correlated random walk
at 19 mm/s with wall following, pauses, and resting under shelters with the joining and
leaving rates of eqs 2.3-2.4 (robots counted as congeners); every parameter, with its
source, is in ``env.society.params``.  The InsBots are the agents.

Agents
------
``robot_0 ... robot_{R-1}`` (default 4 robots and 12 cockroaches; pure groups of
cockroaches have no agent and are run by ``env.society.sim.Society`` directly).

Action Space
------------
``Box(-40, 40, (2,), float32)``: the left and right wheel speeds in mm/s for one
step (``dt``, default 50 ms = InsBot's reactive cycle).  Differential drive, axle
30 mm.

Observation Space
-----------------
``Box(float32)`` of length ``14 + R``: the 12 IR proximity readings in [0, 1] (layout
and reading models for walls, cockroaches and robots in ``env.society.sensors``), the
two top photodiodes in [0, 1] (1 = open arena), then one entry per robot id: the side
(0 front, 1 right, 2 back, 3 left) on which that robot's IR ID message was heard this
step, or -1.

Starting State
--------------
Everybody uniformly in the open arena outside the shelters, headings uniform.

Rewards
-------
None (0.0): the society is a behaviour study, not a learning task.

Episode End
-----------
Truncation after ``duration_s`` simulated seconds (default 3 h, the thesis's
experiment length); no termination.

Infos
-----
``time_s``; ``under``: cockroaches and robots whose centre is under each shelter;
``sheltered``: individuals resting under each shelter (eqs 2.3-2.4's z).  Snapshots
of ``under`` every ``snapshot_s`` (default 60 s) are kept in ``env.snapshots``.

Arguments
---------
``n_cockroaches=12, n_robots=4, shelters="dark-bright"|"identical", duration_s=10800,
dt=0.05, snapshot_s=60, params=None (a SocietyParams), trails=False,
render_mode=None|"rgb_array"``.

Version History
---------------
v0: first version (issue 12).
"""

from __future__ import annotations

import dataclasses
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

from env.society import render
from env.society.params import SocietyParams, two_shelters
from env.society.sim import REST, Society
from swarmtree.errors import ConfigError

ENV_ID = "swarmtree/society-v0"
RENDER_MODES = ("rgb_array",)
Observation = NDArray[np.float32]


def make_params(
    shelters: str = "dark-bright", dt: float = 0.05, params: SocietyParams | None = None
) -> SocietyParams:
    """The model for a shelter condition: ``params`` with its shelters and ``dt`` set."""
    base = params if params is not None else SocietyParams()
    arena = dataclasses.replace(base.arena, shelters=two_shelters(shelters))
    return dataclasses.replace(base, arena=arena, dt=dt)


# PettingZoo ships no type information: ParallelEnv is Any to mypy.
class SocietyEnv(ParallelEnv[str, Observation, Observation]):  # type: ignore[misc]
    """The mixed society; see the module docstring."""

    metadata = {  # noqa: RUF012 (PettingZoo reads a class attribute)
        "name": "society_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        n_cockroaches: int = 12,
        n_robots: int = 4,
        shelters: str = "dark-bright",
        duration_s: float = 10800.0,
        dt: float = 0.05,
        snapshot_s: float = 60.0,
        params: SocietyParams | None = None,
        trails: bool = False,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(
                f"unknown render_mode {render_mode!r}; valid: {', '.join(RENDER_MODES)} or None"
            )
        if not isinstance(n_robots, int) or n_robots < 1:
            raise ConfigError(
                f"n_robots must be an integer >= 1, got {n_robots!r} (pure groups: use "
                "env.society.sim.Society)"
            )
        if not isinstance(n_cockroaches, int) or n_cockroaches < 0:
            raise ConfigError(f"n_cockroaches must be an integer >= 0, got {n_cockroaches!r}")
        if not duration_s > 0 or not snapshot_s > 0:
            raise ConfigError("duration_s and snapshot_s must be > 0 seconds")
        self.params = make_params(shelters, dt, params)
        self.n_cockroaches, self.n_robots = n_cockroaches, n_robots
        self.max_cycles = round(duration_s / dt)
        self.snapshot_every = max(1, round(snapshot_s / dt))
        self.render_mode = render_mode
        self.trails = trails
        self.possible_agents = [f"robot_{i}" for i in range(n_robots)]
        self.agents: list[str] = []
        low = np.concatenate([np.zeros(14), np.full(n_robots, -1.0)]).astype(np.float32)
        high = np.concatenate([np.ones(14), np.full(n_robots, 3.0)]).astype(np.float32)
        self._obs_space = {a: spaces.Box(low, high, dtype=np.float32) for a in self.possible_agents}
        top = self.params.robot.max_speed
        self._act_space = {
            a: spaces.Box(-top, top, (2,), dtype=np.float32) for a in self.possible_agents
        }
        self.np_random = np.random.default_rng()
        self.sim: Society | None = None
        self.cycles = 0
        self.snapshots: list[tuple[float, list[int], list[int]]] = []
        self._trail: deque[tuple[NDArray[np.float64], NDArray[np.float64]]] = deque(maxlen=600)

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of ``agent`` (the same object on every call)."""
        return self._obs_space[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The action space of ``agent`` (the same object on every call)."""
        return self._act_space[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Observation], dict[str, dict[str, Any]]]:
        """Start a trial; ``seed`` reseeds the env's generator."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.sim = Society(
            self.params, self.n_cockroaches, self.n_robots, 1, self.np_random, track_bouts=True
        )
        self.cycles = 0
        self.agents = list(self.possible_agents)
        self.snapshots = []
        self._trail.clear()
        self._snapshot()
        return self._observe(), {a: self._info() for a in self.agents}

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, Observation],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Advance one step (``dt``) with wheel speeds for every live robot."""
        if not self.agents or self.sim is None:
            raise RuntimeError("step() called with no live agents; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action given for {', '.join(missing)}; every robot needs one")
        wheels = np.zeros((1, self.n_robots, 2))
        for i, agent in enumerate(self.possible_agents):
            a = np.asarray(actions[agent], dtype=np.float64).reshape(-1)
            if a.shape != (2,) or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"invalid action {actions[agent]!r} for {agent}; valid: two finite wheel "
                    "speeds in mm/s"
                )
            wheels[0, i] = a
        self.sim.step(wheels)
        self.cycles += 1
        if self.cycles % self.snapshot_every == 0:
            self._snapshot()
        if self.trails:
            self._trail.append((self.sim.cxy[0].copy(), self.sim.rxy[0].copy()))
        truncated = self.cycles >= self.max_cycles
        agents = self.agents
        obs = self._observe()
        info = self._info()
        out = (
            obs,
            dict.fromkeys(agents, 0.0),
            dict.fromkeys(agents, False),
            dict.fromkeys(agents, truncated),
            {a: dict(info) for a in agents},
        )
        if truncated:
            self.agents = []
        return out

    def _observe(self) -> dict[str, Observation]:
        assert self.sim is not None
        obs = self.sim.observe()[0]
        return {a: obs[i].copy() for i, a in enumerate(self.possible_agents)}

    def _info(self) -> dict[str, Any]:
        assert self.sim is not None
        c, r = self.sim.occupancy()
        return {
            "time_s": round(self.sim.time, 6),
            "under": {"cockroaches": c[0].tolist(), "robots": r[0].tolist()},
            "sheltered": self.sim.sheltered()[0].tolist(),
        }

    def _snapshot(self) -> None:
        assert self.sim is not None
        c, r = self.sim.occupancy()
        self.snapshots.append((round(self.sim.time, 6), c[0].tolist(), r[0].tolist()))

    def render(self) -> NDArray[np.uint8] | None:
        """The top view as an RGB array (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        if self.sim is None:
            raise RuntimeError("render() called before reset()")
        return self.top_view()

    def top_view(self, pixels: int = 400) -> NDArray[np.uint8]:
        """Draw the current state from above (trails if the env keeps them)."""
        if self.sim is None:
            raise RuntimeError("top_view() called before reset()")
        sim, p = self.sim, self.params
        shelters = [(s.x, s.y, s.radius) for s in p.arena.shelters]
        light = [p.arena.light_centre(s.kind) for s in p.arena.shelters]
        return render.top_view(
            p.arena.radius,
            shelters,
            light,
            sim.cxy[0],
            sim.cmode[0] == REST,
            sim.rxy[0],
            sim.rphi[0],
            (p.robot.length, p.robot.width),
            p.cockroach.radius,
            list(self._trail)[::10],
            pixels,
        )

    def save_png(self, path: str | Path, pixels: int = 400) -> Path:
        """Write the top view as a PNG file."""
        return render.write_png(path, self.top_view(pixels))

    def close(self) -> None:
        """Nothing to release."""


def parallel_env(**kwargs: Any) -> SocietyEnv:
    """The parallel env; keyword arguments as ``SocietyEnv``."""
    return SocietyEnv(**kwargs)


def env(**kwargs: Any) -> pettingzoo.AECEnv[str, Observation, Observation | None]:
    """The AEC form of the env (PettingZoo's order-enforcing conversion)."""
    return parallel_to_aec(parallel_env(**kwargs))


raw_env = env

if ENV_ID not in pettingzoo.parallel_registry:
    pettingzoo.register("parallel", ENV_ID, entry_point="env.society_v0:parallel_env")
    pettingzoo.register("aec", ENV_ID, entry_point="env.society_v0:env")
