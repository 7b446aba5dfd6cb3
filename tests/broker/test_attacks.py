"""The attacks of issue 26 on the secure service, each on real processes.

One secure broker (``swarmtree broker --secure DIR --id b1 --roster FILE``) runs
for the module on ``tls/127.0.0.1:<free port>``; every certificate is made in the
test's temporary directory.  Each test starts the robots and the coordinator it
needs as an operator would (``swarmtree agent|coordinator --secure DIR``) and
attacks them with a client session holding a valid identity of the lab (a
reader's, a robot's, a broker's), then reads what the processes did: their
heartbeats, ``rounds.jsonl``, their checkpoints.  docs/security.md lists every
attack with its test.  Every wait is bounded; every process started is stopped by
its pid, every session closed.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from broker import config, keys, pki, secure
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    Heartbeats,
    Process,
    agent_args,
    agent_ready,
    cli_args,
    free_port,
    process,
    read_jsonl,
    robot_counters,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TRIAL = "attacks"
ROBOTS = ("r1", "r2")
FLAPPER = "f1"
"""A robot of the roster that only flaps its liveliness token (item 3)."""
LIAR = "h1"
"""A robot of the roster sending extreme values (``tests/broker/hostile_robot.py``)."""
READER = "op"

ROSTER = "\n".join(
    [
        f'trial = "{TRIAL}"',
        "participants = [",
        # r1 plays blue_0 in the hosted game of item 4, bound to it by the roster.
        '  { id = "r1", role = "robot", player = "blue_0" },',
        *[f'  {{ id = "{robot}", role = "robot" }},' for robot in ("r2", FLAPPER, LIAR)],
        '  { id = "coordinator", role = "coordinator" },',
        '  { id = "host", role = "host" },',
        # The brokers of a lab on several hosts are in its roster (item 9's attack).
        '  { id = "b1", role = "broker" },',
        f'  {{ id = "{READER}", role = "reader" }},',
        "]",
        "",
    ]
)

HUGE_ROUND = 2**63 - 1
"""The round of issue 26's attack: the largest int64."""

BOUND_S = 20.0
"""How long a test waits for what must come (heartbeats, a round's line) on a loaded
machine."""

COORDINATOR_TIMEOUT_S = 120.0
"""Longest run of one coordinator (its rounds, on a loaded machine)."""

GAME_EPISODES = 3
"""Episodes of the hosted game of item 4."""


@dataclass(frozen=True)
class Lab:
    """The PKI directory and the running secure broker's endpoint."""

    directory: Path
    endpoint: str
    roster: Path = Path()

    def secure(self) -> tuple[str, str]:
        """The flags that make a process a client of this lab."""
        return ("--secure", str(self.directory))


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    """A secure broker whose roster names the robots, the coordinator and the reader."""
    root = tmp_path_factory.mktemp("attacks")
    directory = root / "pki"
    pki.init_ca(directory)
    pki.issue(directory, role="broker", id="b1")
    pki.issue(directory, role="coordinator", id="coordinator")
    pki.issue(directory, role="reader", id=READER)
    pki.issue(directory, role="host", id="host")
    for robot in (*ROBOTS, FLAPPER, LIAR):
        pki.issue(directory, role="robot", id=robot)
    roster = root / "roster.toml"
    roster.write_text(ROSTER)
    listen = f"tls/127.0.0.1:{free_port()}"
    args = cli_args(
        "broker", "--listen", listen, "--secure", str(directory), "--id", "b1",
        "--roster", str(roster),
    )  # fmt: skip
    with process(args) as broker:
        endpoint = broker.wait_for_line(LISTENING, READY_TIMEOUT_S)["endpoints"].split()[0]
        yield Lab(directory, endpoint, roster)


@contextlib.contextmanager
def session_of(lab: Lab, role: str, ident: str) -> Iterator[zenoh.Session]:
    """A client session holding the lab's identity ``<role>-<ident>``, closed at exit."""
    identity = pki.load_identity(lab.directory, role=role, id=ident)
    settings = secure.client_settings(identity, [lab.endpoint])
    with zenoh.open(config.to_config(settings)) as session:
        yield session


@contextlib.contextmanager
def robot(lab: Lab, ident: str, folder: Path, *extra: str) -> Iterator[Process]:
    """A secure learning robot ``ident`` (state in ``folder/ident``), ready."""
    args = agent_args(lab.endpoint, TRIAL, ident, folder / ident, *lab.secure(), *extra)
    with process(args, ready=agent_ready(ident), timeout=3 * READY_TIMEOUT_S) as started:
        yield started


def coordinate(lab: Lab, out: Path, *extra: str) -> tuple[list[dict[str, Any]], list[str]]:
    """Run a secure coordinator to its end: its ``rounds.jsonl`` lines and its console."""
    args = cli_args(
        "coordinator", "--trial", TRIAL, "--connect", lab.endpoint, "--out", str(out),
        *lab.secure(), *extra,
    )  # fmt: skip
    with process(args) as coordinator:
        code = coordinator.wait(COORDINATOR_TIMEOUT_S)
        assert code == 0, (coordinator.stdout_lines, coordinator.stderr())
        console = list(coordinator.stdout_lines)
    return read_jsonl(out / "rounds.jsonl"), console


def replies(
    session: zenoh.Session, selector: str, timeout: float = 5.0, payload: bytes | None = None
) -> list[zenoh.Reply]:
    """Every reply to one get (a denied get ends at once with none)."""
    block = zenoh.CongestionControl.BLOCK
    return list(session.get(selector, timeout=timeout, congestion_control=block, payload=payload))


# ---------------------------------------------------------------- item 1


def test_a_readers_tree_query_with_a_huge_round_neither_stops_nor_freezes_a_robot(
    lab: Lab, tmp_path: Path
) -> None:
    """Issue 26 item 1: a reader's tree query naming round 2**63 - 1 made the robot stop
    learning, raise its round to that value and save it, and then refuse the real
    coordinator as older (``missing {'r1': 'late'}``).  Now a tree query sets no round
    and makes no robot wait: the robot goes on learning at round 0, and the
    coordinator's next round takes it in."""
    with (
        robot(lab, "r1", tmp_path) as r1,
        session_of(lab, "reader", READER) as reader,
    ):
        heard = Heartbeats(reader, TRIAL)
        attack = f"{keys.tree_key(TRIAL, 'r1')}?round={HUGE_ROUND};samples=0;deadline=0"
        got = replies(reader, attack)
        assert [reply.ok is not None for reply in got] == [True], got  # the tree came
        sent = time.time()

        def beat_after() -> bool:
            return any(t > sent + 0.2 for t, _ in heard.of("r1"))

        assert wait_until(beat_after, BOUND_S), heard.of("r1")
        late = [status for t, status in heard.of("r1") if t > sent + 0.2]
        assert {(s.state, s.round) for s in late} == {("learning", 0)}, late
        heard.close()
        lines, _ = coordinate(
            lab, tmp_path / "coordinator", "--mode", "none", "--rounds", "1",
            "--round-episodes", "3", "--quorum", "1", "--expect", "1",
        )  # fmt: skip
        assert [(line["status"], line["participants"]) for line in lines] == [
            ("gathered", ["r1"])
        ], lines
        r1.stop()
    assert robot_counters(tmp_path / "r1")["round"] == 1


def test_a_reader_cannot_gather(lab: Lab, tmp_path: Path) -> None:
    """The gather has its own key, which only the coordinator may ask: a reader's gather
    is dropped by the broker (no reply, the robot goes on learning); the positive
    control, the reader's tree query next on the same session, is answered."""
    with (
        robot(lab, "r1", tmp_path),
        session_of(lab, "reader", READER) as reader,
    ):
        heard = Heartbeats(reader, TRIAL)
        assert replies(reader, f"{keys.gather_key(TRIAL, 'r1')}?round=1;samples=0", 2.0) == []
        assert [r.ok is not None for r in replies(reader, keys.tree_key(TRIAL, "r1"))] == [True]
        sent = time.time()
        assert wait_until(lambda: any(t > sent + 0.2 for t, _ in heard.of("r1")), BOUND_S)
        assert {s.state for t, s in heard.of("r1") if t > sent + 0.2} == {"learning"}
        heard.close()


def test_a_gather_far_above_a_robots_round_is_refused_with_its_reason_and_then_joined(
    lab: Lab, tmp_path: Path
) -> None:
    """A gather's round may lie at most ``MAX_ROUND_STEP`` above the robot's own, so that
    not even the coordinator's identity can push it out of reach of later rounds.  A
    coordinator whose checkpoint says round 200 asks a fresh robot (round 0): it refuses
    and the reason arrives (rounds.jsonl and the console say why, not just ``late``);
    the coordinator's resume of that round brings the robot up to date and it takes
    part in round 201."""
    from broker.agent import MAX_ROUND_STEP

    out = tmp_path / "coordinator"
    out.mkdir()
    state = {"trial": TRIAL, "mode": "none", "next_round": 200, "versions": {}, "pending": None}
    (out / "coordinator.json").write_text(json.dumps(state | {"logged": []}))
    assert MAX_ROUND_STEP < 200
    with robot(lab, "r1", tmp_path) as r1:
        lines, console = coordinate(
            lab, out, "--mode", "none", "--rounds", "201", "--round-episodes", "3",
            "--quorum", "1", "--expect", "1",
        )  # fmt: skip
        r1.stop()
    first, second = lines
    assert (first["round"], first["status"], first["missing"]) == (
        200,
        "quorum_lost",
        {"r1": "error"},
    ), first
    why = first["rejected"]["r1"]
    assert f"round 200 is more than {MAX_ROUND_STEP} above this robot's round 0" in why, why
    assert any(line.startswith("round 200/201:") and why in line for line in console), console
    assert (second["round"], second["participants"]) == (201, ["r1"]), second
    assert robot_counters(tmp_path / "r1")["round"] == 201


# ---------------------------------------------------------------- item 3

ROUNDS = 5
DEADLINE_S, GATHER_S, PUSH_S = 5.0, 5.0, 5.0
"""The coordinator's round timeouts in the flapping test: a round that works ends within
their sum however loaded the machine, so ``ROUNDS`` rounds end within ``ROUNDS`` times it."""


@contextlib.contextmanager
def flapping(lab: Lab, ident: str) -> Iterator[list[int]]:
    """A session of robot ``ident`` declaring and undeclaring its liveliness token as fast as
    it can, in a thread, until the block ends; yields [toggles so far]."""
    toggles = [0]
    stop = threading.Event()
    with session_of(lab, "robot", ident) as session:

        def flap() -> None:
            key = keys.robot_key(TRIAL, ident)
            while not stop.is_set():
                session.liveliness().declare_token(key).undeclare()  # type: ignore[no-untyped-call]
                toggles[0] += 1

        thread = threading.Thread(target=flap, name="flap", daemon=True)
        thread.start()
        try:
            yield toggles
        finally:
            stop.set()
            thread.join(10)


def test_a_robot_flapping_its_token_does_not_stall_the_rounds(lab: Lab, tmp_path: Path) -> None:
    """Issue 26 item 3: a robot declaring and undeclaring its token for 3 s (114,357
    toggles) left the coordinator 1 round of 5 done after 48 s: every disappearance cost
    a liveliness query and a 0.2 s settle, queued without bound.  Now the token changes
    are coalesced per robot and confirmed once per drain: with a robot flapping through
    the whole run, the coordinator's 5 rounds with the two honest robots end within 5
    times the sum of a round's own timeouts (the bound a working coordinator keeps
    however loaded the machine)."""
    bound = ROUNDS * (DEADLINE_S + GATHER_S + PUSH_S)
    with contextlib.ExitStack() as stack:
        for ident in ROBOTS:
            stack.enter_context(robot(lab, ident, tmp_path))
        toggles = stack.enter_context(flapping(lab, FLAPPER))
        assert wait_until(lambda: toggles[0] > 1000, BOUND_S), toggles
        args = cli_args(
            "coordinator", "--trial", TRIAL, "--connect", lab.endpoint,
            "--out", str(tmp_path / "coordinator"), *lab.secure(), "--mode", "none",
            "--rounds", str(ROUNDS), "--round-episodes", "3", "--quorum", "2", "--expect", "2",
            "--deadline", str(DEADLINE_S), "--gather-timeout", str(GATHER_S),
            "--push-timeout", str(PUSH_S),
        )  # fmt: skip
        started = time.monotonic()
        with process(args) as coordinator:
            code: int | None = None
            with contextlib.suppress(subprocess.TimeoutExpired):
                code = coordinator.wait(bound)
            took = time.monotonic() - started
            done = len(read_jsonl(tmp_path / "coordinator" / "rounds.jsonl"))
        flaps = toggles[0]
    print(f"\n{ROUNDS} rounds in {took:.1f} s (bound {bound:g} s) with {flaps:,} toggles")
    assert code == 0 and done == ROUNDS, (done, took, flaps, coordinator.stdout_lines[-5:])
    lines = read_jsonl(tmp_path / "coordinator" / "rounds.jsonl")
    assert all(line["participants"] == list(ROBOTS) for line in lines), lines


# ---------------------------------------------------------------- item 8


def test_a_robust_round_of_two_tables_is_refused_and_the_liar_moves_nothing(
    lab: Lab, tmp_path: Path
) -> None:
    """Issue 26 item 8: ``--robust median`` over two tables is their mean, so one liar of
    two moved the honest robot's values to half of its 1e6.  Now a coordinator whose
    quorum is below the tables that bound one liar refuses to start, in one line naming
    the fewest, and the honest robot's table stays its own."""
    from agents.learners import restore
    from agents.sarsa import Sarsa
    from swarmtree.run.checkpoints import load

    with contextlib.ExitStack() as stack:
        stack.enter_context(robot(lab, "r1", tmp_path, "--learner", "sarsa"))
        liar = [
            sys.executable, "-m", "tests.broker.hostile_robot", "--id", LIAR, "--trial", TRIAL,
            "--connect", lab.endpoint, *lab.secure(), "--attack", "extreme-q",
            "--learner", "sarsa", "--episodes", "5",
        ]  # fmt: skip
        stack.enter_context(process(liar, timeout=3 * READY_TIMEOUT_S))
        args = cli_args(
            "coordinator", "--trial", TRIAL, "--connect", lab.endpoint,
            "--out", str(tmp_path / "coordinator"), *lab.secure(), "--mode", "wss",
            "--robust", "median", "--rounds", "1", "--round-episodes", "3", "--quorum", "2",
            "--expect", "2", "--stop-robots",
        )  # fmt: skip
        with process(args) as coordinator:
            code = coordinator.wait(COORDINATOR_TIMEOUT_S)
            said = coordinator.stderr().strip().splitlines()
    # The robot checkpointed when it was stopped, as the block ended.
    assert code != 0 and len(said) == 1, (code, said, coordinator.stdout_lines)
    assert "--robust median needs --quorum 3 or more, not 2" in said[0], said
    learner = restore(load(tmp_path / "r1" / "robot.ckpt")["learner"])
    assert isinstance(learner, Sarsa)
    values = learner.table.values()
    assert abs(values).max() < 1e3, abs(values).max()


# ---------------------------------------------------------------- item 2


@contextlib.contextmanager
def peak_rss(pid: int) -> Iterator[list[int]]:
    """[the highest resident set of process ``pid`` so far, in bytes] (``VmHWM``), read
    in a thread until the block ends or the process is gone."""
    peak = [0]
    stop = threading.Event()

    def watch() -> None:
        status = Path(f"/proc/{pid}/status")
        while not stop.is_set():
            try:
                text = status.read_text()
            except OSError:
                return  # gone
            for row in text.splitlines():
                if row.startswith("VmHWM:"):
                    peak[0] = max(peak[0], int(row.split()[1]) * 1024)
            stop.wait(0.02)

    thread = threading.Thread(target=watch, name="rss", daemon=True)
    thread.start()
    try:
        yield peak
    finally:
        stop.set()
        thread.join(5)


BOMB_GROWTH = 128 << 20
"""How much a bomb round may add to the coordinator's peak memory: the 6 MiB message is
held a few times over (Zenoh's buffer, its bytes, the envelope's payload), and what
msgpack builds before the bounds stop it is at most ``wire.LEARNER_BOUNDS`` (16,384
containers, 2**18 entries: a few MiB)."""


def test_a_msgpack_bomb_is_refused_before_it_is_built_and_the_rounds_go_on(
    lab: Lab, tmp_path: Path
) -> None:
    """Issue 26 item 2: a gather reply of nested empty maps took the coordinator's
    memory (6 MB: +808 MB; 24 MB: out of memory, the process gone).  Now decoding is
    bounded before it allocates: the bomb of round 2 is rejected, recorded with its
    reason, the coordinator's peak memory grows by less than ``BOMB_GROWTH``, and round
    3 takes the same robot's honest tree."""
    from tests.broker.hostile_robot import BOMB_BYTES

    out = tmp_path / "coordinator"
    with contextlib.ExitStack() as stack:
        stack.enter_context(robot(lab, "r1", tmp_path))
        bomber = [
            sys.executable, "-m", "tests.broker.hostile_robot", "--id", LIAR, "--trial", TRIAL,
            "--connect", lab.endpoint, *lab.secure(), "--attack", "none,bomb,none",
            "--episodes", "5",
        ]  # fmt: skip
        stack.enter_context(process(bomber, timeout=3 * READY_TIMEOUT_S))
        args = cli_args(
            "coordinator", "--trial", TRIAL, "--connect", lab.endpoint, "--out", str(out),
            *lab.secure(), "--mode", "none", "--rounds", "3", "--round-episodes", "3",
            "--quorum", "1", "--expect", "2",
        )  # fmt: skip
        coordinator = stack.enter_context(process(args))
        peak = stack.enter_context(peak_rss(coordinator.pid))
        assert wait_until(lambda: (out / "rounds.jsonl").exists(), COORDINATOR_TIMEOUT_S)
        before = peak[0]
        code = coordinator.wait(COORDINATOR_TIMEOUT_S)
        grown = peak[0] - before
    lines = read_jsonl(out / "rounds.jsonl")
    print(f"\nbomb of {BOMB_BYTES:,} bytes: coordinator peak +{grown / 2**20:.1f} MiB")
    assert code == 0 and len(lines) == 3, (code, lines, coordinator.stderr())
    assert [line["participants"] for line in lines] == [[LIAR, "r1"], ["r1"], [LIAR, "r1"]]
    why = " ".join(lines[1]["rejected"].values())
    assert "maps and lists (refused before it was built whole)" in why, lines[1]
    assert grown < BOMB_GROWTH, grown


# ---------------------------------------------------------------- item 7

TREE_FLOOD = 2000
"""Tree queries of the flood, sent at once (issue 26: 2,420 in 10 s)."""

TREE_EPISODES = 300
"""Episodes the robot learns before the flood (the issue's robot had done about 300)."""

TREE_GROWTH = 64 << 20
"""How much a flood of tree queries may add to a robot's peak memory: at most
``MAX_TREE_QUERIES`` queries in hand, answered from at most two snapshots of a learner of
``TREE_EPISODES`` episodes (under a MiB each) and their encodings."""


def flood_trees(session: zenoh.Session, selector: str, n: int) -> list[zenoh.Reply]:
    """Send ``n`` gets at once, without waiting for any; every reply once all are done
    (or ``COORDINATOR_TIMEOUT_S`` passes)."""
    got: list[zenoh.Reply] = []
    done = threading.Semaphore(0)
    lock = threading.Lock()

    def on_reply(reply: zenoh.Reply) -> None:
        with lock:
            got.append(reply)

    for _ in range(n):
        session.get(
            selector,
            zenoh.handlers.Callback(on_reply, done.release),
            timeout=COORDINATOR_TIMEOUT_S,
            consolidation=zenoh.ConsolidationMode.NONE,
        )
    deadline = time.monotonic() + COORDINATOR_TIMEOUT_S + 5
    for _ in range(n):
        assert done.acquire(timeout=max(0.0, deadline - time.monotonic())), len(got)
    with lock:
        return list(got)


def test_a_flood_of_tree_queries_costs_a_robot_bounded_memory_and_is_counted(
    lab: Lab, tmp_path: Path
) -> None:
    """Issue 26 item 7: 2,420 tree queries from a reader in 10 s took a robot's memory
    up by 869 MB (an unbounded outbox of full snapshots).  Now a robot holds at most
    ``MAX_TREE_QUERIES`` of them, answered from one snapshot per learner version: every
    query of the flood is answered (a tree, or ``busy`` at once), the robot's peak memory
    grows by less than ``TREE_GROWTH``, its ``events.jsonl`` counts exactly the queries
    it refused, and it keeps learning."""
    from broker.agent import MAX_TREE_QUERIES

    with (
        robot(lab, "r1", tmp_path) as r1,
        session_of(lab, "reader", READER) as reader,
        peak_rss(r1.pid) as peak,
    ):
        heard = Heartbeats(reader, TRIAL)

        def episode() -> int:
            last = heard.last("r1")
            return last.episode if last is not None else -1

        # A learner of a few hundred episodes: its snapshot is a few hundred KB.
        assert wait_until(lambda: episode() >= TREE_EPISODES, 3 * BOUND_S), episode()
        before, learned = peak[0], episode()
        got = flood_trees(reader, f"{keys.tree_key(TRIAL, 'r1')}?samples=1", TREE_FLOOD)
        trees = [reply for reply in got if reply.ok is not None]
        size = len(trees[0].ok.payload) if trees else 0  # type: ignore[union-attr]
        busy = [r for r in got if r.err is not None and "busy" in r.err.payload.to_string()]
        assert len(trees) + len(busy) == len(got) == TREE_FLOOD, (len(trees), len(busy))
        assert trees, "not one tree answered"
        assert wait_until(lambda: episode() > learned, BOUND_S), (learned, episode())
        grown = peak[0] - before
        heard.close()
        r1.stop()
    events = tmp_path / "r1" / "events.jsonl"
    refused = sum(e["count"] for e in read_jsonl(events)) if events.exists() else 0
    print(
        f"\n{TREE_FLOOD} tree queries: {len(trees)} trees of {size:,} bytes, {len(busy)} busy, "
        "robot peak "
        f"+{grown / 2**20:.1f} MiB (bound {TREE_GROWTH >> 20} MiB, {MAX_TREE_QUERIES} in hand)"
    )
    assert grown < TREE_GROWTH, grown
    assert refused == len(busy), (refused, len(busy))


# ---------------------------------------------------------------- item 6

BIG_BEAT = 4 << 20
"""The heartbeat of issue 26's attack: 4 MB."""
BIG_BEATS = 100
"""How many the attack sends (with ``BLOCK``: every one reaches the coordinator)."""
BEAT_GROWTH = 96 << 20
"""How much they may add to the coordinator's peak memory: dropped in the callback before
they are copied, so only Zenoh's own buffers for the messages in flight."""


def test_heartbeats_of_megabytes_are_dropped_unread_and_counted(lab: Lab, tmp_path: Path) -> None:
    """Issue 26 item 6: 4 MB status payloads grew the coordinator's memory by 433 MB (the
    queue was bounded by count, the 64 KiB limit applied after queueing).  Now a robot's
    100 heartbeats of 4 MB grow its peak memory by less than ``BEAT_GROWTH``, every one
    that passes the rate limit is dropped in the callback and counted in events.jsonl
    (``dropped``, ``too large``), and the round goes on with the honest robot."""
    out = tmp_path / "coordinator"
    with contextlib.ExitStack() as stack:
        stack.enter_context(robot(lab, "r1", tmp_path))
        liar = stack.enter_context(session_of(lab, "robot", LIAR))
        token = liar.liveliness().declare_token(keys.robot_key(TRIAL, LIAR))
        stack.callback(token.undeclare)  # type: ignore[no-untyped-call]
        args = cli_args(
            "coordinator", "--trial", TRIAL, "--connect", lab.endpoint, "--out", str(out),
            *lab.secure(), "--mode", "none", "--rounds", "1", "--round-episodes", "3",
            "--quorum", "1", "--expect", "2",
        )  # fmt: skip
        coordinator = stack.enter_context(process(args))
        peak = stack.enter_context(peak_rss(coordinator.pid))

        def joined() -> bool:
            events = out / "events.jsonl"
            return events.exists() and LIAR in events.read_text()

        assert wait_until(joined, BOUND_S)
        before = peak[0]
        block = zenoh.CongestionControl.BLOCK
        for _ in range(BIG_BEATS):
            liar.put(keys.status_key(TRIAL, LIAR), bytes(BIG_BEAT), congestion_control=block)
        code = coordinator.wait(COORDINATOR_TIMEOUT_S)
        grown = peak[0] - before
    events = read_jsonl(out / "events.jsonl")
    large = sum(e["count"] for e in events if e["event"] == "dropped" and e["why"] == "too large")
    print(f"\n{BIG_BEATS} heartbeats of 4 MiB: {large} dropped as too large, coordinator peak "
          f"+{grown / 2**20:.1f} MiB (bound {BEAT_GROWTH >> 20} MiB)")  # fmt: skip
    assert code == 0, coordinator.stderr()
    assert grown < BEAT_GROWTH, grown
    assert 1 <= large <= BIG_BEATS, events
    (line,) = read_jsonl(out / "rounds.jsonl")
    assert line["participants"] == ["r1"], line


# ---------------------------------------------------------------- item 5


def test_a_reader_certificate_made_for_a_robots_id_gets_none_of_its_rights(
    lab: Lab, tmp_path: Path
) -> None:
    """Issue 26 item 5: ``pki issue --role reader --id r1`` succeeded once r1's files had
    moved to its host, and that reader certificate got r1's token and heartbeat rights
    (the access control matched the CN, the id alone).  Now ``pki issue`` refuses a
    second role for an id its ledger has seen, and a reader certificate for r1 made
    without the ledger (a copy of the CA's directory) names its role in its CN
    (``reader:r1``): it matches none of the robot r1's rights, so its token and heartbeat
    never reach anyone, while r1's own certificate's do (the control)."""
    import shutil

    from swarmtree.errors import ConfigError

    copy = tmp_path / "pki"
    shutil.copytree(lab.directory, copy)
    for moved in copy.glob("robot-r1.*"):
        moved.unlink()  # r1's pair went to its host, as the README says
    with pytest.raises(ConfigError, match="'r1' was issued as a robot before"):
        pki.issue(copy, role="reader", id="r1")
    (copy / pki.LEDGER).unlink()
    pki.issue(copy, role="reader", id="r1")
    stolen = Lab(copy, lab.endpoint)
    with (
        session_of(lab, "reader", READER) as witness,
        session_of(stolen, "reader", "r1") as attacker,
    ):
        heard = Heartbeats(witness, TRIAL)
        token = attacker.liveliness().declare_token(keys.robot_key(TRIAL, "r1"))
        attacker.put(keys.status_key(TRIAL, "r1"), b"not a status")
        # The control, after the attack: robot r2's own certificate, declared later.
        with session_of(lab, "robot", "r2") as control:
            own = control.liveliness().declare_token(keys.robot_key(TRIAL, "r2"))

            def present() -> set[str]:
                found = witness.liveliness().get(keys.all_robots(TRIAL), timeout=5.0)
                return {str(reply.ok.key_expr) for reply in found if reply.ok is not None}

            assert wait_until(lambda: keys.robot_key(TRIAL, "r2") in present(), BOUND_S)
            assert present() == {keys.robot_key(TRIAL, "r2")}
            own.undeclare()  # type: ignore[no-untyped-call]
        assert heard.of("r1") == []
        token.undeclare()  # type: ignore[no-untyped-call]
        heard.close()


# ---------------------------------------------------------------- item 4


def test_a_robot_cannot_take_a_player_the_roster_binds_to_another(lab: Lab, tmp_path: Path) -> None:
    """Issue 26 item 4: in a secure hosted game robot h1 claimed ``blue_0``, robot r1's
    player (nothing bound players to robots): r1's moves were refused.  Now a host
    started with the roster takes a player's moves from the robot the roster binds to it
    only: h1 answers every turn for ``blue_0`` from before r1 starts, and still r1 plays
    it, every episode, and h1's moves are counted as conflicts."""
    import re

    from broker.player import read_turn, reply_move
    from swarmtree.errors import SwarmtreeError

    host_ready = re.compile(rf"^swarmtree game {TRIAL}: ")
    out = tmp_path / "game"
    claims = [0]

    def claim(query: zenoh.Query) -> None:
        try:
            turn = read_turn(query, TRIAL)
        except SwarmtreeError:  # not a turn: the attacker answers what it can
            return
        claims[0] += 1
        reply_move(query, TRIAL, LIAR, "blue_0", turn, action=0)

    with contextlib.ExitStack() as stack:
        attacker = stack.enter_context(session_of(lab, "robot", LIAR))
        queryable = attacker.declare_queryable(keys.play_key(TRIAL, LIAR), claim)
        stack.callback(queryable.undeclare)  # type: ignore[no-untyped-call]
        host_args = cli_args(
            "game", "--trial", TRIAL, "--connect", lab.endpoint, *lab.secure(),
            "--team-size", "1,1", "--scripted", "red_0=static", "--episodes", str(GAME_EPISODES),
            "--max-cycles", "60", "--start-timeout", "30", "--step-timeout", "10",
            "--out", str(out), "--roster", str(lab.roster),
        )  # fmt: skip
        host = stack.enter_context(process(host_args, host_ready, timeout=3 * READY_TIMEOUT_S))
        assert wait_until(lambda: claims[0] > 0, BOUND_S), "the host never asked the attacker"
        robot_args = cli_args(
            "agent", "--id", "r1", "--trial", TRIAL, "--connect", lab.endpoint, *lab.secure(),
            "--game", "--player", "blue_0", "--state-dir", str(tmp_path / "r1"),
            "--learner", "sarsa", "--episodes", str(10 * GAME_EPISODES), "--game-timeout", "30",
        )  # fmt: skip
        stack.enter_context(process(robot_args))
        code = host.wait(COORDINATOR_TIMEOUT_S)
    summary = json.loads((out / "game.json").read_text())
    assert code == 0, host.stderr()
    assert summary["joined"] == {"blue_0": "r1"}, summary
    assert summary["episodes"] == GAME_EPISODES, summary
    assert summary["conflicts"] > 0, summary  # the attacker's moves, refused


# ---------------------------------------------------------------- item 10


@pytest.mark.parametrize(
    ("text", "changes"),
    [
        ("{access_control: {enabled: false}}", "access_control"),
        ("{transport: {link: {tls: {enable_mtls: false}}}}", "transport/link/tls"),
        ("{listen: {endpoints: ['tcp/127.0.0.1:0']}}", "listen/endpoints"),
    ],
    ids=["acl-off", "mtls-off", "plain-listen"],
)
def test_a_secure_broker_refuses_a_config_file_that_weakens_it(
    lab: Lab, tmp_path: Path, text: str, changes: str
) -> None:
    """Issue 26 item 10: ``--config`` merged over ``--secure`` could switch off access
    control or client certificates without a word.  Now the secure broker re-checks the
    merged settings and refuses to start, in one line naming the file and the setting;
    a file that changes something else (the lease) is still taken (the control)."""
    weak, benign = tmp_path / "weak.json5", tmp_path / "lease.json5"
    weak.write_text(text)
    benign.write_text("{transport: {link: {tx: {lease: 10000}}}}")
    for path in (weak, benign):
        args = cli_args(
            "broker", "--listen", f"tls/127.0.0.1:{free_port()}", *lab.secure(), "--id", "b1",
            "--roster", str(lab.roster), "--config", str(path),
        )  # fmt: skip
        if path is weak:
            with process(args) as broker:
                code = broker.wait(READY_TIMEOUT_S)
                said = broker.stderr().strip().splitlines()
            assert code != 0 and len(said) == 1, (code, said)
            assert f"{weak} changes {changes} of a secure broker: refused" in said[0], said
        else:
            with process(args, LISTENING):
                pass  # it started


# ---------------------------------------------------------------- item 9


def test_a_stop_sent_with_a_brokers_certificate_is_refused_by_the_robot(
    lab: Lab, tmp_path: Path
) -> None:
    """Issue 26 item 9: a client session holding broker b1's certificate sent ``stop`` to
    r1, which acknowledged it and left (the broker lets a broker's identity send every
    message of the trial).  Now a secure robot obeys commands signed by the coordinator's
    identity only (``pki.sign``, the query's attachment): the broker's stop is refused in
    its acknowledgement and r1 goes on learning; the coordinator's own commands still
    work (the item 1 test's resume brings r1's round to 1)."""
    from broker import wire

    command = wire.Command(kind="stop", round=0, trial=TRIAL, sent=time.time())
    got = _asked_as_the_broker(
        lab, tmp_path, keys.command_key(TRIAL, "r1"), wire.encode_command(command)
    )
    acks = [wire.decode_ack(reply.ok.payload.to_bytes()) for reply in got if reply.ok]
    assert [(a.ok, "not signed by the coordinator" in a.reason) for a in acks] == [(False, True)], (
        acks
    )


def _asked_as_the_broker(
    lab: Lab, tmp_path: Path, selector: str, payload: bytes | None = None
) -> list[zenoh.Reply]:
    """The replies of a secure robot r1 to one query sent with broker b1's certificate,
    once r1 has been heard learning after it and is still running."""
    with (
        robot(lab, "r1", tmp_path) as r1,
        session_of(lab, "broker", "b1") as broker,
        session_of(lab, "reader", READER) as witness,
    ):
        heard = Heartbeats(witness, TRIAL)
        got: list[zenoh.Reply] = []

        def ask() -> bool:
            # A client sends a query only once it has heard of a queryable that matches:
            # right after the session opens, ask again.
            got[:] = replies(broker, selector, 5.0, payload)
            return bool(got)

        assert wait_until(ask, BOUND_S, interval=0.2)
        sent = time.time()
        assert wait_until(lambda: any(t > sent + 0.2 for t, _ in heard.of("r1")), BOUND_S)
        assert {s.state for t, s in heard.of("r1") if t > sent + 0.2} == {"learning"}
        heard.close()
        assert r1.popen.poll() is None  # still running
    return got


def test_a_gather_sent_with_a_brokers_certificate_is_refused_by_the_robot(
    lab: Lab, tmp_path: Path
) -> None:
    """Issue 26 item 9: a broker's identity may query any robot's gather key, and a
    gather stops a robot until its round's command.  Now a secure robot answers only a
    gather whose selector the coordinator signed: the broker's is refused in an error
    reply and r1 goes on learning (before: r1 answered with its tree and waited)."""
    selector = f"{keys.gather_key(TRIAL, 'r1')}?round=1;samples=1;deadline={time.time() + 60}"
    got = _asked_as_the_broker(lab, tmp_path, selector)
    errors = [reply.err.payload.to_string() for reply in got if reply.err]
    assert len(got) == 1 and len(errors) == 1, got
    assert "a gather not signed by the coordinator" in errors[0], errors
