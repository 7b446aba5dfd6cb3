"""What a robot process loads: start-up time, memory and modules of ``swarmtree agent``.

Run ``python benchmarks/startup.py`` from the repository root.  It starts a broker,
then ``--repeats`` times a robot process (``swarmtree agent``, a U-Tree against static
opponents, or ``--game`` a player of a hosted football game's description-less
start), and measures from the spawn to the robot's ready line: the wall time, the
process's resident memory (VmRSS) at that line, and which first-party modules it had
imported (``python -X importtime``, which lists every import on stderr), by package.
As an anchor it measures a bare ``python -c "import zenoh, numpy"`` the same way
(time to exit and its peak RSS): what any zenoh client pays before our code.

``--program broker.cli`` measures a tree from before issue 23, whose command line was
``python -m broker.cli``; run it with ``PYTHONPATH`` at that tree's root.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

READY_TIMEOUT_S = 120.0
FIRST_PARTY = ("agents", "env", "lab", "broker", "swarmtree")
BROKER_READY = re.compile(r"^swarmtree broker listening on (\S+)")
AGENT_READY = re.compile(r"^swarmtree agent \S+ of trial \S+: ")


def _rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def _wait_line(proc: subprocess.Popen[str], pattern: re.Pattern[str]) -> re.Match[str]:
    assert proc.stdout is not None
    deadline = time.monotonic() + READY_TIMEOUT_S
    for line in proc.stdout:
        if match := pattern.search(line):
            return match
        if time.monotonic() > deadline:
            break
    raise SystemExit(f"no ready line matching {pattern.pattern!r}; exit code {proc.poll()}")


def _modules(importtime: str) -> dict[str, list[str]]:
    """First-party modules named in ``-X importtime`` output, by top-level package."""
    found: dict[str, set[str]] = collections.defaultdict(set)
    for line in importtime.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        name = line.rsplit("|", 1)[1].strip()
        top = name.split(".")[0]
        if top in FIRST_PARTY:
            found[top].add(name)
    return {k: sorted(v) for k, v in found.items()}


def robot_once(program: str, endpoint: str, state: Path, k: int) -> dict[str, object]:
    """One robot process from spawn to its ready line."""
    args = [sys.executable, "-X", "importtime", "-m", program, "agent", "--id", f"s{k}"]
    args += ["--trial", "startup", "--connect", endpoint, "--learner", "utree"]
    args += ["--opponents", "static", "--state-dir", str(state / f"s{k}")]
    started = time.perf_counter()
    proc = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        _wait_line(proc, AGENT_READY)
        seconds = time.perf_counter() - started
        rss = _rss_kib(proc.pid) / 1024
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=60)
    return {"seconds": seconds, "rss_mib": rss, "modules": _modules(err)}


def anchor_once() -> dict[str, float]:
    """A bare ``import zenoh, numpy``: its wall time and peak memory."""
    started = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", "import zenoh, numpy"])
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - started
    assert status == 0
    return {"seconds": seconds, "rss_mib": usage.ru_maxrss / 1024}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--program", default="swarmtree", help="python -m PROGRAM (swarmtree)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--state", type=Path, default=Path("/tmp/swarmtree-startup"))
    args = parser.parse_args()
    broker = subprocess.Popen(
        [sys.executable, "-m", args.program, "broker", "--listen", "tcp/127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
    )
    try:
        endpoint = _wait_line(broker, BROKER_READY).group(1)
        runs = [robot_once(args.program, endpoint, args.state, k) for k in range(args.repeats)]
    finally:
        broker.terminate()
        broker.wait(30)
    anchors = [anchor_once() for _ in range(args.repeats)]
    load = os.getloadavg()[0]
    print(f"## A robot process's start-up ({args.program}; load average {load:.1f})\n")
    print("| what | wall s (median) | RSS MiB (median) | ratio to the anchor (time / RSS) |")
    print("| --- | ---: | ---: | ---: |")
    t = statistics.median(float(r["seconds"]) for r in runs)  # type: ignore[arg-type]
    m = statistics.median(float(r["rss_mib"]) for r in runs)  # type: ignore[arg-type]
    at = statistics.median(a["seconds"] for a in anchors)
    am = statistics.median(a["rss_mib"] for a in anchors)
    ratio = f"{t / at:.2f} / {m / am:.2f}"
    print(f"| `swarmtree agent` to its ready line | {t:.2f} | {m:.1f} | {ratio} |")
    print(f"| anchor: `python -c 'import zenoh, numpy'` | {at:.2f} | {am:.1f} | 1 |")
    modules = runs[0]["modules"]
    assert isinstance(modules, dict)
    print("\nFirst-party modules the robot process imported, by package:\n")
    for top in FIRST_PARTY:
        names = modules.get(top, [])
        shown = ", ".join(names) if top in ("lab", "env") else f"{len(names)} modules"
        print(f"- {top}: {len(names)}{': ' + shown if names and top in ('lab', 'env') else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
