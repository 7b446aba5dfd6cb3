"""The lab's entry points: what each ``swarmtree`` lab command does, given typed arguments.

``swarmtree.cli`` parses the flags, builds the frozen configurations and calls
one function here; each prints its result and returns the exit code.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from lab.combine import combine_runs
from lab.runner import Interrupts, format_summary, read_summary, train
from swarmtree.errors import ConfigError
from swarmtree.run import checkpoints
from swarmtree.run.checkpoints import CHECKPOINT, load_run
from swarmtree.run.config import RunConfig


def run(
    config: RunConfig,
    out: Path,
    *,
    resume: Path | None,
    progress: bool,
    force: bool,
    argv: list[str],
) -> int:
    """``swarmtree run``: train, evaluate, save the run folder, print the summary."""
    resumed = load_run(resume) if resume is not None else None
    stops = Interrupts()
    summary = train(
        config,
        out,
        progress=progress,
        force=force,
        argv=argv,
        resume=resumed,
        interrupts=stops,
    )
    print(format_summary(summary, out))
    return stops.exit_code


def show(source: Path, as_json: bool) -> int:
    """``swarmtree show``: print a run folder's summary again, as ``run`` printed it."""
    summary = read_summary(source)
    if as_json:
        print(json.dumps(summary, indent=2))
    else:
        print(format_summary(summary, source))
    return 0


def optimum(opponents: str, as_json: bool, recompute: bool) -> int:
    """``swarmtree optimum``: the exact optimum, from the cache unless ``recompute``."""
    from env.football.game import parse_opponents
    from lab import optima

    def note(message: str) -> None:
        print(f"  {message}", file=sys.stderr, flush=True)

    kinds = parse_opponents(opponents)
    record = None if recompute else optima.cached(kinds)
    cached = record is not None
    if record is None:
        record = optima.compute(kinds, progress=note)
    if as_json:
        print(json.dumps({**record, "cached": cached}, indent=2))
    else:
        source = f"cached in {optima.cache_path()}" if cached else "computed now, cached"
        print(
            f"{opponents}: {record['expected_actions']:.6f} expected actions per episode "
            f"({sum(record['states']):,} states, {record['iterations']} iterations, "
            f"{record['build_seconds'] + record['solve_seconds']:.1f} s; {source})"
        )
    return 0


def tree_show(source: Path, depth: int | None) -> int:
    """``swarmtree tree show``: print a learned tree and write its DOT file beside it."""
    from agents.utree import render

    resumed = load_run(source)
    trees = resumed.learner.members
    if not trees:
        raise ConfigError(
            f"{resumed.path} holds a {resumed.config.learner} learner, which has no tree"
        )
    base = source / "tree" if source.is_dir() else source.with_suffix("")
    for k, member in enumerate(trees):
        tree = member.tree
        label = f" member {k + 1} ({member.config.criterion})" if len(trees) > 1 else ""
        print(
            f"{resumed.config.name}{label}: {tree.n_leaves} leaves, depth {tree.depth()}, "
            f"after {resumed.episodes} episodes"
        )
        print(render.text(tree, resumed.feature_names, resumed.action_names, max_depth=depth))
        suffix = f"-{k + 1}" if len(trees) > 1 else ""
        target = base.with_name(base.name + suffix + ".dot")
        target.write_text(render.dot(tree, resumed.feature_names, resumed.action_names))
        print(f"DOT written to {target}", file=sys.stderr)
    return 0


def class_file(out: str | Path) -> Path:
    """Where ``swarmtree class --out OUT`` writes: ``OUT`` itself, or ``OUT/learner.ckpt``
    when ``OUT`` is a folder or ends with a slash (created if need be)."""
    text = str(out)
    if text == "":
        raise ConfigError("--out must name a file or a folder, not be empty")
    path = Path(text)
    if path.is_dir() or text.endswith(("/", "\\")):
        return path / CHECKPOINT
    return path


def class_(
    first: Path,
    second: Path,
    out: str | Path,
    *,
    expertness: str,
    weighting: str,
    factor: str,
    seed: int,
    force: bool,
) -> int:
    """``swarmtree class``: CLASS on two runs, written as a resumable run checkpoint."""
    target = class_file(out)
    if target.exists() and not force:
        raise FileExistsError(f"{target} exists; pass --force to overwrite it")
    runs = [load_run(first), load_run(second)]
    combined = combine_runs(
        runs[0], runs[1], expertness=expertness, weighting=weighting, factor=factor, seed=seed
    )
    st = combined.stages
    for which, path, key in (("first ", runs[0].path, "first"), ("second", runs[1].path, "second")):
        print(
            f"{which} ({path}): {st[key]} leaves, {st[key + '_pruned']} after balance and pruning"
        )
    print(
        f"merged: {st['merged']} leaves, {st['merged_pruned']} after balance and pruning "
        f"({combined.reduction:.1f}% fewer)"
    )
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        checkpoints.save(target, combined.state)
    except OSError as error:
        raise ConfigError(f"--out {out}: cannot write there ({error.strerror})") from None
    print(f"checkpoint written to {target}")
    return 0


def reproduce(chapter: str, plan: Any) -> int:
    """``swarmtree reproduce``: run (or report) a chapter's reproduction."""
    if chapter == "chapter5":
        from lab.chapter5 import run_chapter5

        report = run_chapter5(plan)
    else:
        from lab.chapter4 import run_chapter4

        report = run_chapter4(plan)
    print(f"report written to {report}")
    return 0
