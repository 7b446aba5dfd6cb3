"""``swarmtree trial --game football``: a hosted team game, its controls, and the report.

Each *arm* is one hosted game, started from nothing: a broker on a free
loopback port, the game host (``swarmtree game``), one robot process per
learning player (``swarmtree agent --game --player ...``), and one coordinator
per cooperating team (``swarmtree coordinator --team ...``).  The arms differ
only in the blue team, with the same red team, seeds and episodes:

* ``coop``: blue's learners cooperate (``mode``: CLASS or strategy sharing
  between teammates, every ``round_episodes`` episodes);
* ``solo``: the same learners, independent (no coordinator);
* ``scripted``: blue's slots are scripted intelligent players (no blue robots);
  when red is scripted too, no player learns and the game is played in-process
  (``lab.scripted_game``, the env's own rules), not hosted.

The host of an arm without a coordinator plays ``rounds * round_episodes``
episodes; with one it plays a round more, since a round waits until every
robot has played ``round_episodes`` episodes since the last round closed (a
few more than the host's), and is stopped once the coordinators have closed
their last round.  The report takes every arm's first ``rounds *
round_episodes`` episodes.  Then every process the trial started is stopped
(and killed if it does not stop in time).  ``lab.game_report`` then
writes ``OUT/report.md``, ``OUT/summary.json`` and the figures from the
files the processes left: each arm's ``game/episodes.csv`` and
``game/game.json``, the coordinators' ``rounds.jsonl``, the robots' state
folders.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import IO, Any

from agents.utree.criteria import CRITERIA
from broker import keys, launch
from broker.coordinator import MODES
from broker.game import HOST_ID
from broker.launch import Child
from env.football.rules import SCRIPTED_KINDS
from lab import game_report, scripted_game
from lab.trial import BROKER_ID, prepare_pki, run_stopping, write_roster
from swarmtree.errors import ConfigError
from swarmtree.progress import Progress

ARMS = ("coop", "solo", "scripted")
"""The arms of a game trial, in the order they run."""
TEAMS = ("blue", "red")


@dataclass(frozen=True)
class GameTrialConf:
    """What a game trial runs (the CLI builds it from flags)."""

    out: Path
    """The trial's folder."""
    team_size: tuple[int, int] = (2, 2)
    """Blue and red players."""
    red: str = "intelligent,static"
    """The red team: scripted kinds for its slots (cycled), or ``learning``."""
    mode: str = "class"
    """Blue's cooperation in the ``coop`` arm: ``class``, ``wss`` or ``none``."""
    red_mode: str = "none"
    """A learning red team's cooperation (in every arm)."""
    members: tuple[str, ...] = ()
    """Learning player i's learner: a U-Tree criterion or ``sarsa``, cycled; default
    ``sands`` (``sarsa`` when a cooperating team shares strategies, ``wss``)."""
    rounds: int = 5
    round_episodes: int = 200
    """Episodes between two rounds; the host plays ``rounds * round_episodes``."""
    reward_preset: str = "ch5"
    field_size: tuple[int, int] = (7, 5)
    max_cycles: int = 500
    seed: int = 0
    """The host's seed; learning player i's robot gets ``seed + i``."""
    name: str = "game"
    """The trial's name on the broker (arms add ``-coop`` and so on)."""
    arms: tuple[str, ...] = ARMS
    """Which arms to run."""
    step_timeout: float = 0.5
    deadline: float = 600.0
    """Seconds a round waits for its episodes."""
    robot_args: tuple[str, ...] = ()
    """Further flags for every robot."""
    progress: bool = True
    asynchronous: bool = False
    """Rounds that never pause the game: robots play on while a round gathers, and the host
    plays a missing move as Pick at ``step_timeout`` (the behaviour before synchronous
    rounds; what each robot learned then depends on timing).  Default: synchronous rounds,
    the robots hold the game at every round's end, the host waits for every move
    (``lockstep``), every team of every arm has a coordinator (mode ``none`` for the
    solo arm) and the same seeds give the same games."""
    secure: Path | None = None
    """A PKI directory: every arm runs over mutual TLS with its broker's access control
    (``broker.acl``: a roster of the arm's robots, the coordinator identity its team
    coordinators share, and the host); what is missing of a CA and the identities of
    broker, coordinator, host and robots is made there first (``prepare_pki``)."""

    def __post_init__(self) -> None:
        keys.check_name(self.name, "trial name")
        for name, mode in (("--mode", self.mode), ("--red-mode", self.red_mode)):
            if mode not in MODES:
                raise ConfigError(f"unknown {name} {mode!r}; valid: {', '.join(MODES)}")
        if not all(1 <= n <= 4 for n in self.team_size):
            raise ConfigError(f"--team-size must be two numbers in 1..4, got {self.team_size}")
        kinds = self.red_kinds()
        bad = [k for k in kinds if k not in SCRIPTED_KINDS]
        if self.red != "learning" and (bad or not kinds):
            raise ConfigError(
                f"--red {self.red!r}: use 'learning' or scripted kinds "
                f"({', '.join(SCRIPTED_KINDS)}), comma-separated"
            )
        unknown = [a for a in self.arms if a not in ARMS]
        if unknown or not self.arms:
            raise ConfigError(f"unknown arms {unknown or '(none)'}; valid: {', '.join(ARMS)}")
        valid = ("sarsa", *CRITERIA)
        bad = [m for m in self.members if m not in valid]
        if bad:
            raise ConfigError(f"unknown --members {', '.join(bad)}; valid: {', '.join(valid)}")
        for team, mode in (("blue", self.mode), ("red", self.red_mode)):
            if team == "red" and self.red != "learning":
                continue
            kinds_of = {self._kind(m) for m in self.members_of(team)}
            if mode == "class" and "sarsa" in kinds_of:
                raise ConfigError(f"{team}: CLASS merges trees: use U-Tree criteria, not sarsa")
            if mode == "wss" and len(kinds_of) > 1:
                raise ConfigError(f"{team}: strategy sharing needs one kind of learner")
        if self.rounds < 1 or self.round_episodes < 1:
            raise ConfigError("--rounds and --round-episodes must be at least 1")

    @staticmethod
    def _kind(member: str) -> str:
        return "sarsa" if member == "sarsa" else "utree"

    def red_kinds(self) -> list[str]:
        """The scripted kinds of the red slots (empty for a learning red team)."""
        if self.red == "learning":
            return []
        kinds = [k.strip() for k in self.red.split(",") if k.strip()]
        return [kinds[i % len(kinds)] for i in range(self.team_size[1])] if kinds else []

    def players(self, team: str) -> list[str]:
        """``blue_0``, ``blue_1``, ..."""
        return [f"{team}_{i}" for i in range(self.team_size[TEAMS.index(team)])]

    def members_of(self, team: str) -> list[str]:
        """The learners of a team's players."""
        mode = self.mode if team == "blue" else self.red_mode
        members = self.members or (("sarsa",) if mode == "wss" else ("sands",))
        offset = 0 if team == "blue" else self.team_size[0]
        return [members[(offset + i) % len(members)] for i in range(len(self.players(team)))]

    def scripted(self, arm: str) -> list[tuple[str, str]]:
        """The scripted slots of an arm."""
        slots = list(zip(self.players("red"), self.red_kinds(), strict=False))
        if arm == "scripted":
            slots += [(p, "intelligent") for p in self.players("blue")]
        return slots

    def learning(self, arm: str) -> list[tuple[str, str]]:
        """``(player, member)`` of an arm's learning players, blue first."""
        scripted = {p for p, _ in self.scripted(arm)}
        out = []
        for team in TEAMS:
            for player, member in zip(self.players(team), self.members_of(team), strict=True):
                if player not in scripted:
                    out.append((player, member))
        return out

    def robot_ids(self, arm: str) -> list[str]:
        """The ids of an arm's robot processes, one per learning player: ``blue_0-sands``."""
        return [f"{player}-{member}" for player, member in self.learning(arm)]

    def modes(self, arm: str) -> dict[str, str]:
        """Each learning team's cooperation in an arm."""
        out = {}
        if arm != "scripted":
            out["blue"] = self.mode if arm == "coop" else "none"
        if self.red == "learning":
            out["red"] = self.red_mode
        return out

    @property
    def episodes(self) -> int:
        return self.rounds * self.round_episodes


def _learner_flags(member: str) -> list[str]:
    if member == "sarsa":
        return ["--learner", "sarsa"]
    return ["--learner", "utree", "--criterion", member]


class GameTrial:
    """One run of ``swarmtree trial --game``: its arms, then the report."""

    def __init__(self, conf: GameTrialConf, stdout: IO[str]) -> None:
        self.conf = conf
        self.stdout = stdout
        self.children: list[Child] = []

    def say(self, text: str) -> None:
        print(text, file=self.stdout, flush=True)

    def run(self) -> int:
        conf = self.conf
        conf.out.mkdir(parents=True, exist_ok=True)
        if conf.secure is not None:
            robots = sorted({rid for arm in conf.arms for rid in conf.robot_ids(arm)})
            prepare_pki(conf.secure, robots, host=HOST_ID)
            self.say(f"secure: mutual TLS and access control, identities in {conf.secure}")
        started = time.time()
        for arm in conf.arms:
            self.arm(arm)
        report = game_report.write(
            conf.out, _plain(asdict(conf)), list(conf.arms), seconds=time.time() - started
        )
        self.say(game_report.terminal_summary(conf.out))
        self.say(f"report written to {report}")
        return 0

    def arm(self, arm: str) -> None:
        """Broker, host, robots and coordinators of one arm; all stopped after."""
        conf = self.conf
        folder = conf.out / arm
        trial = f"{conf.name}-{arm}"
        learning = conf.learning(arm)
        modes = conf.modes(arm)
        scripted = conf.scripted(arm)
        self.say(
            f"{arm}: {conf.team_size[0]}v{conf.team_size[1]}, learning "
            f"{', '.join(f'{p} ({m})' for p, m in learning)}; scripted "
            f"{', '.join(f'{p} ({k})' for p, k in scripted) or 'none'}; "
            + "; ".join(f"{t} {m}" for t, m in modes.items())
            + f"; {conf.episodes} episodes"
        )
        cooperating = any(mode != "none" for mode in modes.values())
        sync = not conf.asynchronous
        # the host plays on while an asynchronous last round runs; a synchronous one holds
        extra = conf.round_episodes if cooperating and not sync else 0
        pace = ["--round-episodes", str(conf.round_episodes)] if sync else []
        pace += ["--wait-timeout", f"{conf.deadline + 300:g}"] if sync else []
        if not learning:
            scripted_game.play(
                folder / "game",
                conf.team_size,
                dict(scripted),
                conf.field_size,
                conf.episodes,
                conf.max_cycles,
                conf.seed,
            )
            return
        secure = [] if conf.secure is None else ["--secure", str(conf.secure)]
        listen = ["--listen", "tcp/127.0.0.1:0"]
        if secure:
            roster = write_roster(folder / "roster.toml", trial, conf.robot_ids(arm), host=HOST_ID)
            listen = ["--listen", "tls/127.0.0.1:0", *secure, "--id", BROKER_ID]
            listen += ["--roster", str(roster)]
        try:
            router = self._start(
                "broker", launch.command("broker", *listen), folder / "logs" / "broker.log"
            )
            endpoint = launch.endpoints_of(router.wait_for_line(launch.BROKER_READY, 30))[0]
            bar = Progress(conf.episodes, arm, "episodes", enabled=conf.progress, stream=sys.stderr)

            def on_host_line(line: str) -> None:
                if line.startswith("episode "):
                    done = line.split()[1].split("/")[0]
                    if done.isdigit():
                        bar.update(int(done))
                    self.say(f"  {arm} {line}")

            host = self._start(
                "host",
                launch.command(
                    "game",
                    "--trial",
                    trial,
                    "--team-size",
                    f"{conf.team_size[0]},{conf.team_size[1]}",
                    "--scripted",
                    ",".join(f"{p}={k}" for p, k in scripted),
                    "--field",
                    f"{conf.field_size[0]},{conf.field_size[1]}",
                    "--reward-preset",
                    conf.reward_preset,
                    "--max-cycles",
                    str(conf.max_cycles),
                    "--episodes",
                    str(conf.episodes + extra),
                    "--seed",
                    str(conf.seed),
                    "--step-timeout",
                    str(conf.step_timeout),
                    "--out",
                    str(folder / "game"),
                    "--connect",
                    endpoint,
                    *(["--lockstep"] if sync else []),
                    *secure,
                ),
                folder / "logs" / "host.log",
                on_host_line,
            )
            host.wait_for_line(launch.game_ready(), 60)
            for i, ((player, member), rid) in enumerate(
                zip(learning, conf.robot_ids(arm), strict=True)
            ):
                self._start(
                    rid,
                    launch.command(
                        "agent",
                        "--id",
                        rid,
                        "--trial",
                        trial,
                        "--game",
                        "--player",
                        player,
                        "--connect",
                        endpoint,
                        "--state-dir",
                        str(folder / "robots" / rid),
                        "--seed",
                        str(conf.seed + i),
                        "--episodes",
                        str(conf.episodes if sync else 10 * conf.episodes + 1000),
                        "--checkpoint-every",
                        str(conf.round_episodes),
                        "--reward-preset",
                        conf.reward_preset,
                        *_learner_flags(member),
                        *pace,
                        *secure,
                        *conf.robot_args,
                    ),
                    folder / "logs" / f"{rid}.log",
                )
            coordinators = []
            for team, mode in modes.items():
                if mode == "none" and not sync:
                    continue  # synchronous robots need one to end their rounds
                n = sum(1 for p, _ in learning if p.startswith(f"{team}_"))
                coordinators.append(
                    self._start(
                        f"coordinator-{team}",
                        launch.command(
                            "coordinator",
                            "--trial",
                            trial,
                            "--team",
                            team,
                            "--mode",
                            mode,
                            "--rounds",
                            str(conf.rounds),
                            "--round-episodes",
                            str(conf.round_episodes),
                            "--quorum",
                            str(1 if mode == "none" else min(2, n)),
                            "--deadline",
                            str(conf.deadline),
                            "--expect",
                            str(n),
                            "--connect",
                            endpoint,
                            "--out",
                            str(folder / f"coordinator-{team}"),
                            *secure,
                        ),
                        folder / "logs" / f"coordinator-{team}.log",
                        lambda line, t=team: self._round_line(arm, t, line),
                    )
                )
            limit = conf.episodes * conf.max_cycles * 0.05 + conf.rounds * conf.deadline + 600
            for coordinator in coordinators:
                try:
                    coordinator.popen.wait(limit)
                except subprocess.TimeoutExpired:
                    raise ConfigError(
                        f"{coordinator.name} did not finish its rounds within {limit:g} s (log "
                        f"{coordinator.log_path})"
                    ) from None
                if coordinator.popen.returncode != 0:
                    tail = " | ".join(coordinator.lines[-3:])
                    raise ConfigError(f"{coordinator.name} failed: {tail}")
            if coordinators:
                host.stop(grace=60)  # its last round is over: it writes its files and leaves
            try:
                host.popen.wait(limit)
            except subprocess.TimeoutExpired:
                raise ConfigError(f"the game host did not finish within {limit:g} s") from None
            bar.close()
            if host.popen.returncode not in (0, 128 + signal.SIGTERM, -signal.SIGTERM):
                tail = " | ".join(host.lines[-3:])
                raise ConfigError(f"the game host failed (log {host.log_path}): {tail}")
        finally:
            self.stop_all()

    def _round_line(self, arm: str, team: str, line: str) -> None:
        if line.startswith("round "):
            self.say(f"  {arm} {team} {line}")

    def _start(self, name: str, args: list[str], log: Path, on_line: Any = None) -> Child:
        child = Child(args, name=name, log=log, on_line=on_line)
        self.children.append(child)
        return child

    def stop_all(self) -> None:
        """Stop every process of the arm: robots, coordinators and host, then the broker."""
        order = [c for c in self.children if c.name != "broker"] + [
            c for c in self.children if c.name == "broker"
        ]
        for child in order:
            child.stop()
        self.children.clear()


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def main(conf: GameTrialConf, *, stdout: IO[str] = sys.stdout, stderr: IO[str] = sys.stderr) -> int:
    """Run the game trial; on SIGINT or SIGTERM stop every process it started."""
    return run_stopping(GameTrial(conf, stdout), stderr)


__all__ = ["ARMS", "GameTrialConf", "main"]
