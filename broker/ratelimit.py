"""Token buckets: how many messages a sender may send a second, the excess counted.

The coordinator hears every robot's heartbeats and late results; a robot that
sends far more than it should (a bug, or a hostile robot holding a valid
certificate) must cost it neither memory nor the other robots' rounds.
``RateLimiter`` keeps one token bucket per key (the coordinator's keys: a robot
and a message kind).  A bucket holds at most ``burst`` tokens and fills at
``rate`` tokens a second; a message passes when it can take a whole token, else
it is refused and counted.  A key is *limited* from its first refused message
until a message finds its bucket full again (the sender kept below its rate for
``burst / rate`` seconds): the start and the end of every such spell are
recorded once, not once per message.

The class is pure: the caller passes the time (``now``, seconds on a clock that
does not jump back much; a step back refills nothing) and does the locking,
so tests drive it with a made-up clock.

Examples
--------
>>> limiter = RateLimiter(rate=2.0, burst=2.0)
>>> [limiter.allow("r1", now=0.0) for _ in range(3)]
[True, True, False]
>>> limiter.allow("r1", now=0.5)  # half a second: one token more
True
>>> limiter.take_dropped(), limiter.take_started()
({'r1': 1}, [('r1', 0.0)])
>>> limiter.allow("r1", now=5.0), limiter.take_ended()  # quiet long enough: a full bucket
(True, [('r1', 5.0, 1)])
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

from swarmtree.errors import ConfigError

K = TypeVar("K", bound=Hashable)


@dataclass
class _Bucket:
    tokens: float
    last: float
    """The time ``tokens`` was counted at."""
    spell: int = 0
    """Messages refused since the key became limited (0: not limited)."""


class RateLimiter(Generic[K]):
    """One token bucket per key: ``rate`` messages a second, bursts of ``burst``.

    Parameters
    ----------
    rate
        Tokens a bucket gains a second (positive).
    burst
        Most tokens a bucket holds, at least 1 (``rate`` by default, and a key
        starts with a full bucket).

    Raises
    ------
    ConfigError
        If ``rate`` is not positive or ``burst`` is below 1.
    """

    def __init__(self, rate: float, burst: float | None = None) -> None:
        burst = max(1.0, rate) if burst is None else burst
        if not rate > 0:
            raise ConfigError(f"rate must be positive, got {rate}")
        if not burst >= 1:
            raise ConfigError(f"burst must be at least 1, got {burst}")
        self.rate = float(rate)
        self.burst = float(burst)
        self._buckets: dict[K, _Bucket] = {}
        self._dropped: dict[K, int] = {}
        self._started: list[tuple[K, float]] = []
        self._ended: list[tuple[K, float, int]] = []

    def allow(self, key: K, now: float) -> bool:
        """Whether a message of ``key`` at time ``now`` passes (it takes a token if so)."""
        bucket = self._buckets.get(key)
        if bucket is None:
            bucket = self._buckets[key] = _Bucket(self.burst, now)
        else:
            gained = max(0.0, now - bucket.last) * self.rate
            bucket.tokens = min(self.burst, bucket.tokens + gained)
            bucket.last = max(bucket.last, now)
        if bucket.tokens >= 1.0:
            if bucket.spell and bucket.tokens >= self.burst:
                self._ended.append((key, now, bucket.spell))
                bucket.spell = 0
            bucket.tokens -= 1.0
            return True
        if not bucket.spell:
            self._started.append((key, now))
        bucket.spell += 1
        self._dropped[key] = self._dropped.get(key, 0) + 1
        return False

    def limited(self, key: K) -> bool:
        """Whether ``key`` is in a spell of refused messages."""
        bucket = self._buckets.get(key)
        return bucket is not None and bucket.spell > 0

    def take_dropped(self) -> dict[K, int]:
        """The messages refused per key since the last call (keys with none left out)."""
        dropped, self._dropped = self._dropped, {}
        return dropped

    def take_started(self) -> list[tuple[K, float]]:
        """The keys that became limited since the last call, with the time, in order."""
        started, self._started = self._started, []
        return started

    def take_ended(self) -> list[tuple[K, float, int]]:
        """The keys whose spell ended since the last call: the time and how many messages
        the spell refused, in order."""
        ended, self._ended = self._ended, []
        return ended
