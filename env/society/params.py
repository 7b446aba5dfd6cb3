"""Every parameter of the mixed society, each with its source.

Units: millimetres, seconds, radians.  ``source`` notes say where a value comes from:
*thesis* (a section of chapter 2), *chosen* (not in the thesis; a plausible value we
picked and document), or *fitted* (calibrated here by simulation on O1 to O3, with the
command that refits it; O4 is never used in a fit).

References
----------
Thesis ch. 2: 2.2.3 (eqs 2.1-2.4), 2.2.5 (the arena), 2.3 and 2.4.1 (InsBot and its
sensors), 2.5.2 (Table 2.1, speeds).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from swarmtree.errors import ConfigError

KINDS = ("dark", "bright")
"""Shelter kinds; ``identical`` shelters are two of the same kind (dark by default)."""


@dataclass(frozen=True)
class ShelterParams:
    """One circular shelter hung above the floor (thesis 2.2.5, 2.4.1)."""

    x: float
    """Centre, mm from the arena's centre."""
    y: float
    """Centre, mm."""
    kind: str = "dark"
    """``dark`` or ``bright`` (fewer plastic layers); sets the light and the leaving rate."""
    radius: float = 75.0
    """mm; 15 cm across (issue 12; Halloy et al. 2007 used 15 cm shelters)."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"shelter kind {self.kind!r} is not valid; valid: dark, bright")
        if not self.radius > 0:
            raise ConfigError(f"shelter radius must be > 0 mm, got {self.radius}")


@dataclass(frozen=True)
class ArenaParams:
    """The round arena and its light (thesis 2.2.5 and 2.4.1 "Shelter Detection")."""

    radius: float = 500.0
    """mm: a disc 1 m across (thesis 2.2.5)."""
    shelters: tuple[ShelterParams, ...] = (
        ShelterParams(-250.0, 0.0, "dark"),
        ShelterParams(250.0, 0.0, "bright"),
    )
    """The shelters; positions chosen (the thesis does not give them): on a diameter,
    halfway between the centre and the wall."""
    light_open: float = 1.0
    """Light reading in the open arena (normalised)."""
    light_centre_dark: float = 0.2
    """Light at the centre of a dark shelter (chosen)."""
    light_centre_bright: float = 0.5
    """Light at the centre of a bright shelter (chosen)."""
    light_border: float = 0.8
    """Light at a shelter's border: the light rises linearly from the centre to the
    border, so the outer part of a dark shelter reads like the centre of a bright one
    (thesis 2.4.1: "some regions have the same luminosity under both shelters")."""

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ConfigError(f"arena radius must be > 0 mm, got {self.radius}")
        for s in self.shelters:
            if (s.x**2 + s.y**2) ** 0.5 + s.radius > self.radius:
                raise ConfigError(
                    f"shelter at ({s.x}, {s.y}) with radius {s.radius} mm does not fit in an "
                    f"arena of radius {self.radius} mm"
                )
        if not 0 <= self.light_centre_dark <= self.light_centre_bright <= self.light_border:
            raise ConfigError(
                "light levels must satisfy 0 <= dark centre <= bright centre <= border"
            )

    def light_centre(self, kind: str) -> float:
        """Light at the centre of a shelter of ``kind``."""
        return self.light_centre_dark if kind == "dark" else self.light_centre_bright


def two_shelters(condition: str, spacing: float = 250.0) -> tuple[ShelterParams, ...]:
    """The shelters of a condition: ``identical`` (two dark) or ``dark-bright``."""
    if condition == "identical":
        kinds = ("dark", "dark")
    elif condition == "dark-bright":
        kinds = ("dark", "bright")
    else:
        raise ConfigError(f"unknown shelter condition {condition!r}; valid: identical, dark-bright")
    return (ShelterParams(-spacing, 0.0, kinds[0]), ShelterParams(spacing, 0.0, kinds[1]))


@dataclass(frozen=True)
class CockroachParams:
    """Periplaneta americana as the env moves it.

    Outside shelters an individual walks a correlated random walk and follows the wall
    when it meets it (thigmotaxis); it may pause.  Under shelter ``i`` a walking
    individual stops at the rate of eq. 2.3, ``K (1 - z_i / C)``, and a resting one
    leaves at the rate of eq. 2.4, ``theta_i / (1 + lam (z_i / C)^f)``, where ``z_i``
    counts the *other* individuals resting under shelter ``i`` (robots included: they
    are congeners), so that ``theta_i`` is the lone leaving rate of Table 2.1.  An
    individual that has just left cannot stop again under the same shelter before it
    has walked out of it.
    """

    speed: float = 19.04
    """mm/s (thesis 2.5.2: 19.04 +- 2.5 mm/s in the calm phase)."""
    radius: float = 10.0
    """mm: the body as a disc for sensing and the wall (chosen; bodies are 24-44 mm
    long, thesis 2.4.1)."""
    rotational_diffusion: float = 0.2
    """rad^2/s of the heading's random walk (chosen: a persistence length of about
    2 * speed / 0.2 = 19 cm)."""
    wall_leave_rate: float = 0.05
    """Per second, a wall-following individual turns back into the arena (chosen)."""
    pause_rate: float = 0.01
    """Per second, a walking individual outside shelters pauses (chosen)."""
    pause_end_rate: float = 0.1
    """Per second, a pause outside shelters ends (chosen: 10 s pauses)."""
    join_rate: float = 0.4
    """K of eq. 2.3, per second while walking under a shelter (fitted, with ``lam``, on
    O2-O3: see ``docs/results/chapter2/calibration.csv``)."""
    capacity: float = 20.0
    """C of eqs 2.3-2.4: individuals a shelter holds, the same for every shelter
    (chosen: above the group of 16, so a shelter can take the whole group)."""
    lam: float = 5000.0
    """lambda of eq. 2.4 (fitted on O2-O3, see ``join_rate``)."""
    f: float = 2.0
    """f of eq. 2.4, the inter-attraction exponent (chosen: 2, as Ame et al. 2006;
    f = 3 fitted no better)."""
    theta_dark: float = 0.00624
    """theta of eq. 2.4 under a dark shelter, per second (fitted: Table 2.1's 0.006 is
    the rate of leaving the shelter, measured here from stopping under it to walking
    out of its disc; a lone individual takes about 6 s to walk out, so
    1 / theta = 1 / 0.006 - 6.3 s)."""
    theta_bright: float = 0.0362
    """theta of eq. 2.4 under a bright shelter, per second (fitted as ``theta_dark``:
    1 / theta = 1 / 0.030 - 5.7 s)."""

    def __post_init__(self) -> None:
        for name in (
            "speed",
            "radius",
            "capacity",
            "theta_dark",
            "theta_bright",
            "pause_end_rate",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(f"cockroach {name} must be > 0, got {getattr(self, name)}")
        for name in ("rotational_diffusion", "wall_leave_rate", "pause_rate", "join_rate", "lam"):
            if getattr(self, name) < 0:
                raise ConfigError(f"cockroach {name} must be >= 0, got {getattr(self, name)}")

    def theta(self, kind: str) -> float:
        """The lone leaving rate under a shelter of ``kind``."""
        return self.theta_dark if kind == "dark" else self.theta_bright


@dataclass(frozen=True)
class RobotParams:
    """InsBot's body, wheels and IR link (thesis 2.3, 2.4.1, 2.5.1)."""

    length: float = 41.0
    """mm, along the heading (thesis 2.3: 41 x 30 x 19 mm)."""
    width: float = 30.0
    """mm; also the wheel axle."""
    max_speed: float = 40.0
    """mm/s per wheel (thesis 2.3: "can move up to 4 cm/s")."""
    body_radius: float = 18.0
    """mm: the body as a disc for other robots' sensors and for the wall (chosen)."""
    link_rate: float = 7.0
    """Messages per second at the closest range (thesis 2.5.1: at most 7 Hz)."""
    link_range_side: float = 225.0
    """mm, left/right (thesis 2.5.1: 22.5 cm)."""
    link_range_front: float = 150.0
    """mm, front/back (thesis 2.5.1: 15 cm)."""

    def __post_init__(self) -> None:
        for name in ("length", "width", "max_speed", "body_radius", "link_range_side"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"robot {name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class SocietyParams:
    """The whole model: arena, cockroaches, robots, time step."""

    arena: ArenaParams = field(default_factory=ArenaParams)
    cockroach: CockroachParams = field(default_factory=CockroachParams)
    robot: RobotParams = field(default_factory=RobotParams)
    dt: float = 0.05
    """Seconds per step: InsBot's reactive cycle (thesis 2.4.2: 50 ms)."""

    def __post_init__(self) -> None:
        if not 0 < self.dt <= 1.0:
            raise ConfigError(f"dt must be in (0, 1] s, got {self.dt}")
