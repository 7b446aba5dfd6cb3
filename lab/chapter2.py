"""The chapter-2 reproduction: shelter choice by cockroaches and InsBots (thesis 2.5.2).

``swarmtree reproduce chapter2 --out DIR`` simulates every condition below with
``env.society.sim.Society`` (thousands of trials stepped together as arrays) and the
InsBot controller of ``agents.insbot`` (one batched controller for every robot of every
trial), then writes the report of ``lab.report2``:

- O1: lone residence times (one individual, one dark and one bright shelter);
- O2: two identical shelters, pure (16 cockroaches) and mixed (12 + 4 InsBots);
- O3: one dark and one bright shelter, pure and mixed;
- O4: InsBots preferring the bright shelter (their table's dark and bright entries
  swapped).  O4 is held out: the model was calibrated on O1 to O3 only.

A run folder holds one sub-folder per condition (``occupancy.npz``: snapshot times and
the cockroaches and robots under each shelter, ``condition.json``), ``o1/bouts.csv``,
the report, its JSON and plots.  Trials of a condition are split in chunks that run in
parallel worker processes; each chunk has its own seed, so a run is reproducible
whatever the number of workers.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import multiprocessing
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from env.society import render
from env.society.params import SocietyParams
from env.society.sim import REST, Society
from env.society_v0 import make_params
from swarmtree.errors import ConfigError
from swarmtree.run.insbot import InsBotModel, make_controller

I64 = NDArray[np.int64]


@dataclass(frozen=True)
class Condition:
    """One experimental condition of thesis 2.5.2."""

    name: str
    shelters: str
    """``identical`` or ``dark-bright``."""
    n_cockroaches: int
    n_robots: int
    prefer: str | None = None
    """The robots' preferred shelter (``dark`` as the cockroach model, or ``bright``)."""


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("o2-pure", "identical", 16, 0),
        Condition("o2-mixed", "identical", 12, 4, "dark"),
        Condition("o3-pure", "dark-bright", 16, 0),
        Condition("o3-mixed", "dark-bright", 12, 4, "dark"),
        Condition("o4-mixed", "dark-bright", 12, 4, "bright"),
    )
}
O1_CONDITIONS: dict[str, Condition] = {
    "o1-cockroach": Condition("o1-cockroach", "dark-bright", 1, 0),
    "o1-insbot": Condition("o1-insbot", "dark-bright", 0, 1, "dark"),
}


def _condition(name: str) -> Condition:
    return O1_CONDITIONS.get(name) or CONDITIONS[name]


TOP_VIEW_CONDITION = "o3-mixed"
"""The condition whose first trial's end is the report's top view."""
HELD_OUT = (
    "O4 is held out: the cockroach model (env.society.params) and the InsBot table were "
    "calibrated on O1 to O3 only, and O4 was run with them unchanged."
)


@dataclass
class Outcome:
    """One chunk's simulation: snapshots and (for O1) the residence bouts."""

    t_s: NDArray[np.float64]
    cockroaches: I64
    robots: I64
    bouts: dict[str, list[Any]] = field(default_factory=dict)
    steps: int = 0
    seconds: float = 0.0
    final: dict[str, Any] = field(default_factory=dict)
    """Trial 0 at the end: positions, resting cockroaches, robot headings (a top view)."""


def simulate(
    condition: Condition,
    trials: int,
    seed: int,
    params: SocietyParams,
    duration_s: float,
    snapshot_s: float = 60.0,
    model: InsBotModel = InsBotModel(),
    track_bouts: bool = False,
    tick: Callable[[float], None] | None = None,
) -> Outcome:
    """Run ``trials`` trials of ``condition`` together; snapshots every ``snapshot_s``."""
    p = make_params(condition.shelters, params.dt, params)
    rng = np.random.default_rng(seed)
    sim = Society(p, condition.n_cockroaches, condition.n_robots, trials, rng, track_bouts)
    nr = condition.n_robots
    controller = (
        make_controller(p, trials * nr, condition.prefer or "dark", rng, model) if nr else None
    )
    steps = round(duration_s / p.dt)
    every = max(1, round(snapshot_s / p.dt))
    times, cs, rs = [], [], []
    started = time.perf_counter()

    def snap() -> None:
        c, r = sim.occupancy()
        times.append(round(sim.time, 6))
        cs.append(c.astype(np.int16))
        rs.append(r.astype(np.int16))

    snap()
    for k in range(1, steps + 1):
        wheels = None
        if controller is not None:
            # IR only for the robots that read it this cycle (the same actions, faster)
            obs = sim.observe(controller.needs_ir().reshape(trials, nr)).reshape(trials * nr, -1)
            wheels = controller.act(obs).reshape(trials, nr, 2)
        sim.step(wheels)
        if k % every == 0:
            snap()
            if tick is not None:
                tick(every * p.dt)
    bouts = sim.close_bouts() if track_bouts else None
    kinds = [s.kind for s in p.arena.shelters]
    return Outcome(
        t_s=np.array(times),
        cockroaches=np.stack(cs, axis=1).astype(np.int64),
        robots=np.stack(rs, axis=1).astype(np.int64),
        bouts={
            "kind": list(bouts.kind),
            "shelter": [kinds[i] for i in bouts.shelter],
            "trial": list(bouts.trial),
            "duration_s": list(bouts.duration),
            "censored": list(bouts.censored),
        }
        if bouts is not None
        else {},
        steps=steps * trials * (condition.n_cockroaches + nr),
        seconds=time.perf_counter() - started,
        final={
            "cxy": sim.cxy[0].copy(),
            "resting": sim.cmode[0] == REST,
            "rxy": sim.rxy[0].copy(),
            "rphi": sim.rphi[0].copy(),
        },
    )


# ------------------------------------------------------------------------ the run


@dataclass(frozen=True)
class Chapter2Plan:
    """Scale and model of one chapter-2 reproduction."""

    out: Path
    """The run folder."""
    trials: int = 1000
    """Simulated trials per condition (issue 12: at least 1,000)."""
    mixed_trials: int | None = None
    """Trials of the mixed conditions (with robots), if not ``trials``: they cost
    several times as much per trial."""
    duration_s: float = 10800.0
    """Simulated seconds per trial: 3 hours, the thesis's experiment length."""
    o1_duration_s: float = 7200.0
    """Simulated seconds per lone-residence trial (O1)."""
    dt: float = 0.1
    """Seconds per step.  0.1 s (not the robot's 50 ms reactive cycle) so the
    reproduction runs in minutes; the robot's controller then runs at 0.1 s too."""
    snapshot_s: float = 60.0
    seed: int = 0
    workers: int = 2
    chunks: int = 2
    """Chunks per condition (parallel tasks); each chunk's seed is derived from
    ``seed``, the condition and the chunk index."""
    conditions: tuple[str, ...] = (*O1_CONDITIONS, *CONDITIONS)
    report_only: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        known = (*O1_CONDITIONS, *CONDITIONS)
        bad = [c for c in self.conditions if c not in known]
        if bad:
            raise ConfigError(f"unknown condition {bad[0]!r}; valid: {', '.join(known)}")
        if self.mixed_trials is not None and self.mixed_trials < 1:
            raise ConfigError("mixed_trials must be >= 1")
        if self.trials < 1 or self.chunks < 1 or self.workers < 1:
            raise ConfigError("trials, chunks and workers must be >= 1")
        if not self.duration_s > 0 or not 0 < self.dt <= 1:
            raise ConfigError("duration must be > 0 s and dt in (0, 1] s")

    def trials_of(self, name: str) -> int:
        """Trials of condition ``name``."""
        cond = _condition(name)
        if cond.n_robots and name not in O1_CONDITIONS and self.mixed_trials is not None:
            return self.mixed_trials
        return self.trials

    @property
    def params(self) -> SocietyParams:
        """The model with this plan's time step."""
        return dataclasses.replace(SocietyParams(), dt=self.dt)


def chunk_seed(seed: int, condition: str, chunk: int) -> int:
    """A chunk's seed: stable across runs and machines (not Python's ``hash``)."""
    return int(np.random.SeedSequence([seed, *condition.encode(), chunk]).generate_state(1)[0])


def _task(args: tuple[Chapter2Plan, str, int, int]) -> tuple[str, int, Outcome]:
    plan, name, chunk, trials = args
    cond = _condition(name)
    o1 = name in O1_CONDITIONS
    duration = plan.o1_duration_s if o1 else plan.duration_s
    simulated = [0.0]
    started = time.perf_counter()

    def tick(seconds: float) -> None:
        # a line every simulated half hour, so a long chunk shows it is alive
        before = simulated[0]
        simulated[0] += seconds
        if plan.progress and int(simulated[0] // 1800) > int(before // 1800):
            print(
                f"  {name} chunk {chunk}: {simulated[0] / 60:.0f} of {duration / 60:.0f} "
                f"simulated min ({time.perf_counter() - started:.0f} s)",
                flush=True,
            )

    outcome = simulate(
        cond,
        trials,
        chunk_seed(plan.seed, name, chunk),
        plan.params,
        duration,
        plan.snapshot_s,
        track_bouts=o1,
        tick=tick,
    )
    return name, chunk, outcome


def _split(total: int, parts: int) -> list[int]:
    base, extra = divmod(total, parts)
    return [base + (i < extra) for i in range(parts) if base + (i < extra) > 0]


def run_chapter2(plan: Chapter2Plan, command: str = "") -> Path:
    """Simulate every condition of ``plan`` (unless ``report_only``) and write the report."""
    out = plan.out
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if not plan.report_only:
        tasks = [
            (plan, name, i, n)
            for name in plan.conditions
            for i, n in enumerate(_split(plan.trials_of(name), plan.chunks))
        ]
        # the costliest chunks first (robots cost most), so the two cores finish together
        tasks.sort(key=lambda t: -t[3] * (1 + 10 * _condition(t[1]).n_robots))
        expected = {name: sum(1 for t in tasks if t[1] == name) for name in plan.conditions}
        results: dict[str, list[tuple[int, Outcome]]] = {}
        bar = _progress(len(tasks), plan.progress)

        def finished(name: str, chunk: int, outcome: Outcome) -> None:
            # a condition is saved as soon as its last chunk is in: a run stopped
            # later keeps what it has finished
            results.setdefault(name, []).append((chunk, outcome))
            bar(name)
            if len(results[name]) == expected[name]:
                parts = [o for _, o in sorted(results.pop(name), key=lambda x: x[0])]
                _save(out, plan, name, parts)

        if plan.workers == 1:
            for name, chunk, outcome in map(_task, tasks):
                finished(name, chunk, outcome)
        else:
            ctx = multiprocessing.get_context("spawn")
            with ctx.Pool(min(plan.workers, len(tasks))) as pool:
                for name, chunk, outcome in pool.imap_unordered(_task, tasks):
                    finished(name, chunk, outcome)
        wall = time.perf_counter() - started
        run_path = out / "run.json"
        runs = json.loads(run_path.read_text()).get("runs", []) if run_path.exists() else []
        runs.append(
            {
                "command": command,
                "wall_time_s": round(wall, 1),
                "conditions": {name: plan.trials_of(name) for name in plan.conditions},
            }
        )
        run_path.write_text(
            json.dumps(
                {
                    "duration_s": plan.duration_s,
                    "o1_duration_s": plan.o1_duration_s,
                    "dt_s": plan.dt,
                    "seed": plan.seed,
                    "workers": plan.workers,
                    "chunks": plan.chunks,
                    "runs": runs,
                },
                indent=2,
            )
        )
    return write_report(out)


def _progress(total: int, enabled: bool) -> Callable[[str], None]:
    done = [0]
    started = time.perf_counter()

    def bar(name: str) -> None:
        done[0] += 1
        if enabled:
            elapsed = time.perf_counter() - started
            print(f"[{done[0]}/{total}] {name} chunk done ({elapsed:.0f} s)", flush=True)

    return bar


def _save(out: Path, plan: Chapter2Plan, name: str, parts: Sequence[Outcome]) -> None:
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    cond = _condition(name)
    cockroaches = np.concatenate([p.cockroaches for p in parts])
    robots = np.concatenate([p.robots for p in parts])
    np.savez_compressed(
        folder / "occupancy.npz",
        t_s=parts[0].t_s,
        cockroaches=cockroaches.astype(np.int16),
        robots=robots.astype(np.int16),
    )
    params = make_params(cond.shelters, plan.dt, plan.params)
    meta = {
        "name": name,
        "n_cockroaches": cond.n_cockroaches,
        "n_robots": cond.n_robots,
        "shelters": ["identical"] * 2
        if cond.shelters == "identical"
        else [s.kind for s in params.arena.shelters],
        "trials": int(cockroaches.shape[0]),
        "duration_s": float(parts[0].t_s[-1]),
        "dt_s": plan.dt,
        "seed": plan.seed,
        "robot_prefer": cond.prefer if cond.n_robots else None,
        "individual_steps": int(sum(p.steps for p in parts)),
        "cpu_seconds": round(sum(p.seconds for p in parts), 1),
    }
    (folder / "condition.json").write_text(json.dumps(meta, indent=2))
    final = parts[0].final
    if final:
        arena = params.arena
        image = render.top_view(
            arena.radius,
            [(s.x, s.y, s.radius) for s in arena.shelters],
            [arena.light_centre(s.kind) for s in arena.shelters],
            final["cxy"],
            final["resting"],
            final["rxy"],
            final["rphi"],
            (params.robot.length, params.robot.width),
            params.cockroach.radius,
        )
        render.write_png(folder / "top_view.png", image)
        if name == TOP_VIEW_CONDITION or not (out / "top_view.png").exists():
            render.write_png(out / "top_view.png", image)
    if name in O1_CONDITIONS:
        with open(folder / "bouts.csv", "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["kind", "shelter", "trial", "duration_s", "censored"])
            offset = 0
            for part in parts:
                b = part.bouts
                for row in zip(
                    b["kind"], b["shelter"], b["trial"], b["duration_s"], b["censored"], strict=True
                ):
                    writer.writerow([row[0], row[1], row[2] + offset, f"{row[3]:.2f}", int(row[4])])
                offset += part.cockroaches.shape[0]


def load_bouts(out: Path) -> dict[str, list[Any]]:
    """Every O1 bout of a run folder as columns."""
    cols: dict[str, list[Any]] = {
        "kind": [],
        "shelter": [],
        "trial": [],
        "duration_s": [],
        "censored": [],
    }
    for name in O1_CONDITIONS:
        path = out / name / "bouts.csv"
        if not path.exists():
            continue
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                cols["kind"].append(row["kind"])
                cols["shelter"].append(row["shelter"])
                cols["trial"].append(int(row["trial"]))
                cols["duration_s"].append(float(row["duration_s"]))
                cols["censored"].append(row["censored"] == "1")
    return cols


def meanfield_params(params: SocietyParams, z: int = 16) -> Any:
    """The mean-field model of eqs 2.1-2.4 matching the env's cockroach model.

    The env's join rate applies while walking under a shelter; an explorer of the mean
    field joins at ``K = join_rate * (shelter area / arena area)``, the share of its
    time a uniformly spread explorer spends under one shelter.  This ignores wall
    following (cockroaches in the model spend much of their time at the wall), so it
    is an approximation: the cross-check compares the individual chain with motion
    removed against the ODE, both with this ``K``.
    """
    from lab import meanfield

    c, arena = params.cockroach, params.arena
    dark_bright = make_params("dark-bright", params.dt, params).arena.shelters
    room = (arena.radius - c.radius) ** 2
    k = tuple(c.join_rate * s.radius**2 / room for s in dark_bright)
    return meanfield.MeanFieldParams(
        K=k,
        C=(c.capacity, c.capacity),
        theta=tuple(c.theta(s.kind) for s in dark_bright),
        lam=c.lam,
        f=c.f,
        Z=16,
    ).scaled(z)


def meanfield_checks(params: SocietyParams) -> dict[str, Any]:
    """The no-motion individual model against the ODE at Z = 16, 160, 1,600."""
    from lab import meanfield

    t_s = np.linspace(0.0, 10800.0, 181)
    return {
        f"Z={z}": meanfield.cross_check(
            meanfield_params(params, z), 200, t_s, 1.0, np.random.default_rng(0)
        )
        for z in (16, 160, 1600)
    }


def write_report(out: Path) -> Path:
    """Summarise a run folder and write its report (``lab.report2``)."""
    from lab import report2, society_stats

    run_path = out / "run.json"
    if not run_path.exists():
        raise ConfigError(f"{out} holds no chapter-2 run (no run.json); run it first")
    run = json.loads(run_path.read_text())
    summaries = {}
    for name in CONDITIONS:
        folder = out / name
        if not (folder / "occupancy.npz").exists():
            continue
        meta = json.loads((folder / "condition.json").read_text())
        data = np.load(folder / "occupancy.npz")
        summaries[name] = society_stats.summarise_condition(
            meta, data["t_s"], data["cockroaches"], data["robots"]
        )
    o1 = society_stats.residence_table(load_bouts(out))
    checks = meanfield_checks(SocietyParams())
    # the runs that filled the folder (a rerun of some conditions adds one)
    runs = run.get("runs", [])
    trials: dict[str, int] = {}
    for entry in runs:
        trials.update(entry["conditions"])
    run_info = {
        "trials": ", ".join(f"{name} {n:,}" for name, n in trials.items()),
        "duration_s": run["duration_s"],
        "dt_s": run["dt_s"],
        "seeds": f"base seed {run['seed']}, {run['chunks']} chunks per condition",
        "wall_time_s": round(sum(entry["wall_time_s"] for entry in runs), 1),
        "command": "; ".join(entry["command"] for entry in runs),
        "held_out": HELD_OUT,
    }
    return report2.write_report(out, summaries, o1, checks, run_info)


# ------------------------------------------------------------------ calibration

INSBOT_TARGET = {"bright": 0.021, "dark": 0.008}
"""Table 2.1's InsBot row: lone leaving rates per second."""


def lone_rates(
    condition: Condition,
    params: SocietyParams,
    trials: int,
    duration_s: float,
    seed: int,
    model: InsBotModel = InsBotModel(),
) -> dict[str, float]:
    """Lone leaving rates by shelter kind (censored exponential fit over the bouts)."""
    from lab import society_stats

    outcome = simulate(condition, trials, seed, params, duration_s, model=model, track_bouts=True)
    kind = "insbot" if condition.n_robots else "cockroach"
    table = society_stats.residence_table(outcome.bouts)
    return {shelter: float(table[(kind, shelter)]["rate"]) for shelter in ("bright", "dark")}


def fit_insbot(
    params: SocietyParams,
    trials: int = 500,
    duration_s: float = 3600.0,
    iterations: int = 3,
    seed: int = 0,
    start: InsBotModel = InsBotModel(),
) -> list[dict[str, float]]:
    """Fit the robot table's lone leaving rates to Table 2.1's InsBot row.

    A fixed-point iteration: each ``theta`` is multiplied by target / measured, where
    measured is the lone InsBot's leaving rate (time from stopping under a shelter to
    leaving its disc) over ``trials`` lone trials.  Returns one row per iteration.
    """
    model = start
    rows = []
    for i in range(iterations):
        rates = lone_rates(O1_CONDITIONS["o1-insbot"], params, trials, duration_s, seed + i, model)
        rows.append(
            {
                "iteration": i,
                "theta_bright": model.theta_bright,
                "theta_dark": model.theta_dark,
                "measured_bright": rates["bright"],
                "measured_dark": rates["dark"],
            }
        )
        model = dataclasses.replace(
            model,
            theta_bright=model.theta_bright * INSBOT_TARGET["bright"] / rates["bright"],
            theta_dark=model.theta_dark * INSBOT_TARGET["dark"] / rates["dark"],
        )
    return rows


def calibrate_cockroaches(
    candidates: Sequence[dict[str, float]],
    trials: int = 200,
    duration_s: float = 10800.0,
    dt: float = 0.1,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Score cockroach-model candidates on O2 and O3 (pure groups of 16).

    Per candidate (keyword arguments of ``CockroachParams``): the share of trials with
    more than half of the group under one shelter (mean of the last 30 snapshots), and
    under each shelter, for identical and for dark-bright shelters.  This is how the
    defaults of ``env.society.params`` were chosen (``docs/results/chapter2/
    calibration.csv``); O4 is never used.
    """
    from env.society.params import CockroachParams

    rows = []
    for kw in candidates:
        params = SocietyParams(cockroach=CockroachParams(**kw), dt=dt)
        row: dict[str, Any] = {"params": json.dumps(kw)}
        for name in ("o2-pure", "o3-pure"):
            out = simulate(CONDITIONS[name], trials, seed, params, duration_s)
            mean = out.cockroaches[:, -30:].mean(axis=1)
            half = 16 / 2
            row[f"{name}_one"] = float((mean > half).any(axis=1).mean())
            row[f"{name}_shelter0"] = float((mean[:, 0] > half).mean())
            row[f"{name}_shelter1"] = float((mean[:, 1] > half).mean())
        rows.append(row)
    return rows


CROWD_TARGET = {"o2-mixed-one": 0.85, "o3-mixed-dark": 0.60, "o3-mixed-bright": 0.25}
"""What the crowd fit aims at: the thesis's mixed groups (Fig. 2.14: one shelter in more
than 85% of the trials; Fig. 2.15: dark 60%, bright 25%, none 15%)."""


def crowd_loss(o2_one: float, o3_dark: float, o3_bright: float) -> float:
    """The crowd fit's loss: O2's shortfall below 85% plus O3's mean absolute error.

    Examples
    --------
    >>> round(crowd_loss(0.85, 0.60, 0.25), 12)
    0.0
    >>> round(crowd_loss(0.75, 0.70, 0.10), 6)  # 0.10 + (0.10 + 0.15 + 0.05) / 3
    0.2
    """
    o3_none = 1.0 - o3_dark - o3_bright
    o3 = abs(o3_dark - 0.60) + abs(o3_bright - 0.25) + abs(o3_none - 0.15)
    return max(0.0, CROWD_TARGET["o2-mixed-one"] - o2_one) + o3 / 3


def _crowd_task(args: tuple[float, str, int, float, int]) -> tuple[float, str, dict[str, float]]:
    crowd, name, trials, duration_s, seed = args
    from lab import society_stats

    params = dataclasses.replace(SocietyParams(), dt=0.1)
    out = simulate(
        CONDITIONS[name], trials, seed, params, duration_s, model=InsBotModel(crowd=crowd)
    )
    group = CONDITIONS[name].n_cockroaches + CONDITIONS[name].n_robots
    won = society_stats.rule_half(society_stats.final_counts(out.cockroaches, out.robots), group)
    result = {"one": float(np.mean(won >= 0)), "shelter0": float(np.mean(won == 0))}
    result["shelter1"] = float(np.mean(won == 1))
    result["robots_sheltered"] = float(out.robots[:, -30:].sum(axis=2).mean() / 4)
    return crowd, name, result


def fit_crowd(
    candidates: Sequence[float],
    trials: int = 200,
    duration_s: float = 10800.0,
    seed: int = 0,
    workers: int = 2,
) -> list[dict[str, float]]:
    """Score values of ``InsBotModel.crowd`` on the mixed groups of O2 and O3.

    Every candidate runs the same seeds (common random numbers); the rule is "more than
    half of the group under one shelter".  O4 is never run: it stays held out.  Returns
    one row per candidate with ``crowd_loss``; the smallest loss is the fit if it stands
    out of the trials' noise (in ``docs/results/chapter2/crowd_fit.csv`` it did not, and
    the default stayed 4).
    """
    tasks = [(c, name, trials, duration_s, seed) for c in candidates for name in
             ("o2-mixed", "o3-mixed")]  # fmt: skip
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        done = pool.map(_crowd_task, tasks)
    by = {(c, name): r for c, name, r in done}
    rows = []
    kinds = [s.kind for s in make_params("dark-bright", 0.1).arena.shelters]
    dark, bright = kinds.index("dark"), kinds.index("bright")
    for c in candidates:
        o2, o3 = by[(c, "o2-mixed")], by[(c, "o3-mixed")]
        row = {
            "crowd": c,
            "o2_mixed_one": o2["one"],
            "o3_mixed_dark": o3[f"shelter{dark}"],
            "o3_mixed_bright": o3[f"shelter{bright}"],
            "o3_mixed_none": 1.0 - o3["one"],
            "o2_robots_sheltered": o2["robots_sheltered"],
            "o3_robots_sheltered": o3["robots_sheltered"],
        }
        row["loss"] = crowd_loss(o2["one"], row["o3_mixed_dark"], row["o3_mixed_bright"])
        rows.append(row)
    return rows


def perception_census(
    condition: str = "o2-mixed",
    trials: int = 100,
    warm_s: float = 3600.0,
    census_s: float = 600.0,
    seed: int = 1,
) -> dict[str, Any]:
    """What stopped robots under a shelter perceive, against who is really there.

    After ``warm_s`` simulated seconds (groups formed), every second for ``census_s``:
    for each robot stopped inside a shelter's disc, the sheltered individuals at that
    shelter (eqs 2.3-2.4's count, itself included) and the neighbour class (0 to 4 or
    more) and shelter type (none, bright, dark) its controller perceived.  Returns
    ``counts[z][n]`` (robot-seconds) and ``shelter_seen`` shares.
    """
    cond = CONDITIONS[condition]
    nr = cond.n_robots
    p = make_params(cond.shelters, 0.1, dataclasses.replace(SocietyParams(), dt=0.1))
    rng = np.random.default_rng(seed)
    sim = Society(p, cond.n_cockroaches, nr, trials, rng)
    ctl = make_controller(p, trials * nr, cond.prefer or "dark", rng)
    group = cond.n_cockroaches + nr
    counts = np.zeros((group + 1, 5), dtype=np.int64)
    seen = np.zeros(3, dtype=np.int64)
    warm, every = round(warm_s / p.dt), round(1.0 / p.dt)
    for k in range(warm + round(census_s / p.dt)):
        obs = sim.observe(ctl.needs_ir().reshape(trials, nr)).reshape(trials * nr, -1)
        sim.step(ctl.act(obs).reshape(trials, nr, 2))
        if k < warm or k % every:
            continue
        disc = sim.disc_of(sim.rxy)
        here = (disc >= 0) & sim.robot_stopped()
        b, _ = np.nonzero(here)
        z = sim.sheltered()[b, disc[here]]
        perceived = np.asarray(ctl.neighbours, dtype=np.int64).reshape(trials, nr)[here]
        np.add.at(counts, (z, perceived), 1)
        seen += np.bincount(
            np.asarray(ctl.shelter, dtype=np.int64).reshape(trials, nr)[here], minlength=3
        )
    return {
        "condition": condition,
        "trials": trials,
        "counts": counts.tolist(),
        "shelter_seen": {
            name: float(share)
            for name, share in zip(("none", "bright", "dark"), seen / seen.sum(), strict=True)
        },
    }


def _main(argv: Sequence[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m lab.chapter2", description="Calibration steps of the chapter-2 model."
    )
    sub = parser.add_subparsers(dest="what", required=True)
    fit = sub.add_parser("fit-insbot", help="fit the robot table's lone leaving rates")
    fit.add_argument("--trials", type=int, default=500)
    fit.add_argument("--hours", type=float, default=1.0)
    fit.add_argument("--iterations", type=int, default=3)
    fit.add_argument("--out", type=Path, required=True, help="CSV to write")
    cal = sub.add_parser("calibrate", help="score cockroach-model candidates on O2-O3")
    cal.add_argument("--candidates", required=True, help="JSON list of CockroachParams kwargs")
    cal.add_argument("--trials", type=int, default=200)
    cal.add_argument("--out", type=Path, required=True, help="CSV to write")
    crowd = sub.add_parser(
        "fit-crowd", help='score the robot table\'s "4 or more" neighbours on mixed O2-O3'
    )
    crowd.add_argument("--candidates", default="4,6,8,11,15", help="comma-separated values")
    crowd.add_argument("--trials", type=int, default=200)
    crowd.add_argument("--hours", type=float, default=3.0)
    crowd.add_argument("--workers", type=int, default=2)
    crowd.add_argument("--out", type=Path, required=True, help="CSV to write")
    census = sub.add_parser(
        "perception", help="what stopped robots under a shelter perceive (o2-mixed)"
    )
    census.add_argument("--trials", type=int, default=100)
    census.add_argument("--out", type=Path, required=True, help="JSON to write")
    args = parser.parse_args(argv)
    if args.what == "perception":
        found = perception_census(trials=args.trials)
        args.out.write_text(json.dumps(found, indent=1) + "\n")
        print(json.dumps(found["shelter_seen"]))
        for z, row in enumerate(found["counts"]):
            if sum(row):
                print(z, row)
        return 0
    params = dataclasses.replace(SocietyParams(), dt=0.1)
    if args.what == "fit-insbot":
        rows: list[dict[str, Any]] = list(
            fit_insbot(params, args.trials, args.hours * 3600.0, args.iterations)
        )
    elif args.what == "fit-crowd":
        values = [float(v) for v in args.candidates.split(",")]
        rows = list(fit_crowd(values, args.trials, args.hours * 3600.0, workers=args.workers))
    else:
        rows = calibrate_cockroaches(json.loads(args.candidates), args.trials)
    with open(args.out, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    for row in rows:
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
