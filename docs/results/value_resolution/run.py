"""Splits on noise: KS, UKS, IGR, UIGR against midfielders with a value resolution.

Usage: python docs/results/value_resolution/run.py OUT [EPISODES] [RESOLUTION] [METHODS]

Runs each of the four value-distribution criteria at its chapter-4 main-stage
threshold (docs/results/chapter4/thresholds.json; METHODS, comma-separated,
default all four), seeds 0-2, against
midfielders, with ``UTreeConfig.value_resolution`` = RESOLUTION (default 0.01),
under the main stage's stop rule (60,000 leaves).  Writes OUT/runs.csv: one row
per run with leaves, the episode it stopped at, the mean actions of its last
2,000 episodes and, for runs that reached EPISODES, the test-phase (last 10%)
and greedy actions.  A run folder already holding a finished run of the same
configuration is read, not rerun.  RESOLUTION 0 repeats the chapter-4 main
stage's own runs (same seeds and configuration): they are the baseline.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from agents.utree.learner import UTreeConfig
from lab.chapter4 import MAIN_GIVE_UP
from lab.runner import train
from swarmtree.run.checkpoints import load_run
from swarmtree.run.config import RunConfig

HERE = Path(__file__).resolve().parent
METHODS = ("ks", "uks", "igr", "uigr")


def main() -> None:
    out = Path(sys.argv[1])
    episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 20_000
    resolution = float(sys.argv[3]) if len(sys.argv) > 3 else 0.01
    methods = sys.argv[4].split(",") if len(sys.argv) > 4 else METHODS
    thresholds = json.loads((HERE.parent / "chapter4" / "thresholds.json").read_text())
    rows = []
    for method in methods:
        threshold = float(thresholds["midfielder"][method][0])
        for seed in (0, 1, 2):
            config = RunConfig(
                learner="utree",
                opponents="midfielder",
                episodes=episodes,
                seed=seed,
                greedy_episodes=100,
                utree=UTreeConfig(
                    criterion=method, threshold=threshold, value_resolution=resolution
                ),
            )
            run = out / f"{method}-s{seed}"
            try:
                same = load_run(run).config == config
            except (OSError, ValueError):
                same = False
            s = json.loads((run / "summary.json").read_text()) if same else {}
            if not s or s.get("interrupted"):
                s = train(config, run, progress=False, force=True, give_up=MAIN_GIVE_UP)
            finished = not s.get("stopped_early")
            with open(run / "episodes.csv", newline="") as handle:
                actions = [int(r["actions"]) for r in csv.DictReader(handle)]
            rows.append(
                {
                    "method": method,
                    "threshold": threshold,
                    "value_resolution": resolution,
                    "seed": seed,
                    "episodes_run": len(actions),
                    "stop_reason": s.get("stop_reason", ""),
                    "leaves": s["leaves"],
                    "last_2000_actions_mean": round(sum(actions[-2000:]) / len(actions[-2000:]), 3),
                    "test_actions_mean": round(s["test_actions_mean"], 3) if finished else "",
                    "greedy_actions_mean": s.get("greedy_actions_mean", ""),
                    "train_seconds": round(s["train_seconds"], 1),
                }
            )
            print(rows[-1], flush=True)
    with open(out / "runs.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"{len(rows)} runs -> {out / 'runs.csv'}")


if __name__ == "__main__":
    main()
