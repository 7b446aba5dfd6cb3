"""Failures of the running service: real processes, a real router, loopback only.

Every test starts ``swarmtree broker``, robots (``swarmtree agent``) and a
coordinator as separate processes on a free port, hurts one of them (SIGKILL,
SIGSTOP, a hang, a router restart, a slow robot, a tiny message limit, ...)
and reads what the coordinator logged (``rounds.jsonl``, ``events.jsonl``),
what the robots left on disk (checkpoint, ``episodes.csv``) and what a test
session heard (heartbeats, liveliness).  Budgets are small (U-Tree robots
against static opponents, rounds of a few dozen episodes); every wait is
bounded and every process is stopped by its pid (``tests.broker.service``).
"""

from __future__ import annotations

import contextlib
import json
import re
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from broker import keys, wire
from broker.agent import CHECKPOINT, Robot, RobotConf
from broker.config import DEFAULT_LEASE_MS
from tests.broker.service import (
    Heartbeats,
    Process,
    broker,
    client_session,
    coordinator_args,
    events_of,
    process,
    read_episodes,
    read_jsonl,
    robot_counters,
    start_agents,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TRIAL = "t1"
ROUND_S = 60.0
"""Longest a round may take on a loaded machine before a test gives up."""
LEASE_S = DEFAULT_LEASE_MS / 1000
"""The robots' and the broker's link lease."""


def round_line(r: int) -> re.Pattern[str]:
    """The coordinator's line for round ``r``."""
    return re.compile(rf"^round {r}/\d+: ")


def rounds_of(out: Path) -> list[dict[str, Any]]:
    """The coordinator's ``rounds.jsonl``."""
    return read_jsonl(out / "rounds.jsonl")


def finish(coordinator: Process, timeout: float = 3 * ROUND_S) -> None:
    """Wait for the coordinator to finish its rounds; it must exit 0 without a traceback."""
    code = coordinator.wait(timeout)
    assert code == 0, (code, coordinator.stdout_lines, coordinator.stderr())
    assert "Traceback" not in coordinator.stderr()


class Service(contextlib.ExitStack):
    """A broker, a test session on it with a heartbeat log; closed (everything stopped by
    pid) when the ``with`` block ends."""

    endpoint: str
    session: zenoh.Session
    beats: Heartbeats
    broker: Process


@contextlib.contextmanager
def service(port: int | None = None) -> Iterator[Service]:
    with Service() as stack:
        stack.broker, stack.endpoint = stack.enter_context(broker(port=port))
        stack.session = stack.enter_context(client_session(stack.endpoint))
        stack.beats = Heartbeats(stack.session, TRIAL)
        stack.callback(stack.beats.close)
        yield stack


def coordinator(s: Service, out: Path, *flags: str) -> Process:
    """A coordinator of ``TRIAL`` on ``s`` (stopped with the service)."""
    return s.enter_context(process(coordinator_args(s.endpoint, TRIAL, out, *flags)))


# ---------------------------------------------------------------- 1. SIGKILL


def test_a_killed_robot_is_lost_at_once_and_resumes_from_its_checkpoint(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    out = tmp_path / "coordinator"
    with service() as s:
        # r0 and r1 take at least 3 s a round (0.1 s an episode): the restarted r2 has
        # rounds 3 to 6 (12 s or more) to rejoin, even on a loaded machine.
        robots = start_agents(
            s,
            s.endpoint,
            TRIAL,
            tmp_path,
            ["r0", "r1", "r2"],
            extra={"r0": ["--fault", "slow:0.1"], "r1": ["--fault", "slow:0.1"]},
            common=["--wait-timeout", "5"],
        )
        coord = coordinator(
            s, out, "--rounds", "6", "--round-episodes", "30", "--quorum", "2", "--expect", "3",
            "--deadline", "20", "--gather-timeout", "10",
        )  # fmt: skip
        coord.wait_for_line(round_line(1), ROUND_S)
        time.sleep(0.3)  # round 2 is waiting for its episodes
        killed_at = time.time()
        robots["r2"].send(signal.SIGKILL)
        assert robots["r2"].wait(5) == -signal.SIGKILL
        coord.wait_for_line(round_line(2), ROUND_S)
        saved = robot_counters(tmp_path / "r2")["episode"]
        again = s.enter_context(process(robots["r2"].args))
        resumed = again.wait_for_line(
            re.compile(r"^swarmtree agent r2 of trial \S+: .*, resumed at episode (\d+)$"), ROUND_S
        )
        finish(coord)
        rounds = rounds_of(out)
        new_beats = [st for _, st in s.beats.of("r2") if st.pid == again.pid]

    lost = events_of(out, "lost", "r2")
    assert len(lost) == 1, lost
    latency = lost[0]["t"] - killed_at
    record_property("lost_after_kill_s", round(latency, 4))
    # Its token vanished with its TCP connection, not at the lease's end: that would come
    # no sooner than 3/4 of a lease after the kill (keep-alives go every quarter lease).
    assert 0 <= latency < 0.75 * LEASE_S, f"r2 was seen lost {latency:.3f} s after its SIGKILL"
    second = rounds[1]
    assert (second["status"], second["participants"], second["missing"]) == (
        "merged",
        ["r0", "r1"],
        {"r2": "lost"},
    )
    # Restarted on its state folder, it goes on from its checkpoint, not from 0.
    assert int(resumed[1]) == saved > 0
    numbers = [int(row["episode"]) for row in read_episodes(tmp_path / "r2")]
    assert numbers == list(range(1, len(numbers) + 1))
    assert len(numbers) > saved
    assert new_beats and new_beats[0].episode >= saved
    assert any("r2" in row["participants"] for row in rounds[2:]), rounds
    assert [row["round"] for row in rounds] == [1, 2, 3, 4, 5, 6]


# ---------------------------------------------------------------- 2. SIGSTOP


STOPPING = re.compile(r"fault: stopping itself at (?P<t>[0-9.]+) with the gather of round 2")
STOPPED_S = 6.0
"""How long r1 stays stopped: past its 2 s lease with room for a loaded machine, and
short of the 7.5 s that Zenoh's default lease (10 s) would take at the least."""


def test_a_stopped_robot_is_lost_after_the_lease_and_its_late_result_is_stale(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    out = tmp_path / "coordinator"
    stopped: dict[str, float] = {}
    with service() as s:
        # r1 stops itself (SIGSTOP) when the gather of round 2 reaches it, before it
        # answers: no race between the test's signal and the robot's reply.
        robots = start_agents(
            s,
            s.endpoint,
            TRIAL,
            tmp_path,
            ["r0", "r1", "r2"],
            extra={"r1": ["--fault", "stop-at-gather:2"]},
            common=["--wait-timeout", "3"],
        )
        coord = coordinator(
            s, out, "--rounds", "100", "--round-episodes", "6", "--quorum", "2", "--expect", "3",
            "--deadline", "15", "--gather-timeout", "2", "--push-timeout", "5",
            "--stall-after", "5",
        )  # fmt: skip
        line = robots["r1"].wait_for_line(STOPPING, 2 * ROUND_S)
        stopped["at"] = float(line["t"])
        time.sleep(max(0.0, stopped["at"] + STOPPED_S - time.time()))
        robots["r1"].send(signal.SIGCONT)
        continued = time.time()
        # Rounds go on; once the late result has come, let one more round close, then stop.
        assert wait_until(lambda: bool(events_of(out, "stale", "r1")), timeout=ROUND_S)
        counted = len(rounds_of(out))
        assert wait_until(lambda: len(rounds_of(out)) > counted, timeout=ROUND_S)
        coord.send(signal.SIGTERM)
        assert coord.wait(ROUND_S) == 128 + signal.SIGTERM, coord.stderr()
        rounds = rounds_of(out)

    lost = events_of(out, "lost", "r1")
    assert lost, "the stopped robot was never seen lost"
    after = lost[0]["t"] - stopped["at"]
    record_property("lost_after_stop_s", round(after, 3))
    assert 1.0 <= after < STOPPED_S, f"seen lost {after:.2f} s after SIGSTOP (lease 2 s)"
    second = rounds[1]
    assert "r1" not in second["participants"], "r1 answered round 2 although stopped"
    assert second["missing"].get("r1") in ("lost", "late")
    assert second["status"] == "merged"
    # It ended at its 2 s timeout (or at the lease), not when r1 answered after SIGCONT.
    assert second["gather_s"] < STOPPED_S
    # After SIGCONT its answer to round 2 comes past the query's deadline: it puts it on
    # its result key, and the coordinator counts it as stale in a later round's line.
    (stale,) = events_of(out, "stale", "r1")
    assert stale["t"] > continued
    record_property("stale_after_cont_s", round(stale["t"] - continued, 3))
    assert sum(row["stale_rejected"] for row in rounds) == 1, rounds
    (late,) = [row for row in rounds if row["stale_rejected"]]
    # Counted by the first round that drained the coordinator's queue after it arrived:
    # the one under way, or the next if it came after that one's wait (the gather,
    # combine and push drain nothing; a loaded machine once put it 4 ms before the
    # round's close).  Either way it arrived after the round before began.
    before = [row for row in rounds if row["round"] == late["round"] - 1]
    assert late["round"] > 2 and before[0]["started"] <= stale["t"] <= late["finished"]
    assert [row["round"] for row in rounds] == list(range(1, len(rounds) + 1))


# ---------------------------------------------------------------- 3. a hang


def hang_scenario(tmp_path: Path, stall_after: str) -> tuple[list[dict[str, Any]], float, Path]:
    """Robot r1 joins after round 1 and hangs in its own code after 8 episodes; the rounds,
    the time of r1's last heartbeat, and the coordinator's folder."""
    out = tmp_path / "coordinator"
    with service() as s:
        start_agents(s, s.endpoint, TRIAL, tmp_path, ["r0", "r2"])
        coord = coordinator(
            s, out, "--rounds", "100", "--round-episodes", "20", "--quorum", "2", "--expect", "2",
            "--deadline", "10", "--gather-timeout", "8", "--stall-after", stall_after,
        )  # fmt: skip
        coord.wait_for_line(round_line(1), ROUND_S)
        start_agents(s, s.endpoint, TRIAL, tmp_path, ["r1"], common=["--fault", "hang-after:8"])
        # Two rounds after r1 joined and hung, stop the coordinator.
        assert wait_until(
            lambda: sum("r1" in row["missing"] for row in rounds_of(out)) >= 2, timeout=2 * ROUND_S
        ), rounds_of(out)
        coord.send(signal.SIGTERM)
        assert coord.wait(ROUND_S) == 128 + signal.SIGTERM, coord.stderr()
        last_beat = s.beats.of("r1")[-1]
    assert last_beat[1].episode <= 8
    return rounds_of(out), last_beat[0], out


def test_a_hung_robot_is_flagged_stalled_from_its_heartbeats(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    rounds, last_beat, out = hang_scenario(tmp_path, stall_after="1.5")
    hung = [row for row in rounds if "r1" in row["missing"]]
    assert hung, rounds
    for row in hung:
        assert (row["status"], row["participants"], row["missing"]) == (
            "merged",
            ["r0", "r2"],
            {"r1": "stalled"},
        )
        # The gather does not ask the hung robot: its queryable never answers, and the
        # gather would have waited its 8 s timeout.
        assert row["gather_s"] < 8.0
        # Flagged while the round waited, which then ended with the others' episodes:
        # had the stall been noticed only at the round's end, the wait would have lasted
        # its 10 s deadline.
        assert row["wait_s"] < 10.0, row
    stalled = events_of(out, "stalled", "r1")
    detected = stalled[0]["t"] - last_beat
    record_property("stalled_after_last_beat_s", round(detected, 3))
    assert detected >= 1.5, f"stalled {detected:.2f} s after its last heartbeat"
    assert not events_of(out, "lost", "r1"), "a hung robot keeps its token: it is not lost"


# ---------------------------------------------------------------- 4. router restart


def test_a_router_restart_pauses_the_rounds_and_applies_none_twice(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    out = tmp_path / "coordinator"
    with service() as s:
        port = int(s.endpoint.rpartition(":")[2])
        robots = start_agents(
            s, s.endpoint, TRIAL, tmp_path, ["r0", "r1"], common=["--wait-timeout", "30"]
        )
        coord = coordinator(
            s, out, "--rounds", "4", "--round-episodes", "40", "--quorum", "2", "--expect", "2",
            "--deadline", "30", "--gather-timeout", "10", "--push-timeout", "10",
        )  # fmt: skip
        coord.wait_for_line(round_line(1), ROUND_S)
        time.sleep(0.5)
        s.broker.send(signal.SIGKILL)
        s.broker.wait(5)
        killed = time.time()
        time.sleep(0.5)
        s.enter_context(broker(port=port))
        finish(coord)
        for proc in robots.values():
            proc.stop()
            assert proc.popen.returncode == 0, proc.stderr()

    paused, resumed = events_of(out, "paused"), events_of(out, "resumed")
    assert len(paused) == len(resumed) == 1, read_jsonl(out / "events.jsonl")
    assert paused[0]["t"] >= killed - 0.1
    assert resumed[0]["after_s"] > 0.5
    record_property("paused_s", resumed[0]["after_s"])
    assert not events_of(out, "lost") and not events_of(out, "left")
    rounds = rounds_of(out)
    assert [row["round"] for row in rounds] == [1, 2, 3, 4]
    assert all(row["status"] == "merged" for row in rounds), rounds
    assert all(row["participants"] == ["r0", "r1"] for row in rounds), rounds
    assert sum(row["paused_s"] for row in rounds) > 0.5
    for robot in robots:
        counters = robot_counters(tmp_path / robot)
        assert counters["adopted"] == 4
        assert counters["version"] - counters["episode"] == 4, counters  # 4 adopts, no more


# ---------------------------------------------------------------- 5. coordinator kill


def test_a_killed_coordinator_goes_on_without_losing_or_repeating_a_round(tmp_path: Path) -> None:
    out = tmp_path / "coordinator"
    flags = (
        "--rounds", "5", "--round-episodes", "6", "--quorum", "2", "--expect", "2",
        "--deadline", "20", "--gather-timeout", "10", "--push-timeout", "10",
    )  # fmt: skip
    with service() as s:
        robots = start_agents(
            s,
            s.endpoint,
            TRIAL,
            tmp_path,
            ["r0", "r1"],
            extra={"r1": ["--fault", "slow:0.5"]},  # its acks wait out its sleep: a long push
            common=["--wait-timeout", "20"],
        )
        coord = coordinator(s, out, *flags)

        def pending() -> int:
            """The round whose push is in flight in the coordinator's checkpoint, or 0."""
            try:
                data = json.loads((out / "coordinator.json").read_text())
            except (FileNotFoundError, ValueError):
                return 0
            return int(data["pending"]["round"]) if data.get("pending") else 0

        def newer_than(r: int) -> Callable[[], bool]:
            return lambda: pending() > r

        kills: list[tuple[int, set[int]]] = []  # (pending round, rounds logged) at each kill
        last = 0
        for _ in range(2):  # twice during a push: the fast robot has had its adopt, the slow
            assert wait_until(newer_than(last), timeout=2 * ROUND_S, interval=0.005)
            time.sleep(0.05)  # one sleeps on; the pending commands are on disk
            coord.send(signal.SIGKILL)
            coord.wait(5)
            kills.append((pending(), {row["round"] for row in rounds_of(out)}))
            last = max([kills[-1][0], *kills[-1][1]])
            coord = coordinator(s, out, *flags)
        # A third kill right after a round closes.
        coord.wait_for_line(round_line(last + 1), 2 * ROUND_S)
        coord.send(signal.SIGKILL)
        coord.wait(5)
        coord = coordinator(s, out, *flags)
        finish(coord)
        for proc in robots.values():
            proc.stop()

    rounds = rounds_of(out)
    assert [row["round"] for row in rounds] == [1, 2, 3, 4, 5]
    assert all(row["status"] == "merged" for row in rounds), rounds
    assert all(row["participants"] == ["r0", "r1"] for row in rounds), rounds
    assert all(not row["missing"] for row in rounds), rounds
    # A push in flight at a kill is finished by the next coordinator, and logged once.
    in_flight = [r for r, logged in kills if r and r not in logged]
    assert in_flight, f"no kill hit a push: {kills}"
    assert [e["round"] for e in events_of(out, "recovered")] == in_flight
    assert [row["round"] for row in rounds if row.get("recovered")] == in_flight
    for robot in robots:
        counters = robot_counters(tmp_path / robot)
        assert counters["adopted"] == 5
        assert counters["version"] - counters["episode"] == 5, counters  # each round once


# ---------------------------------------------------------------- 6. a straggler


def test_a_straggler_is_left_out_at_the_deadline(tmp_path: Path) -> None:
    out = tmp_path / "coordinator"
    with service() as s:
        start_agents(
            s,
            s.endpoint,
            TRIAL,
            tmp_path,
            ["r0", "r1", "r2"],
            extra={"r1": ["--fault", "slow:0.4"]},
        )
        coord = coordinator(
            s, out, "--rounds", "2", "--round-episodes", "20", "--quorum", "2", "--expect", "3",
            "--deadline", "3", "--gather-timeout", "8",
        )  # fmt: skip
        finish(coord)
    rounds = rounds_of(out)
    assert len(rounds) == 2
    for row in rounds:
        assert (row["status"], row["participants"], row["missing"]) == (
            "merged",
            ["r0", "r2"],
            {"r1": "late"},
        )
        # Ended at its 3 s deadline: waiting for r1's 20 episodes at 0.4 s would take 8 s.
        assert 3.0 <= row["wait_s"] < 8.0
        assert row["gather_s"] < 8.0  # within its timeout: every robot asked answered


def test_a_robot_that_refuses_an_adopt_is_resumed_and_takes_the_next_round(
    tmp_path: Path,
) -> None:
    """r1 refuses the adopt of round 2 (``--fault refuse-adopt:2``): the coordinator logs
    why, sends it a resume, and r1 answers the gathers of rounds 3 and 4.  Without the
    resume r1 waited for round 2's command for ever and every later round found it
    ``late`` (seen when visit counts passed the wire's limit after 35 rounds)."""
    out = tmp_path / "coordinator"
    with service() as s:
        refusing = {"r1": ["--fault", "refuse-adopt:2"]}
        start_agents(s, s.endpoint, TRIAL, tmp_path, ["r0", "r1"], extra=refusing)
        coord = coordinator(
            s, out, "--rounds", "4", "--round-episodes", "5", "--quorum", "2", "--expect", "2",
            "--deadline", "20", "--gather-timeout", "8", "--push-timeout", "8",
        )  # fmt: skip
        finish(coord)
    rounds = rounds_of(out)
    assert [row["status"] for row in rounds] == ["merged"] * 4, rounds
    assert rounds[1]["missing"] == {"r1": "refused"}, rounds[1]
    for row in (rounds[0], rounds[2], rounds[3]):
        assert (row["participants"], row["missing"]) == (["r0", "r1"], {}), row
    (refused,) = events_of(out, "refused", "r1")
    assert refused["round"] == 2 and "fault: refusing this adopt" in refused["reason"]
    counters = robot_counters(tmp_path / "r1")
    assert counters["adopted"] == 4 and counters["round"] == 4, counters


# ---------------------------------------------------------------- 7. below quorum


def test_below_quorum_nothing_is_merged_and_the_robots_learn_on(tmp_path: Path) -> None:
    out = tmp_path / "coordinator"
    with service() as s:
        robots = start_agents(s, s.endpoint, TRIAL, tmp_path, ["r0", "r1"])
        coord = coordinator(
            s, out, "--rounds", "2", "--round-episodes", "20", "--quorum", "3", "--expect", "2",
            "--deadline", "10",
        )  # fmt: skip
        finish(coord)
        assert coord.stderr() == ""
        at_end = {r: s.beats.last(r) for r in robots}
        assert wait_until(
            lambda: all(
                (b := s.beats.last(r)) is not None and b.episode > (at_end[r] or b).episode + 5
                for r in robots
            ),
            timeout=ROUND_S,
        ), "the robots stopped learning"
        for proc in robots.values():
            proc.stop()
        beats = {r: [st for _, st in s.beats.of(r)] for r in robots}
    rounds = rounds_of(out)
    assert [(row["round"], row["status"]) for row in rounds] == [
        (1, "quorum_lost"),
        (2, "quorum_lost"),
    ]
    assert all("digest" not in row for row in rounds)
    for robot in robots:
        assert {b.state for b in beats[robot][1:-1]} == {"learning"}
        leaves = [b.leaves for b in beats[robot]]
        assert leaves == sorted(leaves), "a tree shrank: something replaced it"
        counters = robot_counters(tmp_path / robot)
        assert counters["adopted"] == 0
        assert counters["version"] == counters["episode"] > 40  # its own tree, nothing adopted


# ---------------------------------------------------------------- 8. load


CAPACITY = "65532"  # samples per leaf (a multiple of 6 actions, under the wire's 65,536)
LOAD_ROBOTS = [f"r{i}" for i in range(8)]
SLOW_RECEIVER = "{ transport: { link: { tcp: { so_rcvbuf: 4096 } } } }\n"
"""The coordinator reads through a 4 KiB socket buffer: the router's queue to it fills."""


def big_robots(folder: Path, episodes: int = 100) -> list[str]:
    """Checkpoints of 8 robots whose one leaf holds ~65,000 samples (a ~2.8 MB tree each)
    in ``folder/<id>``; the flags that restore them."""
    from swarmtree.cli import build_parser, run_config

    flags = [
        "--learner", "utree", "--opponents", "static", "--capacity", CAPACITY,
        "--process-every", "100000", "--seed", "0",
    ]  # fmt: skip
    args = build_parser().parse_args(["agent", "--id", "r0", "--trial", TRIAL, *flags])
    robot = Robot(RobotConf(robot="r0", trial=TRIAL, run=run_config(args, robot=True)))
    for _ in range(episodes):
        robot.learn()
    size = len(wire.encode_snapshot(robot.snapshot(1)))
    assert size > 2_500_000, f"a tree of {size:,} bytes is no load"
    for rid in LOAD_ROBOTS:  # one learner, saved under every id
        robot.conf = RobotConf(robot=rid, trial=TRIAL, run=robot.config)
        (folder / rid).mkdir(parents=True)
        robot.checkpoint(folder / rid / CHECKPOINT)
    return flags


def test_under_load_block_delivers_every_tree_and_drop_loses_some(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    out = tmp_path / "coordinator"
    flags = big_robots(tmp_path / "robots")
    config = tmp_path / "slow-receiver.json5"
    config.write_text(SLOW_RECEIVER)
    rounds = (
        "--round-episodes", "2", "--quorum", "1", "--expect", "8", "--deadline", "20",
        "--gather-timeout", "4", "--push-timeout", "20", "--config", str(config),
    )  # fmt: skip
    with service() as s:
        start_agents(
            s,
            s.endpoint,
            TRIAL,
            tmp_path / "robots",
            LOAD_ROBOTS,
            # Sleeping 0.3 s after each episode, 8 robots leave the 2 cores some room.
            common=[
                *flags,
                "--checkpoint-every",
                "100000",
                "--wait-timeout",
                "20",
                "--fault",
                "slow:0.3",
            ],
        )
        # The same robots, the same slow receiver: rounds 1 and 2 gather with BLOCK, then the
        # coordinator is restarted on its folder and gathers rounds 3 to 6 with DROP (four
        # rounds: with two, a clean-clone run once saw every reply arrive spread out enough
        # that DROP lost none, and the control failed).
        finish(coordinator(s, out, "--rounds", "2", *rounds))
        finish(coordinator(s, out, "--rounds", "6", "--fault", "gather-drop", *rounds))
    blocked, dropped = rounds_of(out)[:2], rounds_of(out)[2:]
    for row in blocked:
        assert row["participants"] == LOAD_ROBOTS, row["missing"]
        assert (row["status"], row["missing"], row["rejected"]) == ("merged", {}, {})
    assert [row["round"] for row in dropped] == [3, 4, 5, 6]
    lost = sum(len(LOAD_ROBOTS) - len(row["participants"]) for row in dropped)
    record_property("drop_replies_lost", f"{lost} of {len(LOAD_ROBOTS) * len(dropped)}")
    assert lost > 0, "DROP lost no reply: the setup does not congest"
    assert all(set(row["missing"].values()) == {"late"} for row in dropped if row["missing"])


# ---------------------------------------------------------------- 9. an oversized tree


def test_an_oversized_tree_is_refused_with_an_error_reply_not_silence(tmp_path: Path) -> None:
    out = tmp_path / "coordinator"
    with service() as s:
        robots = start_agents(
            s,
            s.endpoint,
            TRIAL,
            tmp_path,
            ["r0", "r1"],
            extra={"r1": ["--max-message-size", "8192"]},
            common=["--wait-timeout", "120"],
        )
        coord = coordinator(
            s, out, "--rounds", "1", "--round-episodes", "10", "--quorum", "2", "--expect", "2",
            "--deadline", "10", "--gather-timeout", "20",
        )  # fmt: skip
        finish(coord)
        closed = time.time()
        # Both were asked and wait for the round's result: told to resume, they learn on
        # (without the resume they would wait their 120 s).
        assert wait_until(
            lambda: all(
                any(t > closed and b.state == "learning" for t, b in s.beats.of(r)) for r in robots
            ),
            timeout=5,
        ), {r: s.beats.last(r) for r in robots}
    (row,) = rounds_of(out)
    assert (row["status"], row["participants"], row["missing"]) == (
        "quorum_lost",
        ["r0"],
        {"r1": "error"},
    )
    assert re.fullmatch(
        r"answered with an error: swarmtree\.tree of [\d,]+ bytes exceeds the limit of "
        r"8,192 bytes",
        row["rejected"]["r1"],
    ), row["rejected"]
    # Waiting for an answer that never came would have lasted its 20 s timeout.
    assert row["gather_s"] < 20.0, "the gather waited for an answer that never came"


# ---------------------------------------------------------------- 10. SIGTERM


def test_sigterm_checkpoints_withdraws_the_token_and_is_a_graceful_leave(tmp_path: Path) -> None:
    out = tmp_path / "coordinator"
    with service() as s:
        robots = start_agents(s, s.endpoint, TRIAL, tmp_path, ["r0", "r1", "r2"])
        coord = coordinator(
            s, out, "--rounds", "3", "--round-episodes", "20", "--quorum", "2", "--expect", "3",
            "--deadline", "10",
        )  # fmt: skip
        coord.wait_for_line(round_line(1), ROUND_S)
        robots["r1"].send(signal.SIGTERM)
        code = robots["r1"].wait(10)

        def tokens() -> set[str]:
            found = set()
            for reply in s.session.liveliness().get(keys.all_robots(TRIAL), timeout=2):
                if reply.ok is not None:
                    found.add(keys.parse_key(str(reply.ok.key_expr)).robot or "")
            return found

        assert wait_until(lambda: tokens() == {"r0", "r2"}, timeout=5), tokens()
        finish(coord)
    assert code == 0, robots["r1"].stderr()
    counters = robot_counters(tmp_path / "r1")
    rows = read_episodes(tmp_path / "r1")
    assert counters["episode"] == int(rows[-1]["episode"]) == len(rows) > 20
    assert robots["r1"].stdout_lines[-1] == f"swarmtree agent r1: left after {len(rows)} episodes"
    assert [e["robot"] for e in events_of(out, "left")] == ["r1"]
    assert not events_of(out, "lost")
    assert rounds_of(out)[1]["missing"] == {"r1": "left"}
