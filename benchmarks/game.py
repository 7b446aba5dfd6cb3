"""Benchmark: the game host, each figure beside an anchor measured in the same run.

Run ``python benchmarks/game.py`` from the repository root.  It starts a broker
(``swarmtree broker``) and a raw echo process that answers a Zenoh get with a
move; then, one game after the other, 1, 2 and 4 robot processes playing the
learning players of a football_v1 game (1v1 and 2v1 against a scripted static
red, then 2v2), SARSA players with epsilon 1 (random actions, so that every
episode is as long as an in-process one).  It stops every process it started
by its pid when it ends.

joint step
    One hosted step: the turn encoded, one wildcard get to the robots, their
    moves decoded, the env stepped (``broker.game.Host``, run in this process),
    averaged over whole episodes; against one Zenoh get/reply round trip to the
    echo process through the same broker, with that game's turn as payload.
    Target (4 robots): at most 3 times the round trip.
episodes
    Hosted 2v2 episodes per second against the same env played in-process with
    random actions (same settings, at most ``--max-cycles`` steps).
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

from broker import keys, launch, wire
from broker.game import GameConf, Host
from broker.session import open_client
from env import football_v1

TRIAL = "bench"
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


CONFIGS: tuple[tuple[str, tuple[int, int], dict[str, str]], ...] = (
    ("1 robot (1v1, red scripted static)", (1, 1), {"red_0": "static"}),
    ("2 robots (2v1, red scripted static)", (2, 1), {"red_0": "static"}),
    ("4 robots (2v2)", (2, 2), {}),
)


def hosted(
    endpoint: str,
    session: zenoh.Session,
    n: int,
    team_size: tuple[int, int],
    scripted: dict[str, str],
    args: argparse.Namespace,
) -> tuple[Host, float, float]:
    """Host one game for its robots; the host, seconds of play, and the round trip (s)."""
    trial = f"{TRIAL}{n}"
    conf = GameConf(
        trial=trial,
        team_size=team_size,
        scripted=tuple(scripted.items()),
        episodes=args.episodes,
        max_cycles=args.max_cycles,
        seed=args.seed,
        connect=(endpoint,),
    )
    host = Host(conf, session, io.StringIO())
    info_data = wire.encode_game(host.info)

    def info(query: zenoh.Query) -> None:
        with query:
            query.reply(keys.game_info_key(trial), info_data, encoding=wire.GAME.encoding)

    with contextlib.ExitStack() as stack:
        stack.callback(session.declare_queryable(keys.game_info_key(trial), info).undeclare)
        for i, player in enumerate(host.players):
            rid = f"p{i}"
            args_ = launch.command(
                "agent", "--id", rid, "--trial", trial, "--connect", endpoint, "--game",
                "--player", player, "--learner", "sarsa", "--epsilon", "1",
                "--epsilon-decay", "1", "--seed", str(i),
            )  # fmt: skip
            ready = re.compile(rf"^swarmtree agent {rid} of trial ")
            stack.enter_context(launch.running(args_, ready, timeout=60))
        host.lobby()
        turn = wire.Turn(
            trial=trial,
            episode=1,
            step=1,
            over=False,
            goal="",
            players={
                p: wire.PlayerTurn(obs=tuple(range(4 * sum(team_size) + 1)), reward=-0.01, end="")
                for p in host.players
            },
        )
        payload = wire.encode_turn(turn)
        before = round_trip(session, payload, args.repeats)
        t0 = time.perf_counter()
        host.play(csv.writer(io.StringIO()), time.time())
        played = time.perf_counter() - t0
        after = round_trip(session, payload, args.repeats)
    return host, played, (before + after) / 2


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--max-cycles", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    endpoint = f"tcp/127.0.0.1:{launch.free_port()}"
    rows = []
    with contextlib.ExitStack() as stack:
        stack.enter_context(
            launch.running(launch.command("broker", "--listen", endpoint), launch.BROKER_READY)
        )
        stack.enter_context(
            launch.running([sys.executable, "-c", ECHO, endpoint], re.compile("echo ready"))
        )
        session = stack.enter_context(open_client([endpoint]))
        for n, (label, team_size, scripted) in enumerate(CONFIGS):
            host, played, rt = hosted(endpoint, session, n, team_size, scripted, args)
            rows.append((label, host, played, rt))
    label, host, played, rt = rows[-1]
    local_s, local_steps = in_process(host.tally.episodes, args.max_cycles, args.seed)
    print(
        f"Hosted football_v1 games, robot processes with SARSA at epsilon 1 (random actions), "
        f"{args.episodes} episodes of at most {args.max_cycles} steps each; the anchor: one "
        f"Zenoh get/reply to an echo process through the same broker with that game's turn "
        f"as payload (median of {args.repeats} before the game and {args.repeats} after)\n"
    )
    print("| figure | ours | anchor | ratio | target |")
    print("| --- | ---: | ---: | ---: | --- |")
    for label, h, t, r in rows:
        step = t / h.tally.steps
        target = f"<= 3: {'met' if step / r <= 3 else 'missed'}" if label.startswith("4") else ""
        print(
            f"| joint step, {label}, vs one get/reply | {1e3 * step:.3f} ms | {1e3 * r:.3f} ms "
            f"| {step / r:.2f} | {target} |"
        )
    steps, episodes = host.tally.steps, host.tally.episodes
    print(
        f"| episodes/s, 2v2 hosted vs in-process | {episodes / played:.1f} | "
        f"{episodes / local_s:.1f} | {local_s / played:.4f} | (none) |"
    )
    print(
        f"| steps/s, 2v2 hosted vs in-process | {steps / played:.0f} | "
        f"{local_steps / local_s:.0f} | {(steps / played) / (local_steps / local_s):.4f} | "
        "(none) |"
    )
    missed = {label: sum(h.tally.missed.values()) for label, h, _, _ in rows}
    print(f"\nmoves missed: {missed}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
