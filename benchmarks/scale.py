"""Benchmark: the service on several hosts, from 2 to 32 robot processes.

Run ``sudo python benchmarks/scale.py`` from the repository root (root: it makes
network namespaces).  Four network namespaces on one bridge stand for four hosts
(``tests.broker.netns.Hosts``, 10.77.0.0/24); each runs ``swarmtree broker``
on its own address, the other three joined to host 0's by ``--peer`` (a star).  For each robot
count n (default 2, 4, 8, 16, 32) a fresh trial ``n<n>`` gets n robot processes
(``swarmtree agent``, U-Tree against static opponents, spread round robin over
the hosts, each a client of its host's broker) and one coordinator on host 0,
which runs ``--rounds`` synchronous CLASS rounds with every robot (quorum n; each
robot learns exactly ``--round-episodes`` episodes a round and waits) and exits.
The first table gives the gather time of its ``rounds.jsonl`` (``gather_s``: the one
wildcard tree query to every robot, across the mesh, and the decoding of the
replies), median and largest over the rounds, beside the anchor measured in the
same run, 2 robots, and the ratio; and each robot process's resident memory
(``VmRSS`` of ``/proc/PID/status``) once its rounds are done.  The second gives
every stage of a round (wait, gather, combine, push; medians over the rounds
after the first, whose combine loads the compiled kernels)
and each beside its 2-robot figure, with the combine's time per tree (issue 25,
item 6: at most linear in the number of robots means that figure does not grow).

Every process is stopped by its pid and the namespaces are deleted when the
run ends, also on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import statistics
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.broker import netns
from tests.broker.service import (
    LISTENING,
    READY_TIMEOUT_S,
    Process,
    agent_args,
    agent_ready,
    cli_args,
    coordinator_args,
    process,
    read_jsonl,
)

PORT = 7447
"""Every host's broker port."""


def machine() -> str:
    """The machine's cores and load, for the table's header."""
    return f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} when it started"


def rss_mib(pid: int) -> float:
    """The resident memory of process ``pid`` in MiB (``VmRSS``), or NaN if it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def endpoint(hosts: netns.Hosts, i: int) -> str:
    """Host ``i``'s broker endpoint."""
    return f"tcp/{hosts.addresses[i]}:{PORT}"


def start_brokers(stack: contextlib.ExitStack, hosts: netns.Hosts) -> list[Process]:
    """One broker per host, each but host 0's with host 0's as ``--peer`` (a star, as
    deploy/README.md advises)."""
    started = []
    for i in range(len(hosts.names)):
        others = [endpoint(hosts, 0)] if i > 0 else []
        peers = [flag for other in others for flag in ("--peer", other)]
        args = cli_args("broker", "--listen", endpoint(hosts, i), "--insecure", *peers)
        started.append(stack.enter_context(process(hosts.args(i, args))))
    for broker in started:
        broker.wait_for_line(LISTENING, READY_TIMEOUT_S)
    return started


def one_count(
    hosts: netns.Hosts, n: int, rounds: int, episodes: int, folder: Path
) -> dict[str, Any]:
    """Run a trial of ``n`` robots to its end; its gather times and the robots' memory."""
    trial = f"n{n}"
    out = folder / trial
    with contextlib.ExitStack() as stack:
        robots = {}
        for k in range(n):
            robot = f"r{k}"
            host = k % len(hosts.names)
            args = agent_args(
                endpoint(hosts, host), trial, robot, None, "--seed", str(k),
                "--round-episodes", str(episodes),
            )  # fmt: skip
            robots[robot] = stack.enter_context(process(hosts.args(host, args)))
        for robot, proc in robots.items():
            proc.wait_for_line(agent_ready(robot), 10 * READY_TIMEOUT_S)
        flags = coordinator_args(
            endpoint(hosts, 0), trial, out, "--rounds", str(rounds), "--round-episodes",
            str(episodes), "--quorum", str(n), "--expect", str(n), "--deadline", "300",
            "--gather-timeout", "120",
        )  # fmt: skip
        started = time.monotonic()
        coordinator = stack.enter_context(process(hosts.args(0, flags)))
        code = coordinator.wait(timeout=rounds * 600.0)
        took = time.monotonic() - started
        if code != 0:
            raise RuntimeError(f"the coordinator of {trial} exited {code}: {coordinator.stderr()}")
        memory = [rss_mib(proc.pid) for proc in robots.values()]
    lines = read_jsonl(out / "rounds.jsonl")
    merged = [row for row in lines if row["status"] == "merged" and len(row["participants"]) == n]
    if len(merged) != rounds:
        statuses = [(line["status"], len(line["participants"])) for line in lines]
        raise RuntimeError(f"{trial}: not every round merged all {n} robots: {statuses}")
    gathers = [float(line["gather_s"]) for line in merged]
    # Round 1's combine loads the compiled CLASS kernels (1-2 s in a new process) and
    # its wait holds the robots' start-up: the stage table leaves it out.
    later = merged[1:] or merged
    stages = {stage: [float(line[f"{stage}_s"]) for line in later] for stage in STAGES}
    return {"n": n, "gathers": gathers, "stages": stages, "memory": memory, "took_s": took}


STAGES = ("wait", "gather", "combine", "push")
"""A round's stages, as ``rounds.jsonl`` times them (``<stage>_s``)."""


def stage_table(results: Sequence[dict[str, Any]]) -> str:
    """Every stage's median over the rounds per count, each beside the first count's."""
    first = results[0]
    base = {stage: statistics.median(first["stages"][stage]) for stage in STAGES}
    head = (
        "## A round's stages against the number of robots (medians over rounds 2 on; in"
        f" brackets the ratio to {first['n']} robots)\n\n"
        "| robots | wait (s) | gather (s) | combine (s) | push (s) | combine per tree (ms) |\n"
        "| ---: | ---: | ---: | ---: | ---: | ---: |\n"
    )
    rows = []
    for result in results:
        cells = []
        for stage in STAGES:
            median = statistics.median(result["stages"][stage])
            cells.append(f"{median:.3f} (x{median / base[stage]:.1f})")
        per_tree = 1000 * statistics.median(result["stages"]["combine"]) / result["n"]
        rows.append(f"| {result['n']} | {' | '.join(cells)} | {per_tree:.1f} |")
    return head + "\n".join(rows)


def table(
    results: Sequence[dict[str, Any]], hosts: int, rounds: int, episodes: int, where: str
) -> str:
    """The results as a Markdown table, each count beside the anchor (the first count)."""
    anchor = statistics.median(results[0]["gathers"])
    head = (
        f"## Gather time and memory against the number of robots ({where}; {hosts}"
        f" namespaces, one broker each in a star; {rounds} rounds of {episodes} episodes"
        " per count)\n\n"
        "| robots | hosts x robots | gather median (s) | gather max (s) | ratio to"
        f" {results[0]['n']} robots | robot RSS median (MiB) | robot RSS max (MiB) |"
        " trial (s) |\n"
        "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    )
    rows = []
    for result in results:
        median = statistics.median(result["gathers"])
        used = min(result["n"], hosts)
        rows.append(
            f"| {result['n']} | {used} x {-(-result['n'] // used)} | {median:.3f}"
            f" | {max(result['gathers']):.3f} | {median / anchor:.2f} |"
            f" {statistics.median(result['memory']):.1f} | {max(result['memory']):.1f} |"
            f" {result['took_s']:.0f} |"
        )
    return head + "\n".join(rows)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt  # unwinds the stacks, which stop every process


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the flags, run every count, print the table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--robots", default="2,4,8,16,32", help="robot counts; the first: anchor")
    parser.add_argument("--hosts", type=int, default=4, help="network namespaces (hosts)")
    parser.add_argument("--rounds", type=int, default=4, help="rounds per count")
    parser.add_argument("--round-episodes", type=int, default=10, help="episodes per round")
    args = parser.parse_args(argv)
    why = netns.unavailable()
    if why is not None:
        print(f"benchmarks/scale.py: {why}", file=sys.stderr)
        return 2
    counts = [int(x) for x in args.robots.split(",")]
    signal.signal(signal.SIGTERM, _interrupt)
    where = machine()
    results = []
    try:
        with (
            tempfile.TemporaryDirectory(prefix="swarmtree-scale-") as folder,
            netns.Hosts(args.hosts) as hosts,
            contextlib.ExitStack() as stack,
        ):
            brokers = start_brokers(stack, hosts)
            for n in counts:
                results.append(one_count(hosts, n, args.rounds, args.round_episodes, Path(folder)))
                print(
                    f"{n} robots: gather {results[-1]['gathers']} s, {results[-1]['took_s']:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            broker_rss = [rss_mib(broker.pid) for broker in brokers]
    except KeyboardInterrupt:
        print("interrupted; every process started was stopped", file=sys.stderr)
        return 130
    print(table(results, args.hosts, args.rounds, args.round_episodes, where))
    print()
    print(stage_table(results))
    print(f"\nBrokers' RSS at the end (MiB): {', '.join(f'{m:.1f}' for m in broker_rss)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
