"""The service's key expressions: the table, the wildcards, bad names, the parser."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import zenoh
from hypothesis import given
from hypothesis import strategies as st

from broker import keys
from swarmtree.errors import ConfigError

ROBOT_KEYS: list[tuple[Callable[[str, str], str], str, keys.KeyKind]] = [
    (keys.robot_key, "swarmtree/t1/robots/r7", "robot"),
    (keys.status_key, "swarmtree/t1/robots/r7/status", "status"),
    (keys.tree_key, "swarmtree/t1/robots/r7/tree", "tree"),
    (keys.gather_key, "swarmtree/t1/robots/r7/gather", "gather"),
    (keys.command_key, "swarmtree/t1/robots/r7/command", "command"),
]
TRIAL_KEYS: list[tuple[Callable[[str], str], str, keys.KeyKind]] = [
    (keys.coordinator_key, "swarmtree/t1/coordinator", "coordinator"),
    (keys.coordinator_status_key, "swarmtree/t1/coordinator/status", "coordinator_status"),
]
WILDCARDS: list[tuple[Callable[[str], str], str]] = [
    (keys.all_robots, "swarmtree/t1/robots/*"),
    (keys.all_statuses, "swarmtree/t1/robots/*/status"),
    (keys.all_trees, "swarmtree/t1/robots/*/tree"),
    (keys.all_gathers, "swarmtree/t1/robots/*/gather"),
]
BAD_NAMES = [
    "",
    "a/b",
    "*",
    "**",
    "a*",
    "$*",
    "a$b",
    "a#b",
    "a?b",
    "@admin",
    ".hidden",
    "-dash",
    "_under",
    "has space",
    "é",
    "x" * 65,
]
GOOD_NAMES = ["a", "0", "robot-3", "r.7", "trial_2024-01-01", "A" * 64]

names = st.from_regex(keys.NAME_PATTERN, fullmatch=True)


@pytest.mark.parametrize(("build", "expected", "kind"), ROBOT_KEYS)
def test_robot_keys(build: Callable[[str, str], str], expected: str, kind: keys.KeyKind) -> None:
    key = build("t1", "r7")
    assert key == expected
    assert str(zenoh.KeyExpr(key)) == key  # canonical: Zenoh takes it as it is
    assert keys.parse_key(key) == keys.KeyParts("t1", "r7", kind)


@pytest.mark.parametrize(("build", "expected", "kind"), TRIAL_KEYS)
def test_trial_keys(build: Callable[[str], str], expected: str, kind: keys.KeyKind) -> None:
    key = build("t1")
    assert key == expected
    assert str(zenoh.KeyExpr(key)) == key
    assert keys.parse_key(key) == keys.KeyParts("t1", None, kind)


@pytest.mark.parametrize(("build", "expected"), WILDCARDS)
def test_wildcards(build: Callable[[str], str], expected: str) -> None:
    assert build("t1") == expected
    assert str(zenoh.KeyExpr(expected)) == expected


def _matches(wildcard: str) -> set[str]:
    """Which of every concrete key of two trials and two robots the wildcard includes."""
    concrete = [build(t, r) for build, _, _ in ROBOT_KEYS for t in ("t1", "t2") for r in ("a", "b")]
    concrete += [build(t) for build, _, _ in TRIAL_KEYS for t in ("t1", "t2")]
    return {key for key in concrete if zenoh.KeyExpr(wildcard).includes(key)}


def test_each_wildcard_includes_exactly_its_keys() -> None:
    assert _matches(keys.all_robots("t1")) == {"swarmtree/t1/robots/a", "swarmtree/t1/robots/b"}
    assert _matches(keys.all_statuses("t1")) == {
        "swarmtree/t1/robots/a/status",
        "swarmtree/t1/robots/b/status",
    }
    assert _matches(keys.all_trees("t1")) == {
        "swarmtree/t1/robots/a/tree",
        "swarmtree/t1/robots/b/tree",
    }
    assert _matches(keys.all_trials_robots()) == {
        f"swarmtree/{t}/robots/{r}" for t in ("t1", "t2") for r in ("a", "b")
    }


@pytest.mark.parametrize("name", GOOD_NAMES)
def test_good_names_are_accepted(name: str) -> None:
    assert keys.check_name(name) == name
    assert keys.parse_key(keys.tree_key(name, name)) == keys.KeyParts(name, name, "tree")


@pytest.mark.parametrize("name", BAD_NAMES)
def test_bad_names_are_refused_by_every_builder(name: str) -> None:
    builders: list[Callable[[], str]] = [
        *(lambda build=build: build(name, "r1") for build, _, _ in ROBOT_KEYS),
        *(lambda build=build: build("t1", name) for build, _, _ in ROBOT_KEYS),
        *(lambda build=build: build(name) for build, _, _ in TRIAL_KEYS),
        *(lambda build=build: build(name) for build, _ in WILDCARDS),
    ]
    for build in builders:
        with pytest.raises(ConfigError, match=r"is not valid: use 1 to 64 characters of"):
            build()


def test_the_error_names_what_was_wrong() -> None:
    with pytest.raises(ConfigError) as caught:
        keys.tree_key("t1", "r/1")
    assert str(caught.value).startswith("robot id 'r/1' is not valid: use 1 to 64 characters")
    with pytest.raises(ConfigError) as caught:
        keys.tree_key("t*", "r1")
    assert str(caught.value).startswith("trial name 't*' is not valid")
    assert isinstance(caught.value, ValueError)


@pytest.mark.parametrize(
    "key",
    [
        "",
        "swarmtree",
        "swarmtree/t1",
        "swarmtree/t1/robots",
        "swarmtree/t1/robots/",
        "swarmtree/t1/robots/r1/",
        "swarmtree/t1/robots/r1/tree/extra",
        "swarmtree/t1/robots/r1/unknown",
        "swarmtree/t1/robots/*/tree",
        "swarmtree/*/robots/r1",
        "swarmtree/t1/coordinator/tree",
        "swarmtree/t1/coordinators",
        "other/t1/robots/r1",
        "/swarmtree/t1/robots/r1",
        "swarmtree//robots/r1",
    ],
)
def test_parse_refuses_what_is_not_a_concrete_key_of_the_service(key: str) -> None:
    with pytest.raises(ConfigError):
        keys.parse_key(key)


@given(trial=names, robot=names)
def test_every_built_key_parses_back(trial: str, robot: str) -> None:
    for build, _, kind in ROBOT_KEYS:
        assert keys.parse_key(build(trial, robot)) == (trial, robot, kind)
    for trial_build, _, kind in TRIAL_KEYS:
        assert keys.parse_key(trial_build(trial)) == (trial, None, kind)
