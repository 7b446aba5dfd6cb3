"""The broker process and the Zenoh behaviour the service is designed around.

Every test that starts a process or opens a session is ``integration``; all
of them use loopback, free ports, multicast scouting off and bounded waits,
and stop what they start by its pid (``tests.broker.service``).
"""

from __future__ import annotations

import io
import json
import re
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from broker import keys
from broker.broker import BrokerConf, main
from broker.config import DEFAULT_LEASE_MS
from swarmtree.errors import ConfigError
from tests.broker.service import (
    LISTENING,
    client_session,
    free_port,
    pid_exists,
    port_is_free,
    process,
    router,
    router_args,
    wait_until,
)

TRIAL = "t1"
GET_TIMEOUT_S = 5.0


@pytest.fixture(scope="module")
def endpoint() -> Iterator[str]:
    """One router shared by the tests that do not stop it."""
    with router() as (_, reported):
        yield reported


@pytest.mark.integration
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_router_relays_a_get_and_stops_cleanly_on(signum: signal.Signals) -> None:
    port = free_port()
    with router(port=port) as (proc, reported):
        assert reported == f"tcp/127.0.0.1:{port}"
        assert proc.stdout_lines == [f"swarmtree broker listening on tcp/127.0.0.1:{port}"]
        with client_session(reported) as robot, client_session(reported) as coordinator:

            def answer(query: zenoh.Query) -> None:
                with query:
                    asked = b"" if query.payload is None else query.payload.to_bytes()
                    query.reply(query.key_expr, b"tree of r1 for " + asked)

            robot.declare_queryable(keys.tree_key(TRIAL, "r1"), answer)
            replies: list[bytes] = []

            def ask() -> bool:
                got = coordinator.get(keys.all_trees(TRIAL), payload=b"c", timeout=1.0)
                replies[:] = [reply.ok.payload.to_bytes() for reply in got if reply.ok]
                return bool(replies)

            # The queryable's declaration reaches the router asynchronously.
            assert wait_until(ask, timeout=GET_TIMEOUT_S)
            assert replies == [b"tree of r1 for c"]
        proc.send(signum)
        assert proc.wait(timeout=5.0) == 0
        assert proc.stderr() == ""
    assert not pid_exists(proc.pid)
    assert port_is_free(port)


@pytest.mark.integration
def test_port_zero_reports_the_port_really_bound() -> None:
    with process(router_args(listen=["tcp/127.0.0.1:0"])) as proc:
        match = proc.wait_for_line(LISTENING, timeout=20.0)
        reported = match["endpoints"]
        port = int(reported.rpartition(":")[2])
        assert reported == f"tcp/127.0.0.1:{port}"
        assert port != 0
        with client_session(reported) as session:
            assert wait_until(lambda: bool(session.info.routers_zid()), timeout=GET_TIMEOUT_S)


def _unusable_endpoints() -> Iterator[tuple[str, str, int]]:
    # A malformed endpoint is bad input, refused before anything starts (the command
    # line's exit code 2); a well-formed one that cannot be used fails at start-up (1).
    yield "tcp/notahost.invalid:7447", "failed to lookup address", 1
    yield "tcp/127.0.0.1", "is not an endpoint", 2
    yield "udp127.0.0.1:7447", "is not an endpoint", 2


@pytest.mark.integration
def test_an_endpoint_in_use_ends_in_one_line_and_exit_1() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        endpoint = f"tcp/127.0.0.1:{holder.getsockname()[1]}"
        with process(router_args(listen=[endpoint])) as proc:
            assert proc.wait(timeout=20.0) == 1
    assert proc.stdout_lines == []
    assert len(proc.stderr_lines) == 1, proc.stderr()
    assert proc.stderr_lines[0].startswith(f"swarmtree broker: cannot listen on {endpoint}: ")
    assert "Address already in use" in proc.stderr_lines[0]


@pytest.mark.integration
@pytest.mark.parametrize(("endpoint", "says", "code"), list(_unusable_endpoints()))
def test_a_bad_endpoint_ends_in_one_line(endpoint: str, says: str, code: int) -> None:
    with process(router_args(listen=[endpoint])) as proc:
        assert proc.wait(timeout=20.0) == code
    assert proc.stdout_lines == []
    assert len(proc.stderr_lines) == 1, proc.stderr()
    assert endpoint in proc.stderr_lines[0]
    assert says in proc.stderr_lines[0]


def test_main_refuses_a_config_file_of_another_mode(tmp_path: Path) -> None:
    path = tmp_path / "peer.json5"
    path.write_text("{mode: 'peer', // not a router\n}")
    out, err = io.StringIO(), io.StringIO()
    assert main(BrokerConf(config_file=path), stdout=out, stderr=err) == 1
    assert out.getvalue() == ""
    assert err.getvalue() == (
        f"swarmtree broker: {path} sets mode 'peer': the broker runs only as 'router'\n"
    )


@pytest.mark.integration
def test_get_without_a_queryable_ends_at_once_and_a_held_query_times_out(
    endpoint: str,
) -> None:
    with client_session(endpoint) as robot, client_session(endpoint) as coordinator:
        # No queryable: the get ends at once, not at its timeout (a bound that holds on a
        # loaded machine, where "at once" can take a second).
        timeout = 20.0
        started = time.monotonic()
        assert list(coordinator.get(keys.tree_key(TRIAL, "nobody"), timeout=timeout)) == []
        assert time.monotonic() - started < timeout

        held: list[zenoh.Query] = []  # a queryable that never replies
        robot.declare_queryable(keys.command_key(TRIAL, "slow"), held.append)
        assert wait_until(
            lambda: bool(list(coordinator.get(keys.command_key(TRIAL, "slow"), timeout=0.3))),
            timeout=GET_TIMEOUT_S,
        )
        started = time.monotonic()
        replies = list(coordinator.get(keys.command_key(TRIAL, "slow"), timeout=0.5))
        assert time.monotonic() - started >= 0.45
        # The timeout comes back as one error reply, not as an exception or as nothing.
        assert [reply.ok for reply in replies] == [None]
        error = replies[0].err
        assert error is not None
        assert error.payload.to_string() == "Timeout"
        held.clear()


HOLDER = """
import sys, time, zenoh
from broker.config import client_config
session = zenoh.open(client_config([sys.argv[1]]))
token = session.liveliness().declare_token(sys.argv[2])
print("holding", flush=True)
time.sleep(60)
"""


@pytest.mark.integration
def test_a_killed_robots_token_vanishes_at_once(endpoint: str) -> None:
    token = keys.robot_key(TRIAL, "r9")
    events: list[tuple[zenoh.SampleKind, float]] = []
    with client_session(endpoint) as coordinator:
        coordinator.liveliness().declare_subscriber(
            keys.all_robots(TRIAL),
            lambda sample: events.append((sample.kind, time.monotonic())),
            history=True,
        )
        args = [sys.executable, "-c", HOLDER, endpoint, token]
        with process(args, ready=re.compile("^holding$")) as holder:
            assert wait_until(lambda: len(events) == 1, timeout=GET_TIMEOUT_S)

            def present() -> bool:
                replies = coordinator.liveliness().get(keys.all_robots(TRIAL), timeout=1.0)
                return [str(reply.ok.key_expr) for reply in replies if reply.ok] == [token]

            # Asked again, not once: a get of a loaded CI machine once came back empty
            # although the subscriber had the token already.
            assert wait_until(present, timeout=GET_TIMEOUT_S)
            killed = time.monotonic()
            holder.send(signal.SIGKILL)
            assert wait_until(lambda: len(events) == 2, timeout=GET_TIMEOUT_S)
        assert [kind for kind, _ in events] == [zenoh.SampleKind.PUT, zenoh.SampleKind.DELETE]
        # Its TCP connection closes with it: no lease to wait for (measured: a few ms).
        # The lease would end it no sooner than 3/4 of a lease after the kill (keep-alives
        # go every quarter lease): a bound that tells the two apart on a loaded machine.
        assert events[1][1] - killed < 0.75 * DEFAULT_LEASE_MS / 1000


def _until_matched(session: zenoh.Session, key: str) -> None:
    """Wait until a subscriber's declaration has reached ``session`` through the router."""
    with session.declare_publisher(key) as publisher:
        # Trap: zenoh's stub types matching_status as bool, but it is a MatchingStatus
        # object, always truthy; whether a subscriber matches is its .matching.
        def matched() -> bool:
            return bool(publisher.matching_status.matching)  # type: ignore[attr-defined]

        assert wait_until(matched, timeout=GET_TIMEOUT_S)


def _count_through_router(
    publisher: zenoh.Session,
    subscriber: zenoh.Session,
    key: str,
    congestion: zenoh.CongestionControl,
    count: int,
    payload: bytes,
    delay: float,
) -> int:
    """Put ``count`` payloads with ``congestion``; return how many a slow subscriber got.

    The last message ("END", sent with BLOCK so it is never dropped) follows
    the others on the same key and priority, so when it arrives every
    message that was not dropped has arrived before it.
    """
    received = 0
    finished = threading.Event()

    def slow(sample: zenoh.Sample) -> None:
        nonlocal received
        if sample.payload.to_bytes() == b"END":
            finished.set()
            return
        received += 1
        time.sleep(delay)

    with subscriber.declare_subscriber(key, slow):
        _until_matched(publisher, key)
        for _ in range(count):
            publisher.put(key, payload, congestion_control=congestion)
        publisher.put(key, b"END", congestion_control=zenoh.CongestionControl.BLOCK)
        assert finished.wait(timeout=10.0), "the END marker never arrived"
    return received


@pytest.mark.integration
@pytest.mark.slow
def test_drop_loses_messages_to_a_slow_subscriber_and_block_loses_none(endpoint: str) -> None:
    # What makes DROP lose on loopback: 1,000 puts of 32 KiB (31 MiB, far more
    # than the queues: 2 batches of 64 KiB per priority, plus the kernel's socket
    # buffers of a few MiB) to a subscriber that spends 1 ms on each.  With DROP
    # a full queue waits 1 ms (transport/link/tx/queue/congestion_control/drop/
    # wait_before_drop) and then drops; measured: 800-900 of 1,000 lost, the
    # puts return in ~0.01 s.  With BLOCK the publisher is held back instead
    # (the router passes the back-pressure on), nothing is lost, and the run
    # takes ~1 s, the subscriber's pace.  Small messages (1 KiB x 3,000) fit in
    # the socket buffers and are not lost even with DROP.  The subscriber's
    # receive buffer is fixed at 64 KiB (transport/link/tcp/so_rcvbuf): Linux
    # would otherwise grow it up to net.ipv4.tcp_rmem's maximum (32 MiB here),
    # enough on some machines to hold every message.
    count, payload, delay = 1_000, bytes(32 * 1024), 0.001
    small_buffer = {"transport": {"link": {"tcp": {"so_rcvbuf": 64 * 1024}}}}
    with (
        client_session(endpoint) as publisher,
        client_session(endpoint, extra=small_buffer) as subscriber,
    ):
        dropped = _count_through_router(
            publisher,
            subscriber,
            keys.status_key(TRIAL, "drop"),
            zenoh.CongestionControl.DROP,
            count,
            payload,
            delay,
        )
        blocked = _count_through_router(
            publisher,
            subscriber,
            keys.status_key(TRIAL, "block"),
            zenoh.CongestionControl.BLOCK,
            count,
            payload,
            delay,
        )
    print(f"DROP delivered {dropped} of {count}, BLOCK delivered {blocked} of {count}")
    assert dropped < count
    assert blocked == count


@pytest.mark.integration
@pytest.mark.parametrize("limited", ["router", "receiver"])
def test_a_message_over_max_message_size_is_dropped_silently(limited: str, tmp_path: Path) -> None:
    # The receiving side's transport/link/rx/max_message_size is what counts
    # (the router's for anything routed; the subscriber's or querier's for
    # what reaches it); the sender's limit does not matter and it sees no error.
    limit = 1 << 20
    small, large = bytes(limit // 2), bytes(2 * limit)
    router_flags: list[str] = []
    receiver_limit = 256 << 20
    if limited == "router":
        path = tmp_path / "router.json5"
        path.write_text(json.dumps({"transport": {"link": {"rx": {"max_message_size": limit}}}}))
        router_flags = ["--config", str(path)]
    else:
        receiver_limit = limit
    with (
        router(*router_flags) as (_, endpoint),
        client_session(endpoint) as robot,
        client_session(endpoint, max_message_size=receiver_limit) as coordinator,
    ):
        sizes: list[int] = []
        status = keys.status_key(TRIAL, "big")
        coordinator.declare_subscriber(status, lambda sample: sizes.append(len(sample.payload)))
        _until_matched(robot, status)
        block = zenoh.CongestionControl.BLOCK
        for payload in (small, large, b"last"):
            robot.put(status, payload, congestion_control=block)  # no error for the large one
        assert wait_until(lambda: len(sizes) >= 2, timeout=GET_TIMEOUT_S)
        assert sizes == [len(small), len(b"last")]

        def answer(query: zenoh.Query) -> None:
            with query:
                size = len(small) if query.parameters.get("size") == "small" else len(large)
                query.reply(query.key_expr, bytes(size))

        tree = keys.tree_key(TRIAL, "big")
        robot.declare_queryable(tree, answer)

        def reply_sizes(which: str) -> list[int]:
            got = coordinator.get(f"{tree}?size={which}", timeout=2.0)
            return [len(reply.ok.payload) for reply in got if reply.ok]

        assert wait_until(lambda: reply_sizes("small") == [len(small)], timeout=GET_TIMEOUT_S)
        # The oversized reply is dropped: the get ends with no reply and no error.
        assert reply_sizes("large") == []
        assert reply_sizes("small") == [len(small)]  # and the session still works


# --- listening beyond loopback (issue 13) -----------------------------------------------


class _Opened(Exception):
    """Raised by a stand-in for zenoh.open: the router got as far as opening its session."""


def _no_open(monkeypatch: pytest.MonkeyPatch) -> list[zenoh.Config]:
    """Replace zenoh.open so that nothing is listened on; return the configs it was given."""
    opened: list[zenoh.Config] = []

    def fake_open(conf: zenoh.Config) -> zenoh.Session:
        opened.append(conf)
        raise _Opened

    monkeypatch.setattr(zenoh, "open", fake_open)
    return opened


@pytest.mark.parametrize(
    "endpoint", ["tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/192.0.2.1:7447", "udp/10.0.0.1:0"]
)
def test_beyond_loopback_without_secure_is_refused_before_any_socket(
    endpoint: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened = _no_open(monkeypatch)
    out, err = io.StringIO(), io.StringIO()
    assert main(BrokerConf(listen=(endpoint,)), stdout=out, stderr=err) == 1
    assert opened == []  # refused before the session (and so any socket) was opened
    assert out.getvalue() == ""
    lines = err.getvalue().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"swarmtree broker: refusing to listen on {endpoint} without")
    assert "--secure DIR --id ID --roster FILE" in lines[0] and "--insecure" in lines[0]


def test_insecure_warns_and_then_opens(monkeypatch: pytest.MonkeyPatch) -> None:
    opened = _no_open(monkeypatch)
    err = io.StringIO()
    endpoint = "tcp/0.0.0.0:7447"
    with pytest.raises(_Opened):
        main(BrokerConf(listen=(endpoint,), insecure=True), stdout=io.StringIO(), stderr=err)
    assert len(opened) == 1
    assert json.loads(opened[0].get_json("listen/endpoints")) == [endpoint]
    assert err.getvalue() == (
        f"swarmtree broker: warning: listening on {endpoint} in the clear (--insecure): anyone"
        " who reaches it can read and write every key\n"
    )


@pytest.mark.parametrize(
    "endpoint", ["tcp/127.0.0.1:0", "tcp/127.3.2.1:7447", "tls/[::1]:7447", "tcp/localhost:0"]
)
def test_loopback_needs_neither_secure_nor_insecure(
    endpoint: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened = _no_open(monkeypatch)
    err = io.StringIO()
    with pytest.raises(_Opened):
        main(BrokerConf(listen=(endpoint,)), stdout=io.StringIO(), stderr=err)
    assert len(opened) == 1
    assert err.getvalue() == ""


def test_a_config_file_cannot_widen_listening_without_secure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened = _no_open(monkeypatch)
    path = tmp_path / "wide.json5"
    path.write_text("{listen: {endpoints: ['tcp/0.0.0.0:7447']}}")
    err = io.StringIO()
    assert main(BrokerConf(config_file=path), stdout=io.StringIO(), stderr=err) == 1
    assert opened == []
    assert "refusing to listen on tcp/0.0.0.0:7447 without --secure" in err.getvalue()


def test_the_cli_refuses_beyond_loopback_in_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from swarmtree import cli

    opened = _no_open(monkeypatch)
    assert cli.main(["broker", "--listen", "tcp/0.0.0.0:7447"]) == 1
    assert opened == []
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.splitlines()) == 1
    assert "refusing to listen on tcp/0.0.0.0:7447 without --secure" in captured.err


@pytest.mark.parametrize(
    ("arguments", "says"),
    [
        ({"secure": Path("pki")}, "--secure DIR needs --id"),
        ({"secure": Path("pki"), "secure_id": "b1"}, "--roster FILE"),
        ({"secure": Path("pki"), "roster": Path("r.toml")}, "needs --id"),
        ({"secure": Path("pki"), "secure_id": "b/1", "roster": Path("r.toml")}, "broker id"),
        (
            {"secure": Path("pki"), "secure_id": "b1", "roster": Path("r.toml"), "insecure": True},
            "--insecure contradicts --secure",
        ),
        ({"roster": Path("r.toml")}, "belong to --secure DIR"),
        ({"secure_id": "b1"}, "belong to --secure DIR"),
    ],
)
def test_router_conf_refuses_inconsistent_security_flags(
    arguments: dict[str, Any], says: str
) -> None:
    with pytest.raises(ConfigError, match=re.escape(says)):
        BrokerConf(**arguments)


def test_the_security_flags_reach_broker_conf(monkeypatch: pytest.MonkeyPatch) -> None:
    from broker import broker, secure
    from swarmtree import cli

    confs: list[BrokerConf] = []
    monkeypatch.setattr(broker, "main", lambda conf: confs.append(conf) or 0)
    assert cli.main(["broker", "--secure", "pki", "--id", "b1", "--roster", "r.toml"]) == 0
    assert cli.main(["broker", "--insecure"]) == 0
    conf = confs[0]
    assert (conf.secure, conf.secure_id, conf.roster) == (Path("pki"), "b1", Path("r.toml"))
    assert conf.listen == secure.DEFAULT_LISTEN  # TLS by default when secure
    assert confs[1].insecure


def test_the_cli_refuses_inconsistent_security_flags_in_one_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from swarmtree import cli

    with pytest.raises(SystemExit) as exited:
        cli.main(["broker", "--roster", "r.toml"])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert err == "swarmtree broker: error: --id and --roster belong to --secure DIR: give it too\n"
