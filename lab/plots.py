"""Plots written beside a run's CSV (matplotlib, headless)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray


def legend_or_note(ax: Any) -> None:
    """A legend on ``ax``, or a "no finished run" note when nothing was plotted."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no finished run", ha="center", transform=ax.transAxes)


def moving_average(values: Sequence[float], window: int) -> NDArray[np.float64]:
    """Trailing mean over ``window`` values (shorter at the start).

    Examples
    --------
    >>> moving_average([1, 3, 5, 7], 2).tolist()
    [1.0, 2.0, 4.0, 6.0]
    """
    data = np.asarray(values, dtype=float)
    sums = np.cumsum(np.concatenate([[0.0], data]))
    idx = np.arange(1, data.size + 1)
    lo = np.maximum(idx - window, 0)
    averages: NDArray[np.float64] = (sums[idx] - sums[lo]) / (idx - lo)
    return averages


def learning_curve(
    actions: Sequence[int],
    sizes: Sequence[int],
    summary: dict[str, Any],
    path: Path,
    size_name: str = "states",
    first: int = 1,
) -> None:
    """Actions per episode (moving average, log scale) and table size over episodes."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    episodes = np.arange(first, first + len(actions))
    if len(actions):
        window = max(1, len(actions) // 200)
        top.plot(
            episodes, moving_average(actions, window), lw=1, label=f"learning (mean of {window})"
        )
    greedy = summary.get("greedy_actions_mean")
    if greedy is not None:
        top.axhline(greedy, color="tab:green", ls="--", lw=1, label=f"greedy {greedy:.2f}")
    best = (summary.get("optimum") or {}).get("expected_actions")
    if best is not None:
        top.axhline(best, color="black", ls=":", lw=1, label=f"optimum {best:.2f}")
    top.set_yscale("log")
    top.set_ylabel("actions per episode")
    top.set_title(summary.get("name", ""))
    top.legend(loc="upper right", fontsize=8)
    bottom.plot(episodes, sizes, color="tab:orange", lw=1)
    bottom.set_ylabel(size_name)
    bottom.set_xlabel("episode")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
