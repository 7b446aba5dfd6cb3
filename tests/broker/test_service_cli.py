"""The operator's commands against a running service, as an operator types them.

A broker and two robots run for the whole module (trial ``ops``, no
coordinator); ``swarmtree agents`` and ``swarmtree tree get`` are run as
processes against them.  The last test runs a whole tiny ``swarmtree trial``
and checks that it leaves no process behind.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.broker.service import (
    REPO,
    broker,
    cli_args,
    free_port,
    pid_exists,
    port_is_free,
    run_trial,
    start_agents,
)

pytestmark = pytest.mark.integration

TRIAL = "ops"
ROBOTS = ["r0", "r1"]
COMMAND_TIMEOUT_S = 60.0


def swarmtree(*args: str, timeout: float = COMMAND_TIMEOUT_S) -> subprocess.CompletedProcess[str]:
    """Run ``swarmtree ARGS`` to its end; its exit code, stdout and stderr."""
    return subprocess.run(
        cli_args(*args), cwd=REPO, capture_output=True, text=True, timeout=timeout, check=False
    )


def one_error_line(done: subprocess.CompletedProcess[str]) -> str:
    """The single line a failed command prints on stderr (no traceback, nothing on stdout)."""
    assert done.returncode != 0, done
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    return lines[0]


@pytest.fixture(scope="module")
def robots_started() -> float:
    """The unix time before the module's robots were started."""
    return time.time()


@pytest.fixture(scope="module")
def endpoint(tmp_path_factory: pytest.TempPathFactory, robots_started: float) -> Iterator[str]:
    """A broker with two learning robots of trial ``ops`` on it."""
    folder = tmp_path_factory.mktemp("robots")
    with contextlib.ExitStack() as stack:
        _, reported = stack.enter_context(broker())
        start_agents(stack, reported, TRIAL, folder, ROBOTS)
        yield reported


@pytest.mark.slow
def test_agents_lists_the_live_robots_as_json(endpoint: str, robots_started: float) -> None:
    done = swarmtree("agents", "--trial", TRIAL, "--json", "--connect", endpoint)
    alive = time.time() - robots_started
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)
    assert [row["id"] for row in rows] == ROBOTS
    for row in rows:
        assert {"id", "learner", "episode", "leaves", "round", "state", "heartbeat_age_s"} <= set(
            row
        )
        assert (row["learner"], row["state"], row["round"]) == ("utree", "learning", 0)
        assert row["episode"] > 0 and row["leaves"] >= 1
        # Seconds since a heartbeat, which no robot sent before it started: a bound that
        # holds on a loaded machine (where a heartbeat may take a second to arrive).
        assert 0 <= row["heartbeat_age_s"] <= alive, (row, alive)
    table = swarmtree("agents", "--trial", TRIAL, "--connect", endpoint)
    assert table.returncode == 0, table.stderr
    header, *lines = table.stdout.splitlines()
    assert header.split() == [
        "trial", "id", "learner", "episode", "leaves", "round", "state", "heartbeat_age_s",
    ]  # fmt: skip
    assert [line.split()[1] for line in lines] == ROBOTS


@pytest.mark.slow
def test_tree_get_prints_the_tree_and_writes_a_checkpoint_others_accept(
    endpoint: str, tmp_path: Path
) -> None:
    files = [tmp_path / f"{robot}.ckpt" for robot in ROBOTS]
    for robot, file in zip(ROBOTS, files, strict=True):
        done = swarmtree(
            "tree", "get", robot, "--trial", TRIAL, "--connect", endpoint, "--out", str(file)
        )
        assert done.returncode == 0, done.stderr
        first, *tree = done.stdout.splitlines()
        assert re.fullmatch(
            rf"robot {robot} of trial {TRIAL}: utree \(sands\), episode \d+, version \d+, "
            r"round 0, \d+ leaves",
            first,
        ), first
        assert tree, "no tree printed"
        assert done.stderr.strip() == f"checkpoint written to {file}"
        assert file.exists()
    shown = swarmtree("tree", "show", str(files[0]))
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.strip()
    combined = tmp_path / "class.ckpt"
    merged = swarmtree("class", str(files[0]), str(files[1]), "--out", str(combined))
    assert merged.returncode == 0, merged.stderr
    assert f"checkpoint written to {combined}" in merged.stdout
    assert swarmtree("tree", "show", str(combined)).returncode == 0


def test_an_unknown_robot_fails_naming_the_live_ones(endpoint: str) -> None:
    done = swarmtree("tree", "get", "nobody", "--trial", TRIAL, "--connect", endpoint)
    line = one_error_line(done)
    assert line.endswith(f"no robot 'nobody' in trial '{TRIAL}'; live robots there: r0, r1"), line
    assert done.stdout == ""


@pytest.mark.slow
def test_a_trial_without_robots_fails_naming_the_trials_with_robots(endpoint: str) -> None:
    done = swarmtree("agents", "--trial", "empty", "--connect", endpoint)
    line = one_error_line(done)
    assert line.endswith(f"trial 'empty' has no live robots; trials with robots: {TRIAL}"), line


@pytest.mark.parametrize(
    "command", [["agents"], ["tree", "get", "r0", "--trial", TRIAL]], ids=["agents", "tree-get"]
)
@pytest.mark.slow
def test_an_unreachable_broker_fails_in_one_line_naming_it(command: list[str]) -> None:
    nowhere = f"tcp/127.0.0.1:{free_port()}"
    line = one_error_line(swarmtree(*command, "--connect", nowhere))
    assert f"cannot reach the broker at {nowhere}" in line, line


@pytest.mark.slow
def test_a_tiny_trial_finishes_reports_and_leaves_no_process(tmp_path: Path) -> None:
    out = tmp_path / "trial"
    args = cli_args(
        "trial", "--robots", "2", "--rounds", "2", "--round-episodes", "30",
        "--greedy-episodes", "20", "--no-progress", "--out", str(out),
    )  # fmt: skip
    code, stdout, stderr, children = run_trial(args, 240)
    assert code == 0, (stdout, stderr)
    assert (out / "report.md").exists() and (out / "summary.json").exists()
    assert list(out.rglob("*.png")) or list(out.rglob("*.svg")), sorted(out.rglob("*"))
    # Its children: per arm a broker, two robots and a coordinator (and their threads'
    # helpers, if any); every one of them is gone.
    assert len(children) >= 8, children
    alive = {pid for pid in children if pid_exists(pid)}
    assert not alive, {pid: Path(f"/proc/{pid}/cmdline").read_bytes() for pid in alive}
    for arm in ("coop", "solo"):
        log = (out / "s0" / arm / "logs" / "broker.log").read_text()
        port = int(re.search(r"listening on tcp/127\.0\.0\.1:(\d+)", log)[1])  # type: ignore[index]
        assert port_is_free(port), f"the {arm} broker's port {port} is still bound"
    mine = [
        pid
        for pid in map(int, filter(str.isdigit, os.listdir("/proc")))
        if str(out).encode() in _cmdline(pid)
    ]
    assert not mine, mine


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def test_a_tiny_game_trial_reports_three_arms_and_leaves_no_process(tmp_path: Path) -> None:
    out = tmp_path / "game"
    args = cli_args(
        "trial", "--game", "football", "--team-size", "2,1", "--red", "static",
        "--rounds", "2", "--round-episodes", "10", "--max-cycles", "60",
        "--no-progress", "--out", str(out),
    )  # fmt: skip
    code, stdout, stderr, children = run_trial(args, 300)
    assert code == 0, (stdout, stderr)
    summary = json.loads((out / "summary.json").read_text())
    arms = summary["arms"]
    assert sorted(arms) == ["coop", "scripted", "solo"]
    assert all(arms[a]["episodes"] == 20 for a in arms), {a: arms[a]["episodes"] for a in arms}
    # the coop arm's blue coordinator merged both rounds over blue's two robots only
    rounds = arms["coop"]["rounds"]["blue"]
    assert rounds["merged"] == 2
    assert rounds["participants"] == [["blue_0-sands", "blue_1-sands"]] * 2
    # the solo arm's coordinator only ends its robots' synchronous rounds: gathers, no merge
    solo = arms["solo"]["rounds"]["blue"]
    assert (solo["rounds"], solo["merged"]) == (2, 0), solo
    assert (out / "report.md").exists() and (out / "score_per_round.png").exists()
    # per hosted arm a broker, a host, two robots and a coordinator: all gone
    assert len(children) >= 9, children
    alive = {pid for pid in children if pid_exists(pid)}
    assert not alive, {pid: Path(f"/proc/{pid}/cmdline").read_bytes() for pid in alive}
