"""A flooding robot: an authenticated robot that publishes as fast as it can.

``python -m tests.broker.flood_robot --connect tls/127.0.0.1:PORT --secure DIR
--trial T --id r3 --seconds 30`` opens a mutual-TLS client session with the
robot certificate ``DIR/robot-<id>.pem`` (the broker's roster must name it, so
its access control lets it publish on its own keys, and only there), declares
its liveliness token, and then, until ``--seconds`` pass or SIGTERM/SIGINT, puts
in turn on its own keys:

* a valid heartbeat (``wire.Status``), its episode count higher every
  ``REFRESH`` puts (encoding one costs as much as ten puts), so that the
  coordinator finds it ready for every round (it has no tree queryable, so it
  is never part of a merge: it is ``late`` in every round);
* a garbage heartbeat (bytes that are not a status);
* a garbage late result on its result key.

It prints ``flood_robot <id> of trial <trial>: flooding`` once its token is
declared, and at the end one JSON line of what it sent (``status_valid``,
``status_garbage``, ``result``, ``sent``, ``seconds``, ``per_s``).  It waits
``LINGER_S`` after its last put before it closes its session: closing drops
what the session's queues still hold (measured: some 3,700 messages lost
without the wait, none with it).

``--congestion block`` (the default) makes every put wait for room in the
session's queue; ``drop`` lets the session drop puts on a full queue.  Measured
here (10 s, a secure broker, one session subscribed to the robots' statuses and
results, 2 cores shared with other work): ``block`` sent 41,800 a second and
every one arrived; ``drop`` sent 72,200 a second of which 45,300 arrived (the
rest dropped on the way).  Both reach the subscriber at about the same rate;
``block`` is the default because then "sent" is "arrived", which the flood test
compares with the coordinator's drop counts.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path
from types import FrameType
from typing import IO

import zenoh

from broker import keys, pki, wire
from broker.session import open_client

GARBAGE = b"\xc1 not a status \xff" * 4
"""Bytes no decoder accepts (0xc1 is never valid msgpack)."""

LINGER_S = 2.0
"""Seconds between the last put and closing the session (which drops what is queued)."""

REFRESH = 100
"""A new valid heartbeat (a higher episode count) every this many."""

CONGESTION = {"block": zenoh.CongestionControl.BLOCK, "drop": zenoh.CongestionControl.DROP}


def _status(robot: str, trial: str, n: int) -> bytes:
    """A valid heartbeat whose episode count is ``n``."""
    return wire.encode_status(
        wire.Status(
            robot=robot,
            trial=trial,
            learner="utree",
            criterion="sands",
            pid=os.getpid(),
            episode=n,
            steps=n,
            leaves=1,
            round=0,
            state="learning",
            version=n,
            seq=n,
            sent=time.time(),
            progress_at=time.time(),
            recent={"episodes": 1.0},
        )
    )


def main(
    connect: str,
    directory: Path,
    trial: str,
    robot: str,
    seconds: float,
    congestion: str = "block",
    stdout: IO[str] = sys.stdout,
) -> int:
    """Flood for ``seconds`` (or until SIGTERM/SIGINT); print what was sent; exit 0."""
    stopped: list[int] = []

    def stop(signum: int, frame: FrameType | None) -> None:
        stopped.append(signum)

    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, stop)
    identity = pki.load_identity(directory, role="robot", id=robot)
    counts = {"status_valid": 0, "status_garbage": 0, "result": 0}
    with open_client([connect], identity=identity) as session:
        token = session.liveliness().declare_token(keys.robot_key(trial, robot))
        control = CONGESTION[congestion]
        status = session.declare_publisher(
            keys.status_key(trial, robot),
            encoding=wire.STATUS.encoding,
            congestion_control=control,
        )
        result = session.declare_publisher(
            keys.result_key(trial, robot), congestion_control=control
        )
        print(f"flood_robot {robot} of trial {trial}: flooding", file=stdout, flush=True)
        started = time.monotonic()
        end = started + seconds
        n = 0
        valid = b""
        while not stopped and time.monotonic() < end:
            n += 1
            if n % REFRESH == 1:  # encoding costs ten puts: a fresh count now and then
                valid = _status(robot, trial, n)
            status.put(valid)
            status.put(GARBAGE)
            result.put(GARBAGE)
            counts["status_valid"] += 1
            counts["status_garbage"] += 1
            counts["result"] += 1
        took = time.monotonic() - started
        # Closing the session drops what its queues still hold: let them go out first.
        time.sleep(LINGER_S)
        token.undeclare()  # type: ignore[no-untyped-call]
    sent = sum(counts.values())
    report = counts | {"sent": sent, "seconds": round(took, 3), "per_s": round(sent / took)}
    print(json.dumps(report), file=stdout, flush=True)
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m tests.broker.flood_robot")
    parser.add_argument("--connect", required=True, help="the secure broker's tls/ endpoint")
    parser.add_argument("--secure", type=Path, required=True, help="the PKI directory")
    parser.add_argument("--trial", required=True)
    parser.add_argument("--id", required=True, help="the robot's id (its certificate's)")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--congestion", choices=sorted(CONGESTION), default="block")
    args = parser.parse_args()
    sys.exit(main(args.connect, args.secure, args.trial, args.id, args.seconds, args.congestion))
