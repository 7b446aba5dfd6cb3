"""The repository's set-up promises: README commands and CI agree."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"^```sh\n(.+?)\n```", text, flags=re.MULTILINE)


def test_ci_runs_exactly_the_readme_test_command() -> None:
    ci = [
        line
        for line in (ROOT / ".ci" / "run").read_text().splitlines()
        if line and not line.startswith("#") and not line.startswith(("set ", "cd "))
    ]
    assert len(ci) == 1
    assert ci[0] in readme_commands()
    assert "pytest" in ci[0] and "ruff" in ci[0] and "mypy" in ci[0]
    # Nothing may mask a failure, pytest's "no tests ran" (exit 5) included.
    assert "||" not in ci[0] and ";" not in ci[0]


def test_readme_first_command_is_the_main_job() -> None:
    commands = readme_commands()
    assert commands[0] == "python -m pip install . && swarmtree trial"


def _normalised(name: str) -> str:
    """A distribution's name as pip compares it: lowercase, runs of ``-``, ``_``, ``.`` alike."""
    return re.sub(r"[-_.]+", "-", name).lower()


def pin_problems(project: dict[str, Any], constraints: str) -> list[str]:
    """What keeps the test command's versions from being fixed, one line each: a
    dependency of ``project`` (pyproject's runtime list and ``dev`` extra) that
    ``constraints`` (the text of constraints.txt) does not pin, a line of it that is not
    ``NAME==VERSION``, and a tool of the ``dev`` extra not pinned exactly."""
    problems = []
    pinned = set()
    for line in constraints.splitlines():
        line = line.partition("#")[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        if not (sep and name.strip() and version.strip()):
            problems.append(f"constraints.txt: {line!r} is not NAME==VERSION")
            continue
        pinned.add(_normalised(name.strip()))
    dev = project["optional-dependencies"]["dev"]
    for requirement in [*project["dependencies"], *dev]:
        match = re.match(r"[A-Za-z0-9][A-Za-z0-9._-]*", requirement)
        assert match, requirement
        if _normalised(match[0]) not in pinned:
            problems.append(f"constraints.txt does not pin {_normalised(match[0])}")
    problems += [f"the dev extra does not pin {r!r} exactly" for r in dev if "==" not in r]
    return problems


def _project() -> dict[str, Any]:
    project: dict[str, Any] = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return project


def test_the_constraints_file_pins_every_dependency() -> None:
    problems = pin_problems(_project(), (ROOT / "constraints.txt").read_text())
    assert not problems, "\n".join(problems)


def test_benchmark_extras_pin_exactly_and_stay_out_of_the_runtime() -> None:
    """The extras other than ``dev`` (``bench-flower``: Flower beside our round transport)
    are exempt from constraints.txt: the test command never installs them, and flwr 1.42
    requires versions of cryptography and packaging that its pins exclude.  They pin their
    own version exactly instead (a benchmark's anchor depends on it), and none of them is
    a runtime dependency."""
    project = _project()
    runtime = {_normalised(re.split(r"[<>=!~;\[ ]", r)[0]) for r in project["dependencies"]}
    extras = {k: v for k, v in project["optional-dependencies"].items() if k != "dev"}
    assert "bench-flower" in extras
    for name, requirements in extras.items():
        for requirement in requirements:
            assert "==" in requirement, f"extra {name}: {requirement!r} is not pinned exactly"
            assert _normalised(requirement.partition("==")[0]) not in runtime, requirement


def test_control_the_pin_check_names_what_is_missing_or_loose() -> None:
    """The check above on copies: one pin removed, a pin without its version, a tool of
    the dev extra given a range."""
    project, constraints = _project(), (ROOT / "constraints.txt").read_text()
    lines = constraints.splitlines()
    (msgpack,) = [line for line in lines if line.lower().startswith("msgpack==")]
    without = "\n".join(line for line in lines if line != msgpack)
    assert pin_problems(project, without) == ["constraints.txt does not pin msgpack"]
    loose = constraints.replace(msgpack, "msgpack>=1.0")
    assert pin_problems(project, loose) == [
        "constraints.txt: 'msgpack>=1.0' is not NAME==VERSION",
        "constraints.txt does not pin msgpack",
    ]
    # pip's spelling of a name is not needed: case, "-" and "_" are alike
    zenoh = constraints.replace("eclipse-zenoh==", "Eclipse_Zenoh==")
    assert zenoh != constraints and pin_problems(project, zenoh) == []
    dev = project["optional-dependencies"]["dev"]
    ranged = {**project, "optional-dependencies": {"dev": [*dev, "pytest-timeout>=2"]}}
    assert pin_problems(ranged, constraints) == [
        "constraints.txt does not pin pytest-timeout",
        "the dev extra does not pin 'pytest-timeout>=2' exactly",
    ]


@pytest.mark.integration
def test_the_readme_python_example_runs_in_a_new_interpreter() -> None:
    """Issue 9: pettingzoo.make failed with NamespaceNotFound in a new interpreter; the
    README's example (importing env first) must run as printed."""
    import subprocess
    import sys

    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"^```python\n(.+?)\n```", text, flags=re.MULTILINE | re.DOTALL)
    assert blocks
    for block in blocks:
        result = subprocess.run(
            [sys.executable, "-c", block], capture_output=True, text=True, cwd="/", timeout=120
        )
        assert result.returncode == 0, result.stderr
