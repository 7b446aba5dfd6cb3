"""The chapter-2 runner: O1 within its target, a tiny run through the CLI, bad input."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from env.society.params import SocietyParams
from lab import chapter2
from lab.thesis import TABLE_2_1
from swarmtree.run import insbot

PARAMS = dataclasses.replace(SocietyParams(), dt=0.1)


@pytest.mark.parametrize("who", ["cockroach", "insbot"])
def test_lone_residence_is_within_10_percent_of_table_2_1(who: str) -> None:
    """O1: the censored exponential rate of lone residence bouts (stopping under a
    shelter to leaving its disc) against Table 2.1, for the model as committed."""
    trials = 2000 if who == "cockroach" else 400
    rates = chapter2.lone_rates(
        chapter2.O1_CONDITIONS[f"o1-{who}"], PARAMS, trials, 1800.0, seed=123
    )
    for shelter in ("bright", "dark"):
        target = TABLE_2_1[(who, shelter)]
        assert rates[shelter] == pytest.approx(target, rel=0.10), (shelter, rates)


def test_the_robot_table_follows_the_cockroach_model() -> None:
    table = insbot.derive_robot_table(PARAMS)
    c = PARAMS.cockroach
    assert table.parameters["lam"] == c.lam
    assert table.parameters["join_rate"] == c.join_rate
    assert table.parameters["capacity"] == c.capacity


def test_the_robot_table_takes_the_models_crowd() -> None:
    four = insbot.derive_robot_table(PARAMS)
    crowd = insbot.derive_robot_table(PARAMS, insbot.InsBotModel(crowd=11.0))
    assert crowd.parameters["crowd"] == 11.0
    assert np.all(crowd.centre_stay[1:, 4] > four.centre_stay[1:, 4])  # stays longer
    np.testing.assert_array_equal(crowd.centre_stay[:, :4], four.centre_stay[:, :4])


def test_the_crowd_fit_scores_mixed_o2_and_o3_only(monkeypatch: pytest.MonkeyPatch) -> None:
    ran = []
    simulate = chapter2.simulate

    def spy(condition: chapter2.Condition, *args: object, **kw: object) -> chapter2.Outcome:
        ran.append((condition.name, kw["model"]))
        return simulate(condition, *args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(chapter2, "simulate", spy)
    monkeypatch.setattr(chapter2.multiprocessing, "get_context", lambda _: _Serial)
    rows = chapter2.fit_crowd([4.0, 9.0], trials=3, duration_s=60.0, workers=1)
    assert sorted(name for name, _ in ran) == ["o2-mixed"] * 2 + ["o3-mixed"] * 2  # no O4
    assert {m.crowd for _, m in ran} == {4.0, 9.0}
    assert [r["crowd"] for r in rows] == [4.0, 9.0]
    for r in rows:
        assert r["loss"] == pytest.approx(
            chapter2.crowd_loss(r["o2_mixed_one"], r["o3_mixed_dark"], r["o3_mixed_bright"])
        )


def test_the_perception_census_counts_each_stopped_robot_among_its_shelters_residents() -> None:
    found = chapter2.perception_census(trials=20, warm_s=900.0, census_s=120.0)
    counts = np.array(found["counts"])
    assert counts.shape == (17, 5) and counts.sum() > 0
    assert counts[0].sum() == 0  # a stopped robot in a disc is itself sheltered
    assert sum(found["shelter_seen"].values()) == pytest.approx(1.0)


class _Serial:
    """A stand-in for a process pool that maps in this process (so a spy sees the calls)."""

    @staticmethod
    def Pool(_: int) -> _Serial:  # the multiprocessing context's name
        return _Serial()

    def __enter__(self) -> _Serial:
        return self

    def __exit__(self, *_: object) -> None:
        return None

    def map(self, fn, items):  # type: ignore[no-untyped-def]
        return [fn(i) for i in items]


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "swarmtree", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
    )


def test_a_tiny_society_run_writes_its_report_and_data(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = run_cli(
        "society",
        "--condition",
        "o3-mixed",
        "--trials",
        "6",
        "--hours",
        "0.05",
        "--workers",
        "2",
        "--out",
        str(out),
        cwd=Path(__file__).resolve().parents[2],
    )
    assert done.returncode == 0, done.stderr
    assert "report written to" in done.stdout
    data = np.load(out / "o3-mixed" / "occupancy.npz")
    assert data["cockroaches"].shape == (6, 4, 2)  # 0, 60, 120, 180 s
    assert (data["robots"].sum(axis=2) <= 4).all()
    meta = json.loads((out / "o3-mixed" / "condition.json").read_text())
    assert meta["n_robots"] == 4 and meta["trials"] == 6
    report = (out / "report.md").read_text()
    assert "0.030" in report and "59%" in report and "o3-mixed" in report
    for name in ("top_view.png", "fig2_15.png", "occupancy.png", "summary.json"):
        assert (out / name).stat().st_size > 0
    again = run_cli(
        "society",
        "--condition",
        "o3-mixed",
        "--report-only",
        "--out",
        str(out),
        cwd=Path(__file__).resolve().parents[2],
    )
    assert again.returncode == 0, again.stderr


def test_a_run_is_the_same_whatever_the_number_of_workers(tmp_path: Path) -> None:
    results = []
    for workers in (1, 2):
        plan = chapter2.Chapter2Plan(
            out=tmp_path / f"w{workers}",
            trials=4,
            duration_s=120.0,
            chunks=2,
            workers=workers,
            conditions=("o2-pure",),
            progress=False,
        )
        chapter2.run_chapter2(plan)
        results.append(np.load(plan.out / "o2-pure" / "occupancy.npz")["cockroaches"])
    assert np.array_equal(results[0], results[1])


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("society", "--condition", "o9", "--out", "x"), "invalid choice"),
        (("society", "--condition", "o2-pure", "--hours", "-1", "--out", "x"), "--hours"),
        (("society", "--condition", "o2-pure", "--dt", "5", "--out", "x"), "--dt"),
        (("reproduce", "chapter2", "--report-only", "--out", "nowhere"), "no chapter-2 run"),
    ],
)
def test_bad_input_is_one_line(args: tuple[str, ...], needle: str, tmp_path: Path) -> None:
    done = run_cli(*args, cwd=tmp_path)
    assert done.returncode == 2
    assert needle in done.stderr
    assert "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_skipping_the_ir_of_stopped_robots_changes_no_action() -> None:
    """The runner computes IR only for robots whose next act reads it: the actions and
    the trajectories are the same, bit for bit, as with every robot's IR computed."""
    from env.society.sim import Society
    from env.society_v0 import make_params

    params = make_params("dark-bright", 0.1, PARAMS)
    runs = []
    skipped = 0
    for lazy in (False, True):
        rng = np.random.default_rng(5)
        sim = Society(params, 12, 4, 8, rng)
        ctl = insbot.make_controller(params, 32, "dark", rng)
        wheels_seen = []
        for _ in range(3000):
            mask = ctl.needs_ir().reshape(8, 4) if lazy else None
            if lazy:
                skipped += int((~ctl.needs_ir()).sum())
            wheels = ctl.act(sim.observe(mask).reshape(32, -1)).reshape(8, 4, 2)
            sim.step(wheels)
            wheels_seen.append(wheels)
        runs.append((np.array(wheels_seen), sim.rxy.copy(), sim.cx.copy()))
    assert skipped > 1000  # stopped robots were skipped
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a, b)
