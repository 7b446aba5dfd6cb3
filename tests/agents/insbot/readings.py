"""Synthetic InsBot observations built from the env's documented reading models."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from agents.insbot.table import ProbabilityTable


def wall(d: float) -> float:
    """A wall at ``d`` mm, bottom and top sensors alike."""
    return float(np.clip(1 - d / 70, 0, 1) ** 2)


def cockroach(d: float) -> float:
    """The bottom reading of a cockroach at ``d`` mm (the top reads 0.3 times it)."""
    return float(0.9 * np.clip(1 - d / 25, 0, 1) ** 1.5)


def robot(d: float) -> float:
    """Another robot at ``d`` mm, bottom and top sensors alike."""
    return float(0.9 * np.clip(1 - d / 30, 0, 1) ** 1.5)


def side(ir: NDArray[np.float64], s: int, bottom0: float, top: float, bottom2: float) -> None:
    """Write one side's three readings into ``ir`` ``(..., 12)``."""
    ir[..., 3 * s : 3 * s + 3] = bottom0, top, bottom2


def observations(
    n: int,
    r: int = 4,
    *,
    ir: NDArray[np.float64] | None = None,
    light: float = 1.0,
    heard: NDArray[np.int64] | None = None,
) -> NDArray[np.float32]:
    """``(n, 14 + r)`` observations: IR readings, both photodiodes at ``light``, messages."""
    obs = np.zeros((n, 14 + r), dtype=np.float32)
    if ir is not None:
        obs[:, :12] = ir
    obs[:, 12:14] = light
    obs[:, 14:] = -1 if heard is None else heard
    return obs


def table_of(
    centre: tuple[float, float, float] = (1.0, 0.0, 0.0),
    periphery: tuple[float, float, float] = (1.0, 0.0, 0.0),
    p_stay: float = 0.0,
) -> ProbabilityTable:
    """A table with the same distribution in every centre cell and every periphery cell."""
    return ProbabilityTable(
        periphery=np.tile(periphery, (5, 1)),
        periphery_stay=np.full(5, p_stay),
        centre=np.tile(centre, (3, 5, 1)),
        centre_stay=np.full((3, 5), p_stay),
    )
