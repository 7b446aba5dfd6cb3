"""A flood (issue 13, section 2, test 5): one robot publishing as fast as it can for 30 s.

A real secure broker (``swarmtree broker --secure DIR --roster FILE``) on
``tls/127.0.0.1:<free port>``, certificates made in the test's temporary
directory, two real learning robots ``r1`` and ``r2`` and a coordinator
(quorum 2, rounds of a few episodes, a deadline) run as an operator would run
them.  After the first round, the authenticated robot ``r3``
(``tests.broker.flood_robot``, in the roster) floods for ``FLOOD_S`` seconds:
valid heartbeats whose episode count keeps rising (so the coordinator finds it
ready, asks it for its tree in every round and finds it ``late``: it has none),
garbage heartbeats and garbage late results, all on its own keys, with
``CongestionControl.BLOCK``.  The broker's publish limit (``--publish-limit``, 50 a
second per robot key by default: ``broker.acl.publish_limits``) lets at most 50 of them
a second and key through to the coordinator and drops the rest at the router.  The test
reads the coordinator's VmRSS in ``/proc/PID/status`` every second.

It checks that every round closed during the flood merged ``r1`` and ``r2`` within
the time its deadline and timeouts allow and dropped nothing of theirs, that the
coordinator's RSS grew by less than ``RSS_GROWTH_MB`` after the first round, that the
drops of ``r3`` logged in ``rounds.jsonl`` are at most what the router may have
forwarded (and at least what that is above the coordinator's own rate limit, so the
coordinator still counts and logs the flood), that the flooder sent at least
``ROUTER_SHARE`` times that, and that there is a ``rate_limited`` event per spell of
limiting in ``events.jsonl`` (one per kind unless the flood stalled).

Measured here on an idle machine (load 0.4; the test prints the line with ``-s``):

==============================  ==========  ========  ======  ===========  =========  ========
run                             sent        a second  rounds  longest (s)  dropped    RSS (MB)
==============================  ==========  ========  ======  ===========  =========  ========
the limit (this test)           12,993,123  433,103   59      2.1          1,530      +24.8
the limit, ``FLOOD_S=90``       40,440,159  449,327   168     2.1          4,810      +71.4
``--publish-limit 0``           2,279,004   75,967    34      1.8          2,277,706  +27.8
==============================  ==========  ========  ======  ===========  =========  ========

(The 90 s run's RSS went up and down between 210 and 264 MB from its 40th second on:
its trees had grown over 168 rounds; 220 MB at the end.)  With the limit the flooder is
not held back by the coordinator's backlog (its puts are
dropped at the router), so it sends six times faster, and the coordinator sees 1,530
of 13 million.  Without it, every message reaches the coordinator (BLOCK), which drops
them unread in its callbacks (``broker.ratelimit``).

History: this test failed on idle machines from round 35 on (push acks "no ack", then
quorum lost), which looked like the flood's backlog.  It was not: two robots' CLASS
merges summed their visit counts every round, which doubled them, and after 35 rounds
they passed the wire's limit and both robots refused the adopt (reproduced with no
flood at all).  Fixed in ``agents.classtree.merge.per_robot``; a robot that refuses an
adopt is now resumed (``Coordinator.push``).

Earlier, under load (2 cores shared with other tests, load 8 to 15, before the router
limit): 671,031 to 1,067,952 sent, 22,000 to 36,000 a second, all of it reaching the
coordinator, 10 to 11 rounds, longest 5.2 to 6.7 s, RSS +5.7 to +11.7 MB.

The control with every limit off (``--publish-limit 0`` at the broker,
``--rate-limit 0 --queue-size 0`` at the coordinator) is not run in CI (slow and
memory-hungry); ``SWARMTREE_FLOOD_CONTROL=1`` runs it.  Measured once, before the
router limit: the coordinator's RSS grew from 138.3 to 284.5 MB (+146 MB, still
growing when the flood ended), one round closed during the flood and it took 46.1 s
(the deadline is 15 s, with the gather and push timeouts 35 s).  The cheap controls
are ``tests/broker/test_publish_limit.py`` (the router's) and
``tests/broker/test_ratelimit.py`` (the coordinator's).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from broker import pki
from broker.config import DEFAULT_PUBLISH_LIMIT
from broker.coordinator import CoordinatorConf
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    ROUND_LINE,
    Process,
    cli_args,
    coordinator_args,
    free_port,
    process,
    read_jsonl,
    start_agents,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TRIAL = "fl"
FLOOD_S = float(os.environ.get("FLOOD_S", "30"))
"""How long ``r3`` floods (``FLOOD_S=90`` in the environment for a longer soak)."""
ROUND_EPISODES = 5
DEADLINE_S = 15.0
"""The rounds' deadline."""
TIMEOUT_S = 10.0
"""The rounds' gather and push timeouts."""
ROUND_MAX_S = DEADLINE_S + 2 * TIMEOUT_S
"""The longest a round may take by its own deadline and timeouts (its combine, of trees
of a few episodes, takes milliseconds): a round that took longer had its loop starved."""
RSS_GROWTH_MB = 80.0
"""Most the coordinator's RSS may grow from the end of its first round to the end of the
flood (measured: 5.7 to 11.7 MB at 22,000 to 36,000 messages a second, 47 to 52 MB at
152,000 to 176,000 a second, flat after 30 s; 146 MB and still growing without the limit
at only 12,000 a second)."""
ROUTER_SHARE = 20
"""What r3 sends is at least this many times what the router may forward of it (measured
at idle: 565,000 a second sent, 100 forwarded; 22,000 a second on a loaded machine)."""
ROUND_WAIT_S = 60.0
"""Longest wait for a round line on a loaded machine."""

ROSTER = f"""\
trial = "{TRIAL}"
participants = [
  {{ id = "r1", role = "robot" }},
  {{ id = "r2", role = "robot" }},
  {{ id = "r3", role = "robot" }},
  {{ id = "coordinator", role = "coordinator" }},
]
"""
FLOODING = re.compile(r"^flood_robot r3 of trial \S+: flooding$")


@dataclass(frozen=True)
class Flood:
    """What one flooded run left: the round lines, the events, the RSS samples, the
    flooder's report and when the flood ran (unix times)."""

    rounds: list[dict[str, Any]]
    events: list[dict[str, Any]]
    rss_mb: list[tuple[float, float]]
    """(unix time, VmRSS in MB), every second from the first round to the flood's end."""
    sent: dict[str, Any]
    began: float
    ended: float
    settled: float
    """When a round after the flood had dropped nothing: every message had arrived."""

    def during(self) -> list[dict[str, Any]]:
        """The round lines of the rounds that were open while the flood ran."""
        return [line for line in self.rounds if line["finished"] > self.began]


def _rss_mb(pid: int) -> float:
    for row in Path(f"/proc/{pid}/status").read_text().splitlines():
        if row.startswith("VmRSS:"):
            return int(row.split()[1]) / 1024
    raise AssertionError(f"no VmRSS in /proc/{pid}/status")


def _settled(coordinator: Process, t: float, out: Path) -> None:
    """Wait for a round that finished after unix time ``t`` and dropped nothing of ``r3``:
    the coordinator's session has been handed every message the flooder sent (it drops
    them in the callbacks, whether or not the round loop is busy)."""
    deadline = time.monotonic() + ROUND_WAIT_S
    while time.monotonic() < deadline:
        coordinator.wait_for_line(ROUND_LINE, deadline - time.monotonic())
        lines = read_jsonl(out / "rounds.jsonl")
        if any(line["finished"] > t and not line["dropped"] for line in lines):
            return
    raise AssertionError(f"the drops went on for {ROUND_WAIT_S} s after the flood")


def _flooded(tmp_path: Path, *coordinator_flags: str, broker_flags: tuple[str, ...] = ()) -> Flood:
    directory = tmp_path / "pki"
    pki.init_ca(directory)
    for role, ident in [("broker", "b1"), ("coordinator", "coordinator")] + [
        ("robot", r) for r in ("r1", "r2", "r3")
    ]:
        pki.issue(directory, role=role, id=ident)
    roster = tmp_path / "roster.toml"
    roster.write_text(ROSTER)
    out = tmp_path / "coordinator"
    listen = f"tls/127.0.0.1:{free_port()}"
    secure = ("--secure", str(directory))
    with contextlib.ExitStack() as stack:
        broker = stack.enter_context(
            process(cli_args("broker", "--listen", listen, *secure, "--id", "b1",
                             "--roster", str(roster), *broker_flags))
        )  # fmt: skip
        endpoint = broker.wait_for_line(LISTENING, READY_TIMEOUT_S)["endpoints"].split()[0]
        # The coordinator starts beside the robots (it waits for both): a loaded machine
        # takes seconds to start each process.
        coordinator = stack.enter_context(
            process(coordinator_args(
                endpoint, TRIAL, out, *secure, "--quorum", "2", "--expect", "2",
                "--rounds", "1000", "--round-episodes", str(ROUND_EPISODES),
                "--deadline", str(DEADLINE_S), "--gather-timeout", str(TIMEOUT_S),
                "--push-timeout", str(TIMEOUT_S), *coordinator_flags,
            ))
        )  # fmt: skip
        robots = start_agents(stack, endpoint, TRIAL, tmp_path, ["r1", "r2"], common=secure)
        coordinator.wait_for_line(ROUND_LINE, ROUND_WAIT_S)  # warmed up: imports, a combine
        rss = [(time.time(), _rss_mb(coordinator.pid))]
        flooder = stack.enter_context(
            process(
                [sys.executable, "-m", "tests.broker.flood_robot", "--connect", endpoint,
                 *secure, "--trial", TRIAL, "--id", "r3", "--seconds", str(FLOOD_S)],
                ready=FLOODING,
            )
        )  # fmt: skip
        began = time.time()
        while flooder.popen.poll() is None and time.time() < began + FLOOD_S + 30:
            time.sleep(1.0)
            rss.append((time.time(), _rss_mb(coordinator.pid)))
        assert flooder.wait(timeout=10) == 0, flooder.stderr()
        ended = time.time()
        sent = json.loads(flooder.stdout_lines[-1])
        _settled(coordinator, ended, out)
        settled = time.time()
        coordinator.stop()
        for robot in robots.values():  # all at once; the stack then waits for each
            robot.send(signal.SIGTERM)
    return Flood(
        read_jsonl(out / "rounds.jsonl"), read_jsonl(out / "events.jsonl"), rss, sent,
        began, ended, settled,
    )  # fmt: skip


def _figures(flood: Flood) -> str:
    """A one-line summary, printed for the docstring's figures (``pytest -s``)."""
    during = flood.during()
    rss = [mb for _, mb in flood.rss_mb]
    took = [line["finished"] - line["started"] for line in during]
    dropped = sum(line["dropped"].get("r3", 0) for line in flood.rounds)
    return (
        f"flooder sent {flood.sent['sent']} ({flood.sent['per_s']}/s); "
        f"{len(during)} rounds during the flood, {[line['status'] for line in during]}, "
        f"longest {max(took, default=0):.1f} s; dropped r3 {dropped}; RSS {rss[0]:.1f} MB "
        f"at the first round, max {max(rss):.1f}, last {rss[-1]:.1f}; "
        f"samples {[round(mb) for mb in rss]}"
    )


def test_a_flooding_robot_is_limited_and_the_others_rounds_complete(tmp_path: Path) -> None:
    flood = _flooded(tmp_path)
    print(_figures(flood))
    during = flood.during()
    assert len(during) >= 3, flood.rounds
    for line in during:
        assert line["status"] == "merged", line
        assert line["participants"] == ["r1", "r2"], line
        assert set(line["missing"]) <= {"r3"}, line
        # Not "within the deadline": the gather, combine and push come after it, and a
        # loaded machine stretches them (15.0 s was seen on an idle one).
        assert line["finished"] - line["started"] <= ROUND_MAX_S, line
        assert set(line["dropped"]) <= {"r3"}, line  # never an honest robot's message
    rss = [mb for _, mb in flood.rss_mb]
    assert max(rss) - rss[0] < RSS_GROWTH_MB, flood.rss_mb
    # The router forwards at most PUBLISH_LIMIT puts a second on each of r3's two keys
    # (and one at the start); the coordinator drops what its own limiter does not let
    # through, so its count is at most what the router forwarded, over the time r3's
    # messages were arriving (from the flood's start until the coordinator had them all).
    conf = CoordinatorConf(trial=TRIAL, out=tmp_path)
    dropped = sum(line["dropped"].get("r3", 0) for line in flood.rounds)
    arriving = flood.settled - flood.began
    forwarded_at_most = 2 * (DEFAULT_PUBLISH_LIMIT * arriving + 1)
    assert dropped <= forwarded_at_most, (dropped, forwarded_at_most, flood.sent)
    # ... which is a small part of what r3 sent: the router dropped the rest.
    assert flood.sent["sent"] >= ROUTER_SHARE * forwarded_at_most, flood.sent
    # What r3 sent above the coordinator's rate for FLOOD_S reached it and was dropped
    # there: the router's limit is above the coordinator's, so the coordinator still
    # sees, counts and logs a robot that sends too much.
    surplus = 2 * ((DEFAULT_PUBLISH_LIMIT - conf.rate_limit) * FLOOD_S / 2 - conf.rate_burst)
    assert dropped >= surplus, (dropped, surplus)
    limited = [(e["robot"], e["messages"]) for e in flood.events if e["event"] == "rate_limited"]
    assert sorted(set(limited)) == [("r3", "late"), ("r3", "status")], limited
    # A spell per kind, not a line per message: a new spell of a kind needs its bucket
    # refilled from under one token to the burst, (burst - 1) / rate seconds.
    spells = 1 + int(arriving * conf.rate_limit / (conf.rate_burst - 1))
    assert max(limited.count(kind) for kind in set(limited)) <= spells, (limited, arriving)


@pytest.mark.skipif(
    not os.environ.get("SWARMTREE_FLOOD_CONTROL"), reason="the control: SWARMTREE_FLOOD_CONTROL=1"
)
def test_control_without_the_limit_the_flood_shows(tmp_path: Path) -> None:
    """``--publish-limit 0`` and ``--rate-limit 0 --queue-size 0``: the memory grows or
    the rounds take longer than their deadline and timeouts allow (the assertions of the
    test above would fail)."""
    flood = _flooded(
        tmp_path, "--rate-limit", "0", "--queue-size", "0", broker_flags=("--publish-limit", "0")
    )
    print(_figures(flood))
    rss = [mb for _, mb in flood.rss_mb]
    took = [line["finished"] - line["started"] for line in flood.during()]
    assert max(rss) - rss[0] >= RSS_GROWTH_MB or max(took, default=0) > ROUND_MAX_S
