"""The chaos soak (``lab.chaos``): its checks, with controls, and a CI-sized soak.

The checks are pure functions over log lines: each is shown failing on a log
that breaks its invariant (a round id that goes back, a round adopted twice, a
result tagged with another round, ...), beside passing on a sound one.  The
zombie and leftover detectors read ``/proc``: they are shown finding a real
zombie and a real leftover process started here.  The soak itself runs a real
broker, four SARSA robots sharing by wss and a coordinator on loopback for 12
rounds with robots killed and restarted on a seeded schedule (15 to 60 s), asserts every
invariant, and then shows the checks failing on its own logs once one line is
forged (a round logged twice, an adopt replayed by another process).
"""

from __future__ import annotations

import doctest
import itertools
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from lab import chaos
from lab.chaos import (
    Adopt,
    ChaosConf,
    adopts_of,
    check_adopted_accepted,
    check_applied_once,
    check_finished,
    check_resources,
    check_robot_logs,
    check_round_ids,
    check_tags,
    check_zombies,
    processes_of,
    resource_figures,
    schedule,
)
from swarmtree.errors import ConfigError
from tests.broker.service import REPO, read_jsonl, wait_until

SEED = 13
"""The CI soak's seed (printed by the test, so a failure reproduces)."""


def beat(robot: str, pid: int, seq: int, episode: int, version: int, round_: int,
         state: str = "learning") -> dict[str, Any]:  # fmt: skip
    """One heartbeat line as ``heartbeats.jsonl`` holds it."""
    return {"t": float(seq), "robot": robot, "pid": pid, "seq": seq, "episode": episode,
            "version": version, "round": round_, "state": state}  # fmt: skip


def test_the_doctests_of_the_checks_pass() -> None:
    result = doctest.testmod(chaos, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 10
    assert result.failed == 0


# ---------------------------------------------------------------- the schedule


def test_the_schedule_is_a_function_of_its_seed() -> None:
    a = schedule(5, robots=5, duration=300.0)
    assert a == schedule(5, robots=5, duration=300.0)
    assert a != schedule(6, robots=5, duration=300.0)
    gaps = [y.at - x.at for x, y in zip([chaos.Event(0.0, "kill", 0), *a], a, strict=False)]
    assert all(2.0 <= g <= 8.0 for g in gaps), gaps
    assert {e.kind for e in a} == {"kill", "restart"}
    assert {e.robot for e in a} == set(range(5))
    # A robot left down is started again by the next event, and is not the one it hits.
    for before, after in itertools.pairwise(a):
        assert after.revive == ((before.robot,) if before.kind == "kill" else ())
        assert after.robot not in after.revive


def test_a_bad_soak_configuration_is_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"quorum must lie in 2\.\.3"):
        ChaosConf(out=tmp_path, robots=4, quorum=4)
    with pytest.raises(ConfigError, match="min_gap <= max_gap"):
        ChaosConf(out=tmp_path, min_gap=9.0)
    assert ChaosConf(out=tmp_path, robots=5).quorum == 3


def test_the_command_has_help() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "lab.chaos", "--help"],
        cwd=REPO, capture_output=True, text=True, timeout=60, check=True,
    )  # fmt: skip
    for flag in ("--seed", "--rounds", "--robots", "--out"):
        assert flag in done.stdout


# ---------------------------------------------------------------- the checks and controls


def test_round_ids_that_go_back_or_repeat_fail() -> None:
    assert check_round_ids([{"round": r} for r in (1, 2, 3)]) == []
    assert check_round_ids([{"round": r} for r in (1, 3, 2)])
    assert check_round_ids([{"round": r} for r in (1, 2, 2)]) == ["round 2 logged after round 2"]


def test_a_trial_that_stopped_short_or_failed_is_not_finished() -> None:
    rows = [{"round": r} for r in (1, 2, 3)]
    assert check_finished(rows, 3, 0) == []
    assert check_finished(rows[:2], 3, 0) == ["rounds [3] not logged"]
    assert check_finished(rows, 3, 1) == ["the coordinator exited 1"]


def test_a_result_tagged_with_another_round_fails() -> None:
    rounds = [{"round": 4, "participants": ["r0", "r1"], "episodes": {"r0": 40, "r1": 41}}]
    sound = [beat("r0", 7, 9, 40, 43, 4, "waiting"), beat("r1", 8, 9, 41, 44, 4, "waiting")]
    assert check_tags(rounds, sound) == []
    # r1 answered round 3 at that episode, not round 4: its result was not round 4's.
    forged = [sound[0], beat("r1", 8, 9, 41, 44, 3, "waiting")]
    assert check_tags(rounds, forged) == [
        "round 4 accepted the result of r1 at episode 41, which no heartbeat shows answering"
        " round 4"
    ]
    # Learning at that episode (not waiting for the round's result) is no answer either.
    assert check_tags(rounds, [sound[0], beat("r1", 8, 9, 41, 44, 4, "learning")])


def test_a_round_applied_twice_fails_within_a_process_and_across_processes() -> None:
    once = [beat("r0", 7, 1, 10, 10, 1), beat("r0", 7, 2, 12, 13, 2)]
    adopts, failures = adopts_of(once)
    assert failures == []
    assert [(a.robot, a.round) for a in adopts] == [("r0", 2)]
    assert check_applied_once(adopts) == []
    # The same adopt applied twice in one process: version - episode steps by two.
    twice = [beat("r0", 7, 1, 10, 10, 1), beat("r0", 7, 2, 12, 14, 2)]
    assert check_applied_once(adopts_of(twice)[0]) == ["r0 adopted round 2 2 times (pids [7, 7])"]
    # Restarted (another pid) and given round 2 again.
    again = [*once, beat("r0", 9, 1, 10, 10, 1), beat("r0", 9, 2, 11, 12, 2)]
    assert check_applied_once(adopts_of(again)[0]) == ["r0 adopted round 2 2 times (pids [7, 9])"]


def test_a_version_that_goes_back_within_a_process_fails() -> None:
    beats = [beat("r0", 7, 1, 10, 12, 1), beat("r0", 7, 2, 11, 12, 1)]
    assert adopts_of(beats)[1] == ["r0 (pid 7): version - episode went back from heartbeat 1 to 2"]
    # Across processes it may: a restart goes back to the checkpoint.
    assert adopts_of([beats[0], beat("r0", 8, 1, 10, 10, 0)])[1] == []


def test_an_adopt_of_a_round_that_did_not_take_the_robot_fails() -> None:
    rounds = [
        {"round": 1, "status": "merged", "participants": ["r0", "r1"]},
        {"round": 2, "status": "quorum_lost", "participants": ["r0"]},
    ]
    assert check_adopted_accepted([Adopt("r0", 7, 1, 0.0), Adopt("r1", 8, 1, 0.0)], rounds) == []
    assert check_adopted_accepted([Adopt("r2", 9, 1, 0.0)], rounds) == [
        "r2 adopted round 1, which merged without its result"
    ]
    assert check_adopted_accepted([Adopt("r0", 7, 2, 0.0)], rounds) == [
        "r0 adopted round 2, which made no result"
    ]


def test_robot_logs_with_a_gap_or_a_checkpoint_out_of_step_fail() -> None:
    rows = [{"episode": str(k), "round": str(k // 3)} for k in range(1, 7)]
    last = beat("r0", 7, 30, 6, 8, 2)
    assert check_robot_logs("r0", {"episode": 6, "version": 8}, rows, [last]) == []
    gap = rows[:3] + rows[4:]
    assert check_robot_logs("r0", {"episode": 6, "version": 8}, gap, [last]) == [
        "r0: episodes.csv numbers its episodes [1, 2, 3, 5, 6]"
    ]
    assert check_robot_logs("r0", {"episode": 6, "version": 9}, rows, [last]) == [
        "r0: its last heartbeat says episode 6 version 8, its checkpoint 6 9"
    ]


def test_a_coordinator_that_grows_fails_the_resource_check() -> None:
    def samples(grow: float) -> list[dict[str, float]]:
        return [
            {"t": float(t), "rss_kb": 1000.0 * (1 + grow * t / 99), "fds": 16.0, "threads": 11.0}
            for t in range(100)
        ]

    steady = resource_figures(samples(0.05), 10.0, 99.0, 5.0)
    assert all(not f for f in check_resources(steady, 0.10).values())
    leak = resource_figures(samples(0.30), 10.0, 99.0, 5.0)
    failures = check_resources(leak, 0.10)
    assert failures["memory within tolerance"], leak
    assert not failures["open files within tolerance"]
    assert leak["rss_kb"]["ratio"] > 1.2


def test_the_zombie_detector_finds_a_real_zombie_and_the_leftover_one_a_process() -> None:
    # A child that exits and is not reaped is a zombie until it is.
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    sampler = chaos.Sampler({child.pid}, period=0.2)
    try:
        assert wait_until(lambda: sampler.zombie_runs.get(child.pid, 0) >= 3, timeout=20.0)
    finally:
        sampler.close()
        child.wait(timeout=10)
    assert check_zombies(sampler.zombie_runs) != []
    assert check_zombies({child.pid: 1}) == []  # seen once: the moment before a reap
    # A process started here and left running is found, and once reaped it is not.
    sleeper = subprocess.Popen(["sleep", "30"], start_new_session=True)
    try:
        assert any(pid == sleeper.pid for pid, _ in processes_of({sleeper.pid}, os.getpid()))
    finally:
        os.kill(sleeper.pid, signal.SIGKILL)
        sleeper.wait(timeout=10)
    assert all(pid != sleeper.pid for pid, _ in processes_of({sleeper.pid}, os.getpid()))


# ---------------------------------------------------------------- the soak


@pytest.mark.integration
@pytest.mark.slow
def test_a_short_chaos_soak_keeps_every_invariant(tmp_path: Path) -> None:
    out = tmp_path / "soak"
    out.mkdir()
    # Gaps of 0.5 to 2 s rather than the soak's 2 to 8: on an idle machine 12 rounds of
    # 400 episodes take about 20 s, and the chaos must hit them.  wss over SARSA tables:
    # a workload that levels off, so the memory check measures the service (with CLASS
    # the coordinator's memory follows the growing trees: docs/benchmarks.md).
    conf = ChaosConf(
        out=out, seed=SEED, rounds=12, robots=4, warmup=3, timeout=240.0, round_episodes=400,
        min_gap=0.5, max_gap=2.0, mode="wss",
    )  # fmt: skip
    print(f"chaos soak seed {SEED}")
    outcome = chaos.run_soak(conf, say=print)
    summary = chaos.evaluate(conf, outcome)
    print(chaos.table(summary))
    # No wall-clock bound here: the soak stops itself past conf.timeout, and then its
    # invariant "trial finished" fails.
    assert summary["failures"] == {}, summary["failures"]
    assert summary["passed"] == list(chaos.INVARIANTS)
    # The chaos did happen and hit the rounds: robots were killed and restarted, lost by
    # the coordinator, and rounds went on without them.
    assert summary["kills"] + summary["restarts"] >= 2, outcome.done
    assert summary["lost_events"] >= 2
    assert summary["participants_min"] < conf.robots
    assert summary["adopts"] > 0 and summary["adopts_round_unknown"] == 0
    assert summary["resources"]["fds"]["warmup"] > 0

    # Controls on the soak's own logs: one forged line and a check fails.
    rounds = read_jsonl(out / "coordinator" / "rounds.jsonl")
    assert check_round_ids([*rounds, rounds[-2]]) != []
    beats = read_jsonl(out / "heartbeats.jsonl")
    adopts, _ = adopts_of(beats)
    replayed = next(a for a in adopts if a.round is not None)
    assert check_applied_once(adopts) == []
    forged = Adopt(replayed.robot, replayed.pid + 1_000_000, replayed.round, replayed.t)
    assert check_applied_once([*adopts, forged]) != []
    merged = next(r for r in rounds if r["status"] == "merged")
    stranger = Adopt("nobody", 1, merged["round"], 0.0)
    assert check_adopted_accepted([*adopts, stranger], rounds) != []
    shifted = [b | {"round": b["round"] + 1} if b["state"] == "waiting" else b for b in beats]
    assert check_tags(rounds, shifted) != []
