"""The secure broker's access control (``broker.acl``) with a real router and real certificates.

The roster parser and the built rules are checked as data.  The
``integration`` tests open the router's session in this process from the
settings the broker process builds (``broker.broker.settings_of`` of a
``BrokerConf`` with ``secure`` and ``roster``), listening on
``tls/127.0.0.1:<free port>``, and client sessions holding certificates made
in the test's temporary directory: robots ``a`` and ``b``, the coordinator
``c1`` and the reader ``op``.  Every wait is bounded and every session closed.

How "not delivered" is shown without waiting for a timeout
-----------------------------------------------------------
Zenoh's access control drops a denied message silently.  Each test sends the
forbidden message first and then, on the same session, an allowed one (the
positive control).  The router handles a session's messages in order and
forwards what it lets through to each link in order, so once the allowed
message (or something caused by it) has arrived, the forbidden one would have
arrived before it had it been let through.  A subscriber on ``**`` of the
router's own session (the "tap", which no access control filters) sees what
passed the router's ingress, wherever it was going.

Two additions to the built rules, for the tests only
-----------------------------------------------------
visibility
    A Zenoh client sends a put only when it knows of a subscriber matching it,
    so a robot that has not heard of one never even sends a forbidden put, and
    the router's deny would go untested.  A hostile client would not hold back:
    the robots are shown every subscriber declaration (egress
    ``declare_subscriber`` on ``**``), the tap's included, and the tests wait
    until the robot knows of one before putting.  This only adds declarations
    sent *to* the robots; it grants nothing they send.
careless allow (variants ``allow-before-deny`` and ``deny-before-allow``)
    With ``default_permission: deny`` a forbidden message is denied whether or
    not a deny rule names it, so the order of allow and deny rules could not
    show.  These variants add an overlapping allow: robots may send every
    message that speaks in a key's name (``broker.acl.IMPERSONATION``) on the
    whole trial.  Now only the built deny rules (``<id>/not-others``) stand
    between robot ``a`` and the keys of ``b`` and of the coordinator, and the
    two variants put the allow rules (and the careless policy) before the deny
    rules, or after them.  Zenoh keeps allow and deny rules in separate trees
    and checks deny first (``policy_decision_point`` in zenoh's
    ``authorization.rs``), so the order cannot matter; the variants show it on
    the installed Zenoh.  The variant ``as-built`` runs the built rules with
    only the visibility rule added.
"""

from __future__ import annotations

import contextlib
import re
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from broker import acl, config, keys, pki, secure
from broker.broker import BrokerConf, settings_of
from broker.pki import Identity
from swarmtree.errors import ConfigError
from tests.broker.service import LISTENING, cli_args, free_port, process, wait_until

TRIAL = "t1"
OTHER_TRIAL = "t2"

ROSTER = f"""\
# the roster of the tests: two robots, the coordinator and an operator
trial = "{TRIAL}"
participants = [
  {{ id = "a", role = "robot" }},
  {{ id = "b", role = "robot" }},
  {{ id = "c1", role = "coordinator" }},
  {{ id = "op", role = "reader" }},
]
"""

BOUND_S = 5.0
"""How long a test waits for what must arrive (the machine may be loaded)."""

GET_TIMEOUT_S = 1.0
"""How long one get waits for replies (a denied get ends at once: the router answers none)."""


# --- the roster -------------------------------------------------------------------------


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "roster.toml"
    path.write_text(text)
    return path


def test_read_roster_reads_trial_and_participants(tmp_path: Path) -> None:
    roster = acl.read_roster(_write(tmp_path, ROSTER))
    assert roster.trial == TRIAL
    assert [(p.id, p.role) for p in roster.participants] == [
        ("a", "robot"),
        ("b", "robot"),
        ("c1", "coordinator"),
        ("op", "reader"),
    ]
    assert roster.ids("robot") == ["a", "b"]


def test_the_roster_may_use_an_array_of_tables(tmp_path: Path) -> None:
    text = 'trial = "t1"\n[[participants]]\nid = "r1"\nrole = "robot"\n'
    assert acl.read_roster(_write(tmp_path, text)) == acl.Roster(
        "t1", (acl.Participant("r1", "robot"),)
    )


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("trial = ", "is not TOML"),
        ("participants = []", "trial is missing"),
        ('trial = "t1"', "participants is missing"),
        ('trial = "t1"\nparticipants = []\nsecret = 1', "unknown key 'secret'"),
        ("trial = 1\nparticipants = []", "trial must be a string"),
        ('trial = "t1"\nparticipants = "a"', "participants must be a list"),
        ('trial = "t1"\nparticipants = []', "names no participant"),
        ('trial = "t/1"\nparticipants = [{id = "a", role = "robot"}]', "trial name 't/1'"),
        ('trial = "t1"\nparticipants = ["a"]', "participant 1: must be a table"),
        ('trial = "t1"\nparticipants = [{id = "a"}]', "participant 1: has keys ['id']"),
        (
            'trial = "t1"\nparticipants = [{id = "a", role = "robot", x = 1}]',
            "give id and role (and a robot's player)",
        ),
        ('trial = "t1"\nparticipants = [{id = "*", role = "robot"}]', "participant id '*'"),
        ('trial = "t1"\nparticipants = [{id = 7, role = "robot"}]', "participant id 7"),
        (
            'trial = "t1"\nparticipants = [{id = "a", role = "robot"}, {id = "b", role = "king"}]',
            "participant 2: role 'king' of 'b' is not valid: use one of robot, coordinator, reader,"
            " host, broker",
        ),
        (
            'trial = "t1"\nparticipants = [{id = "a", role = "robot"}, {id = "a", role = "x"}]',
            "role 'x' of 'a'",
        ),
        (
            'trial = "t"\nparticipants = [{id = "a", role = "robot"}, {id = "a", role = "reader"}]',
            "id 'a' appears twice",
        ),
    ],
)
def test_a_bad_roster_is_refused_with_one_line_naming_the_file(
    tmp_path: Path, text: str, says: str
) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as caught:
        acl.read_roster(path)
    message = str(caught.value)
    assert says in message
    assert str(path) in message
    assert "\n" not in message


def test_a_missing_roster_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"cannot read the roster .*absent\.toml"):
        acl.read_roster(tmp_path / "absent.toml")


# --- the rules as data ------------------------------------------------------------------


@pytest.fixture(scope="module")
def roster() -> acl.Roster:
    return acl.parse_roster(
        {
            "trial": TRIAL,
            "participants": [
                {"id": "a", "role": "robot"},
                {"id": "b", "role": "robot"},
                {"id": "c1", "role": "coordinator"},
                {"id": "op", "role": "reader"},
            ],
        }
    )


def _granted(access: dict[str, Any], who: str, permission: str = "allow") -> set[tuple[str, ...]]:
    """(flow, message, key) of every rule of ``who``'s policy with ``permission``."""
    (policy,) = [p for p in access["policies"] if p["subjects"] == [who]]
    rules = {rule["id"]: rule for rule in access["rules"]}
    return {
        (flow, message, key)
        for rule_id in policy["rules"]
        if rules[rule_id]["permission"] == permission
        for flow in rules[rule_id]["flows"]
        for message in rules[rule_id]["messages"]
        for key in rules[rule_id]["key_exprs"]
    }


def test_the_access_control_denies_by_default_with_one_subject_per_cn(
    roster: acl.Roster,
) -> None:
    access = acl.access_control(roster)
    assert (access["enabled"], access["default_permission"]) == (True, "deny")
    # A certificate's CN is <role>:<id>: a subject grants its roster role to that role only.
    assert access["subjects"] == [
        {"id": who, "cert_common_names": [f"{role}:{who}"]}
        for who, role in (("a", "robot"), ("b", "robot"), ("c1", "coordinator"), ("op", "reader"))
    ]
    ids = [rule["id"] for rule in access["rules"]]
    assert len(ids) == len(set(ids))
    assert sorted(i for p in access["policies"] for i in p["rules"]) == sorted(ids)
    for rule in access["rules"]:
        assert len(rule["flows"]) == 1  # a rule with both flows misbehaved: one each
        assert set(rule["messages"]) <= set(acl.MESSAGES)
        # Every key is one the service uses (keys.py built it): parse_key or a wildcard of it.
        for key in rule["key_exprs"]:
            if "*" not in key:
                assert keys.parse_key(key).trial == TRIAL
    # Zenoh accepts it (it validates every field and rule reference when opening;
    # here at least the schema).
    settings = config.router_settings(["tls/127.0.0.1:0"], extra={"access_control": access})
    config.to_config(settings)


def test_a_robot_may_speak_only_under_its_own_keys(roster: acl.Roster) -> None:
    access = acl.access_control(roster)
    sent = {(m, k) for flow, m, k in _granted(access, "a") if flow == "ingress"}
    assert sent == {
        ("put", keys.status_key(TRIAL, "a")),
        ("put", keys.result_key(TRIAL, "a")),
        *{
            (m, key(TRIAL, "a"))
            for m in ("declare_queryable", "reply")
            for key in (keys.tree_key, keys.gather_key, keys.command_key, keys.play_key)
        },
        ("liveliness_token", keys.robot_key(TRIAL, "a")),
        ("liveliness_query", keys.coordinator_key(TRIAL)),
        # a player of a hosted game: is its host alive, and what is the game
        ("liveliness_query", keys.game_key(TRIAL)),
        ("query", keys.game_info_key(TRIAL)),
    }
    received = {(m, k) for flow, m, k in _granted(access, "a") if flow == "egress"}
    assert ("query", keys.all_trees(TRIAL)) in received  # as the coordinator asks
    assert ("query", keys.command_key(TRIAL, "a")) in received
    assert not any(k.startswith(keys.robot_key(TRIAL, "b")) for _, k in received)
    denied = _granted(access, "a", "deny")
    assert ("ingress", "put", keys.status_key(TRIAL, "b")) in denied
    assert ("ingress", "liveliness_token", keys.coordinator_key(TRIAL)) in denied
    assert not any(k.startswith(keys.robot_key(TRIAL, "a")) for _, _, k in denied)


def test_the_coordinator_commands_and_the_reader_does_not(roster: acl.Roster) -> None:
    access = acl.access_control(roster)
    coordinator, reader = _granted(access, "c1"), _granted(access, "op")
    for robot in ("a", "b"):
        assert ("ingress", "query", keys.command_key(TRIAL, robot)) in coordinator
        assert not any(key == keys.command_key(TRIAL, robot) for _, _, key in reader)
    for granted in (coordinator, reader):
        assert ("ingress", "query", keys.all_trees(TRIAL)) in granted
        assert ("ingress", "declare_subscriber", keys.all_statuses(TRIAL)) in granted
    # Only the coordinator gathers: a gather stops a robot until its round's result.
    assert ("ingress", "query", keys.all_gathers(TRIAL)) in coordinator
    assert not any("gather" in key for _, _, key in reader)
    assert reader < coordinator
    assert not any(m in acl.IMPERSONATION and f == "ingress" for f, m, _ in reader)


def test_the_broker_builds_tls_with_the_rosters_access_control(tmp_path: Path) -> None:
    directory = tmp_path / "pki"
    pki.init_ca(directory)
    pki.issue(directory, role="broker", id="b1")
    roster_file = _write(tmp_path, ROSTER)
    conf = BrokerConf(
        listen=("tls/127.0.0.1:0",), secure=directory, secure_id="b1", roster=roster_file
    )
    settings = settings_of(conf)
    assert settings["access_control"] == acl.access_control(acl.read_roster(roster_file))
    assert settings["transport"]["link"]["protocols"] == ["tls"]
    assert settings["transport"]["link"]["tls"]["enable_mtls"] is True
    with pytest.raises(ConfigError, match="is not a TLS endpoint"):
        settings_of(BrokerConf(secure=directory, secure_id="b1", roster=roster_file))
    with pytest.raises(ConfigError, match=r"broker-b9\.pem"):
        settings_of(
            BrokerConf(
                listen=("tls/127.0.0.1:0",), secure=directory, secure_id="b9", roster=roster_file
            )
        )


def test_the_broker_limits_each_robot_key_from_the_roster(tmp_path: Path) -> None:
    """One downsampling rule per key a robot publishes on (not one wildcard: a peer
    broker's link carries many robots), ingress only, and none with ``publish_limit`` 0."""
    directory = tmp_path / "pki"
    pki.init_ca(directory)
    pki.issue(directory, role="broker", id="b1")
    roster_file = _write(tmp_path, ROSTER)

    def built(limit: float) -> dict[str, Any]:
        return settings_of(
            BrokerConf(listen=("tls/127.0.0.1:0",), secure=directory, secure_id="b1",
                       roster=roster_file, publish_limit=limit)
        )  # fmt: skip

    (item,) = built(12.5)["downsampling"]
    assert (item["flows"], item["messages"]) == (["ingress"], ["put"])
    assert {rule["freq"] for rule in item["rules"]} == {12.5}
    assert [rule["key_expr"] for rule in item["rules"]] == [
        keys.status_key(TRIAL, "a"),
        keys.result_key(TRIAL, "a"),
        keys.status_key(TRIAL, "b"),
        keys.result_key(TRIAL, "b"),
        keys.coordinator_status_key(TRIAL),
    ]
    assert "downsampling" not in built(0)
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="--publish-limit is a number of puts a second"):
            BrokerConf(publish_limit=bad)


# --- a real router ----------------------------------------------------------------------


@dataclass(frozen=True)
class Lab:
    """The PKI and roster of the integration tests."""

    directory: Path
    roster: Path
    identities: dict[str, Identity]


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Lab:
    directory = tmp_path_factory.mktemp("pki")
    pki.init_ca(directory, force=True)
    pki.issue(directory, role="broker", id="b1")
    identities = {
        who: pki.issue(directory, role=role, id=who)
        for who, role in (("a", "robot"), ("b", "robot"), ("c1", "coordinator"), ("op", "reader"))
    }
    roster = directory.parent / "roster.toml"
    roster.write_text(ROSTER)
    return Lab(directory, roster, identities)


VARIANTS = ("as-built", "allow-before-deny", "deny-before-allow")

_VISIBILITY = {
    "id": "test/visibility",
    "permission": "allow",
    "flows": ["egress"],
    "messages": ["declare_subscriber"],
    "key_exprs": ["**"],
}

_CARELESS = {
    "id": "test/careless",
    "permission": "allow",
    "flows": ["ingress"],
    "messages": list(acl.IMPERSONATION),
    "key_exprs": [f"{keys.ROOT}/{TRIAL}/**"],
}


def with_test_rules(access: dict[str, Any], variant: str) -> dict[str, Any]:
    """``access`` with the tests' visibility rule (and for the ordered variants the
    careless allow) granted to the robots, in the variant's order (module docstring)."""
    rules = list(access["rules"])
    extra = [_VISIBILITY] if variant == "as-built" else [_VISIBILITY, _CARELESS]
    policy = {"id": "test", "rules": [r["id"] for r in extra], "subjects": ["a", "b"]}
    if variant == "as-built":
        return access | {"rules": [*rules, *extra], "policies": [*access["policies"], policy]}
    allow = [r for r in [*extra, *rules] if r["permission"] == "allow"]
    deny = [r for r in rules if r["permission"] == "deny"]
    if variant == "allow-before-deny":
        return access | {"rules": allow + deny, "policies": [policy, *access["policies"]]}
    return access | {"rules": deny + allow, "policies": [*access["policies"], policy]}


def test_the_variants_really_reorder_the_rules(roster: acl.Roster) -> None:
    access = acl.access_control(roster)
    first = with_test_rules(access, "allow-before-deny")
    last = with_test_rules(access, "deny-before-allow")
    assert first["rules"][0]["permission"] == "allow"
    assert last["rules"][0]["permission"] == "deny"
    assert first["policies"][0]["id"] == last["policies"][-1]["id"] == "test"
    key = lambda rule: rule["id"]  # noqa: E731
    assert sorted(first["rules"], key=key) == sorted(last["rules"], key=key)


@dataclass
class Broker:
    """A running secure router and what its tap has seen."""

    endpoint: str
    variant: str
    tapped: list[str]
    lock: threading.Lock

    def tap(self) -> list[str]:
        """The keys of every put that passed the router's ingress, in order."""
        with self.lock:
            return list(self.tapped)


@pytest.fixture(scope="module", params=VARIANTS)
def broker(lab: Lab, request: pytest.FixtureRequest) -> Iterator[Broker]:
    """A secure router built as the broker process builds it, with the tests' rules."""
    listen = f"tls/127.0.0.1:{free_port()}"
    conf = BrokerConf(listen=(listen,), secure=lab.directory, secure_id="b1", roster=lab.roster)
    settings = settings_of(conf)
    settings["access_control"] = with_test_rules(settings["access_control"], request.param)
    running = Broker(listen, request.param, [], threading.Lock())

    def tap(sample: zenoh.Sample) -> None:
        with running.lock:
            running.tapped.append(str(sample.key_expr))

    with zenoh.open(config.to_config(settings)) as router:
        router.declare_subscriber("**", tap)
        yield running


@contextlib.contextmanager
def member(lab: Lab, broker: Broker, who: str) -> Iterator[zenoh.Session]:
    """A client session of participant ``who`` (its own certificate), closed at exit."""
    settings = secure.client_settings(lab.identities[who], [broker.endpoint])
    with zenoh.open(config.to_config(settings)) as session:
        yield session


def until_known(session: zenoh.Session, key: str) -> None:
    """Wait until ``session`` knows of a subscriber matching ``key`` (or it would not put)."""
    with session.declare_publisher(key) as publisher:
        # Trap: zenoh's stub types matching_status as bool; it is an object with .matching.
        def known() -> bool:
            return bool(publisher.matching_status.matching)  # type: ignore[attr-defined]

        assert wait_until(known, timeout=BOUND_S), f"no subscriber of {key} became known"


def put(session: zenoh.Session, key: str, payload: bytes) -> None:
    session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)


class Inbox:
    """What a subscriber or queryable callback received, safe to read from the test."""

    def __init__(self) -> None:
        self._items: list[Any] = []
        self._lock = threading.Lock()

    def add(self, item: Any) -> None:
        with self._lock:
            self._items.append(item)

    def items(self) -> list[Any]:
        with self._lock:
            return list(self._items)


def _replies(
    session: zenoh.Session, key: str, payload: bytes = b"", timeout: float = GET_TIMEOUT_S
) -> list[tuple[str, bytes]]:
    got = session.get(key, payload=payload, timeout=timeout)
    return [(str(r.ok.key_expr), r.ok.payload.to_bytes()) for r in got if r.ok is not None]


def _serve(session: zenoh.Session, key: str, inbox: Inbox, *answers: tuple[str, bytes]) -> Any:
    """Declare a queryable on ``key`` recording each query's payload, replying ``answers``."""

    def answer(query: zenoh.Query) -> None:
        with query:
            inbox.add(b"" if query.payload is None else query.payload.to_bytes())
            for reply_key, payload in answers:
                query.reply(reply_key, payload)

    return session.declare_queryable(key, answer)


@pytest.mark.integration
def test_a_robot_publishing_another_robots_status_is_not_delivered(
    lab: Lab, broker: Broker
) -> None:
    own, other = keys.status_key(TRIAL, "a"), keys.status_key(TRIAL, "b")
    heard = Inbox()
    with member(lab, broker, "c1") as coordinator, member(lab, broker, "a") as robot:
        coordinator.declare_subscriber(
            keys.all_statuses(TRIAL), lambda s: heard.add((str(s.key_expr), bytes(s.payload)))
        )
        until_known(robot, other)
        until_known(robot, own)
        put(robot, other, b"a posing as b")
        put(robot, own, b"a's heartbeat")  # the positive control
        assert wait_until(lambda: bool(heard.items()), timeout=BOUND_S)
        assert heard.items() == [(own, b"a's heartbeat")]
    assert other not in broker.tap()


@pytest.mark.integration
def test_a_robot_publishing_outside_the_trial_is_not_delivered(lab: Lab, broker: Broker) -> None:
    own, outside = keys.status_key(TRIAL, "a"), keys.status_key(OTHER_TRIAL, "a")
    with member(lab, broker, "a") as robot:
        until_known(robot, outside)  # the tap's ** (visibility rule)
        until_known(robot, own)
        put(robot, outside, b"elsewhere")
        put(robot, own, b"here")  # the positive control
        assert wait_until(lambda: own in broker.tap(), timeout=BOUND_S)
    assert outside not in broker.tap()


@pytest.mark.integration
def test_a_robot_declaring_another_robots_tree_is_not_reached(lab: Lab, broker: Broker) -> None:
    fake, commands = Inbox(), Inbox()
    command = keys.command_key(TRIAL, "a")
    with member(lab, broker, "c1") as coordinator, member(lab, broker, "a") as robot:
        _serve(robot, keys.tree_key(TRIAL, "b"), fake, (keys.tree_key(TRIAL, "b"), b"fake"))
        # The positive control: a's own queryable, declared next, is reached.  (Not its
        # tree: a session hands a query it receives to all its matching queryables, so
        # a's own tree would let the coordinator's query of every tree reach the fake.)
        _serve(robot, command, commands, (command, b"ack"))
        assert wait_until(lambda: _replies(coordinator, command) == [(command, b"ack")], BOUND_S)
        assert _replies(coordinator, keys.all_trees(TRIAL)) == []
        assert _replies(coordinator, keys.tree_key(TRIAL, "b")) == []
    assert commands.items()
    assert fake.items() == []


@pytest.mark.integration
def test_a_robot_replying_for_another_robot_is_not_delivered(lab: Lab, broker: Broker) -> None:
    asked = Inbox()
    answers = ((keys.tree_key(TRIAL, "b"), b"b's tree, by a"), (keys.tree_key(TRIAL, "a"), b"a"))
    with member(lab, broker, "c1") as coordinator, member(lab, broker, "a") as robot:
        _serve(robot, keys.tree_key(TRIAL, "a"), asked, *answers)
        got: list[tuple[str, bytes]] = []

        def answered() -> bool:
            got[:] = _replies(coordinator, keys.all_trees(TRIAL))
            return bool(got)

        assert wait_until(answered, BOUND_S)
        # Both replies went out in order on one link; only the positive control arrived.
        assert got == [(keys.tree_key(TRIAL, "a"), b"a")]
    assert asked.items()


@pytest.mark.integration
def test_a_robot_sending_a_coordinator_command_is_not_delivered(lab: Lab, broker: Broker) -> None:
    commanded, heard = Inbox(), Inbox()
    command = keys.command_key(TRIAL, "b")
    with (
        member(lab, broker, "c1") as coordinator,
        member(lab, broker, "a") as robot,
        member(lab, broker, "b") as target,
    ):
        _serve(target, command, commanded, (command, b"ack"))
        coordinator.declare_subscriber(keys.all_statuses(TRIAL), lambda s: heard.add(1))
        # The positive control: the coordinator's command reaches b and is acknowledged.
        assert wait_until(
            lambda: _replies(coordinator, command, b"c1") == [(command, b"ack")], BOUND_S
        )
        until_known(robot, keys.status_key(TRIAL, "a"))
        before = len(commanded.items())
        # a's command ends at once with no reply (the router drops it) ...
        assert _replies(robot, command, b"a") == []
        # ... and was not forwarded: a's next message reaches the coordinator, whose
        # command then reaches b; b would have received a's before it.
        put(robot, keys.status_key(TRIAL, "a"), b"after the command")
        assert wait_until(lambda: bool(heard.items()), BOUND_S)
        # Asked once (a retry would be a second command): a get that is answered ends with
        # its answer, so the long timeout costs nothing and holds on a loaded machine.
        assert _replies(coordinator, command, b"c1", timeout=BOUND_S) == [(command, b"ack")]
        assert commanded.items()[before:] == [b"c1"]


@pytest.mark.integration
def test_a_robot_declaring_the_coordinators_token_is_not_delivered(
    lab: Lab, broker: Broker
) -> None:
    def tokens(session: zenoh.Session, key: str) -> list[str]:
        got = session.liveliness().get(key, timeout=GET_TIMEOUT_S)
        return [str(reply.ok.key_expr) for reply in got if reply.ok is not None]

    coordinator_key, own = keys.coordinator_key(TRIAL), keys.robot_key(TRIAL, "a")
    with (
        member(lab, broker, "c1") as coordinator,
        member(lab, broker, "a") as robot,
        member(lab, broker, "b") as witness,
    ):
        fake = robot.liveliness().declare_token(coordinator_key)
        token = robot.liveliness().declare_token(own)
        # The positive control: a's own token is seen; its fake one was declared first.
        assert wait_until(lambda: tokens(coordinator, keys.all_robots(TRIAL)) == [own], BOUND_S)
        assert tokens(witness, coordinator_key) == []
        # ... and the witness does see the coordinator's token once the coordinator declares it.
        real = coordinator.liveliness().declare_token(coordinator_key)
        assert wait_until(lambda: tokens(witness, coordinator_key) == [coordinator_key], BOUND_S)
        for declared in (real, token, fake):
            declared.undeclare()  # type: ignore[no-untyped-call]


@pytest.mark.integration
def test_a_reader_may_ask_trees_but_not_send_commands(lab: Lab, broker: Broker) -> None:
    received = Inbox()
    tree, command = keys.tree_key(TRIAL, "b"), keys.command_key(TRIAL, "b")
    with member(lab, broker, "op") as reader, member(lab, broker, "b") as robot:
        _serve(robot, command, received, (command, b"ack"))
        _serve(robot, tree, received, (tree, b"tree of b"))
        # The positive control: the reader's get of the trees is answered.
        assert wait_until(lambda: _replies(reader, keys.all_trees(TRIAL), b"tree") != [], BOUND_S)
        before = len(received.items())
        assert _replies(reader, command, b"command") == []
        # The reader's next get reaches b after its command would have.
        trees = _replies(reader, keys.all_trees(TRIAL), b"tree", timeout=BOUND_S)
        assert trees == [(tree, b"tree of b")]
        assert received.items()[before:] == [b"tree"]


# --- the broker process logs denials ----------------------------------------------------

ACL_LOG = "zenoh::net::routing::interceptor::access_control=trace"
"""RUST_LOG for the router: the access control's decisions, nothing else."""

_ANSI = re.compile(r"\x1b\[[0-9;]*m")


@pytest.mark.integration
def test_the_broker_process_logs_each_denial_with_the_certificates_cn(lab: Lab) -> None:
    """With RUST_LOG the broker logs each decision, denials included, on stdout.

    The puts are of string keys (no declared key expression), so the lines are
    decisions on the messages themselves, not the verdicts Zenoh computes ahead
    when a key expression is declared.
    """
    import os

    listen = f"tls/127.0.0.1:{free_port()}"
    # As an operator starts it: swarmtree broker --secure DIR --id ID --roster FILE.
    args = cli_args(
        "broker",
        "--listen",
        listen,
        "--secure",
        str(lab.directory),
        "--id",
        "b1",
        "--roster",
        str(lab.roster),
    )
    env = os.environ | {"RUST_LOG": ACL_LOG}
    own, other = keys.status_key(TRIAL, "a"), keys.status_key(TRIAL, "b")
    heard = Inbox()
    with process(args, ready=LISTENING, env=env) as router:
        running = Broker(listen, "process", [], threading.Lock())
        with member(lab, running, "c1") as coordinator, member(lab, running, "a") as robot:
            coordinator.declare_subscriber(keys.all_statuses(TRIAL), lambda s: heard.add(1))
            # As built (no visibility rule): the coordinator's subscription reaches a.
            until_known(robot, other)
            put(robot, other, b"a posing as b")
            put(robot, own, b"a's heartbeat")
            assert wait_until(lambda: bool(heard.items()), timeout=BOUND_S)
        assert heard.items() == [1]
        log = [_ANSI.sub("", line) for line in router.stdout_lines]
    assert any(line.startswith("swarmtree broker listening on tls/") for line in log)

    def logged(verdict: str, key: str) -> bool:
        pattern = re.compile(
            rf"CertCommonName\(robot:a\).* is {verdict} to Put \(ingress\) on {key}$"
        )
        return any(pattern.search(line) for line in log)

    assert logged("unauthorized", other), "\n".join(log[-20:])
    assert logged("authorized", own)


def test_a_roster_binds_players_to_robots_once_each() -> None:
    """Issue 26 item 4: the roster binds a hosted game's players to robots (``player``),
    a robot's only, each player once."""
    bound = acl.parse_roster(
        {
            "trial": TRIAL,
            "participants": [
                {"id": "a", "role": "robot", "player": "blue_0"},
                {"id": "b", "role": "robot"},
            ],
        }
    )
    assert bound.players() == {"blue_0": "a"}
    for entries, message in (
        ([{"id": "a", "role": "robot", "player": "blue_0"},
          {"id": "b", "role": "robot", "player": "blue_0"}], "'blue_0' is bound to two robots"),
        ([{"id": "op", "role": "reader", "player": "blue_0"}], "only a robot plays a player"),
        ([{"id": "a", "role": "robot", "team": "blue"}], "give id and role"),
    ):  # fmt: skip
        with pytest.raises(ConfigError, match=message):
            acl.parse_roster({"trial": TRIAL, "participants": entries})


def test_a_team_coordinator_with_the_roster_ignores_the_team_a_heartbeat_declares(
    tmp_path: Path,
) -> None:
    """The coordinator of team blue counts the robots the roster binds to blue players,
    whatever team their heartbeats name; without the roster it believes the heartbeats."""
    import io
    import time

    from broker import wire
    from broker.coordinator import Coordinator, CoordinatorConf, Seen

    path = tmp_path / "roster.toml"
    path.write_text(
        f'trial = "{TRIAL}"\nparticipants = [\n'
        '  { id = "a", role = "robot", player = "blue_0" },\n'
        '  { id = "b", role = "robot", player = "red_0" },\n]\n'
    )

    def seen(robot: str, team: str) -> Seen:
        status = wire.Status(
            robot=robot, trial=TRIAL, learner="sarsa", criterion=None, pid=1, episode=1,
            steps=1, leaves=1, round=0, state="learning", version=1, seq=1,
            sent=time.time(), progress_at=None, recent={"episodes": 1.0}, team=team,
        )  # fmt: skip
        return Seen(live=True, status=status)

    for roster, expected in ((path, ["a"]), (None, ["b"])):
        conf = CoordinatorConf(trial=TRIAL, out=tmp_path / str(roster is None), team="blue",
                               roster=roster)  # fmt: skip
        coordinator = Coordinator(conf, None, io.StringIO())  # type: ignore[arg-type]
        coordinator.robots = {"a": seen("a", "red"), "b": seen("b", "blue")}  # b lies
        assert coordinator.live() == expected
