"""What an operator asks of a running service: which robots are live, and one robot's tree.

``swarmtree agents`` and ``swarmtree tree get`` call these over a client
session; they only read (liveliness, heartbeats, tree queries without a
round), so they never disturb a trial.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass
from typing import Any

import zenoh

from broker import keys, wire
from broker.session import undeclare
from swarmtree.errors import ConfigError, SwarmtreeError


@dataclass(frozen=True)
class LiveRobot:
    """A robot whose token is present, with its last heartbeat (if one came)."""

    trial: str
    robot: str
    status: wire.Status | None
    age: float | None
    """Seconds since that heartbeat was sent (None without one)."""

    def row(self) -> dict[str, Any]:
        """The ``swarmtree agents --json`` entry."""
        s = self.status
        return {
            "trial": self.trial,
            "id": self.robot,
            "learner": s.learner if s else None,
            "criterion": s.criterion if s else None,
            "episode": s.episode if s else None,
            "leaves": s.leaves if s else None,
            "round": s.round if s else None,
            "state": s.state if s else "no heartbeat",
            "heartbeat_age_s": None if self.age is None else round(self.age, 3),
            "recent": s.recent if s else {},
        }


def live_robots(
    session: zenoh.Session, trial: str | None = None, listen_s: float = 1.2
) -> list[LiveRobot]:
    """The live robots of ``trial`` (of every trial when None), each with a heartbeat
    heard within ``listen_s`` seconds (robots beat at least once a second)."""
    pattern = keys.all_robots(trial) if trial else keys.all_trials_robots()
    heard: queue.Queue[tuple[str, bytes]] = queue.Queue()
    statuses = f"{pattern}/status"
    sub = session.declare_subscriber(
        statuses, lambda sample: heard.put((str(sample.key_expr), sample.payload.to_bytes()))
    )
    try:
        present: set[tuple[str, str]] = set()
        for reply in session.liveliness().get(pattern, timeout=min(5.0, listen_s + 1)):
            if reply.ok is None:
                continue
            try:
                parts = keys.parse_key(str(reply.ok.key_expr))
            except ConfigError:
                continue
            if parts.robot is not None and parts.kind == "robot":
                present.add((parts.trial, parts.robot))
        latest: dict[tuple[str, str], wire.Status] = {}
        deadline = time.monotonic() + listen_s
        while time.monotonic() < deadline:
            try:
                key, data = heard.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            try:
                parts = keys.parse_key(key)
                if parts.robot is None:
                    continue
                status = wire.decode_status(data, robot=parts.robot, trial=parts.trial)
            except SwarmtreeError:
                continue
            latest[(parts.trial, parts.robot)] = status
            if present and all(k in latest for k in present):
                break
    finally:
        undeclare(sub)
    now = time.time()
    out = []
    for trial_name, robot in sorted(present):
        last = latest.get((trial_name, robot))
        age = None if last is None else max(0.0, now - last.sent)
        out.append(LiveRobot(trial_name, robot, last, age))
    return out


def trials_with_robots(session: zenoh.Session) -> list[str]:
    """The trials that have a live robot now."""
    return sorted({r.trial for r in live_robots(session, None, listen_s=0.0)})


def fetch_tree(
    session: zenoh.Session,
    trial: str,
    robot: str,
    *,
    samples: bool = False,
    timeout: float = 10.0,
    max_bytes: int = wire.MAX_MESSAGE,
) -> wire.Snapshot:
    """One robot's snapshot (a tree query without a round: the robot keeps learning).

    ``ConfigError`` when no such robot answers (the message lists the live ones) or
    when its answer is not a valid snapshot.
    """
    key = keys.tree_key(trial, robot)
    errors = []
    # The reply takes the query's congestion control: BLOCK, so a large tree is not dropped.
    selector = f"{key}?samples={int(samples)}"
    block = zenoh.CongestionControl.BLOCK
    for reply in session.get(selector, timeout=timeout, congestion_control=block):
        if reply.ok is None:
            errors.append(reply.err.payload.to_string() if reply.err is not None else "error")
            continue
        try:
            return wire.decode_snapshot(
                reply.ok.payload.to_bytes(), robot=robot, trial=trial, max_bytes=max_bytes
            )
        except SwarmtreeError as error:
            raise ConfigError(f"robot {robot} answered with a bad snapshot: {error}") from None
    live = [r.robot for r in live_robots(session, trial, listen_s=0.0)]
    if robot in live:
        why = "; ".join(errors) or f"no answer within {timeout:g} s"
        raise ConfigError(
            f"robot {robot} of trial {trial} is live but did not send its tree ({why})"
        )
    others = ", ".join(live) if live else "none"
    raise ConfigError(f"no robot {robot!r} in trial {trial!r}; live robots there: {others}")
