"""Every Zenoh key expression of the swarmtree service, built and parsed in one place.

The service lives under ``swarmtree/<trial>/``; a trial is one run of the
service (its robots and its coordinator), so two trials can share a router
without seeing each other's traffic.

    swarmtree/<trial>/robots/<id>            liveliness token of a robot
    swarmtree/<trial>/robots/<id>/status     heartbeat publications of a robot
    swarmtree/<trial>/robots/<id>/tree       queryable: the robot's tree, to look at
    swarmtree/<trial>/robots/<id>/gather     queryable: the coordinator's gather of a round
    swarmtree/<trial>/robots/<id>/command    queryable: commands to the robot
    swarmtree/<trial>/robots/<id>/result     a round's tree put late (its query was gone)
    swarmtree/<trial>/robots/<id>/play       queryable of a robot playing in a hosted game
    swarmtree/<trial>/game                   liveliness token of the game host
    swarmtree/<trial>/game/info              queryable: the hosted game's description
    swarmtree/<trial>/coordinator            liveliness token of the coordinator
    swarmtree/<trial>/coordinator/status     heartbeat publications of the coordinator

Trial names and robot ids are single key chunks of ``[A-Za-z0-9][A-Za-z0-9_.-]{0,63}``:
no ``/`` (a chunk separator), no ``*``, ``$``, ``#`` or ``?`` (wildcards and
selector syntax), no leading ``@`` (Zenoh's admin space) and never empty, so
a built key is always a canonical concrete key expression.  Bad names raise
``ConfigError``.

Examples
--------
>>> tree_key("t1", "r7")
'swarmtree/t1/robots/r7/tree'
>>> parse_key("swarmtree/t1/robots/r7/tree")
KeyParts(trial='t1', robot='r7', kind='tree')
>>> robot_key("t1", "r/7")
Traceback (most recent call last):
...
swarmtree.errors.ConfigError: robot id 'r/7' is not valid: use 1 to 64 characters of \
A-Z a-z 0-9 _ . - starting with a letter or digit (no '/', '*', '$', '#', '?')
"""

from __future__ import annotations

import re
from typing import Literal, NamedTuple

from swarmtree.errors import ConfigError

ROOT = "swarmtree"
"""The first chunk of every key of the service."""

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
"""What a trial name or a robot id must match (whole)."""

KeyKind = Literal[
    "robot",
    "status",
    "tree",
    "gather",
    "command",
    "result",
    "play",
    "coordinator",
    "coordinator_status",
    "game",
    "game_info",
]
"""What a concrete key of the service is: see the module docstring."""

ROBOT_KINDS: tuple[KeyKind, ...] = ("status", "tree", "gather", "command", "result", "play")
"""The kinds of key below a robot's token, in the order they are documented."""

_VALID = (
    "use 1 to 64 characters of A-Z a-z 0-9 _ . - starting with a letter or digit"
    " (no '/', '*', '$', '#', '?')"
)


class KeyParts(NamedTuple):
    """A concrete key of the service taken apart by ``parse_key``."""

    trial: str
    """The trial name."""
    robot: str | None
    """The robot id, or None for the coordinator's keys."""
    kind: KeyKind
    """Which key of the trial this is."""


def check_name(name: str, what: str = "name") -> str:
    """Return ``name`` if it is a valid trial name or robot id, else raise ``ConfigError``.

    Parameters
    ----------
    name
        The name to check.
    what
        What the name is, for the error message ("trial name", "robot id").

    Examples
    --------
    >>> check_name("robot-3.a_b")
    'robot-3.a_b'
    >>> check_name("*", "trial name")
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: trial name '*' is not valid: use 1 to 64 characters of \
A-Z a-z 0-9 _ . - starting with a letter or digit (no '/', '*', '$', '#', '?')
    """
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        raise ConfigError(f"{what} {name!r} is not valid: {_VALID}")
    return name


def _trial(trial: str) -> str:
    return f"{ROOT}/{check_name(trial, 'trial name')}"


def _robot(trial: str, robot: str) -> str:
    return f"{_trial(trial)}/robots/{check_name(robot, 'robot id')}"


def robot_key(trial: str, robot: str) -> str:
    """The key of a robot's liveliness token: present while the robot's session is.

    Examples
    --------
    >>> robot_key("t1", "r7")
    'swarmtree/t1/robots/r7'
    """
    return _robot(trial, robot)


def status_key(trial: str, robot: str) -> str:
    """The key a robot publishes its heartbeats on.

    Examples
    --------
    >>> status_key("t1", "r7")
    'swarmtree/t1/robots/r7/status'
    """
    return f"{_robot(trial, robot)}/status"


def tree_key(trial: str, robot: str) -> str:
    """The key of a robot's tree queryable (a get returns the robot's tree).

    Examples
    --------
    >>> tree_key("t1", "r7")
    'swarmtree/t1/robots/r7/tree'
    """
    return f"{_robot(trial, robot)}/tree"


def gather_key(trial: str, robot: str) -> str:
    """The key of a robot's gather queryable: the coordinator's query for a round's tree.

    Apart from ``tree_key`` so that the access control can let only the coordinator
    ask it: a gather makes the robot stop learning until the round's result and
    raises its round, which a reader's tree query must never do.

    Examples
    --------
    >>> gather_key("t1", "r7")
    'swarmtree/t1/robots/r7/gather'
    """
    return f"{_robot(trial, robot)}/gather"


def command_key(trial: str, robot: str) -> str:
    """The key of a robot's command queryable (request/reply: the reply acknowledges).

    Examples
    --------
    >>> command_key("t1", "r7")
    'swarmtree/t1/robots/r7/command'
    """
    return f"{_robot(trial, robot)}/command"


def result_key(trial: str, robot: str) -> str:
    """The key a robot puts a round's tree on when the round's query was gone before it
    could answer (it had been stopped or cut off): the coordinator sees the late result
    and counts it as stale instead of never hearing of it.

    Examples
    --------
    >>> result_key("t1", "r7")
    'swarmtree/t1/robots/r7/result'
    """
    return f"{_robot(trial, robot)}/result"


def play_key(trial: str, robot: str) -> str:
    """The key of the queryable a robot playing in a hosted game declares: the host's
    query carries the players' turns, the robot's reply its player's move.

    Examples
    --------
    >>> play_key("t1", "r7")
    'swarmtree/t1/robots/r7/play'
    """
    return f"{_robot(trial, robot)}/play"


def game_key(trial: str) -> str:
    """The key of the game host's liveliness token.

    Examples
    --------
    >>> game_key("t1")
    'swarmtree/t1/game'
    """
    return f"{_trial(trial)}/game"


def game_info_key(trial: str) -> str:
    """The key of the game host's description queryable (players, features, actions).

    Examples
    --------
    >>> game_info_key("t1")
    'swarmtree/t1/game/info'
    """
    return f"{game_key(trial)}/info"


def coordinator_key(trial: str) -> str:
    """The key of the coordinator's liveliness token.

    Examples
    --------
    >>> coordinator_key("t1")
    'swarmtree/t1/coordinator'
    """
    return f"{_trial(trial)}/coordinator"


def coordinator_status_key(trial: str) -> str:
    """The key the coordinator publishes its heartbeats on.

    Examples
    --------
    >>> coordinator_status_key("t1")
    'swarmtree/t1/coordinator/status'
    """
    return f"{coordinator_key(trial)}/status"


def all_robots(trial: str) -> str:
    """Every robot token of a trial (``*`` is one chunk: it matches no status or tree key).

    Examples
    --------
    >>> all_robots("t1")
    'swarmtree/t1/robots/*'
    """
    return f"{_trial(trial)}/robots/*"


def all_statuses(trial: str) -> str:
    """Every robot's status key of a trial.

    Examples
    --------
    >>> all_statuses("t1")
    'swarmtree/t1/robots/*/status'
    """
    return f"{all_robots(trial)}/status"


def all_trees(trial: str) -> str:
    """Every robot's tree key of a trial.

    Examples
    --------
    >>> all_trees("t1")
    'swarmtree/t1/robots/*/tree'
    """
    return f"{all_robots(trial)}/tree"


def all_gathers(trial: str) -> str:
    """Every robot's gather key of a trial (what the coordinator's role may ask).

    Examples
    --------
    >>> all_gathers("t1")
    'swarmtree/t1/robots/*/gather'
    """
    return f"{all_robots(trial)}/gather"


def all_results(trial: str) -> str:
    """Every robot's late-result key of a trial.

    Examples
    --------
    >>> all_results("t1")
    'swarmtree/t1/robots/*/result'
    """
    return f"{all_robots(trial)}/result"


def all_plays(trial: str) -> str:
    """Every playing robot's play key of a trial (the host's one query per step).

    Examples
    --------
    >>> all_plays("t1")
    'swarmtree/t1/robots/*/play'
    """
    return f"{all_robots(trial)}/play"


def all_trials_robots() -> str:
    """Every robot token of every trial.

    Examples
    --------
    >>> all_trials_robots()
    'swarmtree/*/robots/*'
    """
    return f"{ROOT}/*/robots/*"


_COORDINATOR_KINDS: dict[tuple[str, ...], KeyKind] = {
    ("coordinator",): "coordinator",
    ("coordinator", "status"): "coordinator_status",
    ("game",): "game",
    ("game", "info"): "game_info",
}


def parse_key(key: str) -> KeyParts:
    """Take a concrete key of the service apart into (trial, robot, kind).

    Parameters
    ----------
    key
        A key as received (for example ``str(sample.key_expr)``).

    Raises
    ------
    ConfigError
        If ``key`` is not one of the service's concrete keys (the module
        docstring lists them), or names an invalid trial or robot.

    Examples
    --------
    >>> parse_key("swarmtree/t1/robots/r7")
    KeyParts(trial='t1', robot='r7', kind='robot')
    >>> parse_key("swarmtree/t1/coordinator/status")
    KeyParts(trial='t1', robot=None, kind='coordinator_status')
    >>> parse_key("swarmtree/t1/robots/*/tree")
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: robot id '*' is not valid: use 1 to 64 characters of \
A-Z a-z 0-9 _ . - starting with a letter or digit (no '/', '*', '$', '#', '?')
    """
    chunks = key.split("/") if isinstance(key, str) else []
    if len(chunks) >= 3 and chunks[0] == ROOT:
        trial = check_name(chunks[1], "trial name")
        rest = tuple(chunks[2:])
        if rest in _COORDINATOR_KINDS:
            return KeyParts(trial, None, _COORDINATOR_KINDS[rest])
        if rest[0] == "robots" and len(rest) in (2, 3):
            robot = check_name(rest[1], "robot id")
            if len(rest) == 2:
                return KeyParts(trial, robot, "robot")
            kind = rest[2]
            for known in ROBOT_KINDS:
                if kind == known:
                    return KeyParts(trial, robot, known)
    raise ConfigError(
        f"{key!r} is not a key of the service: expected {ROOT}/<trial>/robots/<id>"
        f"[/{'|'.join(ROBOT_KINDS)}], {ROOT}/<trial>/coordinator[/status] or "
        f"{ROOT}/<trial>/game[/info]"
    )
