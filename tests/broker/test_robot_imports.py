"""A robot process loads the service and the rules of the game it plays, never the lab.

A real ``swarmtree agent`` is started under ``python -X importtime`` (which lists
every module it imports on stderr) against a real broker, and stopped once it has
printed its ready line; what it loaded is then read from that list.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from broker import launch
from tests.broker.service import REPO

pytestmark = pytest.mark.integration


def imported(importtime: str) -> set[str]:
    """The modules named in ``python -X importtime`` output.

    Examples
    --------
    >>> sorted(imported("import time:  5 |  7 |   lab.runner\\nimport time: 1 | 2 | zenoh"))
    ['lab.runner', 'zenoh']
    """
    names = set()
    for line in importtime.splitlines():
        if line.startswith("import time:") and "|" in line:
            name = line.rsplit("|", 1)[1].strip()
            if name and name != "package":
                names.add(name)
    return names


def robot_modules(tmp_path: Path, *flags: str) -> set[str]:
    """The modules a robot process had imported by its ready line."""
    with launch.broker(cwd=REPO) as (_, endpoint):
        args = [sys.executable, "-X", "importtime", *launch.command("agent")[1:]]
        args += ["--id", "r1", "--trial", "imports", "--connect", endpoint]
        args += ["--state-dir", str(tmp_path / "r1"), *flags]
        with launch.running(args, launch.agent_ready("r1"), 60, cwd=REPO) as robot:
            pass
    return imported(robot.stderr())


def test_a_football_robot_loads_no_lab_and_no_other_environment(tmp_path: Path) -> None:
    names = robot_modules(tmp_path, "--learner", "utree", "--opponents", "offender")
    assert "broker.agent" in names and "agents.utree.learner" in names  # the check sees them
    assert sorted(n for n in names if n == "lab" or n.startswith("lab.")) == []
    envs = sorted(n for n in names if n.startswith("env."))
    assert envs == ["env.football", "env.football.game", "env.football.rules"]
    assert "pettingzoo" not in names and "gymnasium" not in names
