"""The exact optimum of football against passive opponents, by value iteration.

The question: what is the smallest expected number of learner actions per
episode, under the start distribution, for a learner that ends every episode
by scoring in its own target goal?  Scoring in the other goal is excluded (it
is never optimal for a goal-scoring learner and would otherwise count as a
short episode); truncation is ignored (an optimal episode lasts ~10 steps, the
limit is 1,000).

The model is built by breadth-first search from the start states through the
functions of ``env.football.rules`` that the env itself calls
(``enumerate_starts``, ``apply_action``, ``scripted_distribution``), so the
solver and the env cannot disagree about the rules.  A step is split into
phases: phase 0 is the learner's choice, phase k the k-th scripted player's
random move; each phase has its own state index, and

    V0(s) = 1 + min_a V1(apply(s, learner, a))   (0 after a score, inf if wrong goal)
    Vk(s) = sum_b p_k(b | s) V(k+1)(apply(s, k, b)),  V(P) = V0.

Value iteration from V = 0 increases monotonically to the fixed point of this
stochastic-shortest-path problem.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from env.football import rules
from env.football.rules import State
from swarmtree.errors import SwarmtreeError

PASSIVE_KINDS = ("static", "offender", "midfielder")


class OptimumError(SwarmtreeError):
    """The optimum is not defined (or not computable) for these opponents."""


@dataclass(frozen=True)
class Optimum:
    """Result of ``solve``."""

    opponents: tuple[str, ...]
    expected_actions: float
    """Smallest expected learner actions per episode over the start distribution."""
    states: tuple[int, ...]
    """States indexed in each phase (learner, then each scripted player)."""
    start_states: int
    iterations: int
    residual: float
    """Largest change of V in the last iteration."""
    build_seconds: float
    solve_seconds: float
    policy: dict[State, int] | None = field(default=None, repr=False, compare=False)
    """With ``keep_policy``: an optimal learner action for every phase-0 state."""


@dataclass
class _Phase:
    """Successor indices (into the next phase) and probabilities of one phase."""

    succ: NDArray[np.int32]
    prob: NDArray[np.float64] | None  # None for the learner's phase (a min, not a mean)


@dataclass
class _Model:
    phases: list[_Phase]
    start_idx: NDArray[np.int32]
    start_p: NDArray[np.float64]
    counts: tuple[int, ...]
    learner_states: list[State]


def _build(opponents: tuple[str, ...], progress: Callable[[str], None] | None) -> _Model:
    n_phases = 1 + len(opponents)
    index: list[dict[State, int]] = [{} for _ in range(n_phases)]
    order: list[list[State]] = [[] for _ in range(n_phases)]

    def lookup(phase: int, state: State) -> int:
        table = index[phase]
        i = table.get(state)
        if i is None:
            i = table[state] = len(order[phase])
            order[phase].append(state)
        return i

    start_idx, start_p = [], []
    for state, p in rules.enumerate_starts(1, opponents):
        start_idx.append(lookup(0, state))
        start_p.append(p)

    # Special successors of the learner's phase, appended after phase 1's states.
    scored, excluded = -1, -2
    succ: list[list[list[int]]] = [[] for _ in range(n_phases)]
    prob: list[list[list[float]]] = [[] for _ in range(n_phases)]
    done = [0] * n_phases
    while any(done[k] < len(order[k]) for k in range(n_phases)):
        for phase in range(n_phases):
            nxt = (phase + 1) % n_phases
            states = order[phase]
            while done[phase] < len(states):
                state = states[done[phase]]
                done[phase] += 1
                if phase == 0:
                    row = []
                    for action in range(rules.N_ACTIONS):
                        new, goal = rules.apply_action(state, 0, action)
                        if goal == rules.LEARNER_TARGET:
                            row.append(scored)
                        elif goal:
                            row.append(excluded)
                        else:
                            row.append(lookup(nxt, new))
                    succ[0].append(row)
                else:
                    kind = opponents[phase - 1]
                    dist = rules.scripted_distribution(kind, state, phase, 0.0)
                    row, ps = [], []
                    for action, p in dist:
                        new, goal = rules.apply_action(state, phase, action)
                        if goal:
                            raise OptimumError(f"a {kind} opponent scored: not a passive kind")
                        row.append(lookup(nxt, new))
                        ps.append(p)
                    succ[phase].append(row)
                    prob[phase].append(ps)
        if progress is not None:
            progress(f"model: {sum(len(o) for o in order):,} states indexed")

    phases = []
    for phase in range(n_phases):
        width = max(len(r) for r in succ[phase])
        if any(len(r) != width for r in succ[phase]):
            raise OptimumError("scripted distributions of varying size are not supported")
        s = np.array(succ[phase], dtype=np.int32)
        if phase == 0:
            n1 = len(order[1 % n_phases])
            s = np.where(s == scored, n1, np.where(s == excluded, n1 + 1, s)).astype(np.int32)
            phases.append(_Phase(s, None))
        else:
            phases.append(_Phase(s, np.array(prob[phase], dtype=np.float64)))
    counts = tuple(len(o) for o in order)
    return _Model(phases, np.array(start_idx, dtype=np.int32), np.array(start_p), counts, order[0])


def solve(
    opponents: Sequence[str],
    *,
    tol: float = 1e-10,
    max_iterations: int = 100_000,
    progress: Callable[[str], None] | None = None,
    keep_policy: bool = False,
) -> Optimum:
    """Compute the optimum for passive ``opponents`` (see the module docstring).

    Raises
    ------
    OptimumError
        For kinds other than static, offender and midfielder, or no convergence.
    """
    kinds = tuple(opponents)
    bad = [k for k in kinds if k not in PASSIVE_KINDS]
    if bad:
        raise OptimumError(
            f"the optimum is defined for passive opponents only ({', '.join(PASSIVE_KINDS)}); "
            f"got {', '.join(bad)}: an intelligent opponent scores too, so 'actions until the "
            "learner scores' is not the quantity a learner optimises against it"
        )
    t0 = time.perf_counter()
    model = _build(kinds, progress)
    phases, counts = model.phases, model.counts
    t1 = time.perf_counter()
    n_phases = len(phases)
    values = [np.zeros(n) for n in counts]
    tail = np.array([0.0, np.inf])  # scored, excluded
    residual = np.inf
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        for phase in range(n_phases - 1, 0, -1):
            ahead = values[(phase + 1) % n_phases]
            p = phases[phase].prob
            assert p is not None
            values[phase] = np.einsum("ij,ij->i", p, ahead[phases[phase].succ])
        ahead = np.concatenate([values[1 % n_phases], tail])
        new = 1.0 + ahead[phases[0].succ].min(axis=1)
        residual = float(np.max(np.abs(new - values[0])))
        values[0] = new
        if progress is not None and iterations % 50 == 0:
            progress(f"iteration {iterations}: residual {residual:.3g}")
        if residual < tol:
            break
    else:
        raise OptimumError(
            f"no convergence after {max_iterations} iterations (residual {residual})"
        )
    expected = float(np.dot(model.start_p, values[0][model.start_idx]))
    policy = None
    if keep_policy:
        ahead = np.concatenate([values[1 % n_phases], tail])
        best = ahead[phases[0].succ].argmin(axis=1)
        policy = dict(zip(model.learner_states, best.tolist(), strict=True))
    return Optimum(
        opponents=kinds,
        expected_actions=expected,
        states=counts,
        start_states=len(model.start_idx),
        iterations=iterations,
        residual=residual,
        build_seconds=t1 - t0,
        solve_seconds=time.perf_counter() - t1,
        policy=policy,
    )
