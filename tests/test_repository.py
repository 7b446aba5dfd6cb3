"""The repository's set-up promises: README commands and CI agree."""

from __future__ import annotations

import re
from pathlib import Path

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


def test_readme_has_the_main_job_command() -> None:
    assert any(c.endswith("swarmtree run") for c in readme_commands())
