"""The chapter-3 reproduction: Compact Q-learning on simulated Alice robots.

``swarmtree reproduce chapter3 --out DIR`` runs, in simulated time with the model of
``env.alice`` and the learners of ``agents.compact``:

- Fig. 3.4: light-attraction in the rectangle, reward per 15 s;
- Fig. 3.6: safe-wandering in the cross maze, reward per minute;
- Fig. 3.8: safe-wandering in the H maze, reward per minute;
- Fig. 3.9: compact against float Q-learning (alpha 0.1, 0.2, 0.3, temperature 0.5,
  gamma 0.9) in the cross maze: 20 minutes of learning, then 10 minutes of test with
  greedy actions (the robot's Stop command), the robots put back at the start pose;
- Fig. 3.10: light-search in the cross maze with the lamp moved around it, reward
  per 2 minutes;

and Figs 3.5 and 3.7 as pictures: the trail of one robot in its last minute.

Protocol: every replicate is one robot learning alone from a zero table (the Start
command with fixed values).  All replicates of a figure start at the maze's first
start pose; they differ by the learner's seed (replicate ``i`` of a figure gets
``seed + i``, the Xorshift16 of ``CompactQ`` or the generator of ``FloatQ``), by the
wheel noise (one generator per figure, seeded ``[seed, figure number]``) and, with
the lamp, by where on its path the lamp starts (uniform).  Replicates are stepped
together as arrays (``env.alice.sim``): robots neither see nor block each other, so
a replicate depends on the others only through the shared stream of wheel noise.
Intervals are Student-t 95% intervals of the mean over replicates.  The output
folder holds ``report.md``, ``results.json``, one CSV per curve (a column per
replicate) and the PNG figures.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from agents.compact.learner import Q_MAX, CompactQ, FloatQ, discount, roulette, saturate
from agents.compact.rng import mask_for, period_draws
from env.alice import render
from env.alice.mazes import MAZES, get_maze
from env.alice.params import AliceParams
from env.alice.sim import AliceSim
from env.alice.tasks import N_ACTIONS, get_task, state_and_reward
from env.society.render import write_png
from lab.stats import mean_ci
from swarmtree.errors import ConfigError
from swarmtree.progress import Progress

F64 = NDArray[np.float64]
CYCLES_PER_S = 5
"""Learning cycles per simulated second (200 ms cycle, thesis 3.5)."""

FIGURES = ("3.4", "3.6", "3.8", "3.9", "3.10")
CURVE_FIGURES = ("3.4", "3.6", "3.8", "3.10")
ALPHAS = (0.1, 0.2, 0.3)
ABLATIONS = ("without-cap", "without-v")
"""The report's ablations of the compact learner, each one change to it (``ABLATION_LEARNERS``)."""
AUDITED = ("3.6", "3.8", "3.10")
"""Figures whose faithful run also counts the roulette's choices against eq. 3.7."""


@dataclass(frozen=True)
class Curve:
    """One figure's learning curve: task, maze, how long, per how many seconds."""

    figure: str
    task: str
    maze: str
    minutes: float
    """Default length, simulated minutes."""
    bin_s: float
    """Seconds summed into one point (the thesis's 15 s, 1 min or 2 min)."""
    max_per_bin: int
    """The most reward one bin can hold (always forward, never hitting)."""
    thesis: str
    """What the thesis reports, in its words."""


CURVES: dict[str, Curve] = {
    c.figure: c
    for c in (
        Curve(
            "3.4",
            "light-attraction",
            "rectangle",
            6.0,
            15.0,
            75,
            "converges in less than three minutes (Fig. 3.4; its values are not in the text)",
        ),
        Curve(
            "3.6",
            "safe-wandering",
            "cross",
            12.0,
            60.0,
            300,
            "rises to around 160 of at most 300 per minute after 7 minutes",
        ),
        Curve(
            "3.8",
            "safe-wandering",
            "h",
            30.0,
            60.0,
            300,
            "from -213 per minute at the start to 33 after 30 minutes",
        ),
        Curve(
            "3.10",
            "light-search",
            "cross",
            80.0,
            120.0,
            1800,
            "from around -600 to around +200 of at most 1,800 per 2 minutes in about an hour",
        ),
    )
}

THESIS_NUMBERS: dict[str, dict[str, float]] = {
    "3.4": {"converged_by_min": 3.0},
    "3.6": {"final": 160.0, "at_min": 7.0},
    "3.8": {"first": -213.0, "final": 33.0},
    "3.10": {"first": -600.0, "final": 200.0, "at_min": 60.0},
}


def parse_ablations(names: Sequence[str]) -> tuple[str, ...]:
    """The ``--ablations`` names: ``none`` alone means no ablation.

    Examples
    --------
    >>> parse_ablations(["none"]), parse_ablations(["without-cap"])
    ((), ('without-cap',))
    """
    if list(names) == ["none"]:
        return ()
    return tuple(names)


@dataclass(frozen=True)
class Chapter3Plan:
    """The scale of a chapter-3 reproduction."""

    out: Path
    """Output folder."""
    seeds: int = 40
    """Replicates per curve and per learner of Fig. 3.9 (the thesis ran 1 robot per
    curve and 5 repetitions in Fig. 3.9)."""
    seed: int = 0
    """Base seed."""
    scale: float = 1.0
    """Fraction of the default durations (every curve keeps at least 2 points)."""
    compare_learn_minutes: float = 20.0
    """Fig. 3.9's learning phase (thesis 3.7: 20 minutes)."""
    compare_test_minutes: float = 10.0
    """Fig. 3.9's test phase (thesis 3.7: 10 minutes)."""
    figures: tuple[str, ...] = FIGURES
    """Which figures to run."""
    ablations: tuple[str, ...] = ABLATIONS
    """Ablations run beside the faithful learner, each on every figure run (the same
    seeds and noise generator; in Fig. 3.9 as one more learner after the others, so
    the faithful numbers do not depend on them); ``()`` runs none."""
    progress: bool = True
    """Progress lines on stderr."""
    params: AliceParams = field(default_factory=AliceParams)
    """The robot model."""

    def __post_init__(self) -> None:
        if not isinstance(self.seeds, int) or self.seeds < 1:
            raise ConfigError(f"seeds must be an integer >= 1, got {self.seeds!r}")
        if not 0 < self.scale <= 10:
            raise ConfigError(f"scale must be in (0, 10], got {self.scale}")
        if not (self.compare_learn_minutes > 0 and self.compare_test_minutes > 0):
            raise ConfigError("compare_learn_minutes and compare_test_minutes must be > 0")
        unknown = [f for f in self.figures if f not in FIGURES]
        if unknown or not self.figures:
            raise ConfigError(
                f"unknown figure(s) {', '.join(unknown) or '(none)'}; valid: {', '.join(FIGURES)}"
            )
        bad = [a for a in self.ablations if a not in ABLATIONS]
        if bad:
            raise ConfigError(
                f"unknown ablation(s) {', '.join(bad)}; valid: {', '.join(ABLATIONS)} or none"
            )


Learner = CompactQ | FloatQ


class WithoutV(CompactQ):
    """An ablation for the report: eq. 3.8 without v(y), ``Q(x, a) <- sat(Q(x, a) + r)``.

    Examples
    --------
    >>> q = WithoutV(2, 3)
    >>> q.table[1] = 200  # v(y) of state 1 would be 2
    >>> q.update(0, 1, 1, 1)
    >>> q.table[0].tolist()
    [0, 1, 0]
    """

    def update(self, state: int, action: int, reward: int, next_state: int) -> None:
        if self.greedy_mode:
            return
        self.table[state, action] = saturate(int(self.table[state, action]) + reward)


class WithoutCap(CompactQ):
    """An ablation for the report: eq. 3.8 without the 240 cap of sec. 3.5.

    ``Q(x, a) <- max(0, Q(x, a) + r + v(y))`` in an int64 table, v of eq. 3.10
    unchanged; the roulette of eq. 3.7 as in ``CompactQ``.  Where the wheel's
    total passes the 16-bit generator's range (light-search after about 40
    minutes), a draw is a 32-bit word of two ``next()`` calls, masked and
    rejected as ``Xorshift16.below`` does.

    Examples
    --------
    >>> q = WithoutCap(2, 3)
    >>> q.table[0, 0] = 240
    >>> q.table[1] = 100  # v(y) of state 1 is 2
    >>> q.update(0, 0, 1, 1)
    >>> q.table[0].tolist()
    [243, 0, 0]
    """

    def __init__(self, n_states: int, n_actions: int, seed: int = 0) -> None:
        super().__init__(n_states, n_actions, seed=seed)
        # int64: values above 240 must not wrap as uint8 would.
        self.table = self.table.astype(np.int64)

    def select(self, state: int) -> int:
        if self.greedy_mode:
            return self.greedy(state)
        row = self.table[state].tolist()
        return roulette(row, self._draw(self.n_actions + sum(row)))

    def _draw(self, total: int) -> int:
        if total <= 0xFFFF:
            return self.rng.below(total)
        mask = mask_for(total)
        while True:
            v = ((self.rng.next() << 16) | self.rng.next()) & mask
            if v < total:
                return v + 1

    def update(self, state: int, action: int, reward: int, next_state: int) -> None:
        if self.greedy_mode:
            return
        v = discount(max(self.table[next_state].tolist()))
        self.table[state, action] = max(0, int(self.table[state, action]) + reward + v)


ABLATION_LEARNERS: dict[str, type[CompactQ]] = {"without-cap": WithoutCap, "without-v": WithoutV}


def make_learners(kind: str, n_states: int, seeds: Sequence[int]) -> list[Learner]:
    """``compact``, ``compact-<ablation>`` or ``float-<alpha>`` learners, one per seed."""
    if kind == "compact":
        return [CompactQ(n_states, N_ACTIONS, seed=s) for s in seeds]
    if kind.removeprefix("compact-") in ABLATION_LEARNERS:
        cls = ABLATION_LEARNERS[kind.removeprefix("compact-")]
        return [cls(n_states, N_ACTIONS, seed=s) for s in seeds]
    if kind.startswith("float-"):
        alpha = float(kind.removeprefix("float-"))
        return [
            FloatQ(n_states, N_ACTIONS, alpha=alpha, temperature=0.5, gamma=0.9, seed=s)
            for s in seeds
        ]
    raise ConfigError(
        f"unknown learner {kind!r}; valid: compact, "
        + ", ".join(f"compact-{a}" for a in ABLATION_LEARNERS)
        + ", float-<alpha>"
    )


@dataclass
class Run:
    """Replicates of one task learning together."""

    rewards: F64
    """``(replicates, bins)`` reward summed over each bin."""
    learners: list[Learner]
    trail: F64
    """``(cycles, 2)`` positions of replicate 0 over the last minute."""
    hits: F64
    """``(replicates, bins)`` cycles ending in a hit, per bin."""
    roulette: dict[str, Any] | None = None
    """With ``audit``: the roulette's choices against eq. 3.7 (``RouletteAudit.summary``)."""


class RouletteAudit:
    """Counts a run's roulette choices against the probabilities of eq. 3.7 at each draw.

    Per action: draws observed, their expectation (the sum of eq. 3.7's probability
    over the draws) and its variance (the sum of ``p (1 - p)``); and how often a
    robot repeats its previous action against the expectation of that (the
    probability, at each draw, of the action drawn the cycle before).  Were the
    draws independent given the table, ``(observed - expected) / sqrt(variance)``
    would be about standard normal.
    """

    def __init__(self, n: int) -> None:
        self.observed = np.zeros(N_ACTIONS)
        self.expected = np.zeros(N_ACTIONS)
        self.variance = np.zeros(N_ACTIONS)
        self.repeats = [0.0, 0.0, 0.0]  # observed, expected, variance
        self.previous: list[int | None] = [None] * n

    def add(self, i: int, row: list[int], action: int) -> None:
        """Robot ``i`` drew ``action`` from the table row ``row``."""
        total = len(row) + sum(row)
        p = [(q + 1) / total for q in row]
        self.observed[action] += 1
        for a, pa in enumerate(p):
            self.expected[a] += pa
            self.variance[a] += pa * (1.0 - pa)
        before = self.previous[i]
        if before is not None:
            e = p[before]
            self.repeats[0] += action == before
            self.repeats[1] += e
            self.repeats[2] += e * (1.0 - e)
        self.previous[i] = action

    def summary(self) -> dict[str, Any]:
        """Observed and expected counts, their z-scores; the same for repeats."""
        z = (self.observed - self.expected) / np.sqrt(np.maximum(self.variance, 1e-12))
        obs, exp, var = self.repeats
        draws = float(self.observed.sum())
        pairs = max(draws - len(self.previous), 1.0)
        return {
            "draws": int(draws),
            "observed": self.observed.astype(int).tolist(),
            "expected": [round(float(v), 1) for v in self.expected],
            "z": [round(float(v), 2) for v in z],
            "repeat_rate": obs / pairs,
            "repeat_expected": exp / pairs,
            "repeat_z": round((obs - exp) / math.sqrt(max(var, 1e-12)), 2),
        }


def simulate(
    task_name: str,
    maze_name: str,
    cycles: int,
    bin_cycles: int,
    learners: list[Learner],
    params: AliceParams,
    rng: np.random.Generator,
    sim: AliceSim | None = None,
    tick: Callable[[int], None] | None = None,
    audit: bool = False,
) -> tuple[Run, AliceSim]:
    """Run ``cycles`` learning cycles of ``learners`` (one robot each) and sum their
    rewards per ``bin_cycles``; a given ``sim`` continues (its robots are put back at
    the start pose first).  ``audit`` counts the roulette's choices of compact
    learners against eq. 3.7 (``RouletteAudit``); it draws nothing."""
    task, maze = get_task(task_name), get_maze(maze_name)
    n = len(learners)
    if sim is None:
        offsets = rng.uniform(0.0, maze.light_length(), n) if task.light else None
        sim = AliceSim(params, maze, n, rng, light_offset=offsets)
    sim.place(np.tile(np.asarray(maze.starts[0], dtype=float), (n, 1)))
    reading = sim.sense()
    state, _ = state_and_reward(
        task,
        np.ones(n, dtype=np.int64),
        reading.bits,
        reading.hit,
        reading.light_state,
        np.zeros(n, dtype=bool),
    )
    states = state.tolist()
    bins = cycles // bin_cycles
    sums = np.zeros((n, bins))
    trail = np.zeros((min(cycles, 60 * CYCLES_PER_S), 2))
    trail_from = cycles - len(trail)
    hits = np.zeros((n, bins))
    auditor = RouletteAudit(n) if audit else None
    for k in range(bins * bin_cycles):
        actions = [q.select(s) for q, s in zip(learners, states, strict=True)]
        if auditor is not None:
            for i, q in enumerate(learners):
                if isinstance(q, CompactQ) and not q.greedy_mode:
                    auditor.add(i, q.table[states[i]].tolist(), actions[i])
        reading = sim.step(np.array(actions, dtype=np.int64))
        nxt, reward = state_and_reward(
            task, np.array(actions), reading.bits, reading.hit, reading.light_state, sim.blocked
        )
        nxt_l, reward_l = nxt.tolist(), reward.tolist()
        for i, q in enumerate(learners):
            q.update(states[i], actions[i], reward_l[i], nxt_l[i])
        states = nxt_l
        sums[:, k // bin_cycles] += reward
        hits[:, k // bin_cycles] += reading.hit
        if k >= trail_from:
            trail[k - trail_from] = sim.xy[0]
        if tick is not None and (k + 1) % 300 == 0:
            tick(300)
    if tick is not None and bins * bin_cycles % 300:
        tick(bins * bin_cycles % 300)
    audited = None if auditor is None else auditor.summary()
    return Run(sums, learners, trail, hits, audited), sim


# ------------------------------------------------------------ summaries


def curve_summary(rewards: F64, bin_s: float) -> dict[str, Any]:
    """Mean and 95% interval per bin, and the numbers the report quotes."""
    mean = rewards.mean(axis=0)
    cis = [mean_ci(rewards[:, b].tolist()) for b in range(rewards.shape[1])]
    final_bins = max(1, rewards.shape[1] // 4)
    return {
        "time_min": [(b + 1) * bin_s / 60.0 for b in range(rewards.shape[1])],
        "mean": mean.tolist(),
        "ci_low": [c[1] for c in cis],
        "ci_high": [c[2] for c in cis],
        "first": float(mean[0]),
        "peak": float(mean.max()),
        "peak_min": float((int(np.argmax(mean)) + 1) * bin_s / 60.0),
        "final": float(mean[-final_bins:].mean()),
        "final_bins": final_bins,
        # A single robot's spread (the thesis ran one robot per curve).
        "first_spread": _central95(rewards[:, 0]),
        "final_spread": _central95(rewards[:, -final_bins:].mean(axis=1)),
        "settle_min": settle_time(mean, bin_s),
    }


def _central95(values: F64) -> list[float]:
    """The 2.5th and 97.5th percentiles of ``values``."""
    lo, hi = np.percentile(values, [2.5, 97.5])
    return [float(lo), float(hi)]


def settle_time(mean: F64, bin_s: float) -> float | None:
    """Minutes until the mean curve first covers 90% of the way from its first point
    to its final level (the mean of its last quarter); None if it never rises.

    Examples
    --------
    >>> settle_time(np.array([0.0, 5.0, 9.5, 10.0, 10.0, 10.0, 10.0, 10.0]), 60.0)
    3.0
    """
    final = float(mean[-max(1, len(mean) // 4) :].mean())
    rise = final - float(mean[0])
    if not rise > 0:
        return None
    reached = np.nonzero(mean >= mean[0] + 0.9 * rise)[0]
    return float((int(reached[0]) + 1) * bin_s / 60.0)


def _cap_verdict(falling: Sequence[str], without_cap_falls: Sequence[str]) -> str:
    """What the cap ablation says about the fall of the faithful curves.

    Examples
    --------
    >>> _cap_verdict(["3.6", "3.10"], []).split(": ")[1]
    'the cap is what makes them fall.'
    >>> _cap_verdict([], [])
    'No faithful curve falls here, so the ablation has no fall to explain.'
    """
    if not falling:
        return "No faithful curve falls here, so the ablation has no fall to explain."
    figs = ", ".join(falling)
    still = [f for f in falling if f in without_cap_falls]
    if not still:
        return (
            f"Without the cap none of the falling curves (Figs {figs}) falls: "
            "the cap is what makes them fall."
        )
    return (
        f"Without the cap Figs {', '.join(still)} still fall (of {figs}): the cap does not "
        "explain all of the fall."
    )


def _falls(summary: dict[str, Any]) -> bool:
    """Whether a curve's final quarter lies more than a quarter of the curve's range
    (its highest mean point less its lowest) below its peak.

    Examples
    --------
    >>> _falls({"mean": [0.0, 10.0, 10.0, 9.0], "peak": 10.0, "final": 9.0})
    False
    >>> _falls({"mean": [110.0, 100.0, 90.0, 81.0], "peak": 110.0, "final": 81.0})
    True
    """
    spread = max(summary["mean"]) - min(summary["mean"])
    return bool(spread > 0 and summary["peak"] - summary["final"] > 0.25 * spread)


def saturation(learners: Sequence[Learner]) -> float | None:
    """Share of compact Q-table cells at 240, or above it without the cap (None for
    float learners)."""
    tables = [q.table for q in learners if isinstance(q, CompactQ)]
    if not tables:
        return None
    return float(np.mean([np.mean(t >= Q_MAX) for t in tables]))


def free_forward(learners: Sequence[Learner], task_name: str) -> float | None:
    """Eq. 3.7's mean probability of move-forward where no obstacle bit is set (the
    free-space states: safe-wandering's 0, light-search's 0..3), over compact
    learners; None for light-attraction or float learners.

    Examples
    --------
    >>> q = CompactQ(15, 3)
    >>> q.table[0] = (240, 0, 0)
    >>> round(free_forward([q], "safe-wandering"), 4)
    0.9918
    """
    rows = {"safe-wandering": [0], "light-search": [0, 1, 2, 3]}.get(task_name)
    tables = [q.table for q in learners if isinstance(q, CompactQ)]
    if rows is None or not tables:
        return None
    shares = []
    for t in tables:
        w = t[rows].astype(np.float64) + 1.0
        shares.extend((w[:, 0] / w.sum(axis=1)).tolist())
    return float(np.mean(shares))


def roulette_exactness(row: Sequence[int]) -> dict[str, Any]:
    """The roulette of ``CompactQ`` on one table row over the generator's whole period.

    Every draw ``below(n)`` makes over its period (``period_draws``) is fed to
    the roulette of eq. 3.7: the share of each action (against eq. 3.7's
    probability; each action's count lies within one draw of it) and how often
    a selection repeats the one before (against ``sum p**2``, the rate of
    independent draws).  Exact: no sampling error.

    Examples
    --------
    >>> r = roulette_exactness([2, 0, 1])
    >>> r["draws"], r["worst_count_error"] <= 1.0
    (49151, True)
    >>> round(r["repeat"], 4), round(r["repeat_independent"], 4)
    (0.4, 0.3889)
    """
    weights = np.asarray(row, dtype=np.int64) + 1
    total = int(weights.sum())
    draws = period_draws(total)
    actions = np.searchsorted(np.cumsum(weights), draws)  # first i with draw <= partial sum
    p = weights / total
    counts = np.bincount(actions, minlength=len(weights))
    return {
        "row": [int(v) for v in row],
        "draws": len(draws),
        "share": (counts / len(draws)).tolist(),
        "eq_3_7": p.tolist(),
        "worst_count_error": float(np.max(np.abs(counts - len(draws) * p))),
        "repeat": float(np.mean(actions == np.roll(actions, 1))),
        "repeat_independent": float(np.sum(p * p)),
    }


def roulette_scan(rows: Iterable[Sequence[int]]) -> dict[str, Any]:
    """``roulette_exactness`` over many rows: the worst count error and repeat excess.

    The report's 19,721 rows are ``itertools.product(range(25), repeat=3)`` and
    ``itertools.product(range(0, 241, 16), repeat=3)`` (80 s of CPU).

    Examples
    --------
    >>> r = roulette_scan([(0, 0, 0), (2, 0, 1)])
    >>> r["rows"], r["worst_excess_row"], r["worst_count_error"] <= 1.0
    (2, [2, 0, 1], True)
    """
    n, worst_count, worst_excess, worst_row = 0, 0.0, 0.0, None
    for row in rows:
        r = roulette_exactness(row)
        n += 1
        worst_count = max(worst_count, r["worst_count_error"])
        excess = r["repeat"] - r["repeat_independent"]
        if worst_row is None or abs(excess) > abs(worst_excess):
            worst_excess, worst_row = excess, r["row"]
    return {
        "rows": n,
        "worst_count_error": worst_count,
        "worst_excess": worst_excess,
        "worst_excess_row": worst_row,
    }


ROULETTE_ROWS = ((0, 0, 0), (2, 0, 1), (3, 0, 0), (20, 3, 1), (120, 60, 30), (64, 192, 64))
"""Table rows whose roulette the report checks over the full period; (64, 192, 64)
has the largest repeat excess (0.015) that ``roulette_scan`` finds among 19,721
rows (all with entries 0..24 and a 16-step grid to 240)."""


def greedy_policies(learners: Sequence[Learner]) -> list[list[int]]:
    """The greedy action of every state, per learner."""
    return [np.argmax(q.table, axis=1).tolist() for q in learners]


# ------------------------------------------------------------ the run


def _cycles(minutes: float, scale: float, bin_s: float, least: int = 2) -> tuple[int, int]:
    bin_cycles = round(bin_s * CYCLES_PER_S)
    bins = max(least, math.ceil(minutes * scale * 60.0 / bin_s - 1e-9))
    return bins * bin_cycles, bin_cycles


def run_chapter3(plan: Chapter3Plan, command: str = "") -> Path:
    """Run the figures of ``plan`` and write the report; returns its path."""
    out = Path(plan.out)
    out.mkdir(parents=True, exist_ok=True)
    plan_doc = {k: v for k, v in dataclasses.asdict(plan).items() if k != "params"}
    plan_doc["out"] = str(plan.out)
    (out / "plan.json").write_text(json.dumps(plan_doc, indent=2) + "\n")
    seeds = [plan.seed + i for i in range(plan.seeds)]
    results: dict[str, Any] = {
        "plan": plan_doc,
        "command": command,
        "model": {
            "params": dataclasses.asdict(plan.params),
            "mazes": {m.name: m.note for m in MAZES.values()},
        },
        "figures": {},
    }
    results["ablations"] = {a: {} for a in plan.ablations}
    results["roulette_period"] = [roulette_exactness(row) for row in ROULETTE_ROWS]
    total = 0
    for fig in plan.figures:
        if fig == "3.9":
            learn, _ = _cycles(plan.compare_learn_minutes, plan.scale, 60.0, least=1)
            test, _ = _cycles(plan.compare_test_minutes, plan.scale, 60.0, least=1)
            total += (learn + test) * (1 + len(ALPHAS) + len(plan.ablations))
        else:
            cycles = _cycles(CURVES[fig].minutes, plan.scale, CURVES[fig].bin_s)[0]
            total += cycles * (1 + len(plan.ablations))
    started = time.monotonic()
    with Progress(total, "chapter3", "cycles", enabled=plan.progress) as bar:
        for fig in plan.figures:
            rng = np.random.default_rng([plan.seed, int(fig.replace(".", ""))])
            bar.update(bar.done, figure=fig)

            def tick(k: int, fig: str = fig) -> None:
                bar.update(bar.done + k, figure=fig)

            if fig == "3.9":
                results["figures"][fig] = _compare(plan, seeds, rng, tick)
                continue
            c = CURVES[fig]
            cycles, bin_cycles = _cycles(c.minutes, plan.scale, c.bin_s)
            learners = make_learners("compact", get_task(c.task).n_states, seeds)
            t0 = time.monotonic()
            run, _ = simulate(
                c.task,
                c.maze,
                cycles,
                bin_cycles,
                learners,
                plan.params,
                rng,
                tick=tick,
                audit=fig in AUDITED,
            )
            summary = _run_summary(run, c)
            summary.update(
                task=c.task,
                maze=c.maze,
                bin_s=c.bin_s,
                max_per_bin=c.max_per_bin,
                thesis=c.thesis,
                thesis_numbers=THESIS_NUMBERS.get(fig, {}),
                greedy_policy_replicate0=greedy_policies(run.learners)[0],
                wall_s=round(time.monotonic() - t0, 2),
            )
            if run.roulette is not None:
                summary["roulette"] = run.roulette
            results["figures"][fig] = summary
            _write_curve_csv(out / f"fig{fig.replace('.', '_')}.csv", run.rewards, c.bin_s)
            _plot_curve(out / f"fig{fig.replace('.', '_')}.png", fig, c, summary)
            if fig in ("3.6", "3.8"):
                name = "fig3_5_cross_trail.png" if fig == "3.6" else "fig3_7_h_trail.png"
                _draw_trail(out / name, c.maze, run.trail, plan.params)
            for ablation in plan.ablations:
                # The same run (seeds, noise generator, lamp starts), one change to the learner.
                ablated = make_learners(f"compact-{ablation}", get_task(c.task).n_states, seeds)
                again = np.random.default_rng([plan.seed, int(fig.replace(".", ""))])
                run0, _ = simulate(
                    c.task, c.maze, cycles, bin_cycles, ablated, plan.params, again, tick=tick
                )
                results["ablations"][ablation][fig] = _run_summary(run0, c)
    results["wall_s"] = round(time.monotonic() - started, 1)
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    report = out / "report.md"
    report.write_text(render_report(results))
    return report


def _run_summary(run: Run, c: Curve) -> dict[str, Any]:
    """A curve's summary with what shows why it falls: saturation, the roulette's
    forward share in free space, hits per minute in the final quarter."""
    summary = curve_summary(run.rewards, c.bin_s)
    final_bins = summary["final_bins"]
    summary.update(
        saturated_cells=saturation(run.learners),
        free_forward=free_forward(run.learners, c.task),
        final_hits_per_min=float(run.hits[:, -final_bins:].mean() * 60.0 / c.bin_s),
    )
    return summary


def _compare(
    plan: Chapter3Plan, seeds: list[int], rng: np.random.Generator, tick: Callable[[int], None]
) -> dict[str, Any]:
    """Fig. 3.9: each learner's mean reward per minute in learning and in test."""
    learn, bin_cycles = _cycles(plan.compare_learn_minutes, plan.scale, 60.0, least=1)
    test, _ = _cycles(plan.compare_test_minutes, plan.scale, 60.0, least=1)
    n_states = get_task("safe-wandering").n_states
    out: dict[str, Any] = {"learn_min": learn / 300, "test_min": test / 300, "learners": {}}
    per_replicate: dict[str, dict[str, list[float]]] = {}
    # The ablations last: the noise generator is shared in turn, so the faithful
    # learners see the same noise with or without them.
    kinds = ("compact", *(f"float-{a}" for a in ALPHAS), *(f"compact-{a}" for a in plan.ablations))
    for kind in kinds:
        learners = make_learners(kind, n_states, seeds)
        run, sim = simulate(
            "safe-wandering", "cross", learn, bin_cycles, learners, plan.params, rng, tick=tick
        )
        for q in learners:
            q.greedy_mode = True
        tested, _ = simulate(
            "safe-wandering",
            "cross",
            test,
            bin_cycles,
            learners,
            plan.params,
            rng,
            sim=sim,
            tick=tick,
        )
        learning = run.rewards.mean(axis=1)
        testing = tested.rewards.mean(axis=1)
        per_replicate[kind] = {"learning": learning.tolist(), "test": testing.tolist()}
        out["learners"][kind] = {
            "learning": mean_ci(learning.tolist()),
            "test": mean_ci(testing.tolist()),
            "saturated_cells": saturation(learners),
            "free_forward": free_forward(learners, "safe-wandering"),
        }
    out["per_replicate"] = per_replicate
    compact = out["learners"]["compact"]
    low, high = out["learners"]["float-0.1"], out["learners"]["float-0.3"]
    out["between"] = {
        m: bool(min(low[m][0], high[m][0]) <= compact[m][0] <= max(low[m][0], high[m][0]))
        for m in ("learning", "test")
    }
    out["thesis"] = (
        "float alpha 0.1: lowest learning average, best test; alpha 0.3: best learning, "
        "worst test; compact between alpha 0.1 and 0.3 on both measures (5 repetitions)"
    )
    path = Path(plan.out)
    with (path / "fig3_9.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["learner", "replicate", "seed", "learning_per_min", "test_per_min"])
        for kind, v in per_replicate.items():
            for i, (a, b) in enumerate(zip(v["learning"], v["test"], strict=True)):
                w.writerow([kind, i, seeds[i], f"{a:.4f}", f"{b:.4f}"])
    _plot_compare(path / "fig3_9.png", out)
    return out


# ------------------------------------------------------------ files


def _write_curve_csv(path: Path, rewards: F64, bin_s: float) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_min", "mean", *(f"replicate_{i}" for i in range(rewards.shape[0]))])
        for b in range(rewards.shape[1]):
            col = rewards[:, b]
            w.writerow([f"{(b + 1) * bin_s / 60:g}", f"{col.mean():.3f}", *(f"{v:g}" for v in col)])


def _plot_curve(path: Path, fig: str, c: Curve, s: dict[str, Any]) -> None:
    f, ax = plt.subplots(figsize=(6.4, 3.6))
    t = np.array(s["time_min"])
    ax.plot(t, s["mean"], marker="o", ms=3, label="compact, mean of replicates")
    ax.fill_between(t, s["ci_low"], s["ci_high"], alpha=0.25, label="95% interval")
    th = THESIS_NUMBERS.get(fig, {})
    if "first" in th:
        ax.axhline(th["first"], color="grey", ls=":", lw=1, label=f"thesis start {th['first']:g}")
    if "final" in th:
        ax.axhline(th["final"], color="black", ls="--", lw=1, label=f"thesis end {th['final']:g}")
    if "converged_by_min" in th:
        ax.axvline(
            th["converged_by_min"], color="black", ls="--", lw=1, label="thesis: converged by 3 min"
        )
    ax.axhline(c.max_per_bin, color="tab:green", ls=":", lw=1, label=f"maximum {c.max_per_bin}")
    ax.set_xlabel("simulated minutes")
    ax.set_ylabel(f"reward per {c.bin_s:g} s")
    ax.set_title(f"Fig. {fig}: {c.task}, {c.maze} maze")
    ax.legend(fontsize=7)
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)


def _plot_compare(path: Path, res: dict[str, Any]) -> None:
    f, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    kinds = list(res["learners"])
    for ax, measure in zip(axes, ("learning", "test"), strict=True):
        vals = [res["learners"][k][measure] for k in kinds]
        means = [v[0] for v in vals]
        err = np.array([[v[0] - v[1] for v in vals], [v[2] - v[0] for v in vals]])
        ax.bar(
            range(len(kinds)),
            means,
            yerr=err,
            capsize=4,
            color=["tab:blue"] + ["tab:orange"] * (len(kinds) - 1),
        )
        ax.set_xticks(range(len(kinds)), [k.replace("float-", "a=") for k in kinds])
        ax.set_title(
            f"{measure} ({res['learn_min' if measure == 'learning' else 'test_min']:g} min)"
        )
        ax.set_ylabel("mean reward per minute")
    f.suptitle("Fig. 3.9: compact vs float Q-learning, cross maze (95% intervals)", fontsize=9)
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)


def _draw_trail(path: Path, maze_name: str, trail: F64, params: AliceParams) -> None:
    maze = get_maze(maze_name)
    img = render.top_view(
        maze, trail[-1:], np.zeros(1), params.robot.radius, None, [p[None] for p in trail]
    )
    write_png(path, img)


def _fmt(v: float | None, digits: int = 0) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def _inside(value: float, spread: Sequence[float] | None) -> str:
    """Whether the thesis's one-robot ``value`` lies in our single robots' central 95%."""
    if spread is None:
        return "n/a"
    return "inside" if spread[0] <= value <= spread[1] else "outside"


def _opening_table(results: dict[str, Any]) -> list[str]:
    """Every thesis figure beside ours, inside or outside, and a one-line cause."""
    figs, abl = results["figures"], results.get("ablations", {})
    wc = abl.get("without-cap", {})
    start_cause = (
        "the simulated robot collides far less at the start than Alice did (model choices: "
        "sensor ranges, noise, maze geometry, start pose; issue 27, open)"
    )

    def fall_cause(fig: str, verdict: str) -> str:
        s = figs[fig]
        if not _falls(s):
            if verdict == "inside":
                return "as the thesis"
            return "the curve does not fall: the model (maze, sensors; issue 27, open)"
        cause = (
            f"ours falls after its peak ({s['peak']:.0f} at minute {s['peak_min']:g}): "
            "the 240 cap makes the roulette uniform"
        )
        if fig in wc:
            cause += f"; without the cap {wc[fig]['final']:.0f}"
        return cause

    rows: list[tuple[str, str, str, str, str]] = []
    if "3.4" in figs:
        s = figs["3.4"]
        settle = s["settle_min"]
        rows.append(
            (
                "3.4 light-attraction: converged",
                "in less than 3 min",
                "never rises" if settle is None else f"90% of the rise by {settle:g} min",
                "n/a" if settle is None else ("inside" if settle <= 3.0 else "outside"),
                "as the thesis; the curve sags later (the cap)" if _falls(s) else "as the thesis",
            )
        )
    for fig, key, label, value in (
        ("3.6", "final", "3.6 safe-wandering, cross: per minute after 7 min", 160.0),
        ("3.8", "first", "3.8 safe-wandering, H: first minute", -213.0),
        ("3.8", "final", "3.8 safe-wandering, H: after 30 min", 33.0),
        ("3.10", "first", "3.10 light-search: first 2 min", -600.0),
        ("3.10", "final", "3.10 light-search: after about an hour", 200.0),
    ):
        if fig not in figs:
            continue
        s = figs[fig]
        spread = s.get(f"{key}_spread")
        ours = f"{s[key]:.0f}" + (
            "" if spread is None else f" (single robots {spread[0]:.0f} to {spread[1]:.0f})"
        )
        verdict = _inside(value, spread)
        cause = start_cause if key == "first" else fall_cause(fig, verdict)
        if verdict == "inside" and key == "first":
            cause = "as the thesis"
        rows.append((label, f"{value:g}", ours, verdict, cause))
    if "3.9" in figs:
        c = figs["3.9"]["learners"]
        floats = [k for k in c if k.startswith("float-")]
        for measure in ("learning", "test"):
            order = sorted(floats, key=lambda k: c[k][measure][0])
            thesis = (
                "alpha 0.1 lowest, 0.3 highest; compact between"
                if measure == "learning"
                else "alpha 0.1 best, 0.3 worst; compact between"
            )
            ours = (
                "lowest to highest: "
                + ", ".join(k.removeprefix("float-") for k in order)
                + f"; compact {c['compact'][measure][0]:.0f} against "
                + f"{min(c[k][measure][0] for k in floats):.0f}-"
                + f"{max(c[k][measure][0] for k in floats):.0f}"
            )
            means = [c[k][measure][0] for k in floats]
            cause = f"the simulated maze separates the alphas by {max(means) - min(means):.0f} only"
            if c["compact"][measure][0] < min(means):
                cause += "; compact below them all: the cap"
            rows.append(
                (f"3.9 compact against float, {measure}", thesis, ours, "n/a (no values)", cause)
            )
    if not rows:
        return []
    lines = [
        "",
        "## Every thesis figure beside ours",
        "",
        "The thesis ran one robot per curve and gives no uncertainty; its one robot's "
        "number is set against the central 95% of our single robots (inside or outside "
        "that spread).",
        "",
        "| thesis figure | thesis | ours | inside / outside | cause of the difference |",
        "| --- | --- | --- | --- | --- |",
    ]
    lines += [f"| {a} | {b} | {c_} | {d} | {e} |" for a, b, c_, d, e in rows]
    return lines


def _why_they_fall(results: dict[str, Any]) -> list[str]:
    """The report's section on the falling curves: the cause and the ablations."""
    figs, ablations = results["figures"], results.get("ablations", {})
    curves = [f for f in CURVE_FIGURES if f in figs]
    if not curves:
        return []
    lines = [
        "",
        "## Why the curves fall: the 240 cap (ablations)",
        "",
        "The cause is in the thesis's own equations.  Eq. 3.8 adds `r + v(y)` with no "
        "learning rate (sec. 3.3.3 names its lack a drawback), and v(y) of eq. 3.10 is 0, "
        "1 or 2, never negative.  In free space, once V(y) >= 64, a turn gains 0 + 2 each "
        "time it is chosen and move-forward 1 + 2: every value grows, forward's fastest, "
        "until forward reaches the cap of 240 (sec. 3.5).  The turns go on growing until "
        "they reach it too, and the roulette of eq. 3.7 becomes uniform: the robot "
        "wanders at random again and the reward per minute falls toward a random robot's.  "
        "The faithful run (the default, above) keeps the cap; the ablations below rerun "
        "each figure with the same seeds, wheel noise and lamp starts, one change to the "
        "learner each: **without the cap** (`Q <- max(0, Q + r + v(y))`, v kept) and "
        "**without v(y)** (`Q <- sat(Q + r)`, the cap kept).",
        "",
        "| figure | learner | first | peak (min) | final | cells at or above 240 | "
        "P(forward) in free space at the end | hits per minute, final quarter |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    runs = [("faithful", figs), *((f"without {a[8:]}", ablations[a]) for a in ablations)]
    for fig in curves:
        for name, source in runs:
            s = source.get(fig)
            if s is None:
                continue
            free = s.get("free_forward")
            hits = s.get("final_hits_per_min")
            lines.append(
                f"| {fig} | {name} | {s['first']:.0f} | {s['peak']:.0f} ({s['peak_min']:g}) | "
                f"{s['final']:.0f}{' (falls)' if _falls(s) else ''} | "
                f"{_fmt(None if s['saturated_cells'] is None else 100 * s['saturated_cells'])}% | "
                f"{'n/a' if free is None else f'{free:.2f}'} | "
                f"{'n/a' if hits is None else f'{hits:.1f}'} |"
            )
    falling = [f for f in curves if _falls(figs[f])]
    if "without-cap" in ablations:
        wc = ablations["without-cap"]
        lines += [
            "",
            _cap_verdict(falling, [f for f in falling if f in wc and _falls(wc[f])]),
        ]
        worse = [
            f
            for f in curves
            if f in wc and figs[f].get("free_forward") is not None
            and wc[f]["final"] < figs[f]["final"]
        ]  # fmt: skip
        if worse:
            lines[-1] += (
                "  The cap is no defect to remove, though: without it "
                + "; ".join(
                    f"Fig. {f} ends lower ({wc[f]['final']:.0f} against "
                    f"{figs[f]['final']:.0f}, {wc[f]['final_hits_per_min']:.0f} hits a minute "
                    f"against {figs[f]['final_hits_per_min']:.0f})"
                    for f in worse
                )
                + ".  With neither a cap nor a learning rate the values only grow, and a "
                "hit's -1 no longer dents forward's value before a wall.  The fall comes "
                "from the thesis's equations (v never negative, no learning rate), which "
                "the cap turns into a uniform roulette."
            )
    if "without-v" in ablations:
        wv = ablations["without-v"]
        falls_v = [f for f in curves if f in wv and _falls(wv[f])]
        lines += [
            "",
            "The v(y) ablation does not test this cause, and its fall"
            + (
                ""
                if not falls_v
                else f" (Fig. {falls_v[0]})"
                if len(falls_v) == 1
                else f" (Figs {', '.join(falls_v)})"
            )
            + " has another one.  Taking v(y) out removes the turns' growth, but also the "
            "only path by which eq. 3.8 carries a later outcome back to the move that led "
            "to it: the learner becomes myopic.  A forward move toward a wall earns +1 on "
            "every step but the one that hits, so forward's value can grow (to the cap) "
            "in the states before a wall as well as in free space.  Its free-space "
            "roulette stays on forward (the P(forward) column) and, as that predicts, its "
            "hits rise against the faithful run's (the last column).  Removing the cap "
            "instead keeps v(y) and changes only the saturation: that is the ablation "
            "that isolates the cause.",
        ]
    lines += [
        "",
        "To run the faithful learner alone: `swarmtree reproduce chapter3 --out DIR "
        "--ablations none`; one ablation: `--ablations without-cap`.",
    ]
    return lines


def _roulette_section(results: dict[str, Any]) -> list[str]:
    """The report's section on Xorshift16 and the roulette (issue 27)."""
    period = results.get("roulette_period")
    if not period:
        return []
    lines = [
        "",
        "## The generator and the roulette",
        "",
        'The thesis asks for "a uniform random number" (sec. 3.3.3) and names no '
        "generator; ours is a 16-bit xorshift (7, 9, 8) whose bounded draw keeps the "
        "state's low bits (`agents/compact/rng.py`), shared with the C, AVR and PIC16 "
        "ports.  Its low bits are serially correlated: over its whole period a draw of "
        "`below(6)` repeats the previous one with probability 0.2000 where 1/6 is "
        "expected, 0.2184 for `below(5)` (1/5) and 0.1607 for `below(7)` (1/7), exactly "
        "1/n where no value is rejected (n = 2, 3, 4, 8, 16; "
        "`tests/agents/compact/test_rng.py`).  What that does to the roulette of eq. 3.7, "
        "counted exactly over the period (every draw the generator makes fed to the "
        "roulette of one table row):",
        "",
        "| row (Q of forward, right, left) | draws | shares | eq. 3.7 | worst count error "
        "(draws) | repeats the previous choice | independent draws |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in period:
        lines.append(
            f"| {tuple(r['row'])} | {r['draws']:,} | "
            + ", ".join(f"{v:.4f}" for v in r["share"])
            + " | "
            + ", ".join(f"{v:.4f}" for v in r["eq_3_7"])
            + f" | {r['worst_count_error']:.2f} | {r['repeat']:.4f} | "
            f"{r['repeat_independent']:.4f} |"
        )
    audited = [(f, results["figures"][f]["roulette"]) for f in AUDITED if f in results["figures"]]
    audited = [(f, a) for f, a in audited if a is not None and a["draws"]]
    lines += [
        "",
        "The selection frequencies are those of eq. 3.7 (each action's count within one "
        "draw of its expectation over the period); only consecutive choices from the "
        "same row repeat slightly more often than independent draws would (by up to "
        "0.015 among 19,721 rows checked).",
    ]
    if audited:
        lines += [
            "",
            "In the learning runs, where consecutive draws mostly come from different rows "
            "and totals, every choice counted against eq. 3.7's probability at its draw "
            "(z: observed less expected, over the standard deviation independent draws "
            "would give):",
            "",
            "| figure | draws | z per action (forward, right, left) | repeats of the "
            "previous action: observed rate, expected, z |",
            "| --- | --- | --- | --- |",
        ]
        for f, a in audited:
            lines.append(
                f"| {f} | {a['draws']:,} | {', '.join(f'{z:+.2f}' for z in a['z'])} | "
                f"{a['repeat_rate']:.4f}, {a['repeat_expected']:.4f}, {a['repeat_z']:+.2f} |"
            )
    marginal = max((abs(z) for _, a in audited for z in a["z"]), default=0.0)
    serial = max(audited, key=lambda fa: abs(fa[1]["repeat_z"]), default=None)
    parts = [
        "So the robot's roulette draws eq. 3.7's frequencies"
        + (f" in every run (largest |z| {marginal:.2f})" if audited else " over the period")
        if marginal <= 3.0
        else f"The selection frequencies depart from eq. 3.7 (largest |z| {marginal:.2f})"
    ]
    if serial is not None and abs(serial[1]["repeat_z"]) > 3.0:
        f, a = serial
        excess = a["repeat_rate"] - a["repeat_expected"]
        parts.append(
            f"its serial bias shows in Fig. {f} ({a['draws']:,} draws): a choice repeats the "
            f"one before at {a['repeat_rate']:.4f} against {a['repeat_expected']:.4f} for "
            f"independent draws (z {a['repeat_z']:+.2f}), an excess of {excess:+.4f} "
            f"({100 * excess / a['repeat_expected']:.1f}% of the rate)"
        )
    else:
        parts.append("no serial bias shows in the learning runs")
    verdict = (
        "; ".join(parts)
        + ".  Documented, not fixed: the thesis names no generator, and changing it "
        "would change the C, AVR and PIC16 ports and their tests."
    )
    lines += ["", verdict]
    return lines


def render_report(results: dict[str, Any]) -> str:
    """The report in Markdown: our numbers beside the thesis's."""
    plan = results["plan"]
    figs = results["figures"]
    lines = [
        "# Chapter 3 reproduction: Compact Q-learning on simulated Alice robots",
        "",
        f"Command: `{results.get('command') or 'swarmtree reproduce chapter3'}`; "
        f"{plan['seeds']} replicates per curve and per learner (seeds {plan['seed']}.."
        f"{plan['seed'] + plan['seeds'] - 1}), duration scale {plan['scale']:g}, "
        f"{results.get('wall_s', 0):.0f} s of wall time.",
        *_opening_table(results),
        "",
        "## Protocol and model",
        "",
        "Protocol (see `lab/chapter3.py`): simulated time, a 200 ms learning cycle; every "
        "replicate is one robot learning alone from a zero Q-table, starting at the maze's "
        "first start pose; replicates differ by the learner's seed, the wheel noise and (with "
        "the lamp) where the lamp starts on its path.  Intervals: Student-t 95% of the mean "
        "over replicates.  The model (mazes, sensors, light) is in `env/alice/`; its "
        "dimensions are chosen, as the thesis gives none.  The thesis ran one robot per curve.",
        "",
        "Model choices (the thesis gives none of these): "
        + "; ".join(f"**{k}** maze: {v}" for k, v in results["model"]["mazes"].items())
        + ".  Sensors: proximity reading 255 (10 / (d + 10))^2 within 6 cm, an obstacle "
        "bit closer than 2.5 cm, a hit closer than 0.5 cm (the thesis's); 45-degree "
        "front-side sensors; 10% wheel noise; the lamp moves at 15 mm/s along its path, "
        "4 cm outside the walls (`env/alice/params.py`).",
        "",
        "## Summary beside the thesis",
        "",
        "| figure | task, maze | thesis | ours: first point | peak (min) | final "
        "(mean of last quarter) | 90% of the rise by | saturated cells |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for fig in ("3.4", "3.6", "3.8", "3.10"):
        if fig not in figs:
            continue
        s = figs[fig]
        ci = f"[{s['ci_low'][0]:.0f}, {s['ci_high'][0]:.0f}]"
        settle = "never rises" if s["settle_min"] is None else f"{s['settle_min']:g} min"
        lines.append(
            f"| {fig} | {s['task']}, {s['maze']} (per {s['bin_s']:g} s, max "
            f"{s['max_per_bin']}) | {s['thesis']} | {s['first']:.0f} {ci} | "
            f"{s['peak']:.0f} ({s['peak_min']:g}) | {s['final']:.0f} | {settle} | "
            f"{_fmt(100 * s['saturated_cells'], 0)}% |"
        )
    fallen = [
        f"Fig. {fig} peaks at {figs[fig]['peak']:.0f} (minute {figs[fig]['peak_min']:g}) and "
        f"ends at {figs[fig]['final']:.0f}"
        for fig in ("3.4", "3.6", "3.8", "3.10")
        if fig in figs and _falls(figs[fig])
    ]
    if fallen:
        lines += [
            "",
            "Falling after the peak (the final quarter's mean more than a quarter of the "
            "curve's range below its peak): " + "; ".join(fallen) + ".  The thesis's curves do not "
            "fall.",
        ]
    lines += _why_they_fall(results)
    if "3.9" in figs:
        c = figs["3.9"]
        lines += [
            "",
            f"## Fig. 3.9: compact against float Q-learning (cross maze, {c['learn_min']:g} "
            f"min learning, then {c['test_min']:g} min greedy test from the start pose)",
            "",
            f"Thesis: {c['thesis']}.",
            "",
            "| learner | learning: reward per minute [95%] | test: reward per minute [95%] "
            "| saturated cells |",
            "| --- | --- | --- | --- |",
        ]
        for kind, v in c["learners"].items():
            sat = "" if v["saturated_cells"] is None else f"{100 * v['saturated_cells']:.0f}%"
            label = f"{kind} (ablation)" if kind.startswith("compact-") else kind
            lines.append(
                f"| {label} | {v['learning'][0]:.1f} [{v['learning'][1]:.1f}, "
                f"{v['learning'][2]:.1f}] | {v['test'][0]:.1f} [{v['test'][1]:.1f}, "
                f"{v['test'][2]:.1f}] | {sat} |"
            )
        lines += [
            "",
            "Compact between alpha 0.1 and alpha 0.3 (by the means): learning "
            f"{'yes' if c['between']['learning'] else 'no'}, test "
            f"{'yes' if c['between']['test'] else 'no'}.",
        ]
    lines += _roulette_section(results)
    lines += ["", "## Curves (mean [95% interval] per point)", ""]
    for fig in ("3.4", "3.6", "3.8", "3.10"):
        if fig not in figs:
            continue
        s = figs[fig]
        pts = ", ".join(
            f"{t:g}: {m:.0f} [{lo:.0f}, {hi:.0f}]"
            for t, m, lo, hi in zip(
                s["time_min"], s["mean"], s["ci_low"], s["ci_high"], strict=True
            )
        )
        lines += [f"- Fig. {fig} (minute: reward): {pts}", ""]
    lines += [
        "## Files",
        "",
        "`results.json` (everything above, per-replicate Fig. 3.9 numbers, greedy policies), "
        "`fig3_*.csv` (a column per replicate), `fig3_*.png`; `fig3_5_cross_trail.png` and "
        "`fig3_7_h_trail.png` draw replicate 0's last minute in the cross and H mazes.",
        "",
    ]
    return "\n".join(lines)
