"""The service's processes with ``--secure``: a secure broker, a robot, an operator, a trial.

A real ``swarmtree broker --secure DIR --id b1 --roster FILE`` runs for the
module on ``tls/127.0.0.1:<free port>``, with one learning robot ``r1``
started as an operator would (``swarmtree agent --secure DIR``).  Every
certificate is made in the test's temporary directory (``broker.pki``); the
roster names the robots ``r1`` and ``r2``, the coordinator and the reader
``op``.  ``swarmtree agents`` and ``tree get`` run as processes, with and
without ``--secure``.  The last test runs a whole tiny ``swarmtree trial
--secure``, which makes its own CA and identities, and checks that it leaves
no process behind.  Every wait is bounded; every process started is stopped
by its pid.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from broker import acl, pki
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    agent_args,
    agent_ready,
    cli_args,
    free_port,
    pid_exists,
    process,
    read_jsonl,
    run_trial,
)
from tests.broker.test_service_cli import one_error_line, swarmtree

pytestmark = pytest.mark.integration

TRIAL = "sec"

ROSTER = f"""\
trial = "{TRIAL}"
participants = [
  {{ id = "r1", role = "robot" }},
  {{ id = "r2", role = "robot" }},
  {{ id = "coordinator", role = "coordinator" }},
  {{ id = "op", role = "reader" }},
]
"""

HEARD_ATTEMPTS = 10
"""``swarmtree agents`` runs at most this often until it hears a heartbeat (each
listens 1.2 s; the robot beats every 0.5 s, but a loaded machine may delay one)."""


@dataclass(frozen=True)
class Lab:
    """The PKI directory, the roster and the running secure broker's endpoint."""

    directory: Path
    roster: Path
    endpoint: str


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    """A secure broker with the learning robot ``r1`` of trial ``sec`` on it."""
    root = tmp_path_factory.mktemp("secure")
    directory = root / "pki"
    pki.init_ca(directory)
    for role, ident in (
        ("broker", "b1"),
        ("robot", "r1"),
        ("coordinator", "coordinator"),
        ("reader", "op"),
    ):
        pki.issue(directory, role=role, id=ident)
    roster = root / "roster.toml"
    roster.write_text(ROSTER)
    listen = f"tls/127.0.0.1:{free_port()}"
    args = cli_args(
        "broker", "--listen", listen, "--secure", str(directory), "--id", "b1",
        "--roster", str(roster),
    )  # fmt: skip
    with contextlib.ExitStack() as stack:
        broker = stack.enter_context(process(args))
        endpoint = broker.wait_for_line(LISTENING, READY_TIMEOUT_S)["endpoints"].split()[0]
        assert endpoint.startswith("tls/127.0.0.1:"), endpoint
        robot = agent_args(endpoint, TRIAL, "r1", root / "r1", "--secure", str(directory))
        stack.enter_context(process(robot, ready=agent_ready("r1"), timeout=3 * READY_TIMEOUT_S))
        yield Lab(directory, roster, endpoint)


def _reader(lab: Lab) -> list[str]:
    return ["--trial", TRIAL, "--connect", lab.endpoint, "--secure", str(lab.directory)]


def test_a_secure_reader_lists_the_secure_robot_with_its_heartbeat(lab: Lab) -> None:
    rows: list[dict[str, object]] = []
    for _ in range(HEARD_ATTEMPTS):
        done = swarmtree("agents", *_reader(lab), "--as", "op", "--json")
        assert done.returncode == 0, done.stderr
        rows = json.loads(done.stdout)
        assert [row["id"] for row in rows] == ["r1"], rows
        if rows[0]["learner"] is not None:  # its heartbeat came through the broker
            break
    assert (rows[0]["learner"], rows[0]["state"]) == ("utree", "learning"), rows


def test_a_secure_reader_fetches_the_secure_robots_tree(lab: Lab, tmp_path: Path) -> None:
    file = tmp_path / "r1.ckpt"
    done = swarmtree("tree", "get", "r1", *_reader(lab), "--as", "op", "--out", str(file))
    assert done.returncode == 0, done.stderr
    first = done.stdout.splitlines()[0]
    assert re.fullmatch(
        rf"robot r1 of trial {TRIAL}: utree \(sands\), episode \d+, version \d+, round 0, "
        r"\d+ leaves",
        first,
    ), first
    assert file.exists()


@pytest.mark.parametrize("command", [["agents"], ["tree", "get", "r1"]], ids=["agents", "tree-get"])
def test_a_reader_without_secure_is_refused_in_one_line_naming_the_fix(
    lab: Lab, command: list[str]
) -> None:
    line = one_error_line(swarmtree(*command, "--trial", TRIAL, "--connect", lab.endpoint))
    assert f"{lab.endpoint} is a secure broker's TLS endpoint: give --secure DIR" in line, line


def test_a_plain_client_at_the_secure_brokers_port_gets_no_session(lab: Lab) -> None:
    """Dialling the TLS port in the clear: the broker speaks TLS only, no session opens."""
    clear = "tcp/" + lab.endpoint.removeprefix("tls/")
    line = one_error_line(swarmtree("agents", "--trial", TRIAL, "--connect", clear))
    assert f"cannot reach the broker at {clear}" in line, line


def test_a_secure_client_is_refused_a_tcp_endpoint(lab: Lab) -> None:
    clear = "tcp/" + lab.endpoint.removeprefix("tls/")
    args = ["agents", "--trial", TRIAL, "--connect", clear, "--secure", str(lab.directory)]
    line = one_error_line(swarmtree(*args, "--as", "op"))
    assert f"--secure connects over TLS only, and {clear} is not a tls/ endpoint" in line, line


def test_a_secure_reader_without_a_trial_is_refused(lab: Lab) -> None:
    args = ["agents", "--connect", lab.endpoint, "--secure", str(lab.directory), "--as", "op"]
    line = one_error_line(swarmtree(*args))
    assert "with --secure give --trial" in line, line


def _foreign(tmp_path: Path, ident: str) -> Path:
    """A PKI directory of another CA holding the robot ``ident`` (a legitimate CN)."""
    other = tmp_path / "other-ca"
    pki.init_ca(other, name="another lab's CA")
    pki.issue(other, role="robot", id=ident)
    return other


def _agent_error(lab: Lab, directory: Path, robot: str) -> str:
    """The one line ``swarmtree agent --secure directory`` fails with."""
    args = ["agent", "--id", robot, "--trial", TRIAL, "--connect", lab.endpoint]
    done = swarmtree(*args, "--secure", str(directory), "--learner", "utree")
    assert done.returncode == 1, done
    return one_error_line(done)


def test_a_robot_of_another_ca_is_refused_by_the_broker_naming_why(
    lab: Lab, tmp_path: Path
) -> None:
    """Its whole directory is another lab's (it trusts that CA): the handshake fails."""
    other = _foreign(tmp_path, "r2")
    line = _agent_error(lab, other, "r2")
    assert line.startswith(f"swarmtree agent r2: error: cannot reach the broker at {lab.endpoint}")
    assert "did its CA issue your certificate" in line, line
    assert str(other / "robot-r2.pem") in line, line


def test_a_certificate_of_another_ca_beside_our_ca_is_refused_before_connecting(
    lab: Lab, tmp_path: Path
) -> None:
    other = _foreign(tmp_path, "r2")
    mixed = tmp_path / "mixed"
    mixed.mkdir(mode=0o700)
    shutil.copy(lab.directory / "ca.pem", mixed / "ca.pem")
    for suffix in ("key", "pem"):
        shutil.copy(other / f"robot-r2.{suffix}", mixed / f"robot-r2.{suffix}")
    line = _agent_error(lab, mixed, "r2")
    assert f"(id 'r2') was not issued by the CA {mixed / 'ca.pem'}" in line, line


def test_an_expired_robot_certificate_is_refused_naming_its_date(lab: Lab, tmp_path: Path) -> None:
    directory = tmp_path / "pki"
    shutil.copytree(lab.directory, directory)
    then = dt.datetime.now(dt.UTC) - dt.timedelta(days=30)
    pki.issue(directory, role="robot", id="r2", days=1, not_before=then)
    line = _agent_error(lab, directory, "r2")
    assert re.search(r"robot-r2\.pem expired on \d{4}-\d\d-\d\d .* issue a new one$", line), line


def test_a_robot_without_its_identity_is_refused_naming_the_file(lab: Lab) -> None:
    line = _agent_error(lab, lab.directory, "r2")
    assert f"cannot read the certificate {lab.directory / 'robot-r2.pem'}" in line, line


@pytest.mark.slow
def test_a_tiny_secure_trial_finishes_and_leaves_no_process(tmp_path: Path) -> None:
    out, directory = tmp_path / "trial", tmp_path / "pki"
    args = cli_args(
        "trial", "--robots", "2", "--rounds", "2", "--round-episodes", "30",
        "--greedy-episodes", "20", "--no-control", "--no-progress", "--out", str(out),
        "--secure", str(directory),
    )  # fmt: skip
    code, stdout, stderr, children = run_trial(args, 240)
    assert code == 0, (stdout, stderr)
    assert (out / "report.md").exists()
    # Every round gathered both trees and pushed the result, through the access control.
    rounds = read_jsonl(out / "s0" / "coop" / "rounds.jsonl")
    assert [line["round"] for line in rounds] == [1, 2], rounds
    assert [line["status"] for line in rounds] == ["merged", "merged"], rounds
    assert all(len(line["participants"]) == 2 and not line["missing"] for line in rounds), rounds
    log = (out / "s0" / "coop" / "logs" / "broker.log").read_text()
    assert re.search(r"listening on tls/127\.0\.0\.1:\d+", log), log
    robots = acl.read_roster(out / "s0" / "coop" / "roster.toml").ids("robot")
    for role, ident in [("broker", "broker"), ("coordinator", "coordinator")] + [
        ("robot", robot) for robot in robots
    ]:
        pki.load_identity(directory, role=role, id=ident)
    assert len(robots) == 2, robots
    assert len(children) >= 4, children
    alive = {pid for pid in children if pid_exists(pid)}
    assert not alive, {pid: Path(f"/proc/{pid}/cmdline").read_bytes() for pid in alive}
