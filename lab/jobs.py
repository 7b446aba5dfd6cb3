"""Many runs on several processes: the job runner of the reproductions.

A ``Job`` is one run folder to fill; ``run_jobs`` runs jobs longest first,
each in a process of its own, and skips those whose folder already holds a
finished run of the same configuration; an interrupted run continues from its
checkpoint (``lab.runner.interrupted_part``), so an interrupted reproduction
continues where it stopped.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import signal
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

from lab.combine import combine_runs
from lab.runner import GiveUp, Interrupts, train
from swarmtree.errors import ConfigError
from swarmtree.progress import Progress
from swarmtree.run.checkpoints import Resumed, load_run, save
from swarmtree.run.config import RunConfig


@dataclass(frozen=True)
class Job:
    """One run of a reproduction."""

    stage: str  # "sweep" or "main"
    method: str
    opponent: str
    threshold: float | None
    seed: int
    config: RunConfig
    out: Path
    checkpoint: bool = False
    give_up: GiveUp | None = None
    class_inputs: tuple[Path, Path] | None = None
    """Run folders to combine by CLASS first; the run then continues the result."""

    @property
    def cost(self) -> float:
        """Rough relative cost, to start the longest runs first."""
        base = {"static": 1.0, "offender": 1.5, "midfielder": 3.0}.get(self.opponent, 2.0)
        if self.config.learner == "ensemble":
            base *= len(self.config.members)
        if self.method in ("ks", "uks"):
            base *= 2.5
        if self.method == "sarsa":
            base *= 0.3 if self.opponent == "static" else 4.0
        return base * self.config.episodes


def job_dir(
    root: Path, stage: str, method: str, opponent: str, threshold: float | None, seed: int
) -> Path:
    label = "none" if threshold is None else f"{threshold:g}"
    return root / "runs" / stage / opponent / method / f"t{label}-s{seed}"


def _completed(job: Job) -> dict[str, Any] | None:
    try:
        meta = json.loads((job.out / "config.json").read_text())
        summary = json.loads((job.out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    try:
        same = RunConfig.from_dict(meta["config"]) == job.config
    except (KeyError, TypeError, ConfigError):
        return None
    if not same or summary.get("interrupted"):
        return None
    return dict(summary)


def run_job(job: Job, interrupts: Interrupts | None = None) -> dict[str, Any]:
    """Run one job (or read its earlier result); return its summary."""
    done = _completed(job)
    if done is not None:
        return done
    resume = None
    stages: dict[str, Any] = {}
    if job.class_inputs is not None:
        resume, stages = _class_start(job)
    summary = train(
        job.config,
        job.out,
        progress=False,
        force=True,
        argv=["swarmtree", "reproduce"],
        checkpoint=job.checkpoint,
        give_up=job.give_up,
        resume=resume,
        interrupts=interrupts,
        continue_interrupted=job.class_inputs is None,
    )
    if stages:
        summary["class"] = stages
        (job.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _class_start(job: Job) -> tuple[Resumed, dict[str, Any]]:
    """CLASS on the job's two input runs, saved in its folder; the run to resume."""
    assert job.class_inputs is not None
    job.out.mkdir(parents=True, exist_ok=True)
    path = job.out / "class.ckpt"
    first, second = (load_run(p) for p in job.class_inputs)
    combined = combine_runs(first, second, seed=job.seed)
    stages: dict[str, Any] = {**combined.stages, "reduction": combined.reduction}
    combined.state["class"] = stages
    save(path, combined.state)
    return load_run(path), stages


def _job_main(job: Job) -> None:
    """Body of a job's own process: run it; on an exception leave ``<folder>.error.txt``."""
    # The parent's deferring handlers came with the fork; a signal before the run
    # starts deferring its own must stop this process, not be recorded and lost.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        run_job(job)
    except BaseException as error:  # the parent records the failure from the file
        _error_file(job).parent.mkdir(parents=True, exist_ok=True)
        _error_file(job).write_text(f"{type(error).__name__}: {error}\n")
        raise


def _error_file(job: Job) -> Path:
    return job.out.with_name(job.out.name + ".error.txt")


def _failure(job: Job, exitcode: int | None) -> dict[str, Any]:
    error = _error_file(job)
    reason = error.read_text().strip() if error.exists() else f"process exit code {exitcode}"
    if exitcode is not None and exitcode < 0:
        reason += f" (killed by signal {-exitcode}; out of memory?)"
    return no_result(reason)


def no_result(reason: str, not_run: bool = False) -> dict[str, Any]:
    """The summary of a run that produced none: it failed, or (``not_run``) never started."""
    return {
        "failed": True,
        "not_run": not_run,
        "error": reason,
        "stopped_early": True,
        "test_actions_mean": math.nan,
        "episodes": 0,
    }


def episodes_done(folder: Path) -> int:
    """How many episodes a run in ``folder`` has written so far: the numbers on the first
    and last complete lines of its ``episodes.csv`` (0 before the first).  A CLASS run
    numbers its episodes on from its inputs' (20,001 after two 20,000-episode runs).

    The runner flushes the file every 1,000 episodes, so a running job's count may lag
    by up to that many.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> episodes_done(folder)
    0
    >>> _ = (folder / "episodes.csv").write_text("episode,actions\\n1,12\\n2,40\\n3,1")
    >>> episodes_done(folder)  # the last line is still being written
    2
    >>> _ = (folder / "episodes.csv").write_text("episode,actions\\n20001,12\\n20002,40\\n")
    >>> episodes_done(folder)
    2
    """
    try:
        with (folder / "episodes.csv").open("rb") as f:
            head = f.read(4096).split(b"\n")[:-1]
            size = f.seek(0, os.SEEK_END)
            f.seek(max(0, size - 4096))
            lines = f.read().split(b"\n")[:-1]  # the text after the last newline is partial
    except OSError:
        return 0
    first = next((int(n) for n in _numbers(head)), 1)
    last = next((int(n) for n in _numbers(reversed(lines))), 0)
    return max(0, last - first + 1)


def _numbers(lines: Iterable[bytes]) -> Iterator[bytes]:
    """The episode numbers that start ``lines`` (the header and partial lines have none)."""
    for line in lines:
        number = line.split(b",", 1)[0]
        if number.isdigit():
            yield number


def running_note(jobs: Sequence[Job]) -> str:
    """The runs in progress and how far each has got, for the progress line.

    Examples
    --------
    >>> from swarmtree.run.config import RunConfig
    >>> job = Job("main", "ks", "offender", 0.199, 0, RunConfig(episodes=100_000),
    ...           Path("/nonexistent"))
    >>> running_note([job])
    'offender ks s0 0/100,000'
    """
    return "; ".join(
        f"{j.opponent} {j.method} s{j.seed} {episodes_done(j.out):,}/{j.config.episodes:,}"
        for j in jobs
    )


class JobsInterrupted(Exception):
    """The reproduction was interrupted; finished runs are kept, a rerun continues."""


def run_jobs(jobs: Sequence[Job], workers: int, label: str) -> list[tuple[Job, dict[str, Any]]]:
    """Run ``jobs`` on ``workers`` processes, longest first; results in job order.

    Every job runs in a process of its own, so one that crashes or is killed
    (say, for memory) is recorded as failed and the others go on.  With one
    worker, jobs run in this process and errors propagate.  On SIGINT or
    SIGTERM the running jobs are asked to stop after their current episode
    (they are saved as interrupted, and continue from there next time) and ``JobsInterrupted``
    is raised.
    """
    results: dict[int, dict[str, Any]] = {}
    pending = []
    for i, job in enumerate(jobs):
        done = _completed(job)
        if done is not None:
            results[i] = done
        else:
            pending.append(i)
    pending.sort(key=lambda i: -jobs[i].cost)
    stops = Interrupts()
    # A log gets a line a minute (runs take minutes to hours); a terminal's bar moves each second.
    progress = Progress(len(jobs), label, "runs", initial=len(results), log_interval=60.0)
    with progress as bar, stops.deferred():
        bar.update(len(results))
        if workers == 1:
            for i in pending:
                results[i] = run_job(jobs[i], stops)
                bar.update(len(results))
                if stops.requested:
                    raise JobsInterrupted(f"{label}: interrupted")
        else:
            context = multiprocessing.get_context("fork")
            running: dict[int, multiprocessing.process.BaseProcess] = {}
            while pending or running:
                while pending and len(running) < workers and not stops.requested:
                    i = pending.pop(0)
                    started = context.Process(target=_job_main, args=(jobs[i],), daemon=False)
                    started.start()
                    running[i] = started
                wait([p.sentinel for p in running.values()], timeout=1.0)
                bar.update(len(results), running=running_note([jobs[i] for i in running]) or None)
                if stops.requested:
                    for process in running.values():
                        if process.pid is not None and process.exitcode is None:
                            os.kill(process.pid, signal.SIGTERM)
                    for process in running.values():
                        process.join(timeout=120)
                        if process.exitcode is None:
                            process.kill()
                            process.join()
                    raise JobsInterrupted(
                        f"{label}: interrupted; {len(results)} of {len(jobs)} runs finished "
                        "(rerun the same command to continue)"
                    )
                for i, process in list(running.items()):
                    if process.exitcode is None:
                        continue
                    process.join()
                    del running[i]
                    done = _completed(jobs[i])
                    results[i] = done if done is not None else _failure(jobs[i], process.exitcode)
                    bar.update(
                        len(results), running=running_note([jobs[i] for i in running]) or None
                    )
            bar.update(len(results), running=None)
    return [(job, results[i]) for i, job in enumerate(jobs)]


def finished_jobs(jobs: Sequence[Job]) -> list[tuple[Job, dict[str, Any]]]:
    """Each job with its summary if it has finished, else marked as not run."""
    not_run = no_result("not run (report written with --report-only)", not_run=True)
    return [(job, _completed(job) or dict(not_run)) for job in jobs]


def default_workers() -> int:
    """One process per core."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)
