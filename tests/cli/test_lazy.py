"""The command line loads only what the chosen command uses: a robot process and the
broker load no lab module (STYLE.md, "The layout of the whole product")."""

from __future__ import annotations

import subprocess
import sys

import pytest

from swarmtree.cli import app

FIRST_PARTY = ("agents", "env", "lab", "broker", "swarmtree")


def imported(*command: str) -> set[str]:
    """The first-party modules ``python -m swarmtree COMMAND`` imports, by name."""
    result = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "swarmtree", *command],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return modules(result.stderr)


def modules(importtime: str) -> set[str]:
    """First-party module names in ``python -X importtime`` output.

    Examples
    --------
    >>> sorted(modules("import time: 12 | 340 |   lab.jobs\\nimport time: 3 | 3 | json"))
    ['lab.jobs']
    """
    names = set()
    for line in importtime.splitlines():
        if line.startswith("import time:") and "|" in line:
            name = line.rsplit("|", 1)[1].strip()
            if name.split(".")[0] in FIRST_PARTY:
                names.add(name)
    return names


def packages(names: set[str], *tops: str) -> list[str]:
    """The modules of ``names`` in the top-level packages ``tops``."""
    return sorted(n for n in names if n.split(".")[0] in tops)


@pytest.mark.integration
def test_a_robot_process_loads_no_lab_module() -> None:
    names = imported("agent", "--help")
    assert "broker.agent" in names  # the check looks where the robot's modules are
    assert packages(names, "lab") == []
    # of the environments, only football's rules (its flags' choices); no PettingZoo
    assert sorted(n for n in names if n.startswith("env.")) == [
        "env.football",
        "env.football.game",
        "env.football.rules",
    ]
    assert "pettingzoo" not in names and "gymnasium" not in names


@pytest.mark.integration
def test_the_broker_loads_no_lab_learner_or_environment() -> None:
    names = imported("broker", "--help")
    assert "broker.config" in names
    assert packages(names, "lab", "agents", "env") == []


@pytest.mark.integration
def test_the_check_sees_the_lab_where_a_command_loads_it() -> None:
    """The control: ``trial`` reads its defaults from ``lab.trial``, and the same check
    finds it (so an empty list above is not a check that cannot fail)."""
    names = imported("trial", "--help")
    assert "lab.trial" in packages(names, "lab")
    assert packages(names, "agents", "env")


def test_every_command_has_one_group_and_is_listed_once() -> None:
    owned = [name for group in app.GROUPS for name in group.COMMANDS]
    assert sorted(owned) == sorted(set(owned)) == sorted(app.LISTING)
    assert len(app.LISTING) == len(set(app.LISTING))


def _subparsers(parser: object) -> dict[str, object]:
    import argparse

    assert isinstance(parser, argparse.ArgumentParser)
    found: dict[str, object] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found[name] = sub
                found.update({f"{name} {k}": v for k, v in _subparsers(sub).items()})
    return found


def test_a_command_registered_alone_parses_as_in_the_whole_parser() -> None:
    """main registers only the command named in argv: its parser (and every action's)
    must be the one ``swarmtree --help`` knows, help text and all."""
    import argparse

    whole = _subparsers(app.build_parser())
    for name in app.LISTING:
        alone = _subparsers(app.build_parser([name]))
        assert sorted(alone) == sorted(k for k in whole if k.split()[0] == name)
        for key, parser in alone.items():
            assert isinstance(parser, argparse.ArgumentParser)
            other = whole[key]
            assert isinstance(other, argparse.ArgumentParser)
            assert parser.format_help() == other.format_help(), key
            assert parser.get_default("handler") is other.get_default("handler"), key
