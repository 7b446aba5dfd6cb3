"""Chaos soak (issue 13): robots killed or restarted on a seeded schedule during a trial.

Run ``python -m lab.chaos --seed S --rounds 50 --robots 5 --out DIR`` from the
repository root.  It starts ``swarmtree broker``, N robots (``swarmtree agent``, small
U-Tree learners against static opponents, each with its own ``--state-dir``) and a
coordinator (CLASS rounds of a few episodes, quorum below N), all on a free loopback
port.  Every U(2, 8) seconds a seeded schedule (``schedule``) SIGKILLs a robot and
either leaves it down until the next event (*kill*) or starts it again at once on the
same state folder (*restart*); a robot left down is started again at the next event.
The seed is printed first, so a failing run is rerun with the same schedule (the
moments the events hit the rounds still vary with the machine's load).

While the trial runs, a session records every robot heartbeat (``heartbeats.jsonl``)
and a thread samples the coordinator's resident memory (VmRSS), open files
(``/proc/PID/fd``) and threads once a second, and looks for zombies among the
processes started here.  When the coordinator has finished, the robots are stopped
(SIGTERM) and the invariants are checked from the logs (pure functions over the
lines, ``check_*``):

round ids strictly increase
    ``rounds.jsonl`` holds rounds 1, 2, ... in order, none twice.
results tagged with their round
    every participant's result that a round accepted was made for that round: the
    robot's own heartbeat says it answered the round's gather (state ``waiting``,
    round r) at the episode the coordinator logged for it.
no (robot, round) applied twice
    an adopt is a step of one in a robot's ``version - episode`` (every episode and
    every adopt adds one to the version); the round it adopted is the round of the
    heartbeat after it.  Over all of a robot's processes no round is adopted twice.
adopted only accepted results
    a robot adopts round r only if round r merged with its result.
robot logs consistent
    each robot's final checkpoint agrees with its last heartbeat, its ``episodes.csv``
    numbers its episodes 1, 2, ... without a gap or repeat, and its rounds never go back.
trial finished
    the coordinator exited 0 with every round logged.
memory / open files / threads within 10 %
    the median of the coordinator's samples over the last ``window`` seconds is within
    ``tolerance`` of the median over the ``window`` seconds after warm-up (the close of
    round ``warmup``); the peak after warm-up is reported beside it.
no zombie, nothing left running
    no child seen in state Z in two samples in a row (one second apart), and after
    the end no process started here, or of a session started here, is left.

It writes ``OUT/summary.json`` and prints a table of figures; the exit code is 1 if an
invariant failed (each failed one named on stderr), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import itertools
import json
import os
import re
import signal
import statistics
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import zenoh

from broker import keys, launch, wire
from broker.config import client_config
from broker.launch import READY_TIMEOUT_S, Child
from swarmtree.errors import ConfigError, SwarmtreeError
from swarmtree.files import read_jsonl
from swarmtree.run.checkpoints import load

TRIAL = "chaos"
"""The trial's name."""

BASE_FLAGS = ("--learner", "utree", "--opponents", "static")
"""A small robot: a U-Tree against static opponents (about 40 ms an episode)."""
ROBOT_FLAGS = ("--checkpoint-every", "5", "--heartbeat", "0.2", "--wait-timeout", "10")
"""Beside ``BASE_FLAGS`` (replaced by a mode's learner, ``MODE_FLAGS``):
frequent checkpoints, so a restart loses few episodes; heartbeats every 0.2 s, so that
each adopt shows in a heartbeat of its own before the next round's gather."""

MODES = ("class", "wss")
"""The soak's workloads (``ChaosConf.mode``)."""
MODE_FLAGS = {"class": (), "wss": ("--learner", "sarsa")}
"""The robots' flags of each mode, beside ``ROBOT_FLAGS``."""

INVARIANTS = (
    "round ids strictly increase",
    "results tagged with their round",
    "no (robot, round) applied twice",
    "adopted only accepted results",
    "robot logs consistent",
    "trial finished",
    "memory within tolerance",
    "open files within tolerance",
    "threads within tolerance",
    "no zombie",
    "nothing left running",
)
"""The invariants checked, in the order they are reported."""

RESOURCES = (("rss_kb", "memory"), ("fds", "open files"), ("threads", "threads"))
"""The coordinator's sampled figures and the invariant each one belongs to."""


@dataclass(frozen=True)
class ChaosConf:
    """One soak: the trial's size, the schedule's seed and the checks' tolerances."""

    out: Path
    """Folder of everything the soak leaves (must not hold an earlier soak)."""
    seed: int = 0
    """Seed of the schedule of kills and restarts."""
    rounds: int = 50
    """Rounds the coordinator runs."""
    robots: int = 5
    """Robot processes."""
    quorum: int = 0
    """Fewest results a round combines; 0: ``robots - 2`` (at least 2)."""
    round_episodes: int = 20
    """Episodes every robot learns between two rounds."""
    min_gap: float = 2.0
    """Shortest time between two chaos events, in seconds."""
    max_gap: float = 8.0
    """Longest time between two chaos events, in seconds."""
    restart_share: float = 0.5
    """Share of events that start the killed robot again at once."""
    warmup: int = 0
    """The round whose close ends the warm-up of the resource figures; 0: a fifth of the
    rounds (at least 1)."""
    window: float = 5.0
    """Seconds of samples whose median is a resource figure (after warm-up, at the end)."""
    tolerance: float = 0.10
    """Largest relative change of a resource figure from warm-up to the end."""
    timeout: float = 0.0
    """Longest the trial may take, in seconds; 0: 30 s a round."""
    chaos: bool = True
    """Carry out the schedule; False: the same trial with no robot hurt (the anchor of
    the resource figures)."""
    mode: str = "class"
    """``class``: U-Tree robots whose trees CLASS merges (the trees grow all trial, and
    the coordinator's memory with them); ``wss``: flat SARSA robots sharing their tables
    (a workload that levels off: the football table has at most 1,122 states)."""

    def __post_init__(self) -> None:
        if self.rounds < 2:
            raise ConfigError(f"rounds must be at least 2, got {self.rounds}")
        if self.robots < 3:
            raise ConfigError(
                f"robots must be at least 3 (one down, a quorum of 2 left), got {self.robots}"
            )
        if self.quorum == 0:
            object.__setattr__(self, "quorum", max(2, self.robots - 2))
        if not 2 <= self.quorum < self.robots:
            raise ConfigError(
                f"quorum must lie in 2..{self.robots - 1} (below the robots), got {self.quorum}"
            )
        if self.round_episodes < 1:
            raise ConfigError(f"round_episodes must be at least 1, got {self.round_episodes}")
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if not 0 < self.min_gap <= self.max_gap:
            raise ConfigError(f"need 0 < min_gap <= max_gap, got {self.min_gap} and {self.max_gap}")
        if not 0 <= self.restart_share <= 1:
            raise ConfigError(f"restart_share must lie in [0, 1], got {self.restart_share}")
        if self.warmup == 0:
            object.__setattr__(self, "warmup", max(1, self.rounds // 5))
        if not 1 <= self.warmup < self.rounds:
            raise ConfigError(f"warmup must lie in 1..{self.rounds - 1}, got {self.warmup}")
        if not self.window > 0 or not 0 < self.tolerance < 1:
            raise ConfigError(
                f"need window > 0 and tolerance in (0, 1), got {self.window}, {self.tolerance}"
            )
        if self.timeout < 0:
            raise ConfigError(f"timeout must be positive or 0, got {self.timeout}")
        if self.timeout == 0:
            object.__setattr__(self, "timeout", 30.0 * self.rounds)

    @property
    def robot_ids(self) -> list[str]:
        """The robots' ids: ``r0``, ``r1``, ..."""
        return [f"r{k}" for k in range(self.robots)]


# ---------------------------------------------------------------- the schedule


@dataclass(frozen=True)
class Event:
    """One chaos event: at ``at`` seconds from the start, SIGKILL ``robot`` (index)."""

    at: float
    kind: str
    """``kill`` (left down until the next event) or ``restart`` (started again at once)."""
    robot: int
    revive: tuple[int, ...] = ()
    """Robots left down by the previous event, started again first."""


def schedule(
    seed: int,
    robots: int,
    duration: float,
    min_gap: float = 2.0,
    max_gap: float = 8.0,
    restart_share: float = 0.5,
) -> list[Event]:
    """The events of a soak of ``duration`` seconds, drawn from ``seed`` alone.

    Gaps are U(``min_gap``, ``max_gap``); each event first starts again the robot the
    previous one left down, then picks a kind and a robot among those up.

    Examples
    --------
    >>> events = schedule(7, robots=4, duration=30.0)
    >>> events == schedule(7, robots=4, duration=30.0)
    True
    >>> all(2.0 <= b.at - a.at <= 8.0 for a, b in zip(events, events[1:]))
    True
    >>> all(e.robot not in e.revive for e in events)
    True
    """
    rng = np.random.default_rng(seed)
    events: list[Event] = []
    down: tuple[int, ...] = ()
    t = 0.0
    while True:
        t += float(rng.uniform(min_gap, max_gap))
        if t > duration:
            return events
        kind = "restart" if rng.random() < restart_share else "kill"
        # Those down are started again first; the one just started is not picked.
        up = [k for k in range(robots) if k not in down]
        robot = int(up[int(rng.integers(len(up)))])
        events.append(Event(at=round(t, 3), kind=kind, robot=robot, revive=down))
        down = (robot,) if kind == "kill" else ()


# ---------------------------------------------------------------- the checks (pure)


@dataclass(frozen=True)
class Adopt:
    """A round's result adopted by a robot, as its heartbeats show it."""

    robot: str
    pid: int
    round: int | None
    """The adopted round; None when no heartbeat came between the adopt and the next
    gather (the round cannot be told)."""
    t: float


def check_round_ids(rounds: Sequence[dict[str, Any]]) -> list[str]:
    """Failures of "round ids strictly increase" in ``rounds.jsonl``'s lines.

    Examples
    --------
    >>> check_round_ids([{"round": 1}, {"round": 2}, {"round": 3}])
    []
    >>> check_round_ids([{"round": 1}, {"round": 3}, {"round": 2}])
    ['round 2 logged after round 3']
    """
    failures = []
    for before, after in itertools.pairwise(rounds):
        if after["round"] <= before["round"]:
            failures.append(f"round {after['round']} logged after round {before['round']}")
    return failures


def check_finished(
    rounds: Sequence[dict[str, Any]], expected: int, exit_code: int | None
) -> list[str]:
    """Failures of "trial finished": the coordinator exited 0 having logged every round.

    Examples
    --------
    >>> check_finished([{"round": 1}, {"round": 2}], 2, 0)
    []
    >>> check_finished([{"round": 1}], 2, None)
    ['the coordinator did not exit', 'rounds [2] not logged']
    """
    failures = []
    if exit_code is None:
        failures.append("the coordinator did not exit")
    elif exit_code != 0:
        failures.append(f"the coordinator exited {exit_code}")
    missing = sorted(set(range(1, expected + 1)) - {row["round"] for row in rounds})
    if missing:
        failures.append(f"rounds {missing} not logged")
    return failures


def _by_process(beats: Sequence[dict[str, Any]]) -> dict[tuple[str, int], list[dict[str, Any]]]:
    """Heartbeats grouped by (robot, pid), each group in the robot's own order (seq)."""
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for beat in beats:
        groups.setdefault((beat["robot"], beat["pid"]), []).append(beat)
    return {k: sorted(v, key=lambda b: b["seq"]) for k, v in groups.items()}


def check_tags(rounds: Sequence[dict[str, Any]], beats: Sequence[dict[str, Any]]) -> list[str]:
    """Failures of "results tagged with their round".

    Each result a round accepted (``participants``, at the episode in ``episodes``)
    must match a heartbeat of that robot waiting for that round at that episode, which
    a robot publishes at once after it answered the round's gather.

    Examples
    --------
    >>> rounds = [{"round": 2, "participants": ["r0"], "episodes": {"r0": 20}}]
    >>> beat = {"robot": "r0", "pid": 9, "seq": 4, "state": "waiting", "round": 2}
    >>> check_tags(rounds, [beat | {"episode": 20}])
    []
    >>> check_tags(rounds, [beat | {"episode": 20, "round": 1}])
    ['round 2 accepted the result of r0 at episode 20, which no heartbeat shows answering round 2']
    """
    answered = {(b["robot"], b["round"], b["episode"]) for b in beats if b["state"] == "waiting"}
    failures = []
    for row in rounds:
        for robot in row.get("participants", []):
            episode = row.get("episodes", {}).get(robot)
            if episode is None:
                continue  # a recovered round's line holds no episodes
            if (robot, row["round"], episode) not in answered:
                failures.append(
                    f"round {row['round']} accepted the result of {robot} at episode {episode},"
                    f" which no heartbeat shows answering round {row['round']}"
                )
    return failures


def adopts_of(beats: Sequence[dict[str, Any]]) -> tuple[list[Adopt], list[str]]:
    """The adopts the heartbeats show, and failures (a version that went back).

    Within one process every episode and every adopt adds one to ``version``, so a
    step of ``version - episode`` between two heartbeats counts adopts; a step of k
    is k adopts.  The heartbeat after an adopt, if the robot is learning, is in the
    adopted round; if it is already waiting for a later round's result, the round is
    not known (None).

    Examples
    --------
    >>> b = {"robot": "r0", "pid": 9, "t": 0.0, "state": "learning"}
    >>> beats = [b | {"seq": 1, "episode": 10, "version": 10, "round": 1},
    ...          b | {"seq": 2, "episode": 11, "version": 12, "round": 2}]
    >>> adopts_of(beats)
    ([Adopt(robot='r0', pid=9, round=2, t=0.0)], [])
    """
    adopts: list[Adopt] = []
    failures = []
    for (robot, pid), group in _by_process(beats).items():
        for before, after in itertools.pairwise(group):
            step = (after["version"] - after["episode"]) - (before["version"] - before["episode"])
            if step < 0:
                failures.append(
                    f"{robot} (pid {pid}): version - episode went back from heartbeat "
                    f"{before['seq']} to {after['seq']}"
                )
            known = after["state"] != "waiting" or after["round"] == before["round"]
            for _ in range(max(step, 0)):
                adopts.append(Adopt(robot, pid, after["round"] if known else None, after["t"]))
    return adopts, failures


def check_applied_once(adopts: Sequence[Adopt]) -> list[str]:
    """Failures of "no (robot, round) applied twice", over all of a robot's processes.

    Examples
    --------
    >>> check_applied_once([Adopt("r0", 1, 3, 0.0), Adopt("r0", 2, 4, 1.0)])
    []
    >>> check_applied_once([Adopt("r0", 1, 3, 0.0), Adopt("r0", 2, 3, 1.0)])
    ['r0 adopted round 3 2 times (pids [1, 2])']
    """
    seen: dict[tuple[str, int], list[int]] = {}
    for adopt in adopts:
        if adopt.round is not None:
            seen.setdefault((adopt.robot, adopt.round), []).append(adopt.pid)
    return [
        f"{robot} adopted round {r} {len(pids)} times (pids {pids})"
        for (robot, r), pids in sorted(seen.items())
        if len(pids) > 1
    ]


def check_adopted_accepted(adopts: Sequence[Adopt], rounds: Sequence[dict[str, Any]]) -> list[str]:
    """Failures of "adopted only accepted results": a robot adopts round r only when
    round r merged with its result.

    Examples
    --------
    >>> rounds = [{"round": 3, "status": "merged", "participants": ["r0", "r1"]}]
    >>> check_adopted_accepted([Adopt("r1", 5, 3, 0.0)], rounds)
    []
    >>> check_adopted_accepted([Adopt("r2", 5, 3, 0.0)], rounds)
    ['r2 adopted round 3, which merged without its result']
    """
    merged = {row["round"]: row for row in rounds if row["status"] == "merged"}
    failures = []
    for adopt in adopts:
        if adopt.round is None:
            continue
        row = merged.get(adopt.round)
        if row is None:
            failures.append(f"{adopt.robot} adopted round {adopt.round}, which made no result")
        elif adopt.robot not in row["participants"]:
            failures.append(
                f"{adopt.robot} adopted round {adopt.round}, which merged without its result"
            )
    return failures


def check_robot_logs(
    robot: str,
    counters: dict[str, Any],
    episodes: Sequence[dict[str, str]],
    beats: Sequence[dict[str, Any]],
) -> list[str]:
    """Failures of "robot logs consistent" for one robot: its final checkpoint's
    counters, its ``episodes.csv`` rows, its heartbeats.

    Examples
    --------
    >>> rows = [{"episode": "1", "round": "0"}, {"episode": "2", "round": "1"}]
    >>> beat = {"robot": "r0", "pid": 3, "seq": 9, "t": 0.0, "episode": 2, "version": 3}
    >>> check_robot_logs("r0", {"episode": 2, "version": 3}, rows, [beat])
    []
    >>> check_robot_logs("r0", {"episode": 2, "version": 3}, rows[::-1], [beat])
    ['r0: episodes.csv numbers its episodes [2, 1]', 'r0: its round went back in episodes.csv']
    """
    failures = []
    numbers = [int(row["episode"]) for row in episodes]
    if numbers != list(range(1, counters["episode"] + 1)):
        shown = numbers if len(numbers) <= 10 else f"{numbers[:5]} ... {numbers[-5:]}"
        failures.append(f"{robot}: episodes.csv numbers its episodes {shown}")
    rounds = [int(row["round"]) for row in episodes]
    if any(b < a for a, b in itertools.pairwise(rounds)):
        failures.append(f"{robot}: its round went back in episodes.csv")
    if beats:
        last = max(beats, key=lambda b: (b["t"], b["seq"]))
        if (last["episode"], last["version"]) != (counters["episode"], counters["version"]):
            failures.append(
                f"{robot}: its last heartbeat says episode {last['episode']} version "
                f"{last['version']}, its checkpoint {counters['episode']} {counters['version']}"
            )
    return failures


def _median(samples: Sequence[dict[str, float]], name: str, lo: float, hi: float) -> float:
    values = [s[name] for s in samples if lo <= s["t"] <= hi]
    return float(statistics.median(values)) if values else float("nan")


def resource_figures(
    samples: Sequence[dict[str, float]], warm_t: float, end_t: float, window: float
) -> dict[str, dict[str, float]]:
    """Per sampled figure: its median over ``window`` s from ``warm_t`` (``warmup``),
    over ``window`` s up to ``end_t`` (``end``), their ratio, and the peak after
    ``warm_t`` over the warm-up figure (``peak_ratio``).

    Examples
    --------
    >>> samples = [{"t": float(t), "fds": 10.0 + (t > 8)} for t in range(12)]
    >>> resource_figures(samples, 2.0, 11.0, 3.0)["fds"]
    {'warmup': 10.0, 'end': 11.0, 'ratio': 1.1, 'peak_ratio': 1.1}
    """
    figures = {}
    names = [name for name, _ in RESOURCES if samples and name in samples[0]]
    for name in names:
        warm = _median(samples, name, warm_t, warm_t + window)
        end = _median(samples, name, end_t - window, end_t)
        after = [s[name] for s in samples if warm_t <= s["t"] <= end_t]
        peak = max(after) if after else float("nan")
        figures[name] = {
            "warmup": warm,
            "end": end,
            "ratio": round(end / warm, 4) if warm else float("nan"),
            "peak_ratio": round(peak / warm, 4) if warm else float("nan"),
        }
    return figures


def check_resources(figures: dict[str, dict[str, float]], tolerance: float) -> dict[str, list[str]]:
    """Failures of each resource invariant: the end figure more than ``tolerance`` (a
    fraction) away from the warm-up figure, or a figure missing.

    Examples
    --------
    >>> check_resources({"fds": {"warmup": 10.0, "end": 11.0, "ratio": 1.1}}, 0.1)
    {'open files within tolerance': []}
    >>> check_resources({"fds": {"warmup": 10.0, "end": 12.0, "ratio": 1.2}}, 0.1)
    {'open files within tolerance': ['open files: 12 at the end, 10 after warm-up (ratio 1.2)']}
    """
    failures: dict[str, list[str]] = {}
    for name, label in RESOURCES:
        if name not in figures:
            continue
        fig = figures[name]
        invariant = f"{label} within tolerance"
        ratio = fig["ratio"]
        failures[invariant] = (
            []
            if abs(ratio - 1) <= tolerance + 1e-9
            else [
                f"{label}: {fig['end']:g} at the end, {fig['warmup']:g} after warm-up "
                f"(ratio {ratio:g})"
            ]
        )
    return failures


def check_zombies(sightings: dict[int, int]) -> list[str]:
    """Failures of "no zombie": a pid seen in state Z in two samples in a row or more
    (``sightings`` holds the longest such run per pid).

    Examples
    --------
    >>> check_zombies({41: 1})
    []
    >>> check_zombies({41: 3})
    ['pid 41 was a zombie for 3 samples in a row']
    """
    return [
        f"pid {pid} was a zombie for {n} samples in a row"
        for pid, n in sorted(sightings.items())
        if n >= 2
    ]


# ---------------------------------------------------------------- /proc


def _stat(pid: int) -> tuple[str, int, int] | None:
    """State, parent pid and session id of ``pid`` from ``/proc/PID/stat``; None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # the name may hold spaces and brackets
    return fields[0], int(fields[1]), int(fields[3])


def processes_of(pids: set[int], parent: int) -> list[tuple[int, str]]:
    """Childes now alive that are in ``pids``, children of ``parent``, or in a session
    led by one of ``pids`` (their children); (pid, state) each."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        stat = _stat(int(entry))
        if stat is None:
            continue
        state, ppid, sid = stat
        if int(entry) in pids or ppid == parent or sid in pids:
            found.append((int(entry), state))
    return found


def sample_process(pid: int) -> dict[str, float] | None:
    """Resident memory (kB), open files and threads of ``pid``; None if it is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None
    rss = re.search(r"^VmRSS:\s+(\d+)", status, re.M)
    threads = re.search(r"^Threads:\s+(\d+)", status, re.M)
    if rss is None or threads is None:
        return None
    return {
        "t": time.time(),
        "rss_kb": float(rss[1]),
        "fds": float(fds),
        "threads": float(threads[1]),
    }


class Sampler:
    """A thread sampling the coordinator and looking for zombies once a second."""

    def __init__(
        self,
        started: set[int],
        period: float = 1.0,
        robots: Callable[[], dict[str, int]] = dict,
    ) -> None:
        self.started = started
        """Pids started by this soak (the set grows as robots are started again)."""
        self.period = period
        self.coordinator = 0
        self.robots = robots
        """The live robots' pids by robot id, read at every sample."""
        self.samples: list[dict[str, float]] = []
        self.robot_samples: list[dict[str, Any]] = []
        """Every robot's resident memory once a period: t, robot, pid, rss_kb."""
        self.zombie_runs: dict[int, int] = {}
        self._run: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="sampler", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(self.period):
            if self.coordinator and (s := sample_process(self.coordinator)) is not None:
                self.samples.append(s)
            for robot, pid in self.robots().items():
                if (r := sample_process(pid)) is not None:
                    self.robot_samples.append(
                        {"t": r["t"], "robot": robot, "pid": pid, "rss_kb": r["rss_kb"]}
                    )
            zombies = {pid for pid, st in processes_of(set(self.started), os.getpid()) if st == "Z"}
            self._run = {pid: self._run.get(pid, 0) + 1 for pid in zombies}
            for pid, n in self._run.items():
                self.zombie_runs[pid] = max(self.zombie_runs.get(pid, 0), n)

    def close(self) -> None:
        """Stop sampling."""
        self._stop.set()
        self._thread.join(timeout=5.0)


class BeatLog:
    """Every robot heartbeat of the trial, as a session here receives it."""

    def __init__(self, session: zenoh.Session, trial: str) -> None:
        self.trial = trial
        self.beats: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(keys.all_statuses(trial), self._heard)

    def _heard(self, sample: zenoh.Sample) -> None:
        robot = keys.parse_key(str(sample.key_expr)).robot
        if robot is None:
            return
        st = wire.decode_status(sample.payload.to_bytes(), robot=robot, trial=self.trial)
        line = {
            "t": time.time(),
            "robot": robot,
            "pid": st.pid,
            "seq": st.seq,
            "episode": st.episode,
            "version": st.version,
            "round": st.round,
            "state": st.state,
        }
        with self._lock:
            self.beats.append(line)

    def close(self) -> list[dict[str, Any]]:
        """Stop listening; the heartbeats heard."""
        self._sub.undeclare()  # type: ignore[no-untyped-call]
        with self._lock:
            return list(self.beats)


# ---------------------------------------------------------------- the soak


@dataclass
class Outcome:
    """What a soak saw, for the checks and the summary."""

    seed: int
    done: list[dict[str, Any]] = field(default_factory=list)
    """The chaos events carried out: t, kind, robot, old and new pid."""
    coordinator_exit: int | None = None
    started: set[int] = field(default_factory=set)
    samples: list[dict[str, float]] = field(default_factory=list)
    robot_samples: list[dict[str, Any]] = field(default_factory=list)
    """Every robot's resident memory once a second (``Sampler.robot_samples``)."""
    zombie_runs: dict[int, int] = field(default_factory=dict)
    left: list[tuple[int, str]] = field(default_factory=list)
    """Childes of this soak still there after the end."""
    duration_s: float = 0.0
    clock: float = 0.0
    """Unix time the schedule's clock started (the close of round 1)."""


class SoakError(SwarmtreeError):
    """The service could not be brought up for the soak (a robot did not start)."""


class _Interrupted(Exception):
    pass


def _wait_until(predicate: Callable[[], bool], timeout: float, interval: float) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds pass; its last value."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        time.sleep(interval)
    return True


def _episodes(state_dir: Path) -> list[dict[str, str]]:
    """A robot's ``episodes.csv`` rows."""
    with (state_dir / "episodes.csv").open() as stream:
        return list(csv.DictReader(stream))


def _counters(state_dir: Path) -> dict[str, Any]:
    """The counters in a robot's checkpoint: episode, steps, round, version, adopted."""
    robot: dict[str, Any] = load(state_dir / "robot.ckpt")["robot"]
    return robot


def _write_log(out: Path, name: str, proc: Child) -> None:
    (out / "logs").mkdir(exist_ok=True)
    text = "\n".join(proc.stdout_lines) + "\n--- stderr\n" + proc.stderr() + "\n"
    (out / "logs" / f"{name}.log").write_text(text)


def run_soak(conf: ChaosConf, say: Any = print) -> Outcome:
    """Start the service, run the trial under the schedule, stop everything; what it saw."""
    out = conf.out
    outcome = Outcome(seed=conf.seed)
    events = schedule(
        conf.seed, conf.robots, conf.timeout, conf.min_gap, conf.max_gap, conf.restart_share
    )
    if not conf.chaos:
        events = []
    ids = conf.robot_ids
    incarnation = dict.fromkeys(ids, 0)
    robots: dict[str, Child] = {}

    def live() -> dict[str, int]:
        # Read from the sampler's thread while this one starts and kills robots: a copy
        # of the items is one C-level step under the GIL.
        return {robot: proc.pid for robot, proc in list(robots.items())}

    sampler = Sampler(outcome.started, robots=live)
    t_start = time.time()

    def start(robot: str) -> Child:
        k = ids.index(robot)
        args = launch.command(
            "agent", "--id", robot, "--trial", TRIAL, "--connect", endpoint,
            "--state-dir", str(out / "robots" / robot), *BASE_FLAGS, "--seed", str(k),
            *ROBOT_FLAGS, *MODE_FLAGS[conf.mode],
        )  # fmt: skip
        proc = Child(args)
        outcome.started.add(proc.pid)
        robots[robot] = proc
        return proc

    def kill(robot: str) -> int:
        proc = robots.pop(robot)
        proc.send(signal.SIGKILL)
        proc.wait(10.0)  # reaped here: no zombie
        incarnation[robot] += 1
        _write_log(out, f"{robot}.{incarnation[robot]}", proc)
        return proc.pid

    def stop_robots() -> None:
        for proc in robots.values():  # all at once: each checkpoints and closes its session
            proc.send(signal.SIGTERM)
        for robot, proc in list(robots.items()):
            proc.stop()
            _write_log(out, f"{robot}.{incarnation[robot] + 1}", proc)
        robots.clear()

    def ready(robot: str) -> bool:
        return any(launch.agent_ready(robot).search(line) for line in robots[robot].stdout_lines)

    with contextlib.ExitStack() as stack:
        stack.callback(sampler.close)
        broker_proc, endpoint = stack.enter_context(launch.broker())
        outcome.started.add(broker_proc.pid)
        session = stack.enter_context(zenoh.open(client_config([endpoint])))
        beat_log = BeatLog(session, TRIAL)
        stack.callback(stop_robots)
        for robot in ids:
            start(robot)
        for robot in ids:
            if not _wait_until(partial(ready, robot), 3 * READY_TIMEOUT_S, 0.1):
                raise SoakError(f"robot {robot} did not start: {robots[robot].stderr()}")
        flags = (
            "--rounds", str(conf.rounds), "--round-episodes", str(conf.round_episodes),
            "--quorum", str(conf.quorum), "--expect", str(conf.robots), "--deadline", "15",
            "--gather-timeout", "5", "--push-timeout", "5", "--stall-after", "3",
            "--mode", conf.mode,
        )  # fmt: skip
        coord = Child(
            launch.command(
                "coordinator", "--trial", TRIAL, "--connect", endpoint,
                "--out", str(out / "coordinator"), *flags,
            )
        )  # fmt: skip
        outcome.started.add(coord.pid)
        stack.callback(_write_log, out, "coordinator", coord)
        stack.callback(coord.stop)
        sampler.coordinator = coord.pid
        started = time.time()
        # The schedule's clock starts when round 1 has closed: the trial is under way.
        while (
            coord.popen.poll() is None
            and not read_jsonl(out / "coordinator" / "rounds.jsonl")
            and time.time() - started < conf.timeout
        ):
            time.sleep(0.1)
        t0 = time.time()
        outcome.clock = t0
        say(
            f"service up on {endpoint}: {conf.robots} robots, coordinator pid {coord.pid}; "
            f"round 1 closed after {t0 - started:.1f} s: chaos starts"
        )
        pending = list(events)
        while coord.popen.poll() is None:
            now = time.time() - t0
            if time.time() - started > conf.timeout:
                say(f"timeout: the trial took more than {conf.timeout:g} s")
                break
            if pending and now >= pending[0].at:
                event = pending.pop(0)
                for k in event.revive:
                    start(ids[k])
                    outcome.done.append(
                        {
                            "t": round(now, 3),
                            "kind": "revive",
                            "robot": ids[k],
                            "pid": robots[ids[k]].pid,
                        }
                    )
                robot = ids[event.robot]
                old = kill(robot)
                line = {"t": round(now, 3), "kind": event.kind, "robot": robot, "killed": old}
                if event.kind == "restart":
                    line["pid"] = start(robot).pid
                outcome.done.append(line)
                rounds_now = len(read_jsonl(out / "coordinator" / "rounds.jsonl"))
                back = ",".join(ids[k] for k in event.revive)
                say(
                    f"  t={now:6.1f} s  {event.kind:7s} {robot} (pid {old})"
                    + (f", {back} started again" if back else "")
                    + f"  [{rounds_now} rounds closed]"
                )
            time.sleep(0.05)
        outcome.coordinator_exit = coord.popen.poll()
        sampler.close()
        for robot in ids:  # those left down come back, so every robot stops on SIGTERM
            if robot not in robots:
                start(robot)
                outcome.done.append(
                    {
                        "t": round(time.time() - t0, 3),
                        "kind": "revive",
                        "robot": robot,
                        "pid": robots[robot].pid,
                        "final": True,
                    }
                )
        for robot in ids:
            _wait_until(partial(ready, robot), 3 * READY_TIMEOUT_S, 0.1)
        time.sleep(1.0)  # a few heartbeats of the final processes
        stop_robots()
        beats = beat_log.close()
    # Every process is stopped and reaped here (the stack has closed).
    outcome.samples = sampler.samples
    outcome.robot_samples = sampler.robot_samples
    outcome.zombie_runs = sampler.zombie_runs
    time.sleep(0.2)
    outcome.left = processes_of(outcome.started, os.getpid())
    outcome.duration_s = round(time.time() - t_start, 1)
    (out / "heartbeats.jsonl").write_text("".join(json.dumps(b) + "\n" for b in beats))
    (out / "chaos.jsonl").write_text("".join(json.dumps(e) + "\n" for e in outcome.done))
    (out / "samples.jsonl").write_text("".join(json.dumps(s) + "\n" for s in outcome.samples))
    (out / "robot_samples.jsonl").write_text(
        "".join(json.dumps(s) + "\n" for s in outcome.robot_samples)
    )
    return outcome


def evaluate(conf: ChaosConf, outcome: Outcome) -> dict[str, Any]:
    """Check every invariant from what the soak left in ``conf.out``; the summary."""
    out = conf.out
    rounds = read_jsonl(out / "coordinator" / "rounds.jsonl")
    beats = read_jsonl(out / "heartbeats.jsonl")
    adopts, version_failures = adopts_of(beats)
    robot_failures = list(version_failures)
    for robot in conf.robot_ids:
        state_dir = out / "robots" / robot
        try:
            counters = _counters(state_dir)
            rows = _episodes(state_dir)
        except (OSError, SwarmtreeError) as error:
            robot_failures.append(f"{robot}: its state folder cannot be read ({error})")
            continue
        mine = [b for b in beats if b["robot"] == robot]
        robot_failures += check_robot_logs(robot, counters, rows, mine)
    failures: dict[str, list[str]] = {
        "round ids strictly increase": check_round_ids(rounds),
        "results tagged with their round": check_tags(rounds, beats),
        "no (robot, round) applied twice": check_applied_once(adopts),
        "adopted only accepted results": check_adopted_accepted(adopts, rounds),
        "robot logs consistent": robot_failures,
        "trial finished": check_finished(rounds, conf.rounds, outcome.coordinator_exit),
    }
    closes = {row["round"]: row["finished"] for row in rounds}
    robot_rss = robot_memory(outcome.robot_samples, closes)
    samples = outcome.samples
    if conf.warmup in closes and samples:
        figures = resource_figures(samples, closes[conf.warmup], samples[-1]["t"], conf.window)
        failures |= check_resources(figures, conf.tolerance)
    else:
        figures = {}
        for _, label in RESOURCES:
            failures[f"{label} within tolerance"] = [
                f"no samples after round {conf.warmup} (warm-up) closed"
            ]
    failures["no zombie"] = check_zombies(outcome.zombie_runs)
    failures["nothing left running"] = [
        f"pid {pid} (state {state}) still there" for pid, state in outcome.left
    ]
    participants = [len(row["participants"]) for row in rounds]
    statuses: dict[str, int] = {}
    for row in rounds:
        statuses[row["status"]] = statuses.get(row["status"], 0) + 1
    kinds = [e["kind"] for e in outcome.done]
    summary = {
        "seed": conf.seed,
        "conf": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(conf).items()},
        "duration_s": outcome.duration_s,
        "clock": outcome.clock,
        "rounds": len(rounds),
        "statuses": statuses,
        "kills": kinds.count("kill"),
        "restarts": kinds.count("restart"),
        "revives": kinds.count("revive"),
        "processes_started": len(outcome.started),
        "participants_min": min(participants, default=0),
        "participants_mean": round(statistics.fmean(participants), 2) if participants else 0,
        "lost_events": sum(
            1 for e in read_jsonl(out / "coordinator" / "events.jsonl") if e["event"] == "lost"
        ),
        "stale_rejected": sum(row.get("stale_rejected", 0) for row in rounds),
        "heartbeats": len(beats),
        "adopts": len(adopts),
        "adopts_round_unknown": sum(1 for a in adopts if a.round is None),
        "resources": figures,
        "robot_rss_mib": robot_rss,
        "samples": len(samples),
        "coordinator_exit": outcome.coordinator_exit,
        "failures": {k: v for k, v in failures.items() if v},
        "passed": [k for k in INVARIANTS if k in failures and not failures[k]],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def robot_memory(
    samples: Sequence[dict[str, Any]], closes: dict[int, float]
) -> dict[str, dict[str, float]]:
    """Each robot's resident memory (MiB) at each round's close: its last sample at or
    before the close, by round (as a string, for JSON) and robot; a robot down then is
    left out.

    Examples
    --------
    >>> beats = [{"t": 1.0, "robot": "r0", "rss_kb": 1024.0}, {"t": 3.0, "robot": "r0",
    ...     "rss_kb": 2048.0}, {"t": 2.5, "robot": "r1", "rss_kb": 512.0}]
    >>> robot_memory(beats, {1: 2.0, 2: 3.5})
    {'1': {'r0': 1.0}, '2': {'r0': 2.0, 'r1': 0.5}}
    """
    out: dict[str, dict[str, float]] = {}
    for number, close in sorted(closes.items()):
        last: dict[str, float] = {}
        for sample in samples:
            if sample["t"] <= close:
                last[sample["robot"]] = round(sample["rss_kb"] / 1024, 1)
        out[str(number)] = dict(sorted(last.items()))
    return out


def table(summary: dict[str, Any]) -> str:
    """The figures of a soak as a text table."""
    s = summary
    statuses = ", ".join(f"{v} {k}" for k, v in sorted(s["statuses"].items()))
    rows = [
        ("seed", str(summary["seed"])),
        ("duration", f"{summary['duration_s']:.1f} s"),
        ("rounds logged", f"{s['rounds']} ({statuses})"),
        ("kills / restarts / revives", f"{s['kills']} / {s['restarts']} / {s['revives']}"),
        ("processes started", str(summary["processes_started"])),
        ("robots lost (events)", str(summary["lost_events"])),
        ("participants min / mean", f"{s['participants_min']} / {s['participants_mean']}"),
        ("stale results rejected", str(summary["stale_rejected"])),
        ("adopts seen (round unknown)", f"{summary['adopts']} ({summary['adopts_round_unknown']})"),
        ("heartbeats recorded", str(summary["heartbeats"])),
    ]  # fmt: skip
    units = {"rss_kb": "memory (VmRSS kB)", "fds": "open files", "threads": "threads"}
    for name, fig in summary["resources"].items():
        rows.append(
            (
                f"{units[name]} warm-up / end",
                f"{fig['warmup']:g} / {fig['end']:g}  ratio {fig['ratio']:.3f}"
                f"  (peak {fig['peak_ratio']:.3f})",
            )
        )
    for name in INVARIANTS:
        if name in summary["passed"]:
            rows.append((name, "ok"))
        elif name in summary["failures"]:
            rows.append((name, f"FAILED ({len(summary['failures'][name])})"))
    width = max(len(k) for k, _ in rows)
    text = "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)
    per_round = summary.get("robot_rss_mib", {})
    if per_round:
        text += "\n\nrobot memory (VmRSS MiB) at each round's close:\n" + "\n".join(
            f"  round {number}: " + ", ".join(f"{r} {m:g}" for r, m in robots.items())
            for number, robots in per_round.items()
        )
    return text


def main(conf: ChaosConf) -> int:
    """Run the soak, print its table; 0 if every invariant held, else 1."""
    print(f"chaos soak seed {conf.seed}", flush=True)
    try:
        conf.out.mkdir(parents=True, exist_ok=False)
    except FileExistsError:
        print(f"chaos: error: {conf.out} exists: give a new --out", file=sys.stderr)
        return 2

    def say(text: str) -> None:
        print(text, flush=True)

    def interrupted(signum: int, frame: FrameType | None) -> None:
        raise _Interrupted(signal.Signals(signum).name)

    signal.signal(signal.SIGTERM, interrupted)  # Ctrl-C and SIGTERM: stop what was started
    try:
        outcome = run_soak(conf, say)
    except SoakError as error:
        print(f"chaos: error: {error}; every process started was stopped", file=sys.stderr)
        return 1
    except (_Interrupted, KeyboardInterrupt) as why:
        print(
            f"chaos: interrupted ({why or 'SIGINT'}); every process started was stopped",
            file=sys.stderr,
        )
        return 130
    summary = evaluate(conf, outcome)
    print(table(summary), flush=True)
    for name, lines in summary["failures"].items():
        print(f"FAILED: {name}", file=sys.stderr)
        for line in lines[:10]:
            print(f"  {line}", file=sys.stderr)
    print(f"summary written to {conf.out / 'summary.json'}", flush=True)
    return 1 if summary["failures"] else 0


def parse(argv: Sequence[str] | None = None) -> ChaosConf:
    """The soak's configuration from the command line."""
    defaults = ChaosConf(out=Path("."))
    parser = argparse.ArgumentParser(
        prog="python -m lab.chaos",
        description="Chaos soak: robots killed or restarted on a seeded schedule while a "
        "coordinator runs its rounds; the invariants of issue 13 checked from the logs.",
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the schedule (default: drawn, and printed first)",
    )
    parser.add_argument("--rounds", type=int, default=defaults.rounds, help="rounds to run")
    parser.add_argument("--robots", type=int, default=defaults.robots, help="robot processes")
    parser.add_argument("--quorum", type=int, default=0, help="default: robots - 2")
    parser.add_argument(
        "--round-episodes",
        type=int,
        default=defaults.round_episodes,
        help="episodes a robot learns between rounds",
    )
    parser.add_argument(
        "--min-gap",
        type=float,
        default=defaults.min_gap,
        help="shortest gap between two chaos events, s",
    )
    parser.add_argument(
        "--max-gap",
        type=float,
        default=defaults.max_gap,
        help="longest gap between two chaos events, s",
    )
    parser.add_argument(
        "--warmup",
        type=int,
        default=0,
        help="the round whose close ends the warm-up (default: a fifth of the rounds)",
    )
    parser.add_argument(
        "--tolerance",
        type=float,
        default=defaults.tolerance,
        help="largest relative change of memory, files, threads",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=0.0,
        help="longest the trial may take, s (default 30 s a round)",
    )
    parser.add_argument(
        "--no-chaos",
        action="store_true",
        help="hurt no robot: the same trial as an anchor for the resource figures",
    )
    parser.add_argument(
        "--mode",
        choices=MODES,
        default=defaults.mode,
        help="class: U-Tree robots merged by CLASS (trees grow all trial); wss: SARSA "
        "robots sharing tables (a workload that levels off); default class",
    )
    parser.add_argument("--out", type=Path, required=True, help="a new folder for the logs")
    args = parser.parse_args(argv)
    seed = args.seed if args.seed is not None else int.from_bytes(os.urandom(4), "little")
    try:
        return ChaosConf(
            out=args.out,
            seed=seed,
            rounds=args.rounds,
            robots=args.robots,
            quorum=args.quorum,
            round_episodes=args.round_episodes,
            min_gap=args.min_gap,
            max_gap=args.max_gap,
            warmup=args.warmup,
            chaos=not args.no_chaos,
            mode=args.mode,
            tolerance=args.tolerance,
            timeout=args.timeout,
        )
    except ConfigError as error:
        parser.exit(2, f"chaos: error: {error}\n")


if __name__ == "__main__":
    sys.exit(main(parse()))
