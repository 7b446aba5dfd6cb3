"""The repository's set-up promises: README commands and CI agree."""

from __future__ import annotations

import re
from pathlib import Path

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
