"""The game host with real robot processes: one hosted football game, loopback only.

Every test starts ``swarmtree broker``, ``swarmtree game`` and robots playing
players (``swarmtree agent --game --player ...``) as separate processes on a
free port, and reads what they leave on disk: the host's ``episodes.csv`` and
``game.json``, the robots' checkpoints and ``episodes.csv``, the coordinator's
``rounds.jsonl``.  Every wait is bounded; every process is stopped by its pid.
"""

from __future__ import annotations

import contextlib
import csv
import json
import re
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.broker.service import (
    Process,
    agent_ready,
    broker,
    cli_args,
    coordinator_args,
    process,
    read_episodes,
    read_jsonl,
    robot_counters,
    wait_until,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TRIAL = "g1"
HOST_READY = re.compile(r"^swarmtree game g1: ")
GAME_S = 240.0
"""Longest a test game may take on a loaded machine."""
ROBOT = ("--learner", "sarsa", "--checkpoint-every", "5", "--epsilon", "0.2")
LIVE_STEP = ("--step-timeout", "10")
"""For games whose live robots must miss no move: a loaded machine may hold a robot's
answer past the default 0.5 s.  It costs nothing: the host waits only for the robots that
have not answered, and a killed robot's query ends at once."""


def host_args(endpoint: str, out: Path, *extra: str) -> list[str]:
    return cli_args("game", "--trial", TRIAL, "--connect", endpoint, "--out", str(out), *extra)


def player_args(endpoint: str, robot: str, player: str, state: Path, *extra: str) -> list[str]:
    return cli_args(
        "agent",
        "--id",
        robot,
        "--trial",
        TRIAL,
        "--connect",
        endpoint,
        "--game",
        "--player",
        player,
        "--state-dir",
        str(state),
        *ROBOT,
        *extra,
    )


def host_rows(out: Path) -> list[dict[str, str]]:
    path = out / "episodes.csv"
    if not path.exists():
        return []
    with path.open() as stream:
        return [r for r in csv.DictReader(stream) if r.get("time")]


def game_json(out: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((out / "game.json").read_text())
    return data


@contextlib.contextmanager
def game(
    tmp_path: Path, host_flags: tuple[str, ...], players: dict[str, str], seed0: int = 0
) -> Iterator[tuple[str, Process, dict[str, Process]]]:
    """A broker, a host, and one robot per ``players`` entry (robot id -> player)."""
    with contextlib.ExitStack() as stack:
        _, endpoint = stack.enter_context(broker())
        host = stack.enter_context(
            process(host_args(endpoint, tmp_path / "game", *host_flags), HOST_READY)
        )
        robots = {}
        for i, (robot, player) in enumerate(players.items()):
            robots[robot] = stack.enter_context(
                process(
                    player_args(
                        endpoint, robot, player, tmp_path / robot, "--seed", str(seed0 + i)
                    ),
                    agent_ready(robot),
                    timeout=60,
                )
            )
        yield endpoint, host, robots


def test_a_hosted_2v2_game_is_played_by_its_robot_processes(tmp_path: Path) -> None:
    players = {"rb0": "blue_0", "rb1": "blue_1"}
    flags = ("--team-size", "2,2", "--scripted", "red_0=static,red_1=static")
    flags += ("--episodes", "30", "--max-cycles", "200", "--seed", "5", *LIVE_STEP)
    with game(tmp_path, flags, players) as (_, host, robots):
        assert host.wait(GAME_S) == 0, host.stderr()
        out = tmp_path / "game"
        rows = host_rows(out)
        assert len(rows) == 30
        summary = game_json(out)
        assert summary["joined"] == {"blue_0": "rb0", "blue_1": "rb1"}
        assert summary["missed"] == {"blue_0": 0, "blue_1": 0}, "live robots missed moves"
        steps = sum(int(r["steps"]) for r in rows)
        assert summary["steps"] == steps
        for robot in robots.values():
            robot.send(signal.SIGTERM)
            assert robot.wait(30) == 0, robot.stderr()
        for robot in players:
            episodes = read_episodes(tmp_path / robot)
            # every host episode is one robot episode; each robot acted on every step
            assert len(episodes) == 30
            assert sum(int(e["actions"]) for e in episodes) == steps
            assert robot_counters(tmp_path / robot)["episode"] == 30


def test_a_killed_player_is_replaced_by_the_default_and_rejoins_from_its_checkpoint(
    tmp_path: Path,
) -> None:
    players = {"rb0": "blue_0", "rb1": "blue_1"}
    flags = ("--team-size", "2,1", "--scripted", "red_0=static")
    flags += ("--episodes", "60", "--max-cycles", "150", *LIVE_STEP)
    out = tmp_path / "game"
    with game(tmp_path, flags, players) as (endpoint, host, robots):
        # blue_1 checkpoints every 5 episodes: kill it once it has one, mid-game
        assert wait_until(lambda: (tmp_path / "rb1" / "robot.ckpt").exists(), GAME_S, 0.05)
        at_kill = len(host_rows(out))
        robots["rb1"].send(signal.SIGKILL)
        robots["rb1"].wait(10)
        saved = robot_counters(tmp_path / "rb1")["episode"]
        # the game goes on without it: episodes are played, blue_1's moves are defaults
        assert wait_until(lambda: len(host_rows(out)) >= at_kill + 5, 60, 0.2), "the game hung"
        gap_rows = host_rows(out)[at_kill:]
        assert any(int(r["missed"]) > 0 for r in gap_rows)
        with process(
            player_args(endpoint, "rb1", "blue_1", tmp_path / "rb1", "--seed", "1"),
            re.compile(r"^swarmtree agent rb1 of trial g1: .*resumed at episode (\d+)"),
            timeout=60,
        ) as again:
            rejoined = len(host_rows(out))
            assert host.wait(GAME_S) == 0, host.stderr()
            again.send(signal.SIGTERM)
            assert again.wait(30) == 0, again.stderr()
        rows = host_rows(out)
        assert len(rows) == 60
        # after it rejoined, blue_1 plays again: whole episodes without a missed move
        later = rows[rejoined + 2 :]
        assert later and all(int(r["missed"]) == 0 for r in later), [r["missed"] for r in later]
        assert robot_counters(tmp_path / "rb1")["episode"] > saved  # continued, not restarted
        log = read_episodes(tmp_path / "rb1")
        assert [int(e["episode"]) for e in log] == list(range(1, len(log) + 1))
        summary = game_json(out)
        assert summary["missed"]["blue_1"] > 0
        assert summary["missed"]["blue_0"] == 0


def test_a_team_coordinator_merges_only_its_team_and_the_game_holds_for_rounds(
    tmp_path: Path,
) -> None:
    players = {"b0": "blue_0", "b1": "blue_1", "r0": "red_0", "r1": "red_1"}
    flags = ("--team-size", "2,2", "--episodes", "40", "--max-cycles", "150")
    with contextlib.ExitStack() as stack:
        _, endpoint = stack.enter_context(broker())
        # The coordinator first: a round's episodes count from when it begins, so a
        # coordinator that started late (a loaded machine) would leave round 2 after
        # the game's last episode.
        out = tmp_path / "coord"
        coordinator = stack.enter_context(
            process(
                coordinator_args(
                    endpoint,
                    TRIAL,
                    out,
                    "--team",
                    "blue",
                    "--rounds",
                    "2",
                    "--round-episodes",
                    "15",
                    "--expect",
                    "2",
                    "--quorum",
                    "2",
                )
            )
        )
        host = stack.enter_context(
            process(host_args(endpoint, tmp_path / "game", *flags), HOST_READY)
        )
        for i, (robot, player) in enumerate(players.items()):
            stack.enter_context(
                process(
                    cli_args(
                        "agent",
                        "--id",
                        robot,
                        "--trial",
                        TRIAL,
                        "--connect",
                        endpoint,
                        "--game",
                        "--player",
                        player,
                        "--state-dir",
                        str(tmp_path / robot),
                        "--seed",
                        str(i),
                        "--learner",
                        "utree",
                        "--checkpoint-every",
                        "5",
                    ),
                    agent_ready(robot),
                    timeout=60,
                )
            )
        assert coordinator.wait(GAME_S) == 0, (coordinator.stdout_lines, coordinator.stderr())
        assert host.wait(GAME_S) == 0, host.stderr()
    rounds = read_jsonl(out / "rounds.jsonl")
    assert [r["status"] for r in rounds] == ["merged", "merged"]
    assert all(r["participants"] == ["b0", "b1"] for r in rounds)
    for robot in ("b0", "b1"):
        assert robot_counters(tmp_path / robot)["adopted"] == 2
    for robot in ("r0", "r1"):
        assert robot_counters(tmp_path / robot)["adopted"] == 0
    summary = game_json(tmp_path / "game")
    assert summary["holds"] >= 2, "the game did not hold for the rounds"
    assert summary["held_s"] > 0


def test_a_robot_for_a_scripted_or_unknown_player_is_refused_in_one_line(tmp_path: Path) -> None:
    flags = ("--team-size", "1,1", "--scripted", "red_0=static", "--episodes", "5")
    with contextlib.ExitStack() as stack:
        _, endpoint = stack.enter_context(broker())
        stack.enter_context(process(host_args(endpoint, tmp_path / "game", *flags), HOST_READY))
        for player in ("red_0", "green_3"):
            proc = stack.enter_context(
                process(player_args(endpoint, "rx", player, tmp_path / "rx"))
            )
            assert proc.wait(60) == 2
            lines = proc.stderr().strip().splitlines()
            assert lines == [
                f"swarmtree agent rx: error: player {player!r} is not a learning player of the "
                "game of trial 'g1'; valid: blue_0"
            ]


def test_a_robot_without_a_host_gives_up_after_its_game_timeout(tmp_path: Path) -> None:
    with (
        broker() as (_, endpoint),
        process(
            player_args(endpoint, "rx", "blue_0", tmp_path / "rx", "--game-timeout", "2")
        ) as proc,
    ):
        assert proc.wait(60) == 2
        assert "no game host answered for trial 'g1' within 2 s" in proc.stderr()
        assert "Traceback" not in proc.stderr()
