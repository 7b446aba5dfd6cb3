"""The hosted mixed society: InsBot robot processes beside the same trial in one process.

The agreement test hosts one short trial as an operator would (``lab.society_hosted``:
``swarmtree broker``, ``swarmtree game --env society`` and one ``swarmtree agent
--controller insbot`` per InsBot, on a free loopback port) and compares it with the
in-process reference of the same seeds; a control shows the comparison can fail.
The other tests start the processes themselves (``tests.broker.service``).  Every wait
is bounded; every process is stopped by its pid.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import signal
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from broker import game, player, wire
from env import society_v0
from lab.society_hosted import SocietyTrial, agree, play_hosted, play_in_process
from tests.broker.service import broker, cli_args, pid_exists, process

TRIAL = "soc1"
HOST_READY = re.compile(r"^swarmtree game soc1: society ")


def test_the_ids_and_the_description_are_the_envs() -> None:
    assert game.SOCIETY_ID == society_v0.ENV_ID
    assert player.CONTROLLERS["insbot"][0] == society_v0.ENV_ID
    conf = game.GameConf(trial="t1", env="society", robots=3, episodes=1)
    env = conf.make_env()
    info = game.society_info(conf, env)
    assert wire.decode_game(wire.encode_game(info)) == info
    width = env.observation_space("robot_0").shape[0]
    assert all(len(f) == width == 14 + 3 for f in info.features.values())
    assert info.settings["action_low"] == [-40.0, -40.0]


def test_the_society_host_takes_only_wheel_speeds_within_the_action_space() -> None:
    conf = game.GameConf(trial="t1", env="society", robots=2, episodes=1)
    host = game.SocietyHost(conf, None, io.StringIO())  # type: ignore[arg-type]

    def move(**changes: Any) -> wire.Move:
        fields: dict[str, Any] = {
            "robot": "r0",
            "player": "robot_0",
            "episode": 1,
            "step": 0,
            "action": -1,
            "hold": False,
        }
        return wire.Move(**(fields | changes))

    assert host.action_of(move(vector=(17.6, -40.0))).tolist() == [17.6, -40.0]
    assert host.action_of(move()) is None  # an acknowledgement
    assert host.tally.refused == 0
    assert host.action_of(move(vector=(1.0, 2.0, 3.0))) is None
    assert host.action_of(move(vector=(40.5, 0.0))) is None
    assert host.action_of(move(action=3)) is None  # football's kind of move
    assert host.tally.refused == 2


@pytest.mark.integration
@pytest.mark.slow
def test_a_hosted_trial_follows_its_in_process_reference_exactly(tmp_path: Path) -> None:
    trial = SocietyTrial(seed=3, robots=4, cockroaches=12, hours=2 / 60, snapshot_s=10.0)
    hosted = play_hosted(trial, tmp_path / "hosted", timeout=240)
    assert not [pid for pid in hosted.pids if pid_exists(pid)], "a process was left"
    reference = play_in_process(trial)
    assert hosted.steps == reference.steps == 1200
    assert len(hosted.snapshots) == 13  # 0, 10, ..., 120 s
    if hosted.total_missed == 0:
        assert hosted.snapshots == reference.snapshots
        assert hosted.digest == reference.digest  # the very same end state
        assert agree(hosted, reference)
    else:  # a loaded machine missed a deadline: the trajectories part, compare statistics
        warnings.warn(
            f"{hosted.missed} moves missed: comparing occupancy distributions, not trajectories",
            stacklevel=1,
        )
        shares = [
            np.mean([sum(s[1]) for s in o.snapshots]) / trial.cockroaches
            for o in (hosted, reference)
        ]
        assert abs(shares[0] - shares[1]) <= 0.5
    # the control: the comparison fails for other controller seeds or another env seed
    for other in (replace(trial, robot_seed=4), replace(trial, seed=4)):
        control = play_in_process(other)
        assert not agree(control, reference)
        assert control.digest != hosted.digest
    summary = json.loads((tmp_path / "hosted" / "game" / "game.json").read_text())
    assert summary["joined"] == {f"robot_{k}": f"insbot-{k}" for k in range(4)}
    assert summary["shelters"] == ["dark", "bright"]
    for k in range(4):
        log = (tmp_path / "hosted" / "logs" / f"insbot-{k}.log").read_text()
        assert "left after 1200 moves (the game is over); 0 gaps" in log


@pytest.mark.integration
@pytest.mark.slow
def test_insbot_robots_stop_on_signals_and_the_host_stops_their_bodies(tmp_path: Path) -> None:
    out = tmp_path / "game"
    host_args = cli_args(
        "game", "--env", "society", "--trial", TRIAL, "--robots", "2", "--cockroaches", "4",
        "--hours", "1", "--snapshot-s", "5", "--step-timeout", "0.5", "--out", str(out),
    )  # fmt: skip

    def robot(endpoint: str, k: int, *extra: str) -> list[str]:
        return cli_args(
            "agent", "--id", f"ib{k}", "--trial", TRIAL, "--connect", endpoint, "--game",
            "--player", f"robot_{k}", "--seed", "0", *extra,
        )  # fmt: skip

    with contextlib.ExitStack() as stack:
        _, endpoint = stack.enter_context(broker())
        host = stack.enter_context(process([*host_args, "--connect", endpoint], HOST_READY))
        # a learner cannot play the society, a controller only a player of the game
        for extra, message in (
            ((), "whose players a learner cannot play: use --controller"),
            (("--controller", "insbot", "--player", "robot_9"), "player 'robot_9' is not a"),
        ):
            refused = stack.enter_context(process(robot(endpoint, 0, *extra)))
            assert refused.wait(60) == 2
            lines = refused.stderr().strip().splitlines()
            assert len(lines) == 1 and message in lines[0], lines
        robots = [
            stack.enter_context(
                process(
                    robot(endpoint, k, "--controller", "insbot"),
                    re.compile(rf"^swarmtree agent ib{k} of trial {TRIAL}: insbot controller"),
                    timeout=60,
                )
            )
            for k in range(2)
        ]
        host.wait_for_line(re.compile(r"^  t 5 s: under the shelters"), 120)
        for proc, signum in zip(robots, (signal.SIGTERM, signal.SIGINT), strict=True):
            proc.send(signum)
            assert proc.wait(30) == 0, proc.stderr()
            assert re.search(r"left after \d+ moves \(stopped\)", proc.stdout_lines[-1])
        # without its robots the game goes on: their bodies stop, every step is missed
        host.wait_for_line(re.compile(r"^  t 15 s: under the shelters"), 120)
        host.send(signal.SIGTERM)
        assert host.wait(60) == 128 + signal.SIGTERM, host.stderr()
    summary = json.loads((out / "game.json").read_text())
    left = [re.search(r"after (\d+) moves", p.stdout_lines[-1]) for p in robots]
    moves = [int(m[1]) for m in left if m is not None]
    assert len(moves) == 2
    assert summary["steps"] >= 150
    for k in range(2):
        assert summary["missed"][f"robot_{k}"] >= summary["steps"] - moves[k] - 1 > 0
    rows = (out / "snapshots.csv").read_text().splitlines()
    assert rows[0] == ",".join(game.SNAPSHOT_COLUMNS) and len(rows) >= 4
