"""The mean-field aggregation model of thesis eqs 2.1-2.4 and its no-motion individual chain.

``Z`` individuals are each outside (exploring) or under one of ``p`` shelters.  An
explorer joins shelter ``i`` at rate ``I_i = K_i (1 - z_i / C_i)`` (eq. 2.3, clipped
at 0 once the shelter is full) and a sheltered individual leaves it at rate
``O_i = theta_i / (1 + lam (z_i / C_i)^f)`` (eq. 2.4); rates are per second.

Convention: in the individual models ``z_i`` in ``O_i`` counts the *other*
individuals resting under shelter ``i``, so ``theta_i`` is the leaving rate of a lone
resident, the quantity of Table 2.1.  The ODE (eq. 2.1) uses ``z_i`` itself; the two
agree in the continuum limit (``Z`` and ``C`` large, ``z_i - 1 ~ z_i``).

`cross_check` compares the mean of the individual chain with the ODE: the chain is
not exactly its mean field at finite size (rates are non-linear in ``z``, the
``z_i - 1`` convention, and with identical shelters fluctuations pick one shelter at
random while the ODE from a symmetric start stays symmetric), so the difference
shrinks only as ``Z`` grows with ``C`` scaled with it.

References
----------
Thesis sec. 2.2.3, eqs 2.1-2.4 (text lines 366-386); Table 2.1 (lines 685-694).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize
from scipy.integrate import solve_ivp

from swarmtree.errors import SwarmtreeError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class MeanFieldError(SwarmtreeError):
    """Parameters or arguments the model cannot use."""


@dataclass(frozen=True)
class MeanFieldParams:
    """Parameters of eqs 2.1-2.4 for ``p = len(K)`` shelters."""

    K: tuple[float, ...]
    """Maximal joining rate of one explorer per shelter, per second (eq. 2.3)."""
    C: tuple[float, ...]
    """Carrying capacity per shelter, in individuals (eqs 2.3, 2.4)."""
    theta: tuple[float, ...]
    """Leaving rate of a lone resident per shelter, per second (eq. 2.4, Table 2.1)."""
    lam: float
    """Weight of the inter-attraction term of eq. 2.4 (>= 0)."""
    f: float
    """Inter-attraction exponent of eq. 2.4 (> 0)."""
    Z: float
    """Group size (eq. 2.2); an integer for the individual chain."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", tuple(float(v) for v in self.K))
        object.__setattr__(self, "C", tuple(float(v) for v in self.C))
        object.__setattr__(self, "theta", tuple(float(v) for v in self.theta))
        if not len(self.K) == len(self.C) == len(self.theta) >= 1:
            raise MeanFieldError(
                f"K, C and theta need one value per shelter, got {len(self.K)}, "
                f"{len(self.C)} and {len(self.theta)}"
            )
        if min(self.K) < 0 or min(self.theta) < 0 or min(self.C) <= 0:
            raise MeanFieldError("K and theta must be >= 0 and C > 0")
        if self.lam < 0 or self.f <= 0 or self.Z <= 0:
            raise MeanFieldError(f"need lam >= 0, f > 0, Z > 0; got {self.lam}, {self.f}, {self.Z}")

    @property
    def p(self) -> int:
        """The number of shelters."""
        return len(self.K)

    def scaled(self, Z: float) -> MeanFieldParams:
        """The same model for a group of ``Z``, capacities scaled in proportion."""
        factor = Z / self.Z
        return MeanFieldParams(
            self.K, tuple(c * factor for c in self.C), self.theta, self.lam, self.f, Z
        )


def joining_rate(params: MeanFieldParams, z: ArrayLike) -> FloatArray:
    """``I_i`` of eq. 2.3 per explorer, clipped at 0, for counts ``z`` of shape ``(..., p)``.

    Examples
    --------
    >>> q = MeanFieldParams((0.1, 0.1), (10, 10), (0.01, 0.01), 1.0, 2.0, 16)
    >>> joining_rate(q, [5, 12]).tolist()
    [0.05, 0.0]
    """
    zz = np.asarray(z, dtype=float)
    rate: FloatArray = np.clip(np.asarray(params.K) * (1 - zz / np.asarray(params.C)), 0, None)
    return rate


def leaving_rate(params: MeanFieldParams, z: ArrayLike) -> FloatArray:
    """``O_i`` of eq. 2.4 per resident, ``z`` (``(..., p)``) being the count used in it.

    Examples
    --------
    >>> q = MeanFieldParams((0.1,), (10,), (0.03,), 3.0, 2.0, 16)
    >>> leaving_rate(q, [0]).tolist(), leaving_rate(q, [10]).tolist()
    ([0.03], [0.0075])
    """
    zz = np.clip(np.asarray(z, dtype=float), 0, None)
    ratio = zz / np.asarray(params.C)
    rate: FloatArray = np.asarray(params.theta) / (1 + params.lam * ratio**params.f)
    return rate


def derivative(params: MeanFieldParams, z: ArrayLike) -> FloatArray:
    """``dz/dt`` of eq. 2.1 with ``z_e = Z - sum z`` (eq. 2.2)."""
    zz = np.asarray(z, dtype=float)
    outside = params.Z - zz.sum(axis=-1, keepdims=True)
    rate: FloatArray = joining_rate(params, zz) * outside - leaving_rate(params, zz) * zz
    return rate


def integrate(params: MeanFieldParams, z0: ArrayLike, t_s: ArrayLike) -> FloatArray:
    """The ODE's trajectory ``(S, p)`` at times ``t_s`` (increasing, from ``z0`` at ``t_s[0]``).

    Examples
    --------
    >>> q = MeanFieldParams((0.01,), (32,), (0.03,), 0.0, 1.0, 16)
    >>> integrate(q, [0.0], [0.0, 1e4])[-1].round(3).tolist()
    [3.648]
    """
    times = np.asarray(t_s, dtype=float)
    start = np.asarray(z0, dtype=float)
    if start.shape != (params.p,):
        raise MeanFieldError(f"z0 must have one value per shelter ({params.p}), got {start.shape}")
    if times.size == 0:
        return np.zeros((0, params.p))
    solution = solve_ivp(
        lambda _t, y: derivative(params, y),
        (float(times[0]), float(times[-1])),
        start,
        t_eval=times,
        method="LSODA",
        rtol=1e-8,
        atol=1e-10 * max(1.0, params.Z),
    )
    if not solution.success:
        raise MeanFieldError(f"the ODE solver failed: {solution.message}")
    trajectory: FloatArray = solution.y.T
    return trajectory


@dataclass(frozen=True)
class FixedPoint:
    """One steady state of eq. 2.1."""

    z: tuple[float, ...]
    """Individuals under each shelter."""
    stable: bool
    """All eigenvalues of the Jacobian have negative real parts."""
    eigenvalues: tuple[complex, ...]
    """Eigenvalues of the Jacobian at ``z`` (per second)."""


def jacobian(params: MeanFieldParams, z: ArrayLike, step: float = 1e-6) -> FloatArray:
    """Central finite-difference Jacobian of `derivative` at ``z``, ``(p, p)``."""
    zz = np.asarray(z, dtype=float)
    h = step * max(1.0, params.Z)
    columns = [
        (derivative(params, zz + h * e) - derivative(params, zz - h * e)) / (2 * h)
        for e in np.eye(params.p)
    ]
    result: FloatArray = np.stack(columns, axis=1)
    return result


def steady_states(
    params: MeanFieldParams, starts_per_axis: int = 9, tol: float = 1e-7
) -> list[FixedPoint]:
    """The fixed points of eq. 2.1 inside ``z_i >= 0, sum z <= Z``, with their stability.

    Root finding (``scipy.optimize.root``) from a grid of ``starts_per_axis`` points per
    shelter over the simplex and from the end points of long integrations from the
    same grid (which land near the stable states); roots closer than ``1e-4 Z`` are
    merged.  Stability from the eigenvalues of the finite-difference Jacobian.
    Sorted by ``z`` (lexicographically).

    Examples
    --------
    >>> q = MeanFieldParams((0.01,), (32,), (0.03,), 0.0, 1.0, 16)
    >>> [(round(s.z[0], 3), s.stable) for s in steady_states(q)]
    [(3.648, True)]
    """
    grid_1d = np.linspace(0, params.Z, starts_per_axis)
    mesh = np.stack(np.meshgrid(*[grid_1d] * params.p, indexing="ij"), axis=-1)
    starts = mesh.reshape(-1, params.p)
    starts = starts[starts.sum(axis=1) <= params.Z * (1 + 1e-12)]
    horizon = 50.0 / max(min(min(params.K), min(params.theta)), 1e-12)
    ends = [integrate(params, s, [0.0, horizon])[-1] for s in starts]
    candidates = []
    for s in [*ends, *starts]:
        # polish the end points too: near a weakly stable state the flow is slow
        found = optimize.root(lambda y: derivative(params, y), s, tol=1e-12)
        if found.success:
            candidates.append(found.x)
    points: list[FixedPoint] = []
    scale = max(1.0, params.Z)
    for z in candidates:
        inside = np.all(z >= -1e-9 * scale) and z.sum() <= params.Z + 1e-9 * scale
        if not inside or np.max(np.abs(derivative(params, z))) > tol * scale:
            continue
        if any(np.max(np.abs(np.asarray(q.z) - z)) < 1e-4 * scale for q in points):
            continue
        values = np.linalg.eigvals(jacobian(params, z))
        points.append(
            FixedPoint(
                tuple(float(v) for v in z),
                bool(np.all(values.real < 0)),
                tuple(complex(v) for v in values),
            )
        )
    return sorted(points, key=lambda q: q.z)


def simulate_no_motion(
    params: MeanFieldParams,
    trials: int,
    t_s: ArrayLike,
    dt: float,
    rng: np.random.Generator,
    z0: ArrayLike | None = None,
) -> IntArray:
    """The individual model with motion removed: counts ``(trials, S, p)`` at times ``t_s``.

    Each step of ``dt`` seconds, every explorer joins some shelter with probability
    ``1 - exp(-H dt)``, ``H = sum_i I_i`` (competing shelters: total hazard first), and
    then shelter ``i`` with probability ``I_i / H``; every resident of shelter ``i``
    leaves with probability ``1 - exp(-O_i dt)``, ``O_i`` evaluated on the ``z_i - 1``
    others (module convention).  All decisions use the counts at the start of the
    step.  Individuals are exchangeable, so the step is drawn on counts, exactly in
    distribution: ``Binomial(z_i, leave_i)`` leavers per shelter and
    ``Multinomial(z_e, join)`` joiners, vectorised over trials.  ``t_s`` are rounded
    to whole steps; ``z0`` (default: everyone outside) is the count per shelter at
    ``t = 0``.
    """
    if dt <= 0 or trials < 0:
        raise MeanFieldError(f"need dt > 0 and trials >= 0, got dt={dt}, trials={trials}")
    group = round(params.Z)
    if not math.isclose(group, params.Z) or group < 1:
        raise MeanFieldError(f"the individual chain needs an integer Z, got {params.Z}")
    times = np.asarray(t_s, dtype=float)
    steps = np.rint(times / dt).astype(np.int64)
    if np.any(steps < 0) or np.any(np.diff(steps) < 0):
        raise MeanFieldError("t_s must be non-negative and non-decreasing")
    start = np.zeros(params.p, dtype=np.int64) if z0 is None else np.asarray(z0, dtype=np.int64)
    if start.shape != (params.p,) or np.any(start < 0) or start.sum() > group:
        raise MeanFieldError(f"z0 must be {params.p} non-negative counts summing to <= {group}")
    z = np.tile(start, (trials, 1))
    out = np.zeros((trials, times.size, params.p), dtype=np.int64)
    step = 0
    for s, target in enumerate(steps):
        while step < target:
            join = joining_rate(params, z)
            hazard = join.sum(axis=1, keepdims=True)
            p_any = 1 - np.exp(-hazard * dt)
            share = np.divide(join, hazard, out=np.zeros_like(join), where=hazard > 0)
            p_join = np.concatenate([p_any * share, 1 - p_any], axis=1)
            p_join = np.clip(p_join, 0, 1)
            p_join /= p_join.sum(axis=1, keepdims=True)
            joiners = rng.multinomial(group - z.sum(axis=1), p_join)[:, : params.p]
            leave = 1 - np.exp(-leaving_rate(params, np.maximum(z - 1, 0)) * dt)
            leavers = rng.binomial(z, leave)
            z = z + joiners - leavers
            step += 1
        out[:, s, :] = z
    return out


def cross_check(
    params: MeanFieldParams,
    trials: int,
    t_s: ArrayLike,
    dt: float,
    rng: np.random.Generator,
    z0: ArrayLike | None = None,
) -> dict[str, Any]:
    """Mean of `simulate_no_motion` against `integrate`, as fractions of the group.

    Both start from ``z0`` (default everyone outside).  Reported: the maximum over
    time of the absolute difference of the fraction under each shelter
    (``max_abs_diff``) and of the fraction under any shelter (``max_abs_diff_sum``),
    the two trajectories (``ode``, ``chain``: ``(S, p)`` lists), the steady states
    and the parameters.  Identical shelters from a symmetric start: the ODE stays on
    the symmetric line (towards the unstable symmetric state) while each chain run
    leaves it for a random shelter, so the per-shelter mean is a mixture the ODE does
    not follow.  Then either pass an asymmetric ``z0`` (what the tests do; the runs
    then follow the ODE to the same stable state) or read ``max_abs_diff_sum``, which
    does not depend on which shelter wins but still carries the (usually small)
    difference between the totals sheltered at the symmetric and asymmetric states.
    """
    times = np.asarray(t_s, dtype=float)
    start = np.zeros(params.p) if z0 is None else np.asarray(z0, dtype=float)
    ode = integrate(params, start, times) / params.Z
    chain = simulate_no_motion(params, trials, times, dt, rng, start.astype(np.int64))
    mean = chain.mean(axis=0) / params.Z
    return {
        "params": asdict(params),
        "trials": int(trials),
        "dt_s": float(dt),
        "z0": start.tolist(),
        "t_s": times.tolist(),
        "ode": ode.tolist(),
        "chain": mean.tolist(),
        "max_abs_diff": np.max(np.abs(mean - ode), axis=0).tolist(),
        "max_abs_diff_sum": float(np.max(np.abs(mean.sum(axis=1) - ode.sum(axis=1)))),
        "steady_states": [
            {"z": list(q.z), "stable": q.stable} for q in steady_states(params, starts_per_axis=7)
        ],
    }
