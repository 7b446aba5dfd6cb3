"""Shared fixtures: every test gets its own optimum cache."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(autouse=True)
def _isolated_cache(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARMTREE_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    return tmp_path / "run"
