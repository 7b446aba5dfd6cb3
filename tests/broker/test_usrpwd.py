"""User/password authentication (issue 13, test 1, second half): files, settings, a real broker.

The first tests check ``broker.usrpwd`` and the broker's configuration without
a network.  The service tests run a real ``swarmtree broker --users FILE
--roster FILE`` for the module on ``tcp/127.0.0.1:<free port>``, with Zenoh's
handshake log on (``RUST_LOG=zenoh_transport::unicast::establishment::accept=debug``)
so that the broker's side of each refusal can be read from its stdout.
Clients are real Zenoh sessions opened by ``broker.session.open_client`` (what
every swarmtree client uses) and, last, the ``swarmtree agent`` and ``swarmtree
agents`` commands.  Every refusal has its control: the same session with the
right password opens, and a message the ACL drops is shown deliverable when its
owner sends it.  Every wait is bounded; every process is stopped by its pid.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from broker import acl, keys, usrpwd
from broker.broker import BrokerConf, check_exposure, settings_of
from broker.session import BrokerRefused, BrokerUnreachable, open_client
from swarmtree.errors import ConfigError
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    agent_args,
    agent_ready,
    cli_args,
    free_port,
    process,
    wait_until,
)
from tests.broker.test_service_cli import one_error_line, swarmtree

TRIAL = "lab"

ROSTER = f"""\
trial = "{TRIAL}"
participants = [
  {{ id = "r1", role = "robot" }},
  {{ id = "r2", role = "robot" }},
  {{ id = "coordinator", role = "coordinator" }},
  {{ id = "op", role = "reader" }},
]
"""

USERS = ("r1", "r2", "coordinator", "op")

HANDSHAKE_LOG = "zenoh_transport::unicast::establishment::accept=debug"
"""The Zenoh log target where a router says why it refused a link."""

DELIVERY_TIMEOUT_S = 5.0
"""How long a put may take to reach a subscriber through the broker."""

SILENCE_S = 1.5
"""How long a dropped put is waited for (it must not arrive), after a delivered one."""


def _users_dir(tmp_path: Path) -> Path:
    for user in USERS:
        usrpwd.add_user(tmp_path / "users.txt", user)
    (tmp_path / "roster.toml").write_text(ROSTER)
    return tmp_path


# ---------------------------------------------------------------- files and settings


def _mode(path: Path) -> int:
    return path.stat().st_mode & 0o777


def test_add_user_writes_a_random_password_to_two_private_files(tmp_path: Path) -> None:
    old = os.umask(0o022)  # the modes must not depend on it
    try:
        first = usrpwd.add_user(tmp_path / "users.txt", "r1")
        second = usrpwd.add_user(tmp_path / "users.txt", "r2")
    finally:
        os.umask(old)
    assert (first, second) == (tmp_path / "r1.password", tmp_path / "r2.password")
    users = usrpwd.read_users(tmp_path / "users.txt")
    assert users == {"r1": usrpwd.read_password(first), "r2": usrpwd.read_password(second)}
    assert users["r1"] != users["r2"] and len(users["r1"]) == 32
    assert {_mode(tmp_path / name) for name in ("users.txt", "r1.password", "r2.password")} == {
        0o600
    }


def test_add_user_refuses_an_existing_user_unless_forced(tmp_path: Path) -> None:
    path = usrpwd.add_user(tmp_path / "users.txt", "r1")
    before = usrpwd.read_password(path)
    with pytest.raises(ConfigError, match=r"user 'r1' is already in .*: pass --force"):
        usrpwd.add_user(tmp_path / "users.txt", "r1")
    usrpwd.add_user(tmp_path / "users.txt", "r1", force=True)
    after = usrpwd.read_password(path)
    assert after != before and usrpwd.read_users(tmp_path / "users.txt") == {"r1": after}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("r1 secret\n", "line 1: not user:password"),
        ("r1:a\nr1:b\n", "line 2: user 'r1' appears twice"),
        ("r1:\n", "line 1: the password is empty"),
        ("r1: padded\n", "line 1: the password begins or ends with blanks"),
        ("r/1:pw\n", "line 1: user name 'r/1' is not valid"),
        ("\n\n", "names no user"),
    ],
)
def test_a_bad_users_file_is_refused_naming_the_line_not_the_password(
    tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "users.txt"
    path.write_text(text)
    path.chmod(0o600)
    with pytest.raises(ConfigError, match=re.escape(message)) as error:
        usrpwd.read_users(path)
    assert "secret" not in str(error.value) and "padded" not in str(error.value)


@pytest.mark.parametrize("reader", [usrpwd.read_users, usrpwd.read_password])
def test_a_file_other_users_can_read_is_refused(tmp_path: Path, reader: object) -> None:
    path = tmp_path / "secret"
    path.write_text("r1:pw\n")
    path.chmod(0o644)
    with pytest.raises(ConfigError, match=r"readable by other users \(mode 0644\): chmod 600"):
        reader(path)  # type: ignore[operator]
    path.chmod(0o600)
    reader(path)  # type: ignore[operator]  # the control: the same file, private, is read


def test_the_acl_by_user_name_has_the_same_rules_as_by_certificate() -> None:
    roster = acl.parse_roster(
        {
            "trial": TRIAL,
            "participants": [{"id": "r1", "role": "robot"}, {"id": "op", "role": "reader"}],
        }
    )
    by_cn, by_user = acl.access_control(roster), acl.access_control(roster, match="usernames")
    assert by_user["rules"] == by_cn["rules"] and by_user["policies"] == by_cn["policies"]
    assert by_user["subjects"] == [
        {"id": "r1", "usernames": ["r1"]},
        {"id": "op", "usernames": ["op"]},
    ]
    with pytest.raises(ConfigError, match="matched by one of cert_common_names, usernames"):
        acl.access_control(roster, match="zids")


def test_the_broker_settings_hold_the_users_file_and_the_acl_by_user_name(tmp_path: Path) -> None:
    lab = _users_dir(tmp_path)
    conf = BrokerConf(
        listen=("tcp/127.0.0.1:0",), users=lab / "users.txt", roster=lab / "roster.toml"
    )
    settings = settings_of(conf)
    auth = settings["transport"]["auth"]["usrpwd"]
    assert auth == {"dictionary_file": str((lab / "users.txt").absolute())}
    subjects = settings["access_control"]["subjects"]
    assert [s["usernames"] for s in subjects] == [[u] for u in USERS]
    assert settings["access_control"]["default_permission"] == "deny"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"roster": None}, "--users FILE needs --roster FILE"),
        ({"secure": Path("pki"), "secure_id": "b1"}, "--users contradicts --secure"),
        ({"listen": ("tls/127.0.0.1:0",)}, "--users serves tcp/ endpoints, not tls/127.0.0.1:0"),
        ({"secure_id": "b1"}, "takes no --id"),
    ],
)
def test_the_broker_refuses_users_with_a_wrong_companion(
    tmp_path: Path, kwargs: dict[str, object], message: str
) -> None:
    given: dict[str, object] = {
        "listen": ("tcp/127.0.0.1:0",),
        "users": tmp_path / "users.txt",
        "roster": tmp_path / "roster.toml",
    }
    with pytest.raises(ConfigError, match=re.escape(message)):
        BrokerConf(**(given | kwargs))  # type: ignore[arg-type]


def test_a_users_broker_beyond_loopback_still_needs_insecure(tmp_path: Path) -> None:
    lab = _users_dir(tmp_path)
    files = {"users": lab / "users.txt", "roster": lab / "roster.toml"}
    exposed = BrokerConf(listen=("tcp/0.0.0.0:0",), **files)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"with --users alone: .* give --insecure"):
        check_exposure(exposed, settings_of(exposed))
    allowed = BrokerConf(listen=("tcp/0.0.0.0:0",), insecure=True, **files)  # type: ignore[arg-type]
    assert check_exposure(allowed, settings_of(allowed)) == ["tcp/0.0.0.0:0"]
    local = BrokerConf(listen=("tcp/127.0.0.1:0",), **files)  # type: ignore[arg-type]
    assert check_exposure(local, settings_of(local)) == []


# ---------------------------------------------------------------- a real broker


@dataclass(frozen=True)
class Lab:
    """The users file, the password files beside it, the roster, the broker."""

    folder: Path
    endpoint: str
    broker_log: list[str]
    """The broker's stdout so far (its ready line, then Zenoh's handshake log)."""

    def login(self, user: str, password_of: str | None = None) -> usrpwd.Login:
        """``user`` with the password file of ``password_of`` (default: its own)."""
        return usrpwd.Login(user, self.folder / f"{password_of or user}.password")


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    """``swarmtree broker --users --roster`` with Zenoh's handshake log on stdout."""
    folder = _users_dir(tmp_path_factory.mktemp("usrpwd"))
    usrpwd.add_user(folder / "other-users.txt", "eve")  # a user the broker does not know
    listen = f"tcp/127.0.0.1:{free_port()}"
    args = cli_args(
        "broker", "--listen", listen, "--users", str(folder / "users.txt"),
        "--roster", str(folder / "roster.toml"),
    )  # fmt: skip
    env = os.environ | {"RUST_LOG": HANDSHAKE_LOG, "NO_COLOR": "1"}
    with process(args, env=env) as broker:
        endpoint = broker.wait_for_line(LISTENING, READY_TIMEOUT_S)["endpoints"].split()[0]
        yield Lab(folder, endpoint, broker.stdout_lines)


def _refusal(lab: Lab, login: usrpwd.Login | None) -> tuple[str, list[str]]:
    """The one-line error of a session refused, and what the broker logged meanwhile."""
    seen = len(lab.broker_log)
    with pytest.raises(BrokerUnreachable) as error:
        open_client([lab.endpoint], login=login).close()  # type: ignore[no-untyped-call]
    reasons = ("Invalid password.", "Invalid user.", "Expected extension.")
    wait_until(lambda: any(r in line for line in lab.broker_log[seen:] for r in reasons), 5.0)
    logged = [r for line in lab.broker_log[seen:] for r in reasons if r in line]
    message = str(error.value)
    assert "\n" not in message, message
    return message, logged


def test_a_valid_user_connects(lab: Lab) -> None:
    with open_client([lab.endpoint], login=lab.login("op")) as session:
        assert session.info.routers_zid(), "no router in a session that opened"


def test_a_wrong_password_is_refused_in_one_line(lab: Lab) -> None:
    message, logged = _refusal(lab, lab.login("op", password_of="r1"))
    assert message.startswith(f"the broker at {lab.endpoint} refused user 'op': wrong password")
    assert logged == ["Invalid password."], logged  # the broker knows which


def test_an_unknown_user_is_refused_in_one_line(lab: Lab) -> None:
    eve = usrpwd.Login("eve", lab.folder / "eve.password")
    message, logged = _refusal(lab, eve)
    assert message.startswith(f"the broker at {lab.endpoint} refused user 'eve': wrong password")
    assert logged == ["Invalid user."], logged


def test_a_client_without_credentials_is_refused_in_one_line(lab: Lab) -> None:
    message, logged = _refusal(lab, None)
    assert message.startswith(f"cannot reach the broker at {lab.endpoint}"), message
    assert "refused the session: a broker run with --users asks for --user NAME" in message
    assert logged == ["Expected extension."], logged


def test_an_absent_broker_is_told_apart_from_a_refusal(lab: Lab) -> None:
    """The control of the messages above: where nothing listens, no 'refused'."""
    nowhere = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(BrokerUnreachable) as error:
        open_client([nowhere], login=lab.login("op")).close()  # type: ignore[no-untyped-call]
    assert not isinstance(error.value, BrokerRefused)
    assert f"cannot reach the broker at {nowhere}" in str(error.value)
    assert "is 'swarmtree broker' running there?" in str(error.value)


def test_a_password_file_others_can_read_is_refused_before_connecting(
    lab: Lab, tmp_path: Path
) -> None:
    loose = tmp_path / "op.password"
    loose.write_text((lab.folder / "op.password").read_text())
    loose.chmod(0o640)
    with pytest.raises(ConfigError, match=r"readable by other users \(mode 0640\)"):
        open_client([lab.endpoint], login=usrpwd.Login("op", loose))


class _Heard:
    """The keys of the statuses a session's subscriber receives."""

    def __init__(self, session: zenoh.Session) -> None:
        self.keys: list[str] = []
        self._lock = threading.Lock()
        self._subscriber = session.declare_subscriber(keys.all_statuses(TRIAL), self._heard)

    def _heard(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.keys.append(str(sample.key_expr))

    def count(self, key: str) -> int:
        with self._lock:
            return self.keys.count(key)


def _put(session: zenoh.Session, key: str) -> None:
    session.put(key, b"status", congestion_control=zenoh.CongestionControl.BLOCK)


def _impersonation(lab: Lab) -> tuple[int, bool]:
    """How many of ten statuses r1 puts under r2's key reach the coordinator, and
    whether r2's own status on that key reaches it afterwards.

    r1's own status must reach it first (the path works), and again after the ten
    (so they had their chance: one link keeps the order).
    """
    own, other = keys.status_key(TRIAL, "r1"), keys.status_key(TRIAL, "r2")
    with contextlib.ExitStack() as stack:
        coordinator = stack.enter_context(
            open_client([lab.endpoint], login=lab.login("coordinator"))
        )
        heard = _Heard(coordinator)
        r1 = stack.enter_context(open_client([lab.endpoint], login=lab.login("r1")))
        r2 = stack.enter_context(open_client([lab.endpoint], login=lab.login("r2")))
        # A client sends a put only once it knows of a subscriber: repeat until heard.
        assert wait_until(lambda: (_put(r1, own), heard.count(own) > 0)[1], DELIVERY_TIMEOUT_S, 0.1)
        time.sleep(SILENCE_S)  # the repeated puts all arrive
        for _ in range(10):
            _put(r1, other)  # r1 speaking in r2's name
        last = heard.count(own)
        _put(r1, own)
        assert wait_until(lambda: heard.count(own) > last, DELIVERY_TIMEOUT_S)
        time.sleep(SILENCE_S)
        posed = heard.count(other)
        delivered = wait_until(
            lambda: (_put(r2, other), heard.count(other) > posed)[1], DELIVERY_TIMEOUT_S, 0.1
        )
        return posed, delivered


def test_the_acl_by_user_name_lets_a_robot_speak_only_for_itself(lab: Lab) -> None:
    """r1's status reaches the coordinator; r1 posing as r2 does not, though r2's own does."""
    assert _impersonation(lab) == (0, True)


def test_control_without_the_acl_the_impersonation_gets_through(lab: Lab) -> None:
    """The same exchange with the roster's access control switched off (a --config file):
    r1's statuses under r2's key arrive, so the test above would see a broken ACL.  A
    --users broker refuses such a file since issue 26 (``check_not_weakened``): the
    control's broker is started with that check taken out, as the code was before, and
    without the publish limit (``--publish-limit 0``), which lets one of ten puts a few
    microseconds apart through on a key."""
    off = lab.folder / "acl-off.json5"
    off.write_text("{access_control: {enabled: false}}\n")
    listen = f"tcp/127.0.0.1:{free_port()}"
    flags = cli_args(
        "broker", "--listen", listen, "--users", str(lab.folder / "users.txt"),
        "--roster", str(lab.folder / "roster.toml"), "--config", str(off),
        "--publish-limit", "0",
    )[3:]  # fmt: skip
    assert cli_args()[1:3] == ["-m", "swarmtree"]  # the flags follow the module
    unchecked = (
        "import sys, broker.broker as b; b.check_not_weakened = lambda *a: None;"
        " from swarmtree.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    args = [sys.executable, "-c", unchecked, *flags]
    with process(args, ready=LISTENING) as broker:
        posed, delivered = _impersonation(Lab(lab.folder, listen, broker.stdout_lines))
    assert posed == 10 and delivered


def test_agent_and_agents_log_in_with_a_password_file(lab: Lab, tmp_path: Path) -> None:
    """``swarmtree agent --user r1 --password-file`` runs; ``agents --user op`` lists it."""
    robot = agent_args(
        lab.endpoint, TRIAL, "r1", tmp_path / "r1",
        "--user", "r1", "--password-file", str(lab.folder / "r1.password"),
    )  # fmt: skip
    reader = ["--trial", TRIAL, "--connect", lab.endpoint, "--user", "op"]
    with process(robot, ready=agent_ready("r1"), timeout=3 * READY_TIMEOUT_S) as agent:
        rows: list[dict[str, object]] = []
        for _ in range(10):  # each listens 1.2 s for heartbeats
            done = swarmtree(
                "agents", *reader, "--password-file", str(lab.folder / "op.password"), "--json"
            )
            assert done.returncode == 0, done.stderr
            rows = json.loads(done.stdout)
            if rows and rows[0]["learner"] is not None:
                break
        assert [(row["id"], row["state"]) for row in rows] == [("r1", "learning")], rows
        wrong = swarmtree("agents", *reader, "--password-file", str(lab.folder / "r2.password"))
        line = one_error_line(wrong)
        assert line.startswith(
            f"swarmtree agents: error: the broker at {lab.endpoint} refused user 'op'"
        )
        outputs = "\n".join(
            [*agent.stdout_lines, *agent.stderr_lines, *lab.broker_log, done.stderr]
        )
    for user in USERS:
        assert usrpwd.read_password(lab.folder / f"{user}.password") not in outputs


def test_an_agent_must_log_in_as_its_own_id(lab: Lab, tmp_path: Path) -> None:
    robot = agent_args(
        lab.endpoint, TRIAL, "r1", tmp_path / "r1",
        "--user", "r2", "--password-file", str(lab.folder / "r2.password"),
    )  # fmt: skip
    with process(robot) as agent:
        assert agent.wait(READY_TIMEOUT_S) != 0
    assert "--user r2 is not the robot's --id r1" in agent.stderr()


def test_the_cli_adds_a_user_without_printing_its_password(tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    done = swarmtree("users", "add", str(users), "--user", "r9")
    assert done.returncode == 0, done.stderr
    password = usrpwd.read_password(tmp_path / "r9.password")
    assert password not in done.stdout + done.stderr
    assert done.stdout.startswith(f"user r9 added to {users}; its password is in")
    again = one_error_line(swarmtree("users", "add", str(users), "--user", "r9"))
    assert "user 'r9' is already in" in again and password not in again
