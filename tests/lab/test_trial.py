"""``swarmtree trial``: synchronous rounds make a trial an experiment that repeats exactly.

Small real trials (a broker, robot processes and a coordinator per arm, on loopback)
are run twice with the same seeds, and everything they leave is compared after
removing what depends on the machine's speed: the rounds' stage seconds and start
times, the events' times (and the order robots happened to join in), each
episode's wall-clock time, the reports' ``## Time`` sections and the summaries'
``timing`` parts.  Checkpoints are compared byte for byte.  That asynchronous rounds
are the mode that may differ is shown at the service level, where a straggler makes
it certain: tests/broker/test_sync_rounds.py.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from lab.stats import VERDICTS
from tests.broker.service import cli_args, run_trial

pytestmark = [pytest.mark.integration, pytest.mark.slow]

TIMING = {"started", "finished", "wait_s", "gather_s", "combine_s", "push_s", "t", "timing"}
"""Keys whose values are times or durations (``rounds.jsonl``, ``events.jsonl``,
``summary.json``)."""
GAME_TIMING = {"seconds", "held_s"}
"""The game report's summary: each arm's wall time and the seconds it was held."""
TRIAL_S = 600.0
"""A bound on one small trial on a loaded machine (about 15 s on an idle one)."""


def _clean(value: Any, out: Path, timing: set[str]) -> Any:
    if isinstance(value, dict):
        return {k: _clean(v, out, timing) for k, v in value.items() if k not in timing}
    if isinstance(value, list):
        return [_clean(v, out, timing) for v in value]
    if isinstance(value, str):
        return value.replace(str(out), "OUT")
    return value


def results(out: Path) -> dict[str, Any]:
    """What a trial left in ``out``, without what depends on the machine's speed."""
    timing = TIMING | GAME_TIMING
    found: dict[str, Any] = {}
    for path in sorted(out.rglob("*")):
        key = str(path.relative_to(out))
        if path.name == "rounds.jsonl":
            found[key] = [
                _clean(json.loads(x), out, timing) for x in path.read_text().split("\n")[:-1]
            ]
        elif path.name == "events.jsonl":  # which robot joined first is a matter of timing
            lines = path.read_text().split("\n")[:-1]
            found[key] = sorted(json.dumps(_clean(json.loads(x), out, timing)) for x in lines)
        elif path.name == "episodes.csv":
            rows = list(csv.reader(path.open()))
            drop = {rows[0].index(c) for c in ("time", "held_s") if c in rows[0]}
            found[key] = [[v for i, v in enumerate(r) if i not in drop] for r in rows]
        elif path.name in ("summary.json", "game.json"):
            found[key] = _clean(json.loads(path.read_text()), out, timing)
        elif path.name == "report.md":
            found[key] = path.read_text().split("## Time")[0].replace(str(out), "OUT")
        elif path.suffix == ".ckpt":
            found[key] = path.read_bytes()
    return found


def trial(out: Path, *flags: str) -> None:
    """Run ``swarmtree trial FLAGS --out OUT`` to its end; it must succeed."""
    code, stdout, stderr, _ = run_trial(cli_args("trial", *flags, "--out", str(out)), TRIAL_S)
    assert code == 0, (stdout, stderr)


def episode_counts(out: Path) -> set[int]:
    """How many episodes each robot of every arm learned."""
    logs = out.glob("s*/*/robots/*/episodes.csv")
    return {sum(1 for _ in csv.DictReader(log.open())) for log in logs}


SMALL = ("--robots", "2", "--rounds", "2", "--round-episodes", "25", "--greedy-episodes", "10")
SMALL += ("--seed", "7", "--no-progress")


@pytest.mark.parametrize("mode", [("class", "sands,smgr"), ("wss", "sarsa")], ids=["class", "wss"])
def test_a_synchronous_trial_run_twice_is_the_same_trial(
    tmp_path: Path, mode: tuple[str, str]
) -> None:
    flags = (*SMALL, "--mode", mode[0], "--members", mode[1])
    trial(tmp_path / "a", *flags)
    trial(tmp_path / "b", *flags)
    a, b = results(tmp_path / "a"), results(tmp_path / "b")
    assert sorted(a) == sorted(b)
    assert [k for k in a if a[k] != b[k]] == []
    assert any(k.endswith("robot.ckpt") for k in a) and any(k.endswith(".csv") for k in a)
    assert episode_counts(tmp_path / "a") == {50}  # every robot of both arms: 2 x 25


def test_control_another_seed_is_another_trial(tmp_path: Path) -> None:
    """The comparison above sees what the robots learned: seeds 7 and 8 differ in it."""
    flags = (*SMALL, "--mode", "wss", "--members", "sarsa")
    trial(tmp_path / "a", *flags)
    trial(tmp_path / "b", *(f if f != "7" else "8" for f in flags))
    a, b = results(tmp_path / "a"), results(tmp_path / "b")
    differ = [k for k in a if k.endswith(("robot.ckpt", "episodes.csv")) and a[k] != b.get(k)]
    assert differ, "two seeds gave the same robots"


def test_a_hosted_game_trial_run_twice_is_the_same_game(tmp_path: Path) -> None:
    flags = ("--game", "football", "--team-size", "2,1", "--red", "static", "--rounds", "2")
    flags += ("--round-episodes", "5", "--max-cycles", "100", "--arms", "coop,solo")
    flags += ("--no-progress",)
    trial(tmp_path / "a", *flags)
    trial(tmp_path / "b", *flags)
    a, b = results(tmp_path / "a"), results(tmp_path / "b")
    assert sorted(a) == sorted(b)
    assert [k for k in a if a[k] != b[k]] == []
    assert any(k.endswith("game/episodes.csv") for k in a)
    for arm in ("coop", "solo"):
        rows = list(csv.DictReader((tmp_path / "a" / arm / "game" / "episodes.csv").open()))
        assert len(rows) == 10 and {r["missed"] for r in rows} == {"0"}  # lockstep: none missed


def test_a_trial_over_seeds_pairs_them_and_a_rerun_continues(tmp_path: Path) -> None:
    out = tmp_path / "t"
    flags = (*SMALL, "--members", "sands,smgr")
    trial(out, *flags, "--seeds", "2")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == ["s7", "s1007"]
    greedy = summary["figures"]["greedy_actions_mean"]
    assert greedy["paired"]["n"] == 2 and greedy["paired"]["verdict"] in VERDICTS
    assert len(greedy["coop"]["values"]) == len(greedy["solo"]["values"]) == 2
    report = (out / "report.md").read_text()
    assert "over 2 seeds" in report and "[s1007](s1007/report.md)" in report
    kept = (out / "s7" / "coop" / "robots" / "r0-sands" / "robot.ckpt").stat().st_mtime_ns
    trial(out, *flags, "--seeds", "3")  # the first two seeds are kept, the third is run
    assert (out / "s7" / "coop" / "robots" / "r0-sands" / "robot.ckpt").stat().st_mtime_ns == kept
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == ["s7", "s1007", "s2007"]
    assert summary["figures"]["greedy_actions_mean"]["paired"]["n"] == 3
    rows = list(csv.DictReader((out / "seeds.csv").open()))
    assert [(r["seed"], r["arm"]) for r in rows] == [
        (s, arm) for s in ("s7", "s1007", "s2007") for arm in ("coop", "solo")
    ]
    coop = [float(r["greedy_actions_mean"]) for r in rows if r["arm"] == "coop"]
    assert coop == pytest.approx(summary["figures"]["greedy_actions_mean"]["coop"]["values"])
