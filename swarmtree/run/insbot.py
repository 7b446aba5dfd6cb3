"""The InsBot a robot process runs: its controller, calibrated in a society arena.

The probability table is derived from the env's cockroach model (thesis 2.4.2) with
the InsBot's own lone leaving rates (``InsBotModel``), and the controller is
calibrated as the thesis's robots were (2.3.3).  The chapter-2 reproduction
(``lab.chapter2``) and a hosted society game's robots (``broker.player``) both
build their controllers here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.insbot import table as insbot_table
from agents.insbot.controller import InsBotConfig, InsBotController
from env.society.params import SocietyParams
from env.society.sim import Society
from env.society_v0 import make_params


@dataclass(frozen=True)
class InsBotModel:
    """How the InsBot's probability table is derived from the cockroach model.

    The table's rates are the cockroach model's (``env.society.params``), except the
    lone leaving rates: the thesis measured different ones for its robots (Table 2.1:
    InsBot 0.021 bright, 0.008 dark against the cockroach's 0.030 and 0.006), so the
    robot's ``theta`` values are fitted here so that a lone simulated InsBot's residence
    matches Table 2.1's InsBot row (``python -m lab.chapter2 fit-insbot``).
    """

    theta_bright: float = 0.081
    """Lone leaving rate of the table under a bright shelter, per second (fitted:
    ``docs/results/chapter2/insbot_fit.csv``; far above Table 2.1's 0.021 because a
    robot that leaves its stop may stop again before it is out of the shelter)."""
    theta_dark: float = 0.0047
    """Lone leaving rate of the table under a dark shelter, per second (fitted; the
    fit's last step extrapolated linearly from its iterations: a robot in the outer
    part of a dark shelter reads it as bright and uses the bright entries)."""
    turn_rate: float = 0.25
    """Per second, a moving robot in the centre starts a turn (chosen)."""
    crowd: float = 4.0
    """How many neighbours the table's class "4 or more" stands for in eqs 2.3-2.4
    (``agents.insbot.table.derive_table``)."""


def derive_robot_table(
    params: SocietyParams, model: InsBotModel = InsBotModel()
) -> insbot_table.ProbabilityTable:
    """The InsBot probability table from the env's cockroach model (issue 12, 2.4.2)."""
    c = params.cockroach
    return insbot_table.derive_table(
        theta_bright=model.theta_bright,
        theta_dark=model.theta_dark,
        lam=c.lam,
        f=c.f,
        capacity=c.capacity,
        join_rate=c.join_rate,
        stop_rate_open=c.pause_rate,
        theta_open=c.pause_end_rate,
        wall_leave_rate=c.wall_leave_rate,
        turn_rate=model.turn_rate,
        crowd=model.crowd,
    )


def calibration_readings(params: SocietyParams) -> tuple[float, float, float]:
    """The calibration step (thesis 2.3.3): photodiodes in the open and at the centres.

    A robot is placed in the open arena, then at the centre of a bright and of a dark
    shelter of the ``dark-bright`` arena, and its two photodiodes are averaged.
    """
    p = make_params("dark-bright", params.dt, params)
    sim = Society(p, 0, 1, 1, np.random.default_rng(0))
    readings = []
    for x, y in ((0.0, -400.0), (p.arena.shelters[1].x, 0.0), (p.arena.shelters[0].x, 0.0)):
        sim.rxy[0, 0] = (x, y)
        sim.rphi[0, 0] = 0.0
        readings.append(float(sim.observe()[0, 0, 12:14].mean()))
    return readings[0], readings[1], readings[2]


def make_controller(
    params: SocietyParams,
    n: int,
    prefer: str,
    rng: np.random.Generator,
    model: InsBotModel = InsBotModel(),
) -> InsBotController:
    """A batched controller for ``n`` robots, calibrated in ``params``'s arena."""
    table = derive_robot_table(params, model)
    config = InsBotConfig(cycle_s=params.dt, table=table, prefer=prefer)
    controller = InsBotController(config, n, rng)
    controller.calibrate(*calibration_readings(params))
    return controller
