"""Hosted society trials beside the same trials played in one process (issue 12 part 4).

A *hosted* trial runs the mixed society of thesis ch. 2 as the service runs it: a
broker on a free loopback port, the game host (``swarmtree game --env society``) and
one robot process per InsBot (``swarmtree agent --controller insbot --game --player
robot_K --seed S``), each driving its body with its own InsBot controller (``n = 1``).
The *in-process reference* plays the same trial (the same env seed) in this process
with R separate ``n = 1`` controllers made and seeded exactly as the robot processes
make and seed theirs (``broker.player.make_driver``: ``swarmtree.run.insbot.make_controller``
with ``controller_rng(S, K)``).  Observations cross the wire as float64 copies of the
env's float32 readings and wheel speeds as float64 copies of the controller's float32
output, so nothing is rounded: a hosted trial in which no move was missed must match
its reference exactly, snapshot for snapshot, and end in the same state (the host's
``society_digest``).  A missed move (the robot stops for that step) breaks the
equality; then only the statistics can be compared.

    python -m lab.society_hosted --out DIR --seeds 0,1 --hours 3

runs one hosted trial and its reference per seed and writes ``DIR/report.md``
(occupancy at the end and over time, hosted beside in-process, missed moves, wall
times), ``DIR/summary.json`` and each hosted trial's folder (``seed-S/game``: the
host's ``snapshots.csv`` and ``game.json``; ``seed-S/logs``).
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import IO, Any

import numpy as np

from broker import launch
from broker.game import GameConf, society_digest, society_info
from broker.launch import Child
from broker.player import make_driver
from swarmtree.errors import ConfigError

Snapshot = tuple[float, list[int], list[int]]
"""Simulated time, cockroaches under each shelter, robots under each shelter."""
HOST_READY = re.compile(r"^swarmtree game \S+: society ")


@dataclass(frozen=True)
class SocietyTrial:
    """One trial of the mixed society, hosted or in-process."""

    seed: int = 0
    """The env's seed."""
    robot_seed: int | None = None
    """The robots' ``--seed`` (body K's controller: ``controller_rng(robot_seed, K)``);
    None: ``seed``."""
    cockroaches: int = 12
    robots: int = 4
    shelters: str = "dark-bright"
    hours: float = 3.0
    """Simulated hours of the trial."""
    dt: float = 0.1
    """Simulated seconds per step."""
    snapshot_s: float = 60.0
    """Simulated seconds between two snapshots."""
    step_timeout: float = 5.0
    """Seconds the host waits for a step's moves (generous: a missed move breaks the
    exact agreement, a slow step only costs time)."""
    trial: str = "society"
    """The trial's name on the broker."""

    @property
    def seed_of_robots(self) -> int:
        return self.seed if self.robot_seed is None else self.robot_seed

    def game_conf(self) -> GameConf:
        """The host's configuration (and so the env's)."""
        return GameConf(
            trial=self.trial,
            env="society",
            episodes=1,
            seed=self.seed,
            cockroaches=self.cockroaches,
            robots=self.robots,
            shelters=self.shelters,
            duration_s=self.hours * 3600.0,
            dt=self.dt,
            snapshot_s=self.snapshot_s,
            step_timeout=self.step_timeout,
        )

    @property
    def steps(self) -> int:
        """Steps of the trial."""
        return round(self.hours * 3600.0 / self.dt)


@dataclass
class Outcome:
    """What one trial gave."""

    snapshots: list[Snapshot]
    digest: str
    """``broker.game.society_digest`` at the end."""
    steps: int
    missed: dict[str, int]
    """Moves missed per robot (the in-process reference misses none)."""
    seconds: float
    """Wall time: for a hosted trial from starting the broker to the host's exit."""
    pids: list[int] = field(default_factory=list)
    """The processes a hosted trial started (all stopped when it returns)."""

    @property
    def total_missed(self) -> int:
        return sum(self.missed.values())


def agree(a: Outcome, b: Outcome) -> bool:
    """Whether two trials followed the same trajectory: equal snapshots, equal end state."""
    return a.snapshots == b.snapshots and a.digest == b.digest


# ---------------------------------------------------------------- in process


def play_in_process(trial: SocietyTrial) -> Outcome:
    """The reference: the trial played in this process, one ``n = 1`` InsBot controller
    per body, each made and seeded as the robot process of that body makes its own."""
    started = time.perf_counter()
    conf = trial.game_conf()
    env = conf.make_env()
    info = society_info(conf, env)
    controllers = {
        p: make_driver(info, p, "reference", "insbot", trial.seed_of_robots).controller
        for p in env.possible_agents
    }
    obs, _ = env.reset(seed=conf.seed)
    steps = 0
    while env.agents:
        actions = {p: controllers[p].act(obs[p][None, :])[0] for p in env.agents}
        obs, *_ = env.step(actions)
        steps += 1
    return Outcome(
        snapshots=[(float(t), list(c), list(r)) for t, c, r in env.snapshots],
        digest=society_digest(env),
        steps=steps,
        missed=dict.fromkeys(env.possible_agents, 0),
        seconds=time.perf_counter() - started,
    )


# ---------------------------------------------------------------- hosted


def play_hosted(
    trial: SocietyTrial, out: Path, timeout: float | None = None, stdout: IO[str] | None = None
) -> Outcome:
    """The trial hosted: broker, host and one robot process per body, all stopped (by
    pid) before it returns, however it ends.  The host's files go to ``out/game``, the
    processes' logs to ``out/logs``; ``timeout`` bounds the game (default: 300 s plus
    0.1 s a step)."""
    limit = timeout if timeout is not None else 300.0 + 0.1 * trial.steps
    children: list[Child] = []
    started = time.perf_counter()

    def start(name: str, args: list[str], on_line: Any = None) -> Child:
        child = Child(args, name=name, log=out / "logs" / f"{name}.log", on_line=on_line)
        children.append(child)
        return child

    def progress(line: str) -> None:
        if stdout is not None and line.startswith(("  t ", "episode ")):
            print(f"  seed {trial.seed} host: {line.strip()}", file=stdout, flush=True)

    try:
        router = start("broker", launch.command("broker", "--listen", "tcp/127.0.0.1:0"))
        endpoint = launch.endpoints_of(router.wait_for_line(launch.BROKER_READY, 60))[0]
        host = start(
            "host",
            launch.command(
                "game",
                "--env",
                "society",
                "--trial",
                trial.trial,
                "--cockroaches",
                str(trial.cockroaches),
                "--robots",
                str(trial.robots),
                "--shelters",
                trial.shelters,
                "--hours",
                repr(trial.hours),
                "--dt",
                repr(trial.dt),
                "--snapshot-s",
                repr(trial.snapshot_s),
                "--seed",
                str(trial.seed),
                "--step-timeout",
                repr(trial.step_timeout),
                "--out",
                str(out / "game"),
                "--connect",
                endpoint,
            ),
            progress,
        )
        host.wait_for_line(HOST_READY, 60)
        robots = [
            start(
                f"insbot-{k}",
                launch.command(
                    "agent",
                    "--controller",
                    "insbot",
                    "--game",
                    "--player",
                    f"robot_{k}",
                    "--id",
                    f"insbot-{k}",
                    "--trial",
                    trial.trial,
                    "--seed",
                    str(trial.seed_of_robots),
                    "--connect",
                    endpoint,
                ),
            )
            for k in range(trial.robots)
        ]
        for robot in robots:
            robot.wait_for_line(launch.agent_ready(), 120)
        try:
            code = host.popen.wait(limit)
        except subprocess.TimeoutExpired:
            raise ConfigError(f"the hosted trial did not finish within {limit:g} s") from None
        if code != 0:
            raise ConfigError(f"the game host failed (log {host.log_path}): {host.lines[-3:]}")
        seconds = time.perf_counter() - started
        for robot in robots:  # they leave when the host says the game is over
            try:
                left = robot.popen.wait(30)
            except subprocess.TimeoutExpired:
                raise ConfigError(f"{robot.name} did not leave after the game") from None
            if left != 0:
                raise ConfigError(f"{robot.name} failed (log {robot.log_path}): {robot.lines[-3:]}")
    finally:
        pids = [c.popen.pid for c in children]
        for child in [c for c in children if c.name != "broker"] + children[:1]:
            child.stop()
    summary = json.loads((out / "game" / "game.json").read_text())
    return Outcome(
        snapshots=read_snapshots(out / "game" / "snapshots.csv"),
        digest=summary["digests"][0],
        steps=summary["steps"],
        missed=summary["missed"],
        seconds=seconds,
        pids=pids,
    )


def read_snapshots(path: Path) -> list[Snapshot]:
    """A host's ``snapshots.csv`` (its first episode) as the env keeps its snapshots."""
    with path.open() as stream:
        rows = [r for r in csv.DictReader(stream) if r["episode"] == "1"]
    return [
        (
            float(r["time_s"]),
            [int(r["cockroaches_0"]), int(r["cockroaches_1"])],
            [int(r["robots_0"]), int(r["robots_1"])],
        )
        for r in rows
    ]


# ---------------------------------------------------------------- the comparison


def compare(
    trial: SocietyTrial, seeds: Sequence[int], out: Path, stdout: IO[str] = sys.stdout
) -> Path:
    """One hosted trial and its in-process reference per seed; write the report."""
    out.mkdir(parents=True, exist_ok=True)
    results: dict[int, tuple[Outcome, Outcome]] = {}
    started = time.perf_counter()
    for seed in seeds:
        one = replace(trial, seed=seed, robot_seed=None, trial=f"{trial.trial}-{seed}")
        print(f"seed {seed}: hosted trial of {one.steps:,} steps ...", file=stdout, flush=True)
        hosted = play_hosted(one, out / f"seed-{seed}", stdout=stdout)
        print(f"seed {seed}: in-process reference ...", file=stdout, flush=True)
        reference = play_in_process(one)
        results[seed] = (hosted, reference)
        same = "identical" if agree(hosted, reference) else "DIFFERENT"
        print(
            f"seed {seed}: {same}; missed {hosted.total_missed}; hosted {hosted.seconds:.1f} s, "
            f"in-process {reference.seconds:.1f} s",
            file=stdout,
            flush=True,
        )
    wall = time.perf_counter() - started
    summary = {
        "trial": {k: v for k, v in asdict(trial).items() if k not in ("seed", "robot_seed")},
        "seeds": list(seeds),
        "wall_time_s": round(wall, 1),
        "trials": {
            str(seed): {
                "identical": agree(h, r),
                "digest_hosted": h.digest,
                "digest_in_process": r.digest,
                "missed": h.missed,
                "steps": h.steps,
                "seconds_hosted": round(h.seconds, 1),
                "seconds_in_process": round(r.seconds, 1),
                "snapshots_hosted": h.snapshots,
                "snapshots_in_process": r.snapshots,
            }
            for seed, (h, r) in results.items()
        },
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    path = out / "report.md"
    path.write_text(report(trial, results, wall))
    return path


def _row(s: Snapshot) -> str:
    return f"{s[1][0]} / {s[1][1]} | {s[2][0]} / {s[2][1]}"


def _means(outcomes: Sequence[Outcome], n: int) -> tuple[float, float]:
    """Mean fraction of ``n`` individuals under shelter 0 and shelter 1 over a trial's
    snapshots, averaged over trials (cockroaches: ``n`` cockroaches)."""
    first = [np.mean([s[1][0] for s in o.snapshots]) / max(n, 1) for o in outcomes]
    second = [np.mean([s[1][1] for s in o.snapshots]) / max(n, 1) for o in outcomes]
    return float(np.mean(first)), float(np.mean(second))


def report(trial: SocietyTrial, results: dict[int, tuple[Outcome, Outcome]], wall: float) -> str:
    """The Markdown report of ``compare``."""
    kinds = trial.shelters.split("-") if trial.shelters == "dark-bright" else ["dark", "dark"]
    names = f"{kinds[0]} / {kinds[1]}"
    lines = [
        "# Hosted InsBots beside in-process InsBots (issue 12 part 4)",
        "",
        f"{trial.cockroaches} cockroaches and {trial.robots} InsBots, shelters "
        f"{trial.shelters}, {trial.hours:g} simulated hours at dt {trial.dt:g} s "
        f"({trial.steps:,} steps), snapshots every {trial.snapshot_s:g} s.  Hosted: a broker, "
        "`swarmtree game --env society` and one `swarmtree agent --controller insbot` "
        f"process per InsBot (step timeout {trial.step_timeout:g} s; a missed move stops "
        "the robot for that step).  In-process: the same env seed, one `n = 1` controller "
        "per body seeded as the robot processes seed theirs.  Robot seed = env seed.",
        "",
        "| seed | trajectories | missed moves | final state digest | hosted wall s "
        "| in-process wall s |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for seed, (h, r) in results.items():
        lines.append(
            f"| {seed} | {'identical' if agree(h, r) else 'different'} | {h.total_missed} "
            f"| {h.digest[:12]}{' = ' if h.digest == r.digest else ' != '}{r.digest[:12]} "
            f"| {h.seconds:.1f} | {r.seconds:.1f} |"
        )
    hosted = [h for h, _ in results.values()]
    refs = [r for _, r in results.values()]
    hm, rm = _means(hosted, trial.cockroaches), _means(refs, trial.cockroaches)
    lines += [
        "",
        f"Mean share of the cockroaches under the {names} shelter over every snapshot and "
        f"seed: hosted {hm[0]:.3f} / {hm[1]:.3f}, in-process {rm[0]:.3f} / {rm[1]:.3f}.",
        "",
        "## At the end",
        "",
        f"| seed | time s | hosted cockroaches {names} | hosted robots {names} "
        f"| in-process cockroaches {names} | in-process robots {names} |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for seed, (h, r) in results.items():
        lines.append(f"| {seed} | {h.snapshots[-1][0]:g} | {_row(h.snapshots[-1])} | "
                     f"{_row(r.snapshots[-1])} |")  # fmt: skip
    lines += ["", "## Over time", ""]
    for seed, (h, r) in results.items():
        lines += [
            f"Seed {seed} (cockroaches and robots under the {names} shelter):",
            "",
            "| time s | hosted cockroaches | hosted robots | in-process cockroaches "
            "| in-process robots | equal |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for i in range(max(len(h.snapshots), len(r.snapshots))):
            a = h.snapshots[i] if i < len(h.snapshots) else None
            b = r.snapshots[i] if i < len(r.snapshots) else None
            shown = a if a is not None else b
            assert shown is not None
            lines.append(
                f"| {shown[0]:g} | {_row(a) if a else '-'} | {_row(b) if b else '-'} "
                f"| {'yes' if a == b else 'NO'} |"
            )
        lines.append("")
    lines.append(f"Wall time of the whole comparison: {wall:.1f} s.")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- entry point


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m lab.society_hosted``: hosted and in-process trials, and the report."""
    parser = argparse.ArgumentParser(
        prog="python -m lab.society_hosted", description=__doc__.split("\n\n")[0]
    )
    defaults = SocietyTrial()
    parser.add_argument("--out", type=Path, required=True, help="the report's folder")
    parser.add_argument("--seeds", default="0,1", help="env seeds, comma-separated; default 0,1")
    parser.add_argument("--hours", type=float, default=defaults.hours, help="default 3")
    parser.add_argument("--cockroaches", type=int, default=defaults.cockroaches)
    parser.add_argument("--robots", type=int, default=defaults.robots)
    parser.add_argument(
        "--shelters", choices=("dark-bright", "identical"), default=defaults.shelters
    )
    parser.add_argument("--dt", type=float, default=defaults.dt)
    parser.add_argument("--snapshot-s", type=float, default=defaults.snapshot_s)
    parser.add_argument("--step-timeout", type=float, default=defaults.step_timeout)
    args = parser.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        parser.error(f"--seeds {args.seeds!r} is not a comma-separated list of integers")
    if not seeds:
        parser.error("--seeds names no seed")
    trial = SocietyTrial(
        hours=args.hours,
        cockroaches=args.cockroaches,
        robots=args.robots,
        shelters=args.shelters,
        dt=args.dt,
        snapshot_s=args.snapshot_s,
        step_timeout=args.step_timeout,
    )

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    try:
        trial.game_conf()  # checks the settings before anything starts
        path = compare(trial, seeds, args.out)
    except ConfigError as error:
        print(f"lab.society_hosted: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("lab.society_hosted: interrupted; every process it started was stopped")
        return 130
    print(f"report written to {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
