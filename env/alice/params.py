"""Every parameter of the simulated Alice robot, each with its source.

Units: millimetres, seconds, radians.  *thesis* marks a value from chapter 3 (section
given); *chosen* marks a value the thesis does not give, picked to be plausible for a
2 cm robot and documented here.

References
----------
Thesis 3.4 (the robot), 3.5 (light-attraction, the 200 ms cycle), 3.6 (safe-wandering,
hitting is "getting closer than 0.5 cm to the walls").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from swarmtree.errors import ConfigError

SENSOR_NAMES = ("front", "front-left", "front-right", "rear")
"""The four IR proximity sensors, in bit order (thesis 3.6)."""


@dataclass(frozen=True)
class RobotParams:
    """Alice's body and differential drive (thesis 3.4)."""

    length: float = 22.0
    """mm (thesis 3.4: 22 x 21 x 20 mm)."""
    width: float = 21.0
    """mm (thesis 3.4)."""
    radius: float = 11.0
    """mm: the body as a disc for walls and sensors (chosen: half the length)."""
    max_speed: float = 40.0
    """mm/s per wheel (thesis 3.4: "up to 40 mm/s"); every action runs at it ("with the
    fastest speed", thesis 3.5)."""
    axle: float = 20.0
    """mm between the wheels (chosen: just under the width).  A turn at full speed
    rotates 2 * 40 / 20 = 4 rad/s, so 0.8 rad (46 degrees) per cycle."""
    wheel_noise: float = 0.1
    """Relative standard deviation of each wheel's speed per cycle (chosen: watch motors
    driven by phase delays are imprecise; without noise the tasks are deterministic)."""
    sensor_angles: tuple[float, float, float, float] = (
        0.0,
        math.pi / 4,
        -math.pi / 4,
        math.pi,
    )
    """Directions of front, front-left, front-right and rear sensors from the heading
    (thesis 3.4 names them; the 45 degrees are chosen)."""

    def __post_init__(self) -> None:
        for name in ("length", "width", "radius", "max_speed", "axle"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"robot {name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.wheel_noise < 1:
            raise ConfigError(f"robot wheel_noise must be in [0, 1), got {self.wheel_noise}")
        if len(self.sensor_angles) != 4:
            raise ConfigError("robot sensor_angles must hold four angles")


@dataclass(frozen=True)
class ProximityParams:
    """The IR proximity reading as a function of distance (chosen model).

    ``reading(d) = floor(full * (d0 / (d + d0))^2)`` for ``d <= range`` (mm from the
    body's edge to the wall along the sensor's ray), else 0: an 8-bit A/D value falling
    off as the square of distance, as reflected IR does.  The critic and the state
    compare readings with the readings at ``hit_distance`` and ``obstacle_distance``,
    as the robot compares its sensor values with thresholds (thesis 3.6).
    """

    full: int = 255
    """Reading at contact (8-bit A/D converter)."""
    d0: float = 10.0
    """mm: the reading is a quarter of ``full`` at d0."""
    range: float = 60.0
    """mm beyond which the reading is 0 (chosen: a few centimetres, as small IR
    proximity sensors)."""
    hit_distance: float = 5.0
    """mm: closer than this is "hitting" (thesis 3.6: 0.5 cm)."""
    obstacle_distance: float = 25.0
    """mm: an obstacle bit is set closer than this (chosen: a little more than the
    robot's size, so the robot sees a wall before it must turn away)."""

    def __post_init__(self) -> None:
        if not 0 < self.full <= 255:
            raise ConfigError(f"proximity full must be in 1..255, got {self.full}")
        if not 0 < self.hit_distance < self.obstacle_distance < self.range:
            raise ConfigError(
                "proximity distances must satisfy 0 < hit_distance < obstacle_distance < range"
            )
        if not self.d0 > 0:
            raise ConfigError(f"proximity d0 must be > 0 mm, got {self.d0}")


@dataclass(frozen=True)
class LightParams:
    """The light source and the ambient-light reading of the IR sensors (chosen model).

    A sensor pointing along the horizontal unit vector ``u`` reads
    ``power * max(0, u . v / |v|) / |v|^2 + ambient`` with ``v`` the vector from the
    robot to the lamp, which hangs ``height`` above the floor.  The most illuminated
    side is the sensor with the largest reading, so the front sensor wins when the lamp
    lies within 22.5 degrees of the heading.  Walls cast no shadow (they are low).
    """

    height: float = 80.0
    """mm above the floor (chosen)."""
    power: float = 1.0e6
    """Arbitrary units (chosen; only the argmax matters to the tasks)."""
    ambient: float = 1.0
    """Uniform background light (chosen)."""
    speed: float = 15.0
    """mm/s of the lamp along its path (chosen: the thesis moves it by hand; slower than
    the robot's 40 mm/s, so the robot can follow)."""

    def __post_init__(self) -> None:
        for name in ("height", "power", "speed"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"light {name} must be > 0, got {getattr(self, name)}")
        if self.ambient < 0:
            raise ConfigError(f"light ambient must be >= 0, got {self.ambient}")


@dataclass(frozen=True)
class AliceParams:
    """The whole model: robot, proximity sensors, light, learning cycle."""

    robot: RobotParams = field(default_factory=RobotParams)
    proximity: ProximityParams = field(default_factory=ProximityParams)
    light: LightParams = field(default_factory=LightParams)
    dt: float = 0.2
    """Seconds per learning cycle (thesis 3.5: 200 ms, 5 Hz)."""

    def __post_init__(self) -> None:
        if not 0 < self.dt <= 1.0:
            raise ConfigError(f"dt must be in (0, 1] s, got {self.dt}")
        # A move shorter than the body's diameter cannot jump over a wall of zero
        # thickness (see ``sim``): the wheel noise is clipped at 3 standard deviations.
        step = self.robot.max_speed * (1 + 3 * self.robot.wheel_noise) * self.dt
        if step >= 2 * self.robot.radius:
            raise ConfigError(
                f"one cycle moves up to {step:.1f} mm, not less than the body's diameter "
                f"{2 * self.robot.radius} mm: lower dt or max_speed"
            )
