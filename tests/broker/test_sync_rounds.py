"""Synchronous rounds: every robot learns exactly its rounds' episodes, however slow the others.

A real broker, two robots and a coordinator (2 CLASS rounds of 10 episodes).  One
robot is a straggler (``--fault slow:0.1``: a tenth of a second after each of its
episodes), so a round's wait stage lasts until it has done its 10 episodes.  With
``--round-episodes 10`` each robot stops at the round's end and waits: every gather
finds both at exactly 10, then 20 episodes.  The control, the same processes without
it (asynchronous rounds), lets the fast robot learn on while the round waits: it is
gathered past the round's end.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

from tests.broker.service import (
    READY_TIMEOUT_S,
    broker,
    coordinator_args,
    process,
    read_episodes,
    read_jsonl,
    round_line,
    start_agents,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ROUNDS, EPISODES = 2, 10
ROUND_S = 120.0
"""A bound on one round on a loaded machine (each takes about 2 s on an idle one)."""


def gathered_episodes(tmp_path: Path, *robot_flags: str) -> dict[int, dict[str, int]]:
    """Round -> each robot's episode count in the tree the coordinator gathered."""
    out = tmp_path / "coordinator"
    with contextlib.ExitStack() as stack:
        _, endpoint = stack.enter_context(broker())
        start_agents(
            stack,
            endpoint,
            "sync",
            tmp_path / "robots",
            ["fast", "slow"],
            extra={"slow": ["--fault", "slow:0.1"]},
            common=robot_flags,
        )
        flags = ["--rounds", str(ROUNDS), "--round-episodes", str(EPISODES), "--quorum", "2"]
        flags += ["--expect", "2", "--stop-robots"]
        with process(coordinator_args(endpoint, "sync", out, *flags), timeout=READY_TIMEOUT_S) as c:
            c.wait_for_line(round_line(ROUNDS), ROUNDS * ROUND_S)
            assert c.wait(ROUND_S) == 0, c.stderr()
    rounds = read_jsonl(out / "rounds.jsonl")
    assert [line["status"] for line in rounds] == ["merged"] * ROUNDS, rounds
    return {line["round"]: line["episodes"] for line in rounds}


def test_synchronous_rounds_gather_every_robot_at_the_rounds_end(tmp_path: Path) -> None:
    flags = ("--round-episodes", str(EPISODES), "--wait-timeout", "300")
    assert gathered_episodes(tmp_path, *flags) == {
        r: {"fast": r * EPISODES, "slow": r * EPISODES} for r in range(1, ROUNDS + 1)
    }
    for robot in ("fast", "slow"):  # and each one's log numbers its episodes 1 .. 20
        rows = read_episodes(tmp_path / "robots" / robot)
        assert [int(r["episode"]) for r in rows][: ROUNDS * EPISODES] == list(
            range(1, ROUNDS * EPISODES + 1)
        )


def test_control_asynchronous_rounds_let_the_fast_robot_learn_past_the_rounds_end(
    tmp_path: Path,
) -> None:
    episodes = gathered_episodes(tmp_path)
    assert episodes[1]["fast"] > EPISODES, episodes


def test_a_robot_late_for_a_round_joins_a_later_one_at_its_rounds_end(tmp_path: Path) -> None:
    """The straggler sleeps 2 s after each episode: it misses the first rounds' 8 s
    deadlines, reaches the end of its first round (10 episodes) after about 20 s and
    waits there for the result of a round that closed without it.  The coordinator
    takes it into the round under way (with its 10 episodes) rather than leaving it to
    its wait timeout (300 s, longer than this test may take)."""
    out = tmp_path / "coordinator"
    flags = ("--round-episodes", str(EPISODES), "--wait-timeout", "300")
    with contextlib.ExitStack() as stack:
        _, endpoint = stack.enter_context(broker())
        start_agents(
            stack, endpoint, "late", tmp_path / "robots", ["fast", "slow"],
            extra={"slow": ["--fault", "slow:2"]}, common=flags,
        )  # fmt: skip
        args = ["--mode", "none", "--rounds", "4", "--round-episodes", str(EPISODES)]
        args += ["--quorum", "1", "--expect", "2", "--deadline", "8", "--stop-robots"]
        with process(coordinator_args(endpoint, "late", out, *args)) as c:
            c.wait_for_line(round_line(4), 4 * ROUND_S)
    rounds = read_jsonl(out / "rounds.jsonl")
    assert rounds[0]["missing"] == {"slow": "late"}, rounds[0]
    joined = [line for line in rounds if "slow" in line["participants"]]
    assert joined, rounds
    assert joined[0]["episodes"]["slow"] == EPISODES  # gathered at its round's end
