"""``swarmtree trial``: a cooperative trial and its solo control, end to end.

Without ``connect`` the trial starts everything itself, each as its own
process: a broker on a free loopback port, one robot per member, and the
coordinator; runs the rounds; stops every process it started (and kills any
that does not stop in time), so nothing is left running.  Then it runs the
*control*: the same robots, seeds and episodes with mode ``none`` (rounds
that only gather), unless ``control`` is off.  With ``connect`` it coordinates
the robots already registered on that broker under ``name`` (and runs no
control: it did not start those robots, so it cannot start their twins).

With ``secure`` (``--secure DIR``) everything runs over mutual TLS with the
broker's access control (``broker.secure``, ``broker.acl``).  The trial makes
in DIR what is missing (``broker.pki``): a CA, the broker's identity
``broker``, the coordinator's ``coordinator`` (``broker.coordinator.DEFAULT_ID``)
and one per robot id; an identity already there is checked and kept, never
replaced.  Each arm's broker listens on ``tls/127.0.0.1:0`` with the roster
``OUT/<arm>/roster.toml`` (the arm's trial, its robots and the coordinator).
With ``connect`` DIR holds only the coordinator's identity, for a secure
broker someone else runs.

Every arm has a folder (``OUT/coop``, ``OUT/solo``) holding the coordinator's
``rounds.jsonl`` and ``events.jsonl``, one state folder per robot (its
checkpoint and ``episodes.csv``) and the processes' logs; ``lab.trial_report``
then writes ``OUT/report.md``, ``OUT/summary.json`` and the plots.
"""

from __future__ import annotations

import contextlib
import json
import math
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import IO, Any, Protocol

from agents.utree.criteria import CRITERIA
from broker import keys, launch, pki
from broker.config import check_security
from broker.coordinator import DEFAULT_ID, MODES
from broker.launch import Child
from broker.usrpwd import Login
from lab import trial_report
from swarmtree.errors import ConfigError, SwarmtreeError
from swarmtree.progress import Progress

BROKER_ID = "broker"
"""The id of the broker's identity a secure trial makes."""


@dataclass(frozen=True)
class TrialConf:
    """What a trial runs (the CLI builds it from flags)."""

    out: Path
    """The trial's folder."""
    robots: int = 3
    """Robots, each its own process."""
    members: tuple[str, ...] = ("sands", "smgr", "var", "sands")
    """Robot i learns with ``members[i % len(members)]``: a U-Tree criterion (with its
    threshold as ``criterion:threshold``, else the criterion's default), or
    ``sarsa`` for a flat table."""
    mode: str = "class"
    """The cooperative arm's mode: ``class``, ``wss`` or ``none``."""
    rounds: int = 8
    round_episodes: int = 400
    """Episodes every robot does between rounds.  The defaults (3 robots, 8 rounds of
    400 against offenders, 3 seeds) are the smallest of the pilot in
    docs/results/service/pilot.md that resolved the effect the cooperation study found."""
    opponents: str = "offender"
    reward_preset: str = "ch4"
    seed: int = 0
    """Robot i's seed is ``seed + i`` (the control uses the same seeds); with ``seeds``,
    replicate j's robots are seeded ``seed + 1000 j + i``."""
    seeds: int = 3
    """Replicates: each a cooperative arm and its solo control on the same robot seeds,
    in ``OUT/s<seed + 1000 j>``.  The report's comparison is over them (the seed is
    the unit: after a CLASS round a cooperative arm's robots share one tree, so they
    are not independent samples)."""
    asynchronous: bool = False
    """Rounds that never pause learning: a robot learns on while a round waits for the
    slowest, so how many episodes each does depends on timing (the behaviour before
    synchronous rounds).  Default: synchronous rounds, every robot of both arms learns
    exactly ``rounds x round_episodes`` episodes, and the same seeds give the same
    trial."""
    name: str = "trial"
    """The trial's name on the broker (arms add ``-coop`` and ``-solo``)."""
    connect: tuple[str, ...] = ()
    """An existing broker (and its robots); empty: start our own."""
    control: bool = True
    """Also run the solo control."""
    greedy_episodes: int = 100
    """Greedy evaluation episodes per robot after each arm (an unlearned greedy policy
    runs every episode to the 1,000-step limit, so this bounds the evaluation's cost)."""
    quorum: int = 0
    """Fewest trees a round combines (0: half the robots, at least 2 in class mode)."""
    deadline: float = 600.0
    expertness: str = "absolute"
    weighting: str = "all"
    robot_args: tuple[str, ...] = ()
    """Further flags for every robot (e.g. ``--tie-tolerance 0``)."""
    progress: bool = True
    secure: Path | None = None
    """A PKI directory: run over mutual TLS with access control (module docstring).
    None: plain TCP on loopback."""
    login: Login | None = None
    """With ``connect`` only: the coordinator's user name and password file for a broker
    run with ``--users`` (``broker.usrpwd``)."""

    def __post_init__(self) -> None:
        keys.check_name(self.name, "trial name")
        if self.secure is not None:
            object.__setattr__(self, "secure", Path(self.secure))
        if self.connect:
            check_security(self.connect, secure=self.secure is not None)
        if self.login is not None and (not self.connect or self.secure is not None):
            raise ConfigError(
                "--user and --password-file log the coordinator in to a broker run with"
                " --users: give --connect ENDPOINT and no --secure (a trial that starts its own"
                " broker serves loopback, or mutual TLS with --secure DIR)"
            )
        if self.mode not in MODES:
            raise ConfigError(f"unknown --mode {self.mode!r}; valid: {', '.join(MODES)}")
        if not 1 <= self.robots <= 64:
            raise ConfigError(f"--robots must lie in 1..64, got {self.robots}")
        valid = ("sarsa", *CRITERIA)
        bad = [m for m in self.members if _member(m)[0] not in valid or not _threshold_ok(m)]
        if bad or not self.members:
            raise ConfigError(
                f"unknown --members {', '.join(bad) or '(none)'}; valid: {', '.join(valid)}"
            )
        kinds = {"sarsa" if m == "sarsa" else "utree" for m in self.robot_members()}
        if "sarsa" in kinds and any(":" in m for m in self.members):
            raise ConfigError("--members: sarsa takes no threshold")
        if self.mode == "class" and "sarsa" in kinds:
            raise ConfigError(
                "--mode class merges trees: --members must be U-Tree criteria, not sarsa "
                "(use --mode wss for SARSA robots)"
            )
        if self.mode == "wss" and kinds == {"utree", "sarsa"}:
            raise ConfigError("--mode wss shares one kind of knowledge: all sarsa or all trees")
        if not 1 <= self.seeds <= 1000:
            raise ConfigError(f"--seeds must lie in 1..1000, got {self.seeds}")
        if self.connect and self.control:
            object.__setattr__(self, "control", False)
        if self.connect and self.seeds > 1:
            raise ConfigError("--seeds runs robots of its own: not with --connect")

    def robot_members(self) -> list[str]:
        """Robot i's member."""
        return [self.members[i % len(self.members)] for i in range(self.robots)]

    def robot_ids(self) -> list[str]:
        """``r0-sands``, ``r1-smgr``, ..."""
        return [f"r{i}-{_member(m)[0]}" for i, m in enumerate(self.robot_members())]

    def trial_seeds(self) -> list[int]:
        """The seed of every replicate: ``seed``, ``seed + 1000``, ..."""
        return [self.seed + 1000 * j for j in range(self.seeds)]

    def arms(self) -> list[tuple[str, str]]:
        """(arm, mode) of every arm of a replicate: the cooperative one, then the control."""
        return [("coop", self.mode)] + ([("solo", "none")] if self.control else [])

    @property
    def robot_episodes(self) -> int:
        """The most episodes a robot learns: exactly its rounds' with synchronous rounds;
        with asynchronous ones a margin for the episodes learned while rounds wait."""
        episodes = self.rounds * self.round_episodes
        return episodes * 3 + 1000 if self.asynchronous else episodes

    @property
    def robot_wait(self) -> float:
        """Seconds a robot of a synchronous round waits for its result: the round's
        deadline for the slowest robot, then its gather, combination and push."""
        return self.deadline + 300.0

    @property
    def resolved_quorum(self) -> int:
        if self.quorum:
            return self.quorum
        return max(2 if self.mode == "class" else 1, math.ceil(self.robots / 2))


def _member(text: str) -> tuple[str, str | None]:
    """``sands:0.001`` -> ("sands", "0.001"); ``sands`` -> ("sands", None)."""
    name, _, threshold = text.partition(":")
    return name, threshold or None


def _threshold_ok(text: str) -> bool:
    threshold = _member(text)[1]
    if threshold is None:
        return True
    try:
        return float(threshold) >= 0
    except ValueError:
        return False


def prepare_pki(directory: Path, robots: Sequence[str], host: str | None = None) -> None:
    """Make in ``directory`` what a secure trial lacks: a CA, the identities of the
    broker, the coordinator and ``robots`` (and of a game's ``host``); check and keep
    those already there.

    Raises
    ------
    ConfigError
        If an identity there is not valid (``broker.pki.load_identity``), or an id is
        taken by another role.
    """
    if not (directory / pki.CA_CERTIFICATE).exists():
        pki.init_ca(directory)
    wanted: list[tuple[pki.Role, str]] = [("broker", BROKER_ID), ("coordinator", DEFAULT_ID)]
    if host is not None:
        wanted.append(("host", host))
    for role, ident in [*wanted, *(("robot", robot) for robot in robots)]:
        if (directory / f"{role}-{ident}.pem").exists():
            pki.load_identity(directory, role=role, id=ident)
        else:
            pki.issue(directory, role=role, id=ident)


def write_roster(path: Path, trial: str, robots: Sequence[str], host: str | None = None) -> Path:
    """A roster (``broker.acl``) of ``trial``: ``robots``, the coordinator (a game's
    team coordinators share its identity) and a game's ``host``."""
    lines = [f'trial = "{trial}"', "participants = ["]
    lines += [f'  {{ id = "{robot}", role = "robot" }},' for robot in robots]
    lines += [f'  {{ id = "{DEFAULT_ID}", role = "coordinator" }},']
    if host is not None:
        lines += [f'  {{ id = "{host}", role = "host" }},']
    lines += ["]"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def _plain(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples as lists)."""
    return json.loads(json.dumps(value, default=str))


def _login_record(login: Login) -> dict[str, str]:
    """What the report records of a login: the user and the file, never the password."""
    return {"user": login.user, "password_file": str(login.password_file)}


class Trial:
    """One run of ``swarmtree trial``: its replicates and arms, then the reports."""

    def __init__(self, conf: TrialConf, stdout: IO[str]) -> None:
        self.conf = conf
        self.stdout = stdout
        self.children: list[Child] = []
        self.bar: Progress | None = None
        self.rounds_done = 0

    def say(self, text: str) -> None:
        print(text, file=self.stdout, flush=True)

    def record(self) -> dict[str, Any]:
        """The trial's configuration as the reports record it (no password)."""
        conf = self.conf
        return (
            asdict(conf)
            | {"out": str(conf.out), "secure": None if conf.secure is None else str(conf.secure)}
            | {"login": None if conf.login is None else _login_record(conf.login)}
        )

    def finished(self, folder: Path, seed: int) -> bool:
        """Whether ``folder`` holds replicate ``seed`` of this very trial, finished."""
        try:
            done = json.loads((folder / "summary.json").read_text())["config"]
        except (OSError, ValueError, KeyError, TypeError):
            return False
        mine = self.record() | {"seed": seed}
        ignored = {"out", "progress", "seeds", "secure", "login"}  # where, not what
        return all(done.get(k) == _plain(v) for k, v in mine.items() if k not in ignored)

    def run(self) -> int:
        """Every replicate's arms and report (a replicate finished in an earlier run with the
        same configuration is kept), then the report over them; the exit code."""
        conf = self.conf
        conf.out.mkdir(parents=True, exist_ok=True)
        if conf.secure is not None and not conf.connect:
            prepare_pki(conf.secure, conf.robot_ids())
            self.say(f"secure: mutual TLS and access control, identities in {conf.secure}")
        arms = conf.arms()
        seeds = conf.trial_seeds()
        total = len(seeds) * len(arms) * conf.rounds
        started = time.time()
        with Progress(total, "trial", "rounds", enabled=conf.progress, stream=sys.stderr) as bar:
            self.bar = bar
            for seed in seeds:
                folder = conf.out / f"s{seed}"
                if self.finished(folder, seed):
                    self.say(f"s{seed}: finished in an earlier run with this configuration, kept")
                    self.rounds_done += len(arms) * conf.rounds
                    bar.update(self.rounds_done)
                    continue
                if folder.exists():  # unfinished: its robots' checkpoints must not resume
                    shutil.rmtree(folder)
                seconds = {}
                for arm, mode in arms:
                    t0 = time.time()
                    self.arm(folder, seed, arm, mode)
                    seconds[arm] = time.time() - t0
                self.say(f"s{seed}: evaluating every robot greedily beside the exact optimum ...")
                trial_report.write(
                    folder,
                    self.record() | {"seed": seed},
                    [a for a, _ in arms],
                    greedy_episodes=conf.greedy_episodes,
                    arm_seconds=seconds,
                )
        report = trial_report.write_seeds(
            conf.out, self.record(), seeds, [a for a, _ in arms], seconds=time.time() - started
        )
        self.say(trial_report.terminal_summary(conf.out))
        self.say(f"report written to {report}")
        return 0

    def _start_robots(self, folder: Path, trial: str, endpoint: str, seed: int) -> None:
        conf = self.conf
        secure = [] if conf.secure is None else ["--secure", str(conf.secure)]
        pace = [] if conf.asynchronous else ["--round-episodes", str(conf.round_episodes)]
        pace += [] if conf.asynchronous else ["--wait-timeout", f"{conf.robot_wait:g}"]
        for i, (rid, member) in enumerate(zip(conf.robot_ids(), conf.robot_members(), strict=True)):
            criterion, threshold = _member(member)
            learner = (
                ["--learner", "sarsa"]
                if criterion == "sarsa"
                else ["--learner", "utree", "--criterion", criterion]
                + ([] if threshold is None else ["--threshold", threshold])
            )
            args = launch.command(
                "agent", "--id", rid, "--trial", trial, "--connect", endpoint,
                "--state-dir", str(folder / "robots" / rid),
                "--opponents", conf.opponents, "--reward-preset", conf.reward_preset,
                "--seed", str(seed + i), "--episodes", str(conf.robot_episodes),
                *pace, *learner, *secure, *conf.robot_args,
            )  # fmt: skip
            self._start(rid, args, folder / "logs" / f"{rid}.log")

    def _coordinator_args(self, folder: Path, trial: str, endpoint: str, mode: str) -> list[str]:
        conf = self.conf
        secure = [] if conf.secure is None else ["--secure", str(conf.secure)]
        login = []
        if conf.login is not None:  # absolute: the coordinator may run in another folder
            login = ["--user", conf.login.user]
            login += ["--password-file", str(conf.login.password_file.absolute())]
        return launch.command(
            "coordinator", "--trial", trial, "--mode", mode,
            "--rounds", str(conf.rounds), "--round-episodes", str(conf.round_episodes),
            "--quorum", str(1 if mode == "none" else conf.resolved_quorum),
            "--deadline", str(conf.deadline), "--connect", endpoint, "--out", str(folder),
            "--expect", str(conf.robots), "--stop-robots",
            "--expertness", conf.expertness, "--weighting", conf.weighting,
            *secure, *login,
        )  # fmt: skip

    def arm(self, replicate: Path, seed: int, arm: str, mode: str) -> None:
        """Broker (unless given), robots and coordinator for one arm; all stopped after."""
        conf = self.conf
        folder = replicate / arm
        trial = f"{conf.name}-s{seed}-{arm}" if not conf.connect else conf.name
        ids = conf.robot_ids()
        pace = "asynchronous" if conf.asynchronous else "synchronous"
        self.say(
            f"s{seed} {arm}: {len(ids)} robots ({', '.join(ids)}), mode {mode}, {conf.rounds} "
            f"{pace} rounds of {conf.round_episodes} episodes against {conf.opponents}"
        )
        secure = [] if conf.secure is None else ["--secure", str(conf.secure)]
        try:
            if conf.connect:
                endpoint = conf.connect[0]
            else:
                listen = ["--listen", "tcp/127.0.0.1:0"]
                if secure:
                    roster = write_roster(folder / "roster.toml", trial, ids)
                    listen = ["--listen", "tls/127.0.0.1:0", *secure, "--id", BROKER_ID]
                    listen += ["--roster", str(roster)]
                router = self._start(
                    "broker", launch.command("broker", *listen), folder / "logs" / "broker.log"
                )
                endpoint = launch.endpoints_of(router.wait_for_line(launch.BROKER_READY, 30))[0]
                self._start_robots(folder, trial, endpoint, seed)

            def on_line(line: str) -> None:
                if line.startswith("round "):
                    self.rounds_done += 1
                    if self.bar is not None:
                        self.bar.update(self.rounds_done)
                    self.say(f"  s{seed} {arm} {line}")
                elif line.startswith("  "):
                    self.say(f"  s{seed} {arm}{line}")

            coordinator = self._start(
                "coordinator",
                self._coordinator_args(folder, trial, endpoint, mode),
                folder / "logs" / "coordinator.log",
                on_line,
            )
            limit = conf.rounds * (conf.deadline + 120) + 120
            try:
                coordinator.popen.wait(limit)
            except subprocess.TimeoutExpired:
                raise ConfigError(f"the coordinator did not finish within {limit:g} s") from None
            if coordinator.popen.returncode != 0:
                tail = " | ".join(coordinator.lines[-3:])
                raise ConfigError(f"the coordinator failed (log {coordinator.log_path}): {tail}")
            robots = [c for c in self.children if c.name in ids]
            deadline = time.monotonic() + 30
            for child in robots:  # they were told to stop: give them time to checkpoint
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.popen.wait(max(0.1, deadline - time.monotonic()))
        finally:
            self.stop_all()

    def _start(
        self, name: str, args: list[str], log: Path, on_line: Callable[[str], None] | None = None
    ) -> Child:
        child = Child(args, name=name, log=log, on_line=on_line)
        self.children.append(child)
        return child

    def stop_all(self) -> None:
        """Stop every process this trial started: robots and coordinator, then the broker."""
        order = [c for c in self.children if c.name != "broker"] + [
            c for c in self.children if c.name == "broker"
        ]
        for child in order:
            child.stop()
        self.children.clear()


class Stoppable(Protocol):
    """A trial that runs and can stop every process it started."""

    def run(self) -> int: ...

    def stop_all(self) -> None: ...


def run_stopping(trial: Stoppable, stderr: IO[str]) -> int:
    """Run ``trial``; on SIGINT or SIGTERM stop every process it started, exit 130/143;
    on one of our errors stop them and print one line."""
    received: dict[str, int] = {}

    def interrupt(signum: int, frame: Any) -> None:
        received["signal"] = signum
        raise KeyboardInterrupt

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, interrupt)
    try:
        return trial.run()
    except KeyboardInterrupt:
        trial.stop_all()
        print("swarmtree trial: interrupted; every process it started was stopped", file=stderr)
        return 128 + received.get("signal", signal.SIGINT)
    except SwarmtreeError as error:
        trial.stop_all()
        print(f"swarmtree trial: error: {error}", file=stderr)
        return 1
    finally:
        trial.stop_all()


def main(conf: TrialConf, *, stdout: IO[str] = sys.stdout, stderr: IO[str] = sys.stderr) -> int:
    """Run the trial; on SIGINT or SIGTERM stop every process it started, exit 130/143."""
    return run_stopping(Trial(conf, stdout), stderr)


__all__ = ["Stoppable", "TrialConf", "main", "run_stopping"]
