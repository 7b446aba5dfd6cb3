"""The service across hosts, on one machine: network namespaces as hosts, one broker each.

Each host (``tests.broker.netns.Hosts``: namespaces on one bridge, 10.77.0.0/24)
runs its own ``swarmtree broker`` listening on its address, joined to the first
host's broker by ``--peer`` (a star); its robots connect to it, and the coordinator to the
first host's.  Everything runs inside the namespaces (``ip netns exec``), is
stopped by its pid, and the namespaces are deleted however a test ends.  Skipped,
saying why, where namespaces cannot be made (not root, no iproute2).
"""

from __future__ import annotations

import contextlib
import json
import re
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.broker import netns
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    Process,
    agent_args,
    agent_ready,
    cli_args,
    coordinator_args,
    events_of,
    process,
    read_episodes,
    read_jsonl,
    robot_counters,
    wait_until,
)

REASON = netns.unavailable()
pytestmark = [
    pytest.mark.integration,
    pytest.mark.slow,
    pytest.mark.skipif(REASON is not None, reason=f"multi-host tests: {REASON}"),
]

TRIAL = "t1"
PORT = 7447
"""Every host's broker port (each namespace has its own ports)."""
ROUND_S = 60.0
"""Longest a round may take on a loaded machine before a test gives up."""
LEASE_S = 2.0
"""The brokers' link lease (``broker.config.DEFAULT_LEASE_MS``)."""


def endpoint(hosts: netns.Hosts, i: int) -> str:
    """Host ``i``'s broker endpoint."""
    return f"tcp/{hosts.addresses[i]}:{PORT}"


def start_brokers(
    stack: contextlib.ExitStack, hosts: netns.Hosts, mesh: bool = True
) -> list[Process]:
    """One broker per host on its own address, each other host's given host 0's as
    ``--peer`` (``mesh``: a star around the coordinator's host) or not; all started at
    once, then each waited for.

    A star, not a full mesh: with every broker peering with every other, cutting host 2
    left host 1's robots unheard by the coordinator on host 0 for the whole cut in 3 of
    about 12 runs (their heartbeats never arrived; the rounds lost their quorum), as if
    host 1 still routed to host 0 through the cut host.  In a star there is one path
    between two hosts (deploy/README.md).  Measured again on 2026-12-22 (zenoh 1.10.2,
    idle, this test with every broker given every other as ``--peer``): 10 of 12 runs
    passed; in one, host 1's robots were ``stalled`` for the whole cut (their tokens
    stayed, their heartbeats stopped: rounds 3 to 5 lost their quorum); in the other,
    host 2's robots had not joined again 180 s after its cable came back.  The star
    passed in every run of the suite that day.
    """
    started = []
    for i in range(len(hosts.names)):
        others = [endpoint(hosts, 0)] if i > 0 else []
        peers = [flag for other in others for flag in ("--peer", other)]
        args = cli_args("broker", "--listen", endpoint(hosts, i), "--insecure", *(peers * mesh))
        started.append(stack.enter_context(process(hosts.args(i, args))))
    for proc in started:
        proc.wait_for_line(LISTENING, READY_TIMEOUT_S)
    return started


def start_robot(
    stack: contextlib.ExitStack, hosts: netns.Hosts, i: int, robot: str, folder: Path, seed: int
) -> Process:
    """Robot ``robot`` on host ``i``, a client of that host's broker (not yet waited for)."""
    args = agent_args(
        endpoint(hosts, i), TRIAL, robot, folder / robot, "--seed", str(seed),
        "--fault", "slow:0.1", "--wait-timeout", "5",
    )  # fmt: skip
    return stack.enter_context(process(hosts.args(i, args)))


@contextlib.contextmanager
def lab(n: int) -> Iterator[tuple[contextlib.ExitStack, netns.Hosts]]:
    """``n`` hosts and a stack that stops (by pid) what is started on them, before the
    namespaces are deleted."""
    with netns.Hosts(n) as hosts, contextlib.ExitStack() as stack:
        yield stack, hosts


# ---------------------------------------------------------------- the mesh and its control


@pytest.mark.parametrize("mesh", [True, False], ids=["peers", "control-no-peers"])
def test_a_robot_on_another_host_is_seen_through_the_mesh_only(mesh: bool, tmp_path: Path) -> None:
    # The control shows the setup does not route by itself: without --peer, the
    # brokers of two hosts are two separate services.
    with lab(2) as (stack, hosts):
        start_brokers(stack, hosts, mesh=mesh)
        robot = start_robot(stack, hosts, 1, "r1", tmp_path, 0)
        robot.wait_for_line(agent_ready("r1"), 3 * READY_TIMEOUT_S)

        def seen() -> list[str]:
            listed = subprocess.run(
                hosts.args(0, cli_args("agents", "--json", "--connect", endpoint(hosts, 0))),
                capture_output=True, text=True, timeout=READY_TIMEOUT_S, check=True,
            )  # fmt: skip
            return [row["id"] for row in json.loads(listed.stdout)]

        # The routers may take a retry period (250 ms) to mesh after starting.
        assert wait_until(lambda: seen() == ["r1"], 6.0, interval=0.5) == mesh


# ---------------------------------------------------------------- three hosts, one cut


PLACES = {"r0": 0, "r1": 0, "r2": 1, "r3": 1, "r4": 2, "r5": 2}
"""Which host each robot runs on; the coordinator runs on host 0, host 2 is cut."""
CUT = ("r4", "r5")
ROUNDS = 12
GATHER_S = 5
"""The coordinator's gather timeout: a gather that asks the cut robots waits it out."""


def test_three_hosts_run_a_trial_lose_a_cut_host_and_take_it_back(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    out = tmp_path / "coordinator"
    # Each robot takes at least 2 s a round (20 episodes of 0.1 s): rounds 3 to 12
    # leave the cut and the rejoin 20 s or more, even on a loaded machine.
    with lab(3) as (stack, hosts):
        start_brokers(stack, hosts)
        robots = {
            r: start_robot(stack, hosts, i, r, tmp_path, seed)
            for seed, (r, i) in enumerate(PLACES.items())
        }
        for r, proc in robots.items():
            proc.wait_for_line(agent_ready(r), 3 * READY_TIMEOUT_S)
        flags = coordinator_args(
            endpoint(hosts, 0), TRIAL, out, "--rounds", str(ROUNDS), "--round-episodes", "20",
            "--quorum", "3", "--expect", "6", "--deadline", "20", "--gather-timeout", str(GATHER_S),
        )  # fmt: skip
        coord = stack.enter_context(process(hosts.args(0, flags)))
        coord.wait_for_line(round_line(2), 2 * ROUND_S)

        # Pull host 2's cable: its robots are lost once the brokers' link lease expires
        # (seen by the coordinator between two rounds, or after a gather that asked them).
        cut_at = time.time()
        hosts.cut(2)
        assert wait_until(lambda: all(events_of(out, "lost", r) for r in CUT), ROUND_S), read_jsonl(
            out / "events.jsonl"
        )
        # Meanwhile r5's host restarts it: on its own broker, from its state folder.
        robots["r5"].send(signal.SIGKILL)
        assert robots["r5"].wait(5) == -signal.SIGKILL
        saved = robot_counters(tmp_path / "r5")["episode"]
        again = start_robot(stack, hosts, 2, "r5", tmp_path, list(PLACES).index("r5"))
        resumed = again.wait_for_line(
            re.compile(r"^swarmtree agent r5 of trial \S+: .*, resumed at episode (\d+)$"), ROUND_S
        )
        # Rounds go on with the quorum of the other four: wait for two without the cut.
        lost_at = max(events_of(out, "lost", r)[0]["t"] for r in CUT)
        assert wait_until(lambda: len(closed_after(out, lost_at)) >= 2, 2 * ROUND_S), rounds_of(out)

        restored_at = time.time()
        hosts.restore(2)
        assert wait_until(lambda: any(set(CUT) <= set(row["participants"])
                                      for row in closed_after(out, restored_at)), 3 * ROUND_S), (
            rounds_of(out), read_jsonl(out / "events.jsonl")
        )  # fmt: skip
        finish(coord)
        rounds = rounds_of(out)

    assert [row["round"] for row in rounds] == list(range(1, ROUNDS + 1))
    everyone = sorted(PLACES)
    assert [(row["status"], row["participants"]) for row in rounds[:2]] == [
        ("merged", everyone)
    ] * 2
    # Seen lost after the cut, within a gather and a few leases (the link from the
    # coordinator's broker to host 2 expires after a lease; a gather under way asks on).
    for r in CUT:
        (lost,) = events_of(out, "lost", r)
        record_property(f"{r}_lost_after_cut_s", round(lost["t"] - cut_at, 3))
        assert 0 < lost["t"] - cut_at < GATHER_S + 3 * LEASE_S
    during = [row for row in rounds if lost_at < row["started"] and row["finished"] < restored_at]
    assert len(during) >= 2
    for row in during:
        assert (row["status"], row["participants"], row["missing"]) == (
            "merged",
            ["r0", "r1", "r2", "r3"],
            {r: "lost" for r in CUT},
        )
    # Back on the network they join again and take part; r5 had gone on from its checkpoint.
    for r in CUT:
        joined = [e for e in events_of(out, "joined", r) if e["t"] > restored_at]
        assert joined, f"{r} never joined again after the cable came back"
        record_property(f"{r}_joined_after_restore_s", round(joined[0]["t"] - restored_at, 3))
    after = [row for row in rounds if row["finished"] > restored_at]
    back = [row for row in after if set(CUT) <= set(row["participants"])]
    assert back and back[-1]["status"] == "merged" and back[-1]["participants"] == everyone
    assert int(resumed[1]) == saved > 0
    numbers = [int(row["episode"]) for row in read_episodes(tmp_path / "r5")]
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) > saved
    # r4 was never restarted: the same process learned on through the cut.
    assert robots["r4"].popen.returncode is not None  # stopped by the stack, not before
    assert not [line for line in robots["r4"].stdout_lines if "resumed at" in line]


def round_line(r: int) -> re.Pattern[str]:
    """The coordinator's line for round ``r``."""
    return re.compile(rf"^round {r}/\d+: ")


def rounds_of(out: Path) -> list[dict[str, Any]]:
    """The coordinator's ``rounds.jsonl``."""
    return read_jsonl(out / "rounds.jsonl")


def closed_after(out: Path, t: float) -> list[dict[str, Any]]:
    """The rounds that started after unix time ``t``."""
    return [row for row in rounds_of(out) if row["started"] > t]


def finish(coordinator: Process, timeout: float = 4 * ROUND_S) -> None:
    """Wait for the coordinator to finish its rounds; it must exit 0 without a traceback."""
    code = coordinator.wait(timeout)
    assert code == 0, (code, coordinator.stdout_lines, coordinator.stderr())
    assert "Traceback" not in coordinator.stderr()
