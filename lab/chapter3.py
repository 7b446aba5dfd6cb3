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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from agents.compact.learner import Q_MAX, CompactQ, FloatQ, saturate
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
ALPHAS = (0.1, 0.2, 0.3)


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


def make_learners(kind: str, n_states: int, seeds: Sequence[int]) -> list[Learner]:
    """``compact`` or ``float-<alpha>`` learners, one per seed."""
    if kind == "compact":
        return [CompactQ(n_states, N_ACTIONS, seed=s) for s in seeds]
    if kind.startswith("float-"):
        alpha = float(kind.removeprefix("float-"))
        return [
            FloatQ(n_states, N_ACTIONS, alpha=alpha, temperature=0.5, gamma=0.9, seed=s)
            for s in seeds
        ]
    raise ConfigError(f"unknown learner {kind!r}; valid: compact, float-<alpha>")


@dataclass
class Run:
    """Replicates of one task learning together."""

    rewards: F64
    """``(replicates, bins)`` reward summed over each bin."""
    learners: list[Learner]
    trail: F64
    """``(cycles, 2)`` positions of replicate 0 over the last minute."""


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
) -> tuple[Run, AliceSim]:
    """Run ``cycles`` learning cycles of ``learners`` (one robot each) and sum their
    rewards per ``bin_cycles``; a given ``sim`` continues (its robots are put back at
    the start pose first)."""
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
    for k in range(bins * bin_cycles):
        actions = [q.select(s) for q, s in zip(learners, states, strict=True)]
        reading = sim.step(np.array(actions, dtype=np.int64))
        nxt, reward = state_and_reward(
            task, np.array(actions), reading.bits, reading.hit, reading.light_state, sim.blocked
        )
        nxt_l, reward_l = nxt.tolist(), reward.tolist()
        for i, q in enumerate(learners):
            q.update(states[i], actions[i], reward_l[i], nxt_l[i])
        states = nxt_l
        sums[:, k // bin_cycles] += reward
        if k >= trail_from:
            trail[k - trail_from] = sim.xy[0]
        if tick is not None and (k + 1) % 300 == 0:
            tick(300)
    if tick is not None and bins * bin_cycles % 300:
        tick(bins * bin_cycles % 300)
    return Run(sums, learners, trail), sim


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
        "settle_min": settle_time(mean, bin_s),
    }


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


def _ablation_verdict(with_v_falls: bool, without_v_falls: bool) -> str:
    """What the ablation of v(y) says about the fall of the curve."""
    if not with_v_falls:
        return "The curve with v(y) does not fall either."
    if without_v_falls:
        return (
            "It falls as well, so the discount term v(y) alone does not explain the fall; "
            "its cause is not isolated here."
        )
    return "It does not fall: the discount term v(y) is what makes the curve fall."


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
    """Share of compact Q-table cells at 240 (None for float learners)."""
    tables = [q.table for q in learners if isinstance(q, CompactQ)]
    if not tables:
        return None
    return float(np.mean([np.mean(t == Q_MAX) for t in tables]))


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
    total = 0
    for fig in plan.figures:
        if fig == "3.9":
            learn, _ = _cycles(plan.compare_learn_minutes, plan.scale, 60.0, least=1)
            test, _ = _cycles(plan.compare_test_minutes, plan.scale, 60.0, least=1)
            total += (learn + test) * (1 + len(ALPHAS))
        else:
            total += _cycles(CURVES[fig].minutes, plan.scale, CURVES[fig].bin_s)[0]
    if "3.6" in plan.figures:  # the ablation of v(y)
        total += _cycles(CURVES["3.6"].minutes, plan.scale, CURVES["3.6"].bin_s)[0]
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
                c.task, c.maze, cycles, bin_cycles, learners, plan.params, rng, tick=tick
            )
            summary = curve_summary(run.rewards, c.bin_s)
            summary.update(
                task=c.task,
                maze=c.maze,
                bin_s=c.bin_s,
                max_per_bin=c.max_per_bin,
                thesis=c.thesis,
                thesis_numbers=THESIS_NUMBERS.get(fig, {}),
                saturated_cells=saturation(run.learners),
                greedy_policy_replicate0=greedy_policies(run.learners)[0],
                wall_s=round(time.monotonic() - t0, 2),
            )
            results["figures"][fig] = summary
            _write_curve_csv(out / f"fig{fig.replace('.', '_')}.csv", run.rewards, c.bin_s)
            _plot_curve(out / f"fig{fig.replace('.', '_')}.png", fig, c, summary)
            if fig in ("3.6", "3.8"):
                name = "fig3_5_cross_trail.png" if fig == "3.6" else "fig3_7_h_trail.png"
                _draw_trail(out / name, c.maze, run.trail, plan.params)
            if fig == "3.6":
                # The same run (seeds, noise generator) with v(y) taken out of eq. 3.8.
                ablated: list[Learner] = [
                    WithoutV(get_task(c.task).n_states, N_ACTIONS, seed=s) for s in seeds
                ]
                again = np.random.default_rng([plan.seed, int(fig.replace(".", ""))])
                run0, _ = simulate(
                    c.task, c.maze, cycles, bin_cycles, ablated, plan.params, again, tick=tick
                )
                without = curve_summary(run0.rewards, c.bin_s)
                without["saturated_cells"] = saturation(run0.learners)
                results["ablation_without_v"] = {"figure": fig, **without}
    results["wall_s"] = round(time.monotonic() - started, 1)
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    report = out / "report.md"
    report.write_text(render_report(results))
    return report


def _compare(
    plan: Chapter3Plan, seeds: list[int], rng: np.random.Generator, tick: Callable[[int], None]
) -> dict[str, Any]:
    """Fig. 3.9: each learner's mean reward per minute in learning and in test."""
    learn, bin_cycles = _cycles(plan.compare_learn_minutes, plan.scale, 60.0, least=1)
    test, _ = _cycles(plan.compare_test_minutes, plan.scale, 60.0, least=1)
    n_states = get_task("safe-wandering").n_states
    out: dict[str, Any] = {"learn_min": learn / 300, "test_min": test / 300, "learners": {}}
    per_replicate: dict[str, dict[str, list[float]]] = {}
    for kind in ("compact", *(f"float-{a}" for a in ALPHAS)):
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
    ablation = results.get("ablation_without_v")
    if ablation is not None:
        falls = _falls(ablation)
        lines += [
            "",
            f"Ablation: Fig. {ablation['figure']}'s run again, the same seeds and noise "
            "generator, with v(y) taken out of eq. 3.8 (Q <- sat(Q + r)): first point "
            f"{ablation['first']:.0f}, peak {ablation['peak']:.0f} (minute "
            f"{ablation['peak_min']:g}), final {ablation['final']:.0f}, "
            f"{_fmt(100 * ablation['saturated_cells'], 0)}% of cells at 240.  "
            + _ablation_verdict(_falls(figs[ablation["figure"]]), falls),
        ]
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
            lines.append(
                f"| {kind} | {v['learning'][0]:.1f} [{v['learning'][1]:.1f}, "
                f"{v['learning'][2]:.1f}] | {v['test'][0]:.1f} [{v['test'][1]:.1f}, "
                f"{v['test'][2]:.1f}] | {sat} |"
            )
        lines += [
            "",
            "Compact between alpha 0.1 and alpha 0.3 (by the means): learning "
            f"{'yes' if c['between']['learning'] else 'no'}, test "
            f"{'yes' if c['between']['test'] else 'no'}.",
        ]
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
