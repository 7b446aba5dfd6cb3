#!/bin/bash
# The no-op trap experiment (docs/results/README.md): static opponents, KS at the
# chapter-4 sweep's threshold, seeds 0-9, exact greedy (thesis) against a tie
# tolerance.  Usage: run.sh OUT_DIR [EPISODES]; writes OUT_DIR/trap.csv.
set -euo pipefail
out=${1:?usage: run.sh OUT_DIR [EPISODES]}
episodes=${2:-10000}
mkdir -p "$out"
for tol in 0 0.005; do
  for seed in 0 1 2 3 4 5 6 7 8 9; do
    d="$out/tol$tol-s$seed"
    [ -f "$d/summary.json" ] || swarmtree run --learner utree --criterion ks --threshold 0.00627 \
      --opponents static --seed "$seed" --episodes "$episodes" --tie-tolerance "$tol" \
      --greedy-episodes 100 --out "$d" --force --no-progress > "$out/tol$tol-s$seed.log"
  done
done
python - "$out" <<'PY'
import csv, json, sys
from pathlib import Path
out = Path(sys.argv[1])
rows = []
for f in sorted(out.glob("tol*-s*/summary.json")):
    s = json.loads(f.read_text())
    tol = f.parent.name.split("-s")[0][3:]
    rows.append({
        "tie_tolerance": tol, "seed": s["seed"], "episodes": s["episodes"],
        "learn_scored": s["learn_outcomes"].get("learner_left", 0),
        "test_scored": s["test_outcomes"].get("learner_left", 0),
        "test_actions_mean": round(s["test_actions_mean"], 3),
        "greedy_actions_mean": round(s["greedy_actions_mean"], 3),
        "leaves": s["leaves"], "train_seconds": round(s["train_seconds"], 1),
    })
with open(out / "trap.csv", "w", newline="") as handle:
    writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
print(f"{len(rows)} runs -> {out / 'trap.csv'}")
PY
