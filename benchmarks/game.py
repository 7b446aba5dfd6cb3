"""Benchmark: the game host, each figure beside an anchor measured in the same run.

Run ``python benchmarks/game.py`` from the repository root.  It starts a broker
(``swarmtree broker``), four robot processes playing ``blue_0``, ``blue_1``,
``red_0``, ``red_1`` of a 2v2 football_v1 game (SARSA players with epsilon 1:
random actions, so that every episode is as long as the in-process one), and a
raw echo process that answers a Zenoh get with a move-sized payload; it stops
every one of them by its pid when it ends.

joint step
    One hosted step: the turn encoded, one wildcard get to the four robots, their
    moves decoded, the env stepped (``broker.game.Host``, run in this process),
    averaged over whole episodes; against one Zenoh get/reply round trip to the
    echo process through the same broker.  Target: at most 3 times the round trip.
episodes
    Hosted episodes per second against the same env played in-process with random
    actions (same settings, 2v2, at most ``--max-cycles`` steps).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import re
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from broker import keys, wire
from broker.config import open_client
from broker.game import GameConf, Host
from env import football_v1
from tests.broker.service import LISTENING, cli_args, free_port, process

TRIAL = "bench"
PLAYERS = ("blue_0", "blue_1", "red_0", "red_1")
ECHO = """
import sys, time, zenoh
from broker import keys, wire
from broker.config import open_client
session = open_client([sys.argv[1]])
move = wire.encode_move(wire.Move(robot="echo", player="blue_0", episode=1, step=1,
                                  action=1, hold=False))
key = keys.play_key("echo", "echo")
def reply(query):
    with query:
        query.reply(key, move, encoding=wire.MOVE.encoding)
q = session.declare_queryable(key, reply)
print("echo ready", flush=True)
while True:
    time.sleep(1)
"""


def round_trip(session: zenoh.Session, payload: bytes, repeats: int) -> float:
    """Median seconds of one get/reply to the echo process (the reply decoded)."""
    key = keys.play_key("echo", "echo")
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        replies = list(session.get(key, payload=payload, timeout=5.0))
        wire.decode_move(replies[0].ok.payload.to_bytes())  # type: ignore[union-attr]
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def in_process(episodes: int, max_cycles: int, seed: int) -> tuple[float, int]:
    """Seconds and steps of ``episodes`` random-action 2v2 episodes in-process."""
    env = football_v1.parallel_env(team_size=(2, 2), max_cycles=max_cycles)
    rng = np.random.default_rng(seed)
    steps = 0
    t0 = time.perf_counter()
    env.reset(seed=seed)
    for e in range(episodes):
        if e:
            env.reset()
        while env.agents:
            env.step({a: int(rng.integers(7)) for a in env.agents})
            steps += 1
    return time.perf_counter() - t0, steps


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--max-cycles", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with contextlib.ExitStack() as stack:
        stack.enter_context(process(cli_args("broker", "--listen", endpoint), LISTENING))
        stack.enter_context(
            process([sys.executable, "-c", ECHO, endpoint], re.compile("echo ready"))
        )
        conf = GameConf(
            trial=TRIAL,
            team_size=(2, 2),
            episodes=args.episodes,
            max_cycles=args.max_cycles,
            seed=args.seed,
            connect=(endpoint,),
        )
        session = stack.enter_context(open_client([endpoint]))
        host = Host(conf, session, io.StringIO())
        info_data = wire.encode_game(host.info)

        def info(query: zenoh.Query) -> None:
            with query:
                query.reply(keys.game_info_key(TRIAL), info_data, encoding=wire.GAME.encoding)

        stack.callback(session.declare_queryable(keys.game_info_key(TRIAL), info).undeclare)
        for i, player in enumerate(PLAYERS):
            stack.enter_context(
                process(
                    cli_args(
                        "agent",
                        "--id",
                        f"p{i}",
                        "--trial",
                        TRIAL,
                        "--connect",
                        endpoint,
                        "--game",
                        "--player",
                        player,
                        "--learner",
                        "sarsa",
                        "--epsilon",
                        "1",
                        "--epsilon-decay",
                        "1",
                        "--seed",
                        str(i),
                    ),
                    re.compile(rf"^swarmtree agent p{i} of trial "),
                    timeout=60,
                )
            )
        host.lobby()
        turn = wire.Turn(
            trial=TRIAL,
            episode=1,
            step=1,
            over=False,
            goal="",
            players={
                p: wire.PlayerTurn(obs=tuple(range(15)), reward=-0.01, end="") for p in PLAYERS
            },
        )
        payload = wire.encode_turn(turn)
        before = round_trip(session, payload, args.repeats)
        t0 = time.perf_counter()
        host.play(csv.writer(io.StringIO()), time.time())
        hosted_s = time.perf_counter() - t0
        after = round_trip(session, payload, args.repeats)
        steps, episodes = host.tally.steps, host.tally.episodes
        local_s, local_steps = in_process(episodes, args.max_cycles, args.seed)
    rt = (before + after) / 2
    step = hosted_s / steps
    print(
        f"Hosted 2v2 football_v1, 4 robot processes (SARSA, epsilon 1), {episodes} episodes "
        f"of at most {args.max_cycles} steps; Zenoh round trip: median of {args.repeats} gets "
        f"before and after, {len(payload)}-byte turn as payload\n"
    )
    print("| figure | ours | anchor | ratio | target |")
    print("| --- | ---: | ---: | ---: | --- |")
    verdict = "met" if step / rt <= 3 else "missed"
    print(
        f"| joint step (4 robots) vs one get/reply | {1e3 * step:.3f} ms | {1e3 * rt:.3f} ms | "
        f"{step / rt:.2f} | <= 3: {verdict} |"
    )
    print(
        f"| episodes/s hosted vs in-process | {episodes / hosted_s:.1f} | "
        f"{episodes / local_s:.1f} | {local_s / hosted_s:.4f} | (none) |"
    )
    print(
        f"| steps/s hosted vs in-process | {steps / hosted_s:.0f} | {local_steps / local_s:.0f} | "
        f"{(steps / hosted_s) / (local_steps / local_s):.4f} | (none) |"
    )
    print(
        f"\nmissed moves: {sum(host.tally.missed.values())} of {steps * len(PLAYERS)}; "
        f"round trip before {1e3 * before:.3f} ms, after {1e3 * after:.3f} ms"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
