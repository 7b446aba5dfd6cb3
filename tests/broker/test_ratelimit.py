"""The rate limiter (``broker.ratelimit``) and the coordinator's bounded hand-over, in process.

The limiter is driven by a made-up clock.  The coordinator's callbacks are the
real ones (``Coordinator.listen`` on a stand-in session that only records the
callbacks it is given): a flood of 20,000 samples from robot ``r3`` goes
through them in a fraction of a second, interleaved with an honest robot's
heartbeats and a token event.  The control runs the same flood with the limit
off and the queue unbounded (``rate_limit=0, queue_size=0``): everything is
queued, so the bound asserted with the limit on would fail.
"""

from __future__ import annotations

import io
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zenoh

from broker import keys, wire
from broker.coordinator import Coordinator, CoordinatorConf
from broker.ratelimit import RateLimiter
from swarmtree.errors import ConfigError

TRIAL = "fl"
FLOOD = 20_000


# --- the limiter ------------------------------------------------------------------------


def test_a_full_bucket_lets_a_burst_through_then_refuses_and_counts() -> None:
    limiter: RateLimiter[str] = RateLimiter(rate=10.0, burst=5.0)
    passed = [limiter.allow("a", now=100.0) for _ in range(8)]
    assert passed == [True] * 5 + [False] * 3
    assert limiter.take_dropped() == {"a": 3}
    assert limiter.take_dropped() == {}  # taken: counted once


def test_the_bucket_refills_at_the_rate_and_holds_at_most_the_burst() -> None:
    limiter: RateLimiter[str] = RateLimiter(rate=10.0, burst=5.0)
    for _ in range(5):
        assert limiter.allow("a", now=0.0)
    assert not limiter.allow("a", now=0.05)  # half a token
    assert limiter.allow("a", now=0.1)  # one token
    assert not limiter.allow("a", now=0.1)
    # An hour of silence fills the bucket to the burst, no more.
    assert [limiter.allow("a", now=3600.0) for _ in range(6)] == [True] * 5 + [False]


@pytest.mark.parametrize(("rate", "burst", "seconds"), [(20, 40, 10), (5, 1, 3), (50, 50, 2)])
def test_a_flood_gets_exactly_the_burst_and_the_rate_through(
    rate: float, burst: float, seconds: float
) -> None:
    """10,000 messages a second: what passes is the burst plus the rate times the time."""
    limiter: RateLimiter[str] = RateLimiter(rate=rate, burst=burst)
    n = int(seconds * 10_000)
    passed = sum(limiter.allow("r3", now=i / 10_000) for i in range(n))
    assert abs(passed - (burst + rate * seconds)) <= 1, passed
    assert limiter.take_dropped() == {"r3": n - passed}


def test_keys_have_their_own_buckets() -> None:
    limiter: RateLimiter[tuple[str, str]] = RateLimiter(rate=1.0, burst=2.0)
    for _ in range(10):
        limiter.allow(("r3", "status"), now=0.0)
    assert limiter.allow(("r3", "late"), now=0.0)
    assert limiter.allow(("r1", "status"), now=0.0)
    assert limiter.take_dropped() == {("r3", "status"): 8}


def test_honest_heartbeats_are_never_refused_at_the_coordinators_defaults() -> None:
    """Every 0.5 s with jitter, and bunches of five after a stall, for an hour."""
    conf = CoordinatorConf(trial=TRIAL, out=Path("unused"))
    limiter: RateLimiter[str] = RateLimiter(conf.rate_limit, conf.rate_burst)
    t = 0.0
    for i in range(7200):
        t += 0.5 + (0.2 if i % 3 else -0.2)
        bunch = 5 if i % 600 == 0 else 1  # a stalled link delivering at once
        for _ in range(bunch):
            assert limiter.allow("r1", now=t), (i, t)
    assert limiter.take_dropped() == {}
    assert limiter.take_started() == []


def test_a_spell_of_limiting_is_recorded_once_at_its_start_and_once_at_its_end() -> None:
    limiter: RateLimiter[str] = RateLimiter(rate=10.0, burst=10.0)
    for i in range(10_000):  # 10 s at 1,000 a second
        limiter.allow("r3", now=i / 1000)
    assert limiter.limited("r3")
    started = limiter.take_started()
    assert len(started) == 1 and started[0][0] == "r3", started
    assert limiter.take_ended() == []
    # Quiet for a second: the next message finds a full bucket and ends the spell.
    assert limiter.allow("r3", now=11.0)
    ended = limiter.take_ended()
    dropped = limiter.take_dropped()["r3"]
    assert ended == [("r3", 11.0, dropped)], (ended, dropped)
    assert not limiter.limited("r3")
    assert limiter.take_started() == []


def test_a_clock_going_back_refills_nothing() -> None:
    limiter: RateLimiter[str] = RateLimiter(rate=1.0, burst=1.0)
    assert limiter.allow("a", now=10.0)
    assert not limiter.allow("a", now=5.0)
    assert not limiter.allow("a", now=10.5)  # counted from 10.0, not from 5.0
    assert limiter.allow("a", now=11.0)


@pytest.mark.parametrize(
    ("rate", "burst", "says"),
    [(0, 1, "rate must be positive"), (-1, 1, "rate must be positive"),
     (5, 0.5, "burst must be at least 1")],
)  # fmt: skip
def test_bad_settings_are_refused_in_one_line(rate: float, burst: float, says: str) -> None:
    with pytest.raises(ConfigError, match=says):
        RateLimiter(rate, burst)


@pytest.mark.parametrize(
    ("field", "value", "says"),
    [("rate_limit", 0.5, "rate_limit must be 0 .no limit. or at least 1"),
     ("rate_limit", -1, "rate_limit must be 0"),
     ("rate_burst", 0, "rate_burst must be at least 1"),
     ("queue_size", -1, "queue_size must be 0 .unbounded. or more")],
)  # fmt: skip
def test_the_coordinator_refuses_bad_limits(field: str, value: float, says: str) -> None:
    with pytest.raises(ConfigError, match=says):
        CoordinatorConf(trial=TRIAL, out=Path("unused"), **{field: value})


# --- the coordinator's callbacks ---------------------------------------------------------


class _Payload:
    def __init__(self, data: bytes) -> None:
        self.data = data
        self.read = 0

    def to_bytes(self) -> bytes:
        self.read += 1
        return self.data

    def __len__(self) -> int:  # as ZBytes: no copy, not a read
        return len(self.data)


class _Sample:
    """What the callbacks use of a ``zenoh.Sample``."""

    def __init__(self, key: str, data: bytes = b"", kind: Any = zenoh.SampleKind.PUT) -> None:
        self.key_expr = key
        self.payload = _Payload(data)
        self.kind = kind


class _Liveliness:
    def __init__(self, session: _Session) -> None:
        self.session = session

    def declare_subscriber(self, key: str, callback: Callable[[Any], None], history: bool) -> str:
        self.session.callbacks[key] = callback
        return key

    def declare_token(self, key: str) -> str:
        return key


class _Info:
    def routers_zid(self) -> list[str]:
        return ["router"]


class _Session:
    """Records the callbacks ``Coordinator.listen`` declares, by key expression."""

    def __init__(self) -> None:
        self.callbacks: dict[str, Callable[[Any], None]] = {}
        self.info = _Info()

    def declare_subscriber(self, key: str, callback: Callable[[Any], None]) -> str:
        self.callbacks[key] = callback
        return key

    def liveliness(self) -> _Liveliness:
        return _Liveliness(self)


def _heartbeat(robot: str, seq: int) -> bytes:
    return wire.encode_status(
        wire.Status(
            robot=robot, trial=TRIAL, learner="utree", criterion="sands", pid=1, episode=seq,
            steps=seq, leaves=1, round=0, state="learning", version=seq, seq=seq,
            sent=time.time(), progress_at=None, recent={"episodes": 0.0},
        )
    )  # fmt: skip


def _flooded(tmp_path: Path, **limits: Any) -> tuple[Coordinator, list[_Sample], float]:
    """A coordinator whose callbacks got a flood from ``r3`` (FLOOD heartbeats, half
    garbage, and FLOOD late results) with one honest heartbeat of ``r1`` every 1,000
    messages and ``r1``'s token in the middle; the samples and the seconds it took."""
    conf = CoordinatorConf(trial=TRIAL, out=tmp_path, **limits)
    session = _Session()
    coordinator = Coordinator(conf, session, io.StringIO())  # type: ignore[arg-type]
    coordinator.listen()
    status = session.callbacks[keys.all_statuses(TRIAL)]
    late = session.callbacks[keys.all_results(TRIAL)]
    token = session.callbacks[keys.all_robots(TRIAL)]
    valid, garbage = _heartbeat("r3", 1), b"\xc1 garbage"
    samples = []
    started = time.monotonic()
    for i in range(FLOOD):
        sample = _Sample(keys.status_key(TRIAL, "r3"), valid if i % 2 else garbage)
        samples.append(sample)
        status(sample)
        late(_Sample(keys.result_key(TRIAL, "r3"), garbage))
        if i % 1000 == 0:
            status(_Sample(keys.status_key(TRIAL, "r1"), _heartbeat("r1", i // 1000)))
        if i == FLOOD // 2:
            token(_Sample(keys.robot_key(TRIAL, "r1")))
    return coordinator, samples, time.monotonic() - started


def test_the_callbacks_queue_at_most_the_burst_and_the_rate_of_a_flood(tmp_path: Path) -> None:
    coordinator, samples, took = _flooded(tmp_path)
    conf = coordinator.conf
    honest = FLOOD // 1000
    bound = 2 * (conf.rate_burst + conf.rate_limit * took + 1)  # two kinds
    queued = coordinator.events.qsize()
    assert queued <= bound + honest, (queued, bound, took)
    # The dropped ones were never read.
    assert sum(s.payload.read for s in samples) <= bound
    coordinator.drain()
    seen = coordinator.robots["r1"]
    assert seen.live, "the token event was lost"
    assert seen.status is not None and seen.status.seq == honest - 1, "an honest beat was lost"
    dropped = coordinator.take_dropped()
    assert list(dropped) == ["r3"], dropped
    assert dropped["r3"] == 2 * FLOOD - (queued - honest), (dropped, queued)
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    limited = [(e["robot"], e["messages"]) for e in events if e["event"] == "rate_limited"]
    assert sorted(set(limited)) == [("r3", "late"), ("r3", "status")], events
    # A spell per kind, not a line per message.  Not exactly one: a stall of the flood
    # (a loaded machine) of burst / rate seconds fills the bucket, ends the spell and
    # lets the next one start.  Each new spell needs (burst - 1) / rate seconds of
    # refilling, so there are at most 1 + took * rate / (burst - 1) per kind.
    spells = 1 + int(took * conf.rate_limit / (conf.rate_burst - 1))
    assert max(limited.count(kind) for kind in set(limited)) <= spells, (limited, took)
    assert [e["robot"] for e in events if e["event"] == "joined"] == ["r1"], events


def test_control_without_the_limit_the_whole_flood_is_queued(tmp_path: Path) -> None:
    """The same flood with ``rate_limit=0, queue_size=0``: the bound above fails."""
    coordinator, samples, took = _flooded(tmp_path, rate_limit=0, queue_size=0)
    conf = CoordinatorConf(trial=TRIAL, out=tmp_path)
    bound = 2 * (conf.rate_burst + conf.rate_limit * took + 1)
    assert coordinator.events.qsize() == 2 * FLOOD + FLOOD // 1000 > bound + FLOOD // 1000
    assert all(s.payload.read == 1 for s in samples)
    assert coordinator.take_dropped() == {}


def test_a_full_queue_drops_and_counts_but_keeps_the_token_events(tmp_path: Path) -> None:
    """No rate limit, a queue of 100: the rest is dropped and counted, the honest robot's
    beats among them (hence the rate limit), but never its token."""
    coordinator, _, _ = _flooded(tmp_path, rate_limit=0, queue_size=100)
    assert coordinator.events.qsize() == 100
    assert len(coordinator.tokens) == 1
    coordinator.drain()
    assert coordinator.robots["r1"].live
    dropped = coordinator.take_dropped()
    assert sum(dropped.values()) == 2 * FLOOD + FLOOD // 1000 - 100, dropped
    assert dropped.get("r1", 0) > 0, dropped
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert [e["event"] for e in events].count("queue_full") == 1, events


def test_heartbeats_over_their_limit_are_dropped_unread_and_the_queue_is_bounded_in_bytes(
    tmp_path: Path,
) -> None:
    """Issue 26 item 6: 4 MB heartbeats were queued whole (the queue bounded by count, the
    64 KiB limit applied after it).  Now a heartbeat over ``wire.MAX_SMALL_MESSAGE`` is
    dropped before its payload is copied, and those under it fill at most
    ``queue_bytes``: counted per robot and reason in ``events.jsonl``."""
    conf = CoordinatorConf(
        trial=TRIAL, out=tmp_path, rate_limit=0, queue_size=0, queue_bytes=1 << 20
    )
    session = _Session()
    coordinator = Coordinator(conf, session, io.StringIO())  # type: ignore[arg-type]
    coordinator.listen()
    status = session.callbacks[keys.all_statuses(TRIAL)]
    huge = [_Sample(keys.status_key(TRIAL, "r3"), bytes(4 << 20)) for _ in range(8)]
    large = [_Sample(keys.status_key(TRIAL, "r3"), bytes(60 << 10)) for _ in range(100)]
    for sample in (*huge, *large):
        status(sample)
    assert all(s.payload.read == 0 for s in huge)
    fits = (1 << 20) // (60 << 10)
    assert coordinator.events.qsize() == fits == sum(s.payload.read for s in large)
    assert coordinator.queued_bytes == fits * (60 << 10)
    coordinator.drain()
    assert coordinator.queued_bytes == 0
    assert coordinator.take_dropped() == {"r3": 8 + 100 - fits}
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    counts = {e["why"]: e["count"] for e in events if e["event"] == "dropped"}
    assert counts == {"too large": 8, "queue full": 100 - fits}, events
