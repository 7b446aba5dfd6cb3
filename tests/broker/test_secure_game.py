"""A hosted game over mutual TLS with the broker's access control (role ``host``).

A real ``swarmtree broker --secure`` with a roster, a game host
(``swarmtree game --secure``) and a robot playing blue_0
(``swarmtree agent --game --secure``), on a free loopback port; the control
gives the host's identity the role ``reader`` in the roster instead of
``host``, and the same game then never starts.  The last test runs a whole
tiny ``swarmtree trial --game --secure`` and checks its rounds went through the
access control and that it leaves no process behind.  Every wait is bounded;
every process started is stopped by its pid.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from broker import acl, keys, pki
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    cli_args,
    free_port,
    pid_exists,
    process,
    read_episodes,
    read_jsonl,
    run_trial,
)

pytestmark = pytest.mark.integration

TRIAL = "sg"
HOST_READY = re.compile(rf"^swarmtree game {TRIAL}: ")
EPISODES = 8


def roster(host_role: str) -> str:
    return f"""\
trial = "{TRIAL}"
participants = [
  {{ id = "b0", role = "robot" }},
  {{ id = "coordinator", role = "coordinator" }},
  {{ id = "host", role = "{host_role}" }},
]
"""


def test_the_host_role_grants_the_game_and_nobody_else_may_speak_for_it() -> None:
    parsed = acl.parse_roster(
        {
            "trial": TRIAL,
            "participants": [
                {"id": "b0", "role": "robot"},
                {"id": "host", "role": "host"},
            ],
        }
    )
    rules = {r["id"]: r for r in acl.access_control(parsed)["rules"]}
    assert rules["host/turns"]["key_exprs"] == [keys.all_plays(TRIAL)]
    assert rules["host/serve"]["messages"] == ["declare_queryable", "reply"]
    assert rules["host/token"]["key_exprs"] == [keys.game_key(TRIAL)]
    # A robot may not declare the host's queryable or token, the host not a robot's.
    denied = rules["b0/not-others"]
    assert denied["permission"] == "deny"
    assert {keys.game_key(TRIAL), keys.game_info_key(TRIAL)} <= set(denied["key_exprs"])
    assert keys.play_key(TRIAL, "b0") in rules["host/not-others"]["key_exprs"]
    # The robot receives the host's turns, asked of every robot at once.
    assert keys.all_plays(TRIAL) in rules["b0/queries-to-it"]["key_exprs"]


def test_every_role_a_roster_grants_can_be_issued(tmp_path: Path) -> None:
    from swarmtree.cli import main

    assert acl.ROLES == pki.ROLES and "host" in acl.ROLES
    directory = tmp_path / "pki"
    assert main(["pki", "init", str(directory)]) == 0
    assert main(["pki", "issue", str(directory), "--role", "host", "--id", "host"]) == 0
    assert pki.load_identity(directory, role="host", id="host").id == "host"


@pytest.mark.parametrize("host_role", ["host", "reader"])
def test_a_secure_game_is_played_only_by_a_host_the_roster_names_as_host(
    tmp_path: Path, host_role: str
) -> None:
    directory = tmp_path / "pki"
    pki.init_ca(directory)
    for role, ident in (("broker", "b1"), ("robot", "b0"), ("host", "host")):
        pki.issue(directory, role=role, id=ident)
    path = tmp_path / "roster.toml"
    path.write_text(roster(host_role))
    secure = ("--secure", str(directory))
    listen = f"tls/127.0.0.1:{free_port()}"
    broker = cli_args("broker", "--listen", listen, *secure, "--id", "b1", "--roster", str(path))
    with process(broker, LISTENING):
        endpoint = listen
        host_args = cli_args(
            "game", "--trial", TRIAL, "--connect", endpoint, *secure, "--team-size", "1,1",
            "--scripted", "red_0=static", "--episodes", str(EPISODES), "--max-cycles", "60",
            "--start-timeout", "30" if host_role == "host" else "8",
            # the robot must miss no move: room for a loaded machine (a live robot
            # answers in milliseconds; the host waits for no one who has answered)
            "--step-timeout", "10", "--out", str(tmp_path / "game"),
        )  # fmt: skip
        with process(host_args, HOST_READY, timeout=3 * READY_TIMEOUT_S) as host:
            robot_args = cli_args(
                "agent", "--id", "b0", "--trial", TRIAL, "--connect", endpoint, *secure,
                "--game", "--player", "blue_0", "--state-dir", str(tmp_path / "b0"),
                "--learner", "sarsa", "--episodes", str(10 * EPISODES),
                "--game-timeout", "30" if host_role == "host" else "8",
            )  # fmt: skip
            with process(robot_args) as robot:
                code = host.wait(120)
                if host_role == "host":
                    assert code == 0, host.stderr()
                    summary = json.loads((tmp_path / "game" / "game.json").read_text())
                    assert summary["joined"] == {"blue_0": "b0"}
                    assert summary["missed"] == {"blue_0": 0}
                    assert summary["episodes"] == EPISODES
                    robot.stop()
                    assert len(read_episodes(tmp_path / "b0")) == EPISODES
                else:
                    # Control: the same identity as a reader may not ask the players.
                    assert code == 1, host.stderr()
                    assert "only 0 of 1 players joined" in host.stderr()
                    assert robot.wait(60) != 0
                    assert "no game host answered" in robot.stderr()


@pytest.mark.slow
def test_a_tiny_secure_game_trial_finishes_and_leaves_no_process(tmp_path: Path) -> None:
    out, directory = tmp_path / "game", tmp_path / "pki"
    args = cli_args(
        "trial", "--game", "football", "--team-size", "2,1", "--red", "static",
        "--rounds", "2", "--round-episodes", "10", "--max-cycles", "60", "--arms", "coop",
        "--no-progress", "--out", str(out), "--secure", str(directory),
    )  # fmt: skip
    code, stdout, stderr, children = run_trial(args, 240)
    assert code == 0, (stdout, stderr)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["arms"]["coop"]["episodes"] == 20
    rounds = read_jsonl(out / "coop" / "coordinator-blue" / "rounds.jsonl")
    assert [line["status"] for line in rounds] == ["merged", "merged"], rounds
    assert all(sorted(line["participants"]) == ["blue_0-sands", "blue_1-sands"] for line in rounds)
    log = (out / "coop" / "logs" / "broker.log").read_text()
    assert re.search(r"listening on tls/127\.0\.0\.1:\d+", log), log
    listed = acl.read_roster(out / "coop" / "roster.toml")
    assert listed.ids("host") == ["host"] and listed.ids("coordinator") == ["coordinator"]
    for role, ident in [("broker", "broker"), ("host", "host"), ("coordinator", "coordinator")]:
        pki.load_identity(directory, role=role, id=ident)
    alive = {pid for pid in children if pid_exists(pid)}
    assert not alive, {pid: Path(f"/proc/{pid}/cmdline").read_bytes() for pid in alive}
