"""``lab.optima``: each optimum is solved once and then read from the cache (issue 9:
``optimum --help`` said results were cached while every call recomputed, and every
chapter-4 ``--report-only`` solved the midfielder optimum twice)."""

from __future__ import annotations

from typing import Any

import pytest

from env.football import optimum
from lab import optima


@pytest.fixture
def solves(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, ...]]:
    """Count the solver's calls (the real solver, on static opponents: about a second)."""
    calls: list[tuple[str, ...]] = []
    real = optimum.solve

    def counting(opponents: tuple[str, ...], **kwargs: Any) -> optimum.Optimum:
        calls.append(tuple(opponents))
        return real(opponents, **kwargs)

    monkeypatch.setattr(optimum, "solve", counting)
    return calls


def test_an_optimum_is_solved_once_then_read_from_the_cache(
    solves: list[tuple[str, ...]],
) -> None:
    kinds = ("static", "static")  # two opponents, as the thesis plays
    assert optima.cached(kinds) is None
    first = optima.optimum_actions(kinds)
    assert solves == [kinds] and optima.cache_path().exists()
    assert optima.optimum_actions(kinds) == first
    assert optima.football_optimum(kinds) == optima.cached(kinds)
    assert solves == [kinds]  # neither call solved again
    assert first == pytest.approx(10.405, abs=5e-4)


def test_the_expensive_optimum_is_never_solved_on_the_way(
    solves: list[tuple[str, ...]],
) -> None:
    # A run against midfielders reports the optimum only once it is cached.
    assert optima.football_optimum(("midfielder", "midfielder")) is None
    assert optima.football_optimum(("intelligent", "intelligent")) is None
    assert solves == []


def test_derived_values_are_computed_once(solves: list[tuple[str, ...]]) -> None:
    computed: list[int] = []

    def floor() -> float:
        computed.append(1)
        return 11.5

    for _ in range(3):
        assert optima.cached_value("floor-eps0.0775", ("static", "static"), floor) == 11.5
    assert computed == [1] and solves == []


def test_a_change_of_the_rules_is_a_new_key(
    solves: list[tuple[str, ...]], monkeypatch: pytest.MonkeyPatch
) -> None:
    kinds = ("static", "static")  # two opponents, as the thesis plays
    optima.optimum_actions(kinds)
    monkeypatch.setattr(optima, "_key", lambda opponents: "static,static@rules-changed")
    assert optima.cached(kinds) is None
    optima.optimum_actions(kinds)
    assert solves == [kinds, kinds]
