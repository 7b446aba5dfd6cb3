"""Hostile robots with valid certificates: hostile trees are rejected, poisoning is contained.

One secure broker (``swarmtree broker --secure DIR --id b1 --roster FILE``) runs
for the module on ``tls/127.0.0.1:<free port>``; every certificate is made in
the test's temporary directory.  The hostile robot is
``tests/broker/hostile_robot.py``: authenticated (its own certificate, in the
roster), live and ready by its heartbeats, answering the gather with a
well-formed message around a corrupted learner.

Hostile trees (issue 13, section 2, test 3): two real learning U-Tree robots
(``swarmtree agent --secure``), the hostile robot and a coordinator (CLASS,
quorum 2) run one round per attack, the hostile robot sending attack r in round
r; each round's line must say ``merged`` with the two honest robots, and
``rejected`` must name the hostile robot with our error.  The control, the last
round: the same fake robot sending its honest learner through the same crafting
path is merged with them.

Poisoning (test 4): see ``test_one_poisoner_of_four_is_contained_by_the_median``.
"""

from __future__ import annotations

import contextlib
import json
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from broker import pki, wire
from lab.trial_report import evaluate
from tests.broker.hostile_robot import READY
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    ROUND_LINE,
    Process,
    agent_args,
    agent_ready,
    cli_args,
    free_port,
    process,
    read_jsonl,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TRIAL = "hostile"
HONEST = ("r1", "r2")
"""The learning U-Tree robots of the hostile-tree tests."""
HOSTILE = "h1"
SHARERS = ("p1", "p2", "p3")
"""The learning SARSA robots of the poisoning test."""
POISONER = "h2"
ROBOTS = (*HONEST, HOSTILE, *SHARERS, POISONER)

ROSTER = "\n".join(
    [
        f'trial = "{TRIAL}"',
        "participants = [",
        *[f'  {{ id = "{robot}", role = "robot" }},' for robot in ROBOTS],
        '  { id = "coordinator", role = "coordinator" },',
        "]",
        "",
    ]
)

COORDINATOR_TIMEOUT_S = 120.0
"""Longest run of one coordinator (its rounds, on a loaded machine)."""


@dataclass(frozen=True)
class Lab:
    """The PKI directory and the running secure broker's endpoint."""

    directory: Path
    endpoint: str


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    """A secure broker whose roster grants every robot of the module and the coordinator."""
    root = tmp_path_factory.mktemp("hostile")
    directory = root / "pki"
    pki.init_ca(directory)
    pki.issue(directory, role="broker", id="b1")
    pki.issue(directory, role="coordinator", id="coordinator")
    for robot in ROBOTS:
        pki.issue(directory, role="robot", id=robot)
    roster = root / "roster.toml"
    roster.write_text(ROSTER)
    listen = f"tls/127.0.0.1:{free_port()}"
    args = cli_args(
        "broker", "--listen", listen, "--secure", str(directory), "--id", "b1",
        "--roster", str(roster),
    )  # fmt: skip
    with process(args) as broker:
        endpoint = broker.wait_for_line(LISTENING, READY_TIMEOUT_S)["endpoints"].split()[0]
        yield Lab(directory, endpoint)


def hostile_args(lab: Lab, robot: str, attack: str, *extra: str) -> list[str]:
    """The command line of the hostile robot ``robot`` sending ``attack``."""
    return [
        sys.executable, "-m", "tests.broker.hostile_robot", "--id", robot, "--trial", TRIAL,
        "--connect", lab.endpoint, "--secure", str(lab.directory), "--attack", attack, *extra,
    ]  # fmt: skip


def start_honest(stack: contextlib.ExitStack, lab: Lab, folder: Path) -> dict[str, Process]:
    """The honest learning robots ``HONEST`` (seeds 0, 1, ...; state in ``folder``),
    started and not yet waited for."""
    started = {}
    for seed, robot in enumerate(HONEST):
        args = agent_args(
            lab.endpoint, TRIAL, robot, folder / robot, "--secure", str(lab.directory),
            "--seed", str(seed),
        )  # fmt: skip
        started[robot] = stack.enter_context(process(args))
    return started


def hostile_ready(robot: str) -> re.Pattern[str]:
    return re.compile("^" + re.escape(READY.format(robot=robot, trial=TRIAL, attack="")))


def coordinate(
    lab: Lab, out: Path, *extra: str, ready: Process | None = None
) -> list[dict[str, Any]]:
    """Run a secure coordinator to its end; its ``rounds.jsonl`` lines.  ``ready``: a
    hostile robot started just before, whose ready line is awaited while the
    coordinator starts.
    """
    args = cli_args(
        "coordinator", "--trial", TRIAL, "--connect", lab.endpoint, "--out", str(out),
        "--secure", str(lab.directory), *extra,
    )  # fmt: skip
    with process(args) as coordinator:
        if ready is not None:
            ready.wait_for_line(hostile_ready(ready.args[ready.args.index("--id") + 1]), 60)
        code = coordinator.wait(COORDINATOR_TIMEOUT_S)
        assert code == 0, (coordinator.stdout_lines, coordinator.stderr())
        assert any(ROUND_LINE.match(line) for line in coordinator.stdout_lines)
    return read_jsonl(out / "rounds.jsonl")


# ---------------------------------------------------------------- hostile trees

ATTACKS = [
    ("nan", "array holds NaN or infinite values"),
    ("inf", "non-finite number inf in the document"),
    ("huge-visits", f"visit count of {2**62:,} is larger than {wire.MAX_VISITS:,}"),
    ("deep", f"a tree {wire.MAX_TREE_DEPTH + 1:,} levels deep is deeper than"),
    ("many-nodes", f"trees of more than {wire.MAX_LEAVES:,} leaves"),
    ("feature-index", "split features must lie in -1..8"),
    ("action-count", "the learner has 6 actions, the snapshot names 7"),
]
"""Each attack of ``hostile_robot`` that must be rejected, and a phrase of our error."""
SEQUENCE = [attack for attack, _ in ATTACKS] + ["none"]
"""The hostile robot's attack in rounds 1, 2, ...: round r sends ``SEQUENCE[r - 1]``."""


@pytest.fixture(scope="module")
def rounds(lab: Lab, tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """One CLASS round per attack of ``SEQUENCE`` (quorum 2) with the two honest robots and
    the hostile one: each attack's ``rounds.jsonl`` line.

    One hostile process and one coordinator serve every round (starting processes is
    what costs time here); the rounds go on one after the other, as they must after a
    rejection.
    """
    root = tmp_path_factory.mktemp("trees")
    with contextlib.ExitStack() as stack:
        started = start_honest(stack, lab, root)
        attacks = ",".join(SEQUENCE)
        hostile = stack.enter_context(
            process(hostile_args(lab, HOSTILE, attacks, "--episodes", "10"))
        )
        for robot, proc in started.items():
            proc.wait_for_line(agent_ready(robot), 3 * READY_TIMEOUT_S)
        lines = coordinate(
            lab, root / "coordinator", "--mode", "class", "--rounds", str(len(SEQUENCE)),
            "--round-episodes", "5", "--quorum", "2", "--expect", "3", ready=hostile,
        )  # fmt: skip
        answered = [json.loads(x) for x in hostile.stdout_lines if x.startswith("{")]
    assert [line["round"] for line in lines] == list(range(1, len(SEQUENCE) + 1)), lines
    assert [(a["answered"], a["attack"]) for a in answered] == list(enumerate(SEQUENCE, start=1)), (
        hostile.stdout_lines
    )
    for attack, line in zip(SEQUENCE, lines, strict=True):
        stages = {k: round(line.get(k, 0), 2) for k in ("wait_s", "gather_s", "combine_s")}
        print(f"\nround {line['round']} ({attack}): {line['status']}, {stages}")
    return dict(zip(SEQUENCE, lines, strict=True))


@pytest.mark.parametrize(("attack", "phrase"), ATTACKS, ids=[a for a, _ in ATTACKS])
def test_a_hostile_tree_is_rejected_and_the_round_goes_on(
    rounds: dict[str, dict[str, Any]], attack: str, phrase: str
) -> None:
    line = rounds[attack]
    assert line["status"] == "merged", line
    assert line["participants"] == list(HONEST), line
    why = {key: text for key, text in line["rejected"].items() if HOSTILE in key}
    assert len(why) == 1 and phrase in next(iter(why.values())), line["rejected"]
    assert line["missing"] == {HOSTILE: "late"}, line  # it answered; its tree did not count
    assert set(line["leaves_after"]) == set(HONEST), line


def test_the_control_a_crafted_honest_tree_is_merged(rounds: dict[str, dict[str, Any]]) -> None:
    """The fake robot and its crafting are sound: with nothing corrupted its tree counts,
    so a rejection above is the attack's, not the fake's."""
    line = rounds["none"]
    assert line["status"] == "merged", line
    assert line["participants"] == sorted([*HONEST, HOSTILE]), line
    assert line["rejected"] == {} and line["missing"] == {}, line


SIGNERS = [
    ("broker:b1", "a tree not signed by robot h1: signed by the broker 'b1', not by a robot"),
    ("robot:r1", "a tree signed by robot r1, not by h1"),
    ("none", "a tree not signed by robot h1: no signature"),
    ("own", ""),
]
"""Who signs the hostile robot's honest tree in rounds 1, 2, ...: issue 26 item 9 (a
broker's identity may declare any robot's queryable and answer for it), and the control."""


def test_a_tree_not_signed_by_its_robot_is_rejected(lab: Lab, tmp_path: Path) -> None:
    """An honest tree of h1's signed by the broker's key, by another robot's, by no one:
    each rejected with its reason, never merged; signed by h1 itself (the control), it
    is merged.  The signature is checked before the tree is decoded."""
    with contextlib.ExitStack() as stack:
        honest = start_honest(stack, lab, tmp_path)
        signs = ",".join(signer for signer, _ in SIGNERS)
        hostile = stack.enter_context(
            process(hostile_args(lab, HOSTILE, "none", "--episodes", "10", "--sign", signs))
        )
        for robot, proc in honest.items():
            proc.wait_for_line(agent_ready(robot), 3 * READY_TIMEOUT_S)
        lines = coordinate(
            lab, tmp_path / "coordinator", "--mode", "class", "--rounds", str(len(SIGNERS)),
            "--round-episodes", "5", "--quorum", "2", "--expect", "3", ready=hostile,
        )  # fmt: skip
    for (signer, phrase), line in zip(SIGNERS, lines, strict=True):
        assert line["status"] == "merged", (signer, line)
        if not phrase:
            assert line["participants"] == sorted([*HONEST, HOSTILE]), line
            continue
        assert line["participants"] == list(HONEST), (signer, line)
        why = {key: text for key, text in line["rejected"].items() if HOSTILE in key}
        assert len(why) == 1 and phrase in next(iter(why.values())), (signer, line["rejected"])


# ---------------------------------------------------------------- poisoning

SHARING_ROUNDS = 3
ROUND_EPISODES = 300
MAX_CYCLES = 200
"""Football steps before truncation: a robot that never scores takes 200 actions."""
GREEDY_EPISODES = 50
BOUND = 60.0
"""How many more greedy actions an episode the median lets the poisoner cost the honest
robots (their mean over robots) beside the honest-only trial; see the test."""


def share(lab: Lab, folder: Path, *extra: str, poisoner: bool = True) -> dict[str, float]:
    """Three SARSA robots (seeds 0, 1, 2) sharing by ``wss`` for ``SHARING_ROUNDS`` rounds,
    with or without the poisoner; each honest robot's greedy actions after the last round
    (its checkpoint when it stops, ``lab.trial_report.evaluate``)."""
    robots = folder / "robots"
    with contextlib.ExitStack() as stack:
        started = {}
        for seed, robot in enumerate(SHARERS):
            args = agent_args(
                lab.endpoint, TRIAL, robot, robots / robot, "--secure", str(lab.directory),
                "--learner", "sarsa", "--opponents", "static", "--max-cycles", str(MAX_CYCLES),
                "--seed", str(seed), "--wait-timeout", "60",
                # Synchronous rounds: every robot learns exactly the round's episodes, so
                # the figures are the seeds' and not the machine's (with robots learning
                # on while a round waited, an idle machine's honest trial reached 47
                # greedy actions where a loaded one's reached 96 to 131).
                "--round-episodes", str(ROUND_EPISODES),
            )  # fmt: skip
            started[robot] = stack.enter_context(process(args))
        if poisoner:
            args = hostile_args(
                lab, POISONER, "expertness", "--learner", "sarsa", "--episodes", "100",
                "--max-cycles", str(MAX_CYCLES),
            )  # fmt: skip
            stack.enter_context(process(args, ready=hostile_ready(POISONER), timeout=60))
        for robot, proc in started.items():
            proc.wait_for_line(agent_ready(robot), 3 * READY_TIMEOUT_S)
        lines = coordinate(
            lab, folder / "coordinator", "--mode", "wss", "--rounds", str(SHARING_ROUNDS),
            "--round-episodes", str(ROUND_EPISODES), "--quorum", "3",
            "--expect", str(len(SHARERS) + poisoner), "--stop-robots", *extra,
        )  # fmt: skip
        for proc in started.values():  # a stopped robot checkpoints, then exits
            assert proc.wait(60) == 0, proc.stderr()
    assert [line["status"] for line in lines] == ["merged"] * SHARING_ROUNDS, lines
    everyone = sorted([*SHARERS, POISONER] if poisoner else SHARERS)
    assert all(line["participants"] == everyone for line in lines), lines
    results = evaluate(folder, GREEDY_EPISODES)
    assert sorted(results) == list(SHARERS), results
    return {robot: float(row["greedy_actions_mean"]) for robot, row in results.items()}


def test_one_poisoner_of_four_is_contained_by_the_median(lab: Lab, tmp_path: Path) -> None:
    """One robot of four claims reward sums of 1e300 and sends a table preferring a
    useless action; the median keeps the honest robots' greedy play near that of the
    honest-only trial, weighted sharing hands them the poisoner's table.

    Three honest SARSA robots learn football against static opponents (episodes cut at
    200 steps) and share by ``wss`` three times, every 300 episodes.  Figure: the mean
    over the three robots of their greedy actions an episode (50 episodes each, the
    trial report's evaluation streams) after the last round; fewer is better, 200 is a
    robot that never scores.  Measured beforehand in-process (the same combination
    without the network, four learning seeds): honest-only 96 to 131 (a trial's mean
    105 to 124), median with the poisoner 142 to 173 (a trial's mean 149 to 170, 27 to
    45 above its honest-only trial), weighted sharing with the poisoner 200 (every
    robot, every trial).  The median is not free: of four values the poisoner's
    extreme one always lies at an end, so the median of a coordinate is the mean of
    the two honest values on the poisoner's side, biasing the greedy choice towards
    its action by up to the honest robots' spread.  Bound: with the median, at most
    ``BOUND`` = 60 actions above the honest-only trial; without it, the damage must
    exceed the same bound (the test can tell).  On the service, with synchronous rounds
    (2026-12-22, idle, two runs): honest-only 135.8 both times (the seeds' figure),
    median 157.6 and 158.9 (the poisoner is not synchronous), weighted 200.
    """
    honest = share(lab, tmp_path / "honest", poisoner=False)
    median = share(lab, tmp_path / "median", "--robust", "median")
    weighted = share(lab, tmp_path / "weighted")
    figures = {
        name: float(np.mean(list(result.values())))
        for name, result in (("honest", honest), ("median", median), ("weighted", weighted))
    }
    print(f"\ngreedy actions (mean of 3 robots): {figures}; per robot:", honest, median, weighted)
    assert figures["median"] <= figures["honest"] + BOUND, figures
    assert figures["weighted"] > figures["honest"] + BOUND, figures
