"""The InsBot controller: perception, arbitration and motor schema for a batch of robots.

``InsBotController.act`` maps the observations of ``n`` robots to their wheel
speeds for one reactive cycle (thesis: 50 ms), every step vectorised over the
robots:

1. perceptual schema (``agents.insbot.perception``): cockroaches, walls and
   obstacles per side, the shelter type, the log of robots heard;
2. arbitration (``agents.insbot.arbiter``): robots whose behaviour is over
   draw a new one from their decision cell of the probability table;
3. motor schema (``agents.insbot.motor``): the behaviour of each robot's state
   (fused by weights) gives a force, mapped to wheel speeds by eq. 2.6.

Observation of one robot (the env's public API): float32 of length ``14 + R``:
``[0:12]`` IR proximity readings (``3 * side + k``, sides 0 front, 1 right, 2
back, 3 left; ``k = 1`` the top sensor), ``[12:14]`` the two photodiodes,
``[14:14 + R]`` per robot id the side that heard its IR message this cycle or
-1 (see ``agents.insbot.perception``).  Action: float32 ``(left, right)`` wheel
speeds in mm/s (the env clips them to [-40, 40]); differential drive with a 30
mm axle, turning at ``(v_right - v_left) / 30`` rad/s, counter-clockwise
positive.

Two readings of ours:

* the neighbour count of a decision is the number of sides with a cockroach
  plus the robots heard within the log's window, capped at 4 (">= 4").  A robot
  seen as a cockroach and also heard counts twice; with the env's models robots
  look like walls, not cockroaches, so this is rare;
* robots close by look like walls (thesis Fig. 2.7), which would put every
  member of an aggregate "at the periphery".  A side on which a robot was heard
  within ``robot_mask_s`` seconds is therefore not taken for a wall.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from agents.insbot.arbiter import MOVING, STOPPED, TURNING, Arbiter, escape_angle
from agents.insbot.motor import MotorParams, Percept, fuse, to_wheels
from agents.insbot.perception import (
    N_IR,
    N_SIDES,
    FloatArray,
    IntArray,
    IrThresholds,
    NeighbourLog,
    ShelterThresholds,
    calibrate,
    detect,
    row_count,
    sensor_planes,
    shelter_type,
    side_bits,
)
from agents.insbot.table import (
    PERIPHERY,
    ProbabilityTable,
    load_default_table,
    load_table,
    swap_dark_bright,
)
from swarmtree.errors import ConfigError

OBS_FIXED = N_IR + 2
"""Observation entries before the per-robot message entries."""
PREFERENCES = ("dark", "bright")


def _default_centre_move() -> dict[str, float]:
    return {"obstacle_avoidance": 1.0}


def _default_periphery_move() -> dict[str, float]:
    return {"wall_following": 1.0, "cockroach_avoidance": 1.0}


def _default_turning() -> dict[str, float]:
    return {"turn_in_place": 1.0}


@dataclass(frozen=True)
class InsBotConfig:
    """Configuration of ``InsBotController``."""

    cycle_s: float = 0.05
    """Reactive cycle in seconds (thesis: 50 ms)."""
    decision_s: float = 0.5
    """Decision period ΔT of the arbiter (thesis: 500 ms); a whole number of cycles."""
    cruise_speed: float = 17.6
    """Wheel speed in mm/s of move-forward (thesis sec. 2.5.2)."""
    turn_speed: float = 30.0
    """Wheel speed in mm/s of turn-in-place and wall-avoidance (ours): 2 rad/s."""
    max_speed: float = 40.0
    """Fastest wheel speed commanded, mm/s (the env's limit); eq. 2.6 scales down to it."""
    k: float = 2.0
    """Torque arm ratio ``L'/L`` of eq. 2.6 (thesis: 2)."""
    axle_mm: float = 30.0
    """Distance between the wheels, for the turning rate of the commands."""
    gains: MotorParams = field(default_factory=MotorParams)
    """Gains of the object behaviours; its ``forward`` and ``turn`` are replaced by
    the forces of ``cruise_speed`` and ``turn_speed``."""
    centre_move: Mapping[str, float] = field(default_factory=_default_centre_move)
    """Behaviour weights of *moving* in the centre (obstacle-avoidance forward move)."""
    periphery_move: Mapping[str, float] = field(default_factory=_default_periphery_move)
    """Behaviour weights of *moving* at the periphery (wall-following)."""
    turning: Mapping[str, float] = field(default_factory=_default_turning)
    """Behaviour weights of *turning* (turn-in-place and wall-avoidance)."""
    ir: IrThresholds = field(default_factory=IrThresholds)
    """Thresholds of cockroach, wall and obstacle detection."""
    shelter: ShelterThresholds = field(default_factory=ShelterThresholds)
    """Shelter thresholds until ``InsBotController.calibrate`` is called."""
    log_size: int = 8
    """Records of each robot's log table (L)."""
    log_window_s: float = 5.0
    """Time window T of the log table: robots heard within it are neighbours."""
    robot_mask_s: float = 1.0
    """A side a robot was heard on within this many seconds is not a wall (0: off)."""
    turn_angle_deg: tuple[float, float] = (30.0, 180.0)
    """Range of turn-in-place angles in degrees, drawn uniformly (direction random)."""
    table: ProbabilityTable | str | Path | None = None
    """The probability table, or the path of its JSON file; None: the committed default."""
    prefer: str = "dark"
    """Shelter the robot prefers: "dark" uses the table as is, "bright" swaps its
    dark and bright cells (thesis sec. 2.5)."""

    def __post_init__(self) -> None:
        for name in ("cycle_s", "decision_s", "cruise_speed", "turn_speed", "max_speed"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("k", "axle_mm", "log_window_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        ratio = self.decision_s / self.cycle_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ConfigError(
                f"decision_s must be a whole number (>= 1) of cycles of {self.cycle_s} s, "
                f"got {self.decision_s!r}"
            )
        if self.cruise_speed > self.max_speed or self.turn_speed > self.max_speed:
            raise ConfigError(
                f"cruise_speed and turn_speed may not exceed max_speed {self.max_speed}"
            )
        if not (isinstance(self.log_size, int) and self.log_size >= 1):
            raise ConfigError(f"log_size must be an integer >= 1, got {self.log_size!r}")
        if not self.robot_mask_s >= 0:
            raise ConfigError(f"robot_mask_s must be >= 0, got {self.robot_mask_s!r}")
        low, high = self.turn_angle_deg
        if not 0 <= low <= high <= 360:
            raise ConfigError(f"turn_angle_deg needs 0 <= low <= high <= 360, got {low}, {high}")
        if self.prefer not in PREFERENCES:
            raise ConfigError(f"unknown prefer {self.prefer!r}; valid: {', '.join(PREFERENCES)}")
        for name in ("centre_move", "periphery_move", "turning"):
            fuse(getattr(self, name))  # raises ConfigError naming the valid behaviours

    @property
    def decision_cycles(self) -> int:
        """Reactive cycles per decision (10 by default)."""
        return round(self.decision_s / self.cycle_s)

    def motor_params(self) -> MotorParams:
        """``gains`` with the forces of the cruise and turning speeds (eq. 2.6)."""
        return dataclasses.replace(
            self.gains, forward=2.0 * self.cruise_speed, turn=2.0 * self.turn_speed / self.k
        )

    def resolve_table(self) -> ProbabilityTable:
        """The table of the robot's preference (file loaded, dark and bright swapped)."""
        if self.table is None:
            table = load_default_table()
        elif isinstance(self.table, ProbabilityTable):
            table = self.table
        else:
            table = load_table(self.table)
        return swap_dark_bright(table) if self.prefer == "bright" else table


def _read_only(array: NDArray[np.generic]) -> NDArray[np.generic]:
    view = array.view()
    view.flags.writeable = False
    return view


class InsBotController:
    """Behaviour-based controller of ``n_robots`` InsBots (thesis sec. 2.4).

    Parameters
    ----------
    config
        The controller's configuration.
    n_robots
        Batch size ``n`` (for example 1,000 trials x 4 robots).
    rng
        Source of every random draw; the same seed gives the same actions.

    Examples
    --------
    >>> ctrl = InsBotController(InsBotConfig(), 2, np.random.default_rng(0))
    >>> obs = np.zeros((2, 14 + 2), np.float32)
    >>> obs[:, 12:14] = 1.0
    >>> obs[:, 14:] = -1
    >>> ctrl.act(obs).shape
    (2, 2)
    """

    def __init__(self, config: InsBotConfig, n_robots: int, rng: np.random.Generator) -> None:
        if not (isinstance(n_robots, int) and n_robots >= 1):
            raise ConfigError(f"n_robots must be an integer >= 1, got {n_robots!r}")
        self.config = config
        self.n = n_robots
        self.rng = rng
        self.table = config.resolve_table()
        self.motor = config.motor_params()
        self.shelter_thresholds = config.shelter
        self._behaviours = {
            "centre": fuse(config.centre_move),
            "periphery": fuse(config.periphery_move),
            "turning": fuse(config.turning),
        }
        self.log = NeighbourLog(n_robots, config.log_size, config.log_window_s)
        self.arbiter = Arbiter(
            self.table,
            n_robots,
            rng,
            decision_cycles=config.decision_cycles,
            turn_range=(
                math.radians(config.turn_angle_deg[0]),
                math.radians(config.turn_angle_deg[1]),
            ),
        )
        self.cycle = 0
        self._neighbours: IntArray = np.zeros(n_robots, dtype=np.int64)
        self._periphery = np.zeros(n_robots, dtype=np.bool_)
        self._shelter: IntArray = np.zeros(n_robots, dtype=np.int64)

    def reset(self) -> None:
        """Start a new trial: arbiter, log table and clock back to their initial state."""
        self.arbiter.reset()
        self.log.reset()
        self.cycle = 0
        self._neighbours.fill(0)
        self._periphery.fill(False)
        self._shelter.fill(0)

    def calibrate(self, open_light: float, bright_centre: float, dark_centre: float) -> None:
        """Set the shelter thresholds from three light readings (thesis sec. 2.3.3)."""
        self.shelter_thresholds = calibrate(open_light, bright_centre, dark_centre)

    @property
    def state(self) -> NDArray[np.generic]:
        """``(n,)`` state per robot: 0 random-decision, 1 moving, 2 turning, 3 stopped."""
        return _read_only(self.arbiter.state)

    @property
    def cell(self) -> NDArray[np.generic]:
        """``(n, 3)`` last decision cell: position (0 periphery, 1 centre), shelter, class."""
        return _read_only(self.arbiter.cell)

    @property
    def decisions(self) -> NDArray[np.generic]:
        """``(n,)`` decisions taken per robot since the reset."""
        return _read_only(self.arbiter.decisions)

    @property
    def neighbours(self) -> NDArray[np.generic]:
        """``(n,)`` neighbour count (0..4) perceived in the last cycle."""
        return _read_only(self._neighbours)

    @property
    def periphery(self) -> NDArray[np.generic]:
        """``(n,)`` whether each robot perceived the periphery in the last cycle."""
        return _read_only(self._periphery)

    @property
    def shelter(self) -> NDArray[np.generic]:
        """``(n,)`` shelter type (0 none, 1 bright, 2 dark) perceived in the last cycle."""
        return _read_only(self._shelter)

    def needs_ir(self) -> NDArray[np.bool_]:
        """``(n,)``: the robots whose next ``act`` reads their IR readings.

        A stopped robot reads them only when it decides (its stop ends or is renewed
        at a decision); until then it outputs zero whatever it sees.  A batched
        simulator may skip computing the IR of the others (their entries are then
        ignored): the actions are the same, bit for bit.
        """
        arbiter = self.arbiter
        needs: NDArray[np.bool_] = (arbiter.state != STOPPED) | (arbiter.remaining <= 0)
        return needs

    def act(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        """Wheel speeds ``(n, 2)`` (left, right; mm/s) for one cycle of observations.

        Parameters
        ----------
        obs
            ``(n, 14 + R)`` observations (module docstring).
        """
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[0] != self.n or obs.shape[1] <= OBS_FIXED:
            raise ConfigError(
                f"observations must have shape ({self.n}, 14 + R) with R >= 1, got {obs.shape}"
            )
        cfg, arbiter = self.config, self.arbiter
        now = self.cycle * cfg.cycle_s
        planes = sensor_planes(obs[:, :N_IR])
        self.log.update(obs[:, OBS_FIXED:], now)
        seen = detect(planes, cfg.ir)
        if cfg.robot_mask_s > 0:
            robots = side_bits(self.log.side_mask(now, cfg.robot_mask_s)) > 0
            wall = seen.wall & ~robots
        else:
            robots = np.zeros((self.n, N_SIDES), dtype=np.bool_)
            wall = seen.wall
        periphery = row_count(wall) > 0
        shelter = shelter_type(obs[:, N_IR:OBS_FIXED], self.shelter_thresholds)
        neighbours = np.minimum(row_count(seen.cockroach) + self.log.count(now), 4)
        self._neighbours[:], self._periphery[:], self._shelter[:] = neighbours, periphery, shelter

        def escape(rows: IntArray) -> FloatArray:
            return escape_angle(planes[1][rows] * wall[rows])

        arbiter.step(periphery, shelter, neighbours, escape)

        state = arbiter.state
        direction = np.copysign(1.0, arbiter.target)
        percept = Percept(planes, seen.cockroach, wall, seen.obstacle, robots, direction)
        moving = state == MOVING
        turning = state == TURNING
        at_wall = arbiter.cell[:, 0] == PERIPHERY
        rx, ry = np.zeros(self.n), np.zeros(self.n)
        # Each behaviour runs on the whole batch (cheaper than gathering its rows) and
        # only when some robot uses it; the groups are disjoint, so masked sums select.
        for name, mask in (
            ("centre", moving & ~at_wall),
            ("periphery", moving & at_wall),
            ("turning", turning),
        ):
            if mask.any():
                bx, by = self._behaviours[name](percept, self.motor)
                rx += bx * mask
                ry += by * mask
        wheels = to_wheels(rx, ry, cfg.k, cfg.max_speed)
        rotation = (wheels[:, 1] - wheels[:, 0]) * (cfg.cycle_s / cfg.axle_mm)
        if turning.any():
            # The last cycle of a turn turns only by what is left of its angle.
            full = np.abs(rotation)
            left = arbiter.turn_left()
            scale = np.where(turning & (full > left), left / np.maximum(full, 1e-12), 1.0)
            wheels *= scale[:, None]
            rotation *= scale
        arbiter.advance(rotation)
        self.cycle += 1
        return wheels.astype(np.float32)
