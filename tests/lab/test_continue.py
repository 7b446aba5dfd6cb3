"""An interrupted run continued from its checkpoint ends as the uninterrupted run does."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Any

import pytest

from agents.utree.learner import UTreeConfig
from lab import jobs, runner
from lab.runner import Interrupts, train
from swarmtree.run.config import RunConfig

TIMING = {"train_seconds", "steps_per_second"}


def config(learner: str) -> RunConfig:
    extra: dict[str, Any] = {}
    if learner == "utree":
        extra["utree"] = UTreeConfig(criterion="smgr", threshold=0.05)
    return RunConfig(
        opponents="offender", learner=learner, episodes=400, greedy_episodes=20, **extra
    )


def counting(monkeypatch: pytest.MonkeyPatch, stops: Interrupts | None, at: int) -> dict[str, int]:
    """Count the episodes run; ask ``stops`` to stop after episode ``at``."""
    real = runner.run_episode
    calls = {"n": 0}

    def episode(learner: Any, task: Any) -> Any:
        calls["n"] += 1
        if stops is not None and calls["n"] == at:
            stops.signal = signal.SIGINT
        return real(learner, task)

    monkeypatch.setattr(runner, "run_episode", episode)
    return calls


@pytest.mark.parametrize("learner", ["sarsa", "utree"])
def test_an_interrupted_run_continues_to_the_uninterrupted_result(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, learner: str
) -> None:
    cfg = config(learner)
    whole = train(cfg, tmp_path / "whole", progress=False, checkpoint=False)
    out = tmp_path / "parts"
    stops = Interrupts()
    calls = counting(monkeypatch, stops, 150)
    part = train(cfg, out, progress=False, checkpoint=False, interrupts=stops,
                 continue_interrupted=True)  # fmt: skip
    assert part["interrupted"] and part["episodes"] == 150 and calls["n"] == 150
    assert (out / "learner.ckpt").exists()  # kept for continuing, checkpoint=False or not
    calls = counting(monkeypatch, None, 0)
    rest = train(cfg, out, progress=False, checkpoint=False, continue_interrupted=True)
    assert calls["n"] == 250  # the first 150 episodes were not played again
    assert not rest["interrupted"]
    assert {k: v for k, v in rest.items() if k not in TIMING} == {
        k: v for k, v in whole.items() if k not in TIMING
    }
    assert (out / "episodes.csv").read_bytes() == (tmp_path / "whole" / "episodes.csv").read_bytes()
    assert not (out / "learner.ckpt").exists()
    meta = json.loads((out / "config.json").read_text())
    assert [c["after_episode"] for c in meta["continued"]] == [150]


def test_a_part_killed_during_its_evaluation_still_continues(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A job runner's SIGTERM may kill an interrupted run in its greedy evaluation, after
    the checkpoint and before the summary: the run still continues from the checkpoint."""
    cfg = config("sarsa")
    stops = Interrupts()
    counting(monkeypatch, stops, 100)
    train(cfg, tmp_path, progress=False, checkpoint=False, interrupts=stops)
    (tmp_path / "summary.json").unlink()
    calls = counting(monkeypatch, None, 0)
    done = train(cfg, tmp_path, progress=False, checkpoint=False, continue_interrupted=True)
    assert calls["n"] == 300 and done["episodes"] == 400


def test_without_a_usable_checkpoint_the_run_starts_over(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = config("sarsa")
    stops = Interrupts()
    counting(monkeypatch, stops, 100)
    train(cfg, tmp_path, progress=False, checkpoint=False, interrupts=stops)
    (tmp_path / "learner.ckpt").write_bytes(b"damaged")
    calls = counting(monkeypatch, None, 0)
    done = train(cfg, tmp_path, progress=False, force=True, checkpoint=False,
                 continue_interrupted=True)  # fmt: skip
    assert calls["n"] == 400 and done["episodes"] == 400
    other = RunConfig(opponents="offender", episodes=401, greedy_episodes=20)
    assert runner.interrupted_part(other, tmp_path) is None  # another configuration


def test_the_job_runner_continues_an_interrupted_job(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    job = jobs.Job("main", "sarsa", "offender", None, 0, config("sarsa"), tmp_path / "job")
    stops = Interrupts()
    counting(monkeypatch, stops, 120)
    assert jobs.run_job(job, stops)["interrupted"]
    assert jobs.running_note([job]) == "offender sarsa s0 120/400"  # the progress line's count
    calls = counting(monkeypatch, None, 0)
    summary = jobs.run_job(job)
    assert calls["n"] == 280 and summary["episodes"] == 400 and not summary["interrupted"]
    assert jobs.episodes_done(job.out) == 400
