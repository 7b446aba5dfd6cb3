"""The broker's publish limit (``--publish-limit``, zenoh downsampling per robot key).

A real secure broker with a roster, the flooding robot ``r3``
(``tests.broker.flood_robot``) putting on its status and result keys as fast as it can
for ``FLOOD_S`` seconds, the honest robot ``r1`` putting ``HONEST_HZ`` heartbeats a
second from this process, and a subscriber with the coordinator's identity counting what
the router forwards on each key.  With the limit (the default, 50 a second) at most
``limit * seconds + 1`` puts of each of r3's keys arrive, far below what it sent, and
every one of r1's arrives: its keys have their own allowance.  The control,
``--publish-limit 0``, shows the flood reaching the subscriber.
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
import zenoh

from broker import keys, pki
from broker.config import DEFAULT_PUBLISH_LIMIT
from broker.session import open_client
from tests.broker.service import LISTENING, READY_TIMEOUT_S, cli_args, free_port, process
from tests.broker.test_flood import FLOODING

pytestmark = [pytest.mark.integration]

TRIAL = "pl"
FLOOD_S = 4.0
HONEST_HZ = 10.0
"""r1's heartbeats a second: five times the robots' own, a fifth of the limit."""
ROSTER = f"""\
trial = "{TRIAL}"
participants = [
  {{ id = "r1", role = "robot" }},
  {{ id = "r3", role = "robot" }},
  {{ id = "coordinator", role = "coordinator" }},
]
"""


def _run(tmp_path: Path, *broker_flags: str) -> tuple[Counter[str], dict[str, int], int, float]:
    """What arrived on each key, what r3 sent, what r1 sent, and for how long r3 sent."""
    directory = tmp_path / "pki"
    pki.init_ca(directory)
    for role, ident in [("broker", "b1"), ("coordinator", "coordinator"), ("robot", "r1"),
                        ("robot", "r3")]:  # fmt: skip
        pki.issue(directory, role=role, id=ident)
    roster = tmp_path / "roster.toml"
    roster.write_text(ROSTER)
    arrived: Counter[str] = Counter()
    lock = threading.Lock()

    def count(sample: zenoh.Sample) -> None:
        with lock:
            arrived[str(sample.key_expr)] += 1

    listen = f"tls/127.0.0.1:{free_port()}"
    with contextlib.ExitStack() as stack:
        broker = stack.enter_context(
            process(cli_args("broker", "--listen", listen, "--secure", str(directory), "--id",
                             "b1", "--roster", str(roster), *broker_flags))
        )  # fmt: skip
        endpoint = broker.wait_for_line(LISTENING, READY_TIMEOUT_S)["endpoints"].split()[0]
        watcher = stack.enter_context(
            open_client([endpoint], identity=pki.load_identity(directory, role="coordinator",
                                                               id="coordinator"))
        )  # fmt: skip
        for key in (keys.all_statuses(TRIAL), keys.all_results(TRIAL)):
            stack.callback(watcher.declare_subscriber(key, count).undeclare)
        honest = stack.enter_context(
            open_client([endpoint], identity=pki.load_identity(directory, role="robot", id="r1"))
        )
        beats = honest.declare_publisher(
            keys.status_key(TRIAL, "r1"), congestion_control=zenoh.CongestionControl.BLOCK
        )
        time.sleep(0.5)  # the subscriber's declaration reaches the publishers
        flooder = stack.enter_context(
            process(
                [sys.executable, "-m", "tests.broker.flood_robot", "--connect", endpoint,
                 "--secure", str(directory), "--trial", TRIAL, "--id", "r3",
                 "--seconds", str(FLOOD_S)],
                ready=FLOODING,
            )
        )  # fmt: skip
        honest_sent = 0
        while flooder.popen.poll() is None and honest_sent < 10 * FLOOD_S * HONEST_HZ:
            beats.put(b"beat")
            honest_sent += 1
            time.sleep(1 / HONEST_HZ)
        assert flooder.wait(timeout=30) == 0, flooder.stderr()
        time.sleep(1.0)  # the last puts arrive
        sent = json.loads(flooder.stdout_lines[-1])
    with lock:
        return Counter(arrived), sent, honest_sent, float(sent["seconds"])


def test_the_router_forwards_at_most_the_limit_per_robot_key(tmp_path: Path) -> None:
    arrived, sent, honest_sent, seconds = _run(tmp_path)
    print(dict(arrived), sent, honest_sent)
    # r3's puts arrived from its first put to its last, LINGER_S after which it closed:
    # the limit holds over the whole time it was connected and flooding.
    most = DEFAULT_PUBLISH_LIMIT * seconds + 1
    flooded = {
        keys.status_key(TRIAL, "r3"): sent["status_valid"] + sent["status_garbage"],
        keys.result_key(TRIAL, "r3"): sent["result"],
    }
    for key, put in flooded.items():
        assert 0 < arrived[key] <= most, (key, arrived[key], most)
        assert put >= 10 * most, (key, put, most)  # a flood, not a trickle
    # r1's heartbeats, a fifth of the limit on a key of its own, all arrived.
    assert arrived[keys.status_key(TRIAL, "r1")] == honest_sent, (arrived, honest_sent)


def test_control_without_the_limit_the_flood_arrives(tmp_path: Path) -> None:
    """``--publish-limit 0``: r3's puts arrive by the hundred thousand (BLOCK: all)."""
    arrived, sent, _, seconds = _run(tmp_path, "--publish-limit", "0")
    most = DEFAULT_PUBLISH_LIMIT * seconds + 1
    assert arrived[keys.result_key(TRIAL, "r3")] > 10 * most, (arrived, sent)
