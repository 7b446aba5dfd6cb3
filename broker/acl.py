"""The broker's access control: who may touch which key, from a roster of the trial.

A secure broker (``swarmtree broker --secure DIR --roster FILE``) knows every
participant of its trial by the common name of its certificate (``broker.pki``:
CN = ``<role>:<id>``) and grants each only what its role in the roster needs, to a
certificate of that role only.  Everything else is denied
(``default_permission: deny``), and a denial is silent: the message is dropped
at the router, the sender is not told.  A lab broker with user/password
authentication (``swarmtree broker --users FILE --roster FILE``,
``broker.usrpwd``) knows them by user name instead (``usernames``; the same
roles and rules, ``access_control(roster, match="usernames")``).

The roster
----------
A TOML file naming the trial and its participants::

    trial = "t1"                                # the trial the broker serves
    participants = [
      { id = "r1", role = "robot", player = "blue_0" },  # player: in a hosted game
      { id = "r2", role = "robot" },
      { id = "c1", role = "coordinator" },
      { id = "op", role = "reader" },           # an operator's 'agents' and 'tree get'
      { id = "host", role = "host" },           # a hosted game's host ('swarmtree game')
    ]

Ids are unique and valid robot ids (``broker.keys.check_name``); roles are
``robot``, ``coordinator``, ``reader``, ``host`` or ``broker`` (the other brokers of
a lab on several hosts, ``--peer``; a single broker needs no place).  A game's two
team coordinators (``--team``) share one coordinator identity.  ``read_roster``
refuses anything else with a one-line ``ConfigError``.

What each role may do (T the trial, r the robot's own id)
----------------------------------------------------------
robot r
    send (ingress): put its status and late results (``status_key``,
    ``result_key``), declare and answer its queryables (``tree_key``,
    ``gather_key``, ``command_key``, ``play_key``), declare its liveliness token
    (``robot_key``), and ask whether the coordinator is alive (liveliness query
    of ``coordinator_key``, which the robot's outbox does before a late result).
    receive (egress): the queries addressed to it (``all_trees(T)``, as a
    reader may ask, and its own tree, gather, command and play keys), the
    coordinator's token in answer to its liveliness query, and the declarations
    of the subscribers to statuses and results (a Zenoh client sends a put only
    when it knows of a matching subscriber: without them its heartbeats would
    never leave it).
coordinator
    send: gather the trees of a round (queries of ``gather_key(T, r)``, granted as
    ``all_gathers(T)``), query every tree (``all_trees(T)``) and send commands (a
    query of ``command_key(T, r)`` for each robot of the roster); subscribe to statuses
    and late results; watch and ask the robots' tokens; declare its own token.
    receive: the replies of trees and commands, statuses, late results, tokens.
reader
    as the coordinator, but only trees, statuses and the robots' tokens: no
    gathers (a gather stops a robot until its round's result), no commands, no
    token, no late results.
host
    a hosted game's (``swarmtree game``): send its turns to every player
    (queries of ``all_plays(T)``, and of one robot's ``play_key``), serve the
    game's description (``game_info_key``) and declare its token
    (``game_key``); receive the players' moves and the queries for the
    description.  A robot may, besides the above, ask for the description and
    whether the host is alive, and receives the host's turns and token.
broker
    another host's broker joined by ``--peer``: every message of the trial
    (``swarmtree/T/**``) both ways, and no deny rule, since it forwards what its
    own clients send in their names.  It is trusted as infrastructure: each
    broker enforces the roster on the clients connected to it.

Besides these allow rules every participant has an explicit deny rule on the
keys of every *other* participant (their tokens, queryables and publications)
for the messages that would speak in their name (put, delete, declare
queryable, reply, liveliness token): a broader allow laid over the built config
by mistake cannot let one robot pose as another.  Zenoh checks deny rules
before allow rules whatever their order in the file (``policy_decision_point``
in zenoh's ``authorization.rs``; ``tests/broker/test_acl.py`` runs both orders).

Not covered yet: a reader listing the robots of every trial (``swarmtree agents`` without
``--trial`` asks ``all_trials_robots()``, which this trial's roster does not grant).

The Zenoh 1.x schema (``access_control`` of its ``DEFAULT_CONFIG.json5``)
-------------------------------------------------------------------------
``enabled``, ``default_permission`` (allow|deny); ``rules``: ``{id, permission,
flows: [ingress|egress], messages: [...], key_exprs: [...]}`` with messages
among put, delete, declare_subscriber, query, reply, declare_queryable,
liveliness_token, liveliness_query, declare_liveliness_subscriber; ``subjects``:
``{id, cert_common_names: [...]}`` or ``{id, usernames: [...]}`` (also interfaces,
link_protocols, zids, unused here); ``policies``: ``{id, rules: [...], subjects: [...]}``.  A
rule applies to a message when one of its key expressions *includes* the
message's: a robot's allow on ``robots/r1/tree`` does not cover the
coordinator's query on ``robots/*/tree``, which is why that wildcard is
granted as it is asked.  Ingress is what a client sends to the router, egress
what the router sends to it.  Each rule here holds one flow (a rule with both
flows misbehaved when measured).

Examples
--------
>>> roster = Roster("t1", (Participant("r1", "robot"), Participant("c1", "coordinator")))
>>> acl = access_control(roster)
>>> acl["default_permission"], acl["subjects"][0]
('deny', {'id': 'r1', 'cert_common_names': ['robot:r1']})
>>> [rule["id"] for rule in acl["rules"] if rule["id"].startswith("r1/")][:2]
['r1/publish', 'r1/serve']
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from broker import keys
from swarmtree.errors import ConfigError

Role = Literal["robot", "coordinator", "reader", "host", "broker"]
"""The roles a roster may give (``broker.pki.ROLES``)."""

ROLES: tuple[Role, ...] = ("robot", "coordinator", "reader", "host", "broker")
"""Every role of a roster, in the order they are documented."""

MESSAGES: tuple[str, ...] = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
)
"""Every message kind Zenoh 1.x access control filters."""

IMPERSONATION: tuple[str, ...] = (
    "put",
    "delete",
    "declare_queryable",
    "reply",
    "liveliness_token",
)
"""The messages that speak in a key's owner's name: denied on others' keys."""

_VALID_ROLES = ", ".join(ROLES)


@dataclass(frozen=True)
class Participant:
    """One entry of the roster: a certificate's id and the role it is granted."""

    id: str
    """The participant's id: its certificate's common name."""
    role: Role
    """What it may do (module docstring)."""
    player: str = ""
    """A robot's player in the trial's hosted game (``blue_0``, ...): the game host
    started with the roster takes that player's moves from this robot only, and a team
    coordinator counts the robot in the player's team; "" binds none."""

    def __post_init__(self) -> None:
        keys.check_name(self.id, "participant id")
        if self.role not in ROLES:
            raise ConfigError(
                f"role {self.role!r} of {self.id!r} is not valid: use one of {_VALID_ROLES}"
            )
        if self.player:
            keys.check_name(self.player, "player")
            if self.role != "robot":
                raise ConfigError(f"{self.id!r} is a {self.role}: only a robot plays a player")


@dataclass(frozen=True)
class Roster:
    """The trial a broker serves and who takes part in it."""

    trial: str
    """The trial's name (``swarmtree/<trial>/...``)."""
    participants: tuple[Participant, ...]
    """Every participant, ids unique, at least one."""

    def __post_init__(self) -> None:
        keys.check_name(self.trial, "trial name")
        object.__setattr__(self, "participants", tuple(self.participants))
        if not self.participants:
            raise ConfigError("the roster names no participant: give at least one {id, role}")
        seen: set[str] = set()
        for participant in self.participants:
            if not isinstance(participant, Participant):
                raise ConfigError(f"a roster holds Participant entries, not {participant!r}")
            if participant.id in seen:
                raise ConfigError(f"id {participant.id!r} appears twice in the roster")
            seen.add(participant.id)
        players = [p.player for p in self.participants if p.player]
        if len(players) != len(set(players)):
            twice = sorted({p for p in players if players.count(p) > 1})[0]
            raise ConfigError(f"player {twice!r} is bound to two robots in the roster")

    def players(self) -> dict[str, str]:
        """Player -> the robot the roster binds to it."""
        return {p.player: p.id for p in self.participants if p.player}

    def ids(self, role: Role) -> list[str]:
        """The ids of the participants of ``role``, in roster order."""
        return [p.id for p in self.participants if p.role == role]


def parse_roster(data: Mapping[str, Any], source: str = "the roster") -> Roster:
    """A ``Roster`` from the table a roster file holds (see the module docstring).

    Raises
    ------
    ConfigError
        On a missing or unknown key, a value of the wrong type, a bad id or
        role, or a repeated id; the message names ``source`` and the entry.

    Examples
    --------
    >>> parse_roster({"trial": "t1", "participants": [{"id": "r1", "role": "robot"}]})
    Roster(trial='t1', participants=(Participant(id='r1', role='robot', player=''),))
    >>> parse_roster({"trial": "t1", "participants": [{"id": "r1", "role": "king"}]})
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: the roster: participant 1: role 'king' of 'r1' is not \
valid: use one of robot, coordinator, reader, host, broker
    """
    unknown = sorted(set(data) - {"trial", "participants"})
    if unknown:
        raise ConfigError(
            f"{source}: unknown key {unknown[0]!r}: a roster holds trial and participants"
        )
    for key in ("trial", "participants"):
        if key not in data:
            raise ConfigError(f"{source}: {key} is missing: a roster holds trial and participants")
    entries = data["participants"]
    if not isinstance(data["trial"], str):
        raise ConfigError(f"{source}: trial must be a string, not {data['trial']!r}")
    if not isinstance(entries, list):
        raise ConfigError(f"{source}: participants must be a list of {{id, role}} tables")
    participants = []
    for number, entry in enumerate(entries, start=1):
        where = f"{source}: participant {number}"
        if not isinstance(entry, dict):
            raise ConfigError(f"{where}: must be a table {{id = ..., role = ...}}, not {entry!r}")
        if not {"id", "role"} <= set(entry) <= {"id", "role", "player"}:
            raise ConfigError(
                f"{where}: has keys {sorted(entry)}: give id and role (and a robot's player)"
            )
        try:
            participants.append(Participant(entry["id"], entry["role"], entry.get("player", "")))
        except ConfigError as error:
            raise ConfigError(f"{where}: {error}") from None
    try:
        return Roster(data["trial"], tuple(participants))
    except ConfigError as error:
        raise ConfigError(f"{source}: {error}") from None


def read_roster(path: Path) -> Roster:
    """Read and check a roster file (TOML; see the module docstring).

    Raises
    ------
    ConfigError
        If the file cannot be read or is not TOML, or as ``parse_roster``; one
        line naming the file.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"cannot read the roster {path}: {error}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"the roster {path} is not TOML: {error}") from None
    return parse_roster(data, source=f"the roster {path}")


def _rule(
    rule_id: str, permission: str, flow: str, messages: Sequence[str], key_exprs: Sequence[str]
) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": permission,
        "flows": [flow],
        "messages": list(messages),
        "key_exprs": list(key_exprs),
    }


_ROBOT_KEYS: tuple[Callable[[str, str], str], ...] = (
    keys.robot_key,
    keys.status_key,
    keys.tree_key,
    keys.gather_key,
    keys.command_key,
    keys.result_key,
    keys.play_key,
)


def owned_keys(roster: Roster, participant: Participant) -> list[str]:
    """The keys that speak in ``participant``'s name: a robot's token and every key
    below it, the coordinator's token and status; a reader owns none.

    Examples
    --------
    >>> coordinator = Participant("c", "coordinator")
    >>> owned_keys(Roster("t1", (coordinator,)), coordinator)
    ['swarmtree/t1/coordinator', 'swarmtree/t1/coordinator/status']
    """
    trial = roster.trial
    if participant.role == "robot":
        return [key(trial, participant.id) for key in _ROBOT_KEYS]
    if participant.role == "coordinator":
        return [keys.coordinator_key(trial), keys.coordinator_status_key(trial)]
    if participant.role == "host":
        return [keys.game_key(trial), keys.game_info_key(trial)]
    return []


def _robot_rules(trial: str, robot: str) -> list[dict[str, Any]]:
    own_queryables = [
        keys.tree_key(trial, robot),
        keys.gather_key(trial, robot),
        keys.command_key(trial, robot),
        keys.play_key(trial, robot),
    ]
    return [
        _rule(
            f"{robot}/publish",
            "allow",
            "ingress",
            ["put"],
            [keys.status_key(trial, robot), keys.result_key(trial, robot)],
        ),
        _rule(f"{robot}/serve", "allow", "ingress", ["declare_queryable", "reply"], own_queryables),
        _rule(
            f"{robot}/token",
            "allow",
            "ingress",
            ["liveliness_token"],
            [keys.robot_key(trial, robot)],
        ),
        _rule(
            f"{robot}/ask-coordinator",
            "allow",
            "ingress",
            ["liveliness_query"],
            [keys.coordinator_key(trial), keys.game_key(trial)],
        ),
        _rule(f"{robot}/ask-game", "allow", "ingress", ["query"], [keys.game_info_key(trial)]),
        _rule(f"{robot}/game", "allow", "egress", ["reply"], [keys.game_info_key(trial)]),
        _rule(
            f"{robot}/queries-to-it",
            "allow",
            "egress",
            ["query"],
            [keys.all_trees(trial), keys.all_plays(trial), *own_queryables],
        ),
        _rule(
            f"{robot}/coordinator-token",
            "allow",
            "egress",
            ["liveliness_token"],
            [keys.coordinator_key(trial), keys.game_key(trial)],
        ),
        _rule(
            f"{robot}/its-subscribers",
            "allow",
            "egress",
            ["declare_subscriber"],
            [
                keys.all_statuses(trial),
                keys.all_results(trial),
                keys.status_key(trial, robot),
                keys.result_key(trial, robot),
            ],
        ),
    ]


def _host_rules(trial: str, who: str) -> list[dict[str, Any]]:
    return [
        _rule(f"{who}/turns", "allow", "ingress", ["query"], [keys.all_plays(trial)]),
        _rule(f"{who}/moves", "allow", "egress", ["reply"], [keys.all_plays(trial)]),
        _rule(
            f"{who}/serve",
            "allow",
            "ingress",
            ["declare_queryable", "reply"],
            [keys.game_info_key(trial)],
        ),
        _rule(f"{who}/asked", "allow", "egress", ["query"], [keys.game_info_key(trial)]),
        _rule(f"{who}/token", "allow", "ingress", ["liveliness_token"], [keys.game_key(trial)]),
    ]


def _broker_rules(trial: str, who: str) -> list[dict[str, Any]]:
    everything = [f"{keys.ROOT}/{keys.check_name(trial, 'trial name')}/**"]
    return [
        _rule(f"{who}/forward-in", "allow", "ingress", list(MESSAGES), everything),
        _rule(f"{who}/forward-out", "allow", "egress", list(MESSAGES), everything),
    ]


def _reader_rules(trial: str, who: str) -> list[dict[str, Any]]:
    return [
        _rule(f"{who}/ask-trees", "allow", "ingress", ["query"], [keys.all_trees(trial)]),
        _rule(
            f"{who}/watch-status",
            "allow",
            "ingress",
            ["declare_subscriber"],
            [keys.all_statuses(trial)],
        ),
        _rule(
            f"{who}/watch-robots",
            "allow",
            "ingress",
            ["liveliness_query", "declare_liveliness_subscriber"],
            [keys.all_robots(trial)],
        ),
        _rule(f"{who}/trees", "allow", "egress", ["reply"], [keys.all_trees(trial)]),
        _rule(f"{who}/statuses", "allow", "egress", ["put"], [keys.all_statuses(trial)]),
        _rule(f"{who}/robots", "allow", "egress", ["liveliness_token"], [keys.all_robots(trial)]),
    ]


def _coordinator_rules(trial: str, who: str, robots: Sequence[str]) -> list[dict[str, Any]]:
    commands = [keys.command_key(trial, robot) for robot in robots]
    rules = _reader_rules(trial, who)
    rules.append(_rule(f"{who}/gather", "allow", "ingress", ["query"], [keys.all_gathers(trial)]))
    rules.append(_rule(f"{who}/gathered", "allow", "egress", ["reply"], [keys.all_gathers(trial)]))
    if commands:
        rules.append(_rule(f"{who}/command", "allow", "ingress", ["query"], commands))
        rules.append(_rule(f"{who}/acks", "allow", "egress", ["reply"], commands))
    return [
        *rules,
        _rule(
            f"{who}/watch-results",
            "allow",
            "ingress",
            ["declare_subscriber"],
            [keys.all_results(trial)],
        ),
        _rule(f"{who}/results", "allow", "egress", ["put"], [keys.all_results(trial)]),
        _rule(
            f"{who}/token", "allow", "ingress", ["liveliness_token"], [keys.coordinator_key(trial)]
        ),
    ]


def rules_of(roster: Roster, participant: Participant) -> list[dict[str, Any]]:
    """The Zenoh rules of one participant: its allow rules, then its deny rule.

    Every rule holds one flow and one permission; its id is ``<participant id>/<what>``.
    """
    trial = roster.trial
    if participant.role == "broker":
        return _broker_rules(trial, participant.id)
    if participant.role == "robot":
        rules = _robot_rules(trial, participant.id)
    elif participant.role == "coordinator":
        rules = _coordinator_rules(trial, participant.id, roster.ids("robot"))
    elif participant.role == "host":
        rules = _host_rules(trial, participant.id)
    else:
        rules = _reader_rules(trial, participant.id)
    others = [
        key
        for other in roster.participants
        if other.id != participant.id
        for key in owned_keys(roster, other)
    ]
    if others:
        rules.append(
            _rule(f"{participant.id}/not-others", "deny", "ingress", IMPERSONATION, others)
        )
    return rules


def publish_limits(roster: Roster, freq: float) -> list[dict[str, Any]]:
    """The router's ``downsampling`` settings: at most ``freq`` puts a second forwarded
    on each key a roster's robot (or its coordinator) publishes on, per link.

    One rule per concrete key, not one wildcard rule: Zenoh keeps one clock per rule
    and link, and a peer broker's link carries every robot of its host, so a wildcard
    would make them share one allowance.  The limit is Zenoh's: a put less than
    ``1 / freq`` s after the last one forwarded on its key is dropped at the router,
    uncounted (the coordinator's own limiter, ``broker.ratelimit``, counts what passes).
    Ingress only: what a router forwards has been limited where it came in.

    Raises
    ------
    ConfigError
        If ``freq`` is not positive and finite.

    Examples
    --------
    >>> roster = Roster("t1", (Participant("r1", "robot"),))
    >>> [rule["key_expr"] for rule in publish_limits(roster, 50.0)[0]["rules"]]
    ['swarmtree/t1/robots/r1/status', 'swarmtree/t1/robots/r1/result']
    """
    if not math.isfinite(freq) or freq <= 0:
        raise ConfigError(f"a publish limit is a positive number of puts a second, not {freq}")
    published = [
        key
        for robot in roster.ids("robot")
        for key in (keys.status_key(roster.trial, robot), keys.result_key(roster.trial, robot))
    ]
    if roster.ids("coordinator"):
        published.append(keys.coordinator_status_key(roster.trial))
    if not published:
        return []
    return [
        {
            "id": "publish-limit",
            "flows": ["ingress"],
            "messages": ["put"],
            "rules": [{"key_expr": key, "freq": float(freq)} for key in published],
        }
    ]


SUBJECT_MATCHES: tuple[str, ...] = ("cert_common_names", "usernames")
"""How a subject names a participant: by its certificate's CN (``--secure``) or by
its user name (``--users``, ``broker.usrpwd``)."""


def access_control(roster: Roster, match: str = "cert_common_names") -> dict[str, Any]:
    """The router's ``access_control`` settings for ``roster`` (module docstring).

    One subject per participant (its id, matched by ``match``: the common name
    of its certificate, or its user name of user/password authentication),
    its rules (``rules_of``) and one policy joining them.  The rules are the
    same whatever ``match``.  A client whose certificate or user names no
    participant matches no subject and gets the default: deny.

    Raises
    ------
    ConfigError
        If ``match`` is not one of ``SUBJECT_MATCHES``.

    Examples
    --------
    >>> roster = Roster("t1", (Participant("r1", "robot"),))
    >>> access_control(roster, match="usernames")["subjects"]
    [{'id': 'r1', 'usernames': ['r1']}]
    """
    if match not in SUBJECT_MATCHES:
        raise ConfigError(
            f"a subject is matched by one of {', '.join(SUBJECT_MATCHES)}, not {match!r}"
        )
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for participant in roster.participants:
        own = rules_of(roster, participant)
        rules.extend(own)
        # A certificate's CN names its role with its id: the roster's role must be the
        # certificate's, or the subject matches nothing (a reader's cert for a robot's id).
        name = (
            f"{participant.role}:{participant.id}"
            if match == "cert_common_names"
            else participant.id
        )
        subjects.append({"id": participant.id, match: [name]})
        policies.append(
            {
                "id": participant.id,
                "rules": [rule["id"] for rule in own],
                "subjects": [participant.id],
            }
        )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
