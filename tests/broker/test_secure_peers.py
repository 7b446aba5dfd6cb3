"""Two secure brokers joined by ``--peer`` (a lab on two hosts, here both on loopback).

Broker ``b2`` listens on its own port and joins ``b1`` with ``--peer``, both over
mutual TLS with the lab's CA and the roster's access control.  Robot ``r1`` is a
client of ``b2``; the operator ``op`` (a reader) asks ``b1`` which robots are live
and for ``r1``'s tree.  The roster names both brokers with the role ``broker``
(``broker.acl``: every message of the trial, both ways).  The control: ``b1``'s
roster without ``b2`` (its certificate still valid, so the link is made) forwards
nothing, and ``op`` sees no robot: the broker rule is what lets the trial through.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
from pathlib import Path

import pytest

from broker import pki
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    agent_args,
    agent_ready,
    cli_args,
    free_port,
    process,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TRIAL = "mesh"
PARTICIPANTS = [("r1", "robot"), ("op", "reader")]


def roster(path: Path, brokers: list[str]) -> Path:
    rows = [*PARTICIPANTS, *[(b, "broker") for b in brokers]]
    body = "\n".join(f'  {{ id = "{i}", role = "{r}" }},' for i, r in rows)
    path.write_text(f'trial = "{TRIAL}"\nparticipants = [\n{body}\n]\n')
    return path


def listed(directory: Path, endpoint: str) -> list[str]:
    """The robot ids ``swarmtree agents`` sees at ``endpoint`` as the reader ``op`` (none:
    it says the trial has no live robots, exit 2)."""
    done = subprocess.run(
        cli_args("agents", "--json", "--trial", TRIAL, "--connect", endpoint,
                 "--secure", str(directory), "--as", "op"),
        capture_output=True, text=True, timeout=READY_TIMEOUT_S,
    )  # fmt: skip
    if done.returncode == 2 and f"trial {TRIAL!r} has no live robots" in done.stderr:
        return []
    assert done.returncode == 0, done.stderr
    return [row["id"] for row in json.loads(done.stdout)]


@pytest.mark.parametrize("b1_knows_b2", [True, False], ids=["roster-with-b2", "control-without"])
def test_a_robot_behind_a_peer_broker_is_reached_only_with_the_broker_rule(
    b1_knows_b2: bool, tmp_path: Path
) -> None:
    directory = tmp_path / "pki"
    pki.init_ca(directory)
    for role, ident in [("broker", "b1"), ("broker", "b2"), ("robot", "r1"), ("reader", "op")]:
        pki.issue(directory, role=role, id=ident)
    both = roster(tmp_path / "both.toml", ["b1", "b2"])
    first = roster(tmp_path / "b1.toml", ["b1", "b2"] if b1_knows_b2 else ["b1"])
    e1, e2 = (f"tls/127.0.0.1:{free_port()}" for _ in range(2))
    secure = ("--secure", str(directory))
    with contextlib.ExitStack() as stack:
        b1 = stack.enter_context(
            process(
                cli_args("broker", "--listen", e1, *secure, "--id", "b1", "--roster", str(first))
            )
        )
        b1.wait_for_line(LISTENING, READY_TIMEOUT_S)
        b2 = stack.enter_context(
            process(
                cli_args(
                    "broker",
                    "--listen",
                    e2,
                    "--peer",
                    e1,
                    *secure,
                    "--id",
                    "b2",
                    "--roster",
                    str(both),
                )
            )
        )
        b2.wait_for_line(LISTENING, READY_TIMEOUT_S)
        robot = stack.enter_context(process(agent_args(e2, TRIAL, "r1", tmp_path / "r1", *secure)))
        robot.wait_for_line(agent_ready("r1"), 3 * READY_TIMEOUT_S)
        assert listed(directory, e2) == ["r1"]  # on its own broker, in both arms
        # Through b1: the routers mesh within a retry period or two.
        seen = wait_until(lambda: listed(directory, e1) == ["r1"], 8.0, interval=0.5)
        assert seen == b1_knows_b2, listed(directory, e1)
        if b1_knows_b2:
            got = subprocess.run(
                cli_args("tree", "get", "r1", "--trial", TRIAL, "--connect", e1, *secure,
                         "--as", "op", "--out", str(tmp_path / "r1.ckpt")),
                capture_output=True, text=True, timeout=READY_TIMEOUT_S,
            )  # fmt: skip
            assert got.returncode == 0, got.stderr
            assert (tmp_path / "r1.ckpt").stat().st_size > 0
