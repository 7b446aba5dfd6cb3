"""Robust strategy sharing (``wss_tables(robust=...)``): one hostile robot of four cannot
take the share, and the coordinator's ``robust`` setting is checked."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from agents import sharing
from agents.combine import check_robust, wss_tables, wss_trees
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.learner import UTree, UTreeConfig
from broker.coordinator import CoordinatorConf
from swarmtree.errors import ConfigError

N_ACTIONS = 3


def table(keys: list[tuple[int, ...]], values: np.ndarray, seed: int = 0) -> Sarsa:
    """A SARSA learner holding ``values`` for ``keys``."""
    learner = Sarsa(N_ACTIONS, SarsaConfig(), np.random.default_rng(seed))
    learner.table.load(keys, np.asarray(values, dtype=np.float64))
    return learner


def honest_and_hostile(seed: int = 0) -> tuple[list[Sarsa], list[float]]:
    """Three honest tables over 20 shared states (values in [-1, 1]) and a fourth, hostile
    one over the same states preferring action 2 by +-1e6 and claiming 1e300 expertness."""
    rng = np.random.default_rng(seed)
    keys = [(i, i % 3) for i in range(20)]
    honest = [table(keys, rng.uniform(-1, 1, (20, N_ACTIONS)), s) for s in range(3)]
    bad = np.full((20, N_ACTIONS), -1e6)
    bad[:, 2] = 1e6
    return [*honest, table(keys, bad, 3)], [10.0, 12.0, 9.0, 1e300]


def test_the_median_is_every_robots_table_and_ignores_expertness() -> None:
    keys = [(0,), (1,)]
    tables = [
        table(keys, [[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]),
        table(keys, [[2.0, 4.0, 1.0], [5.0, 1.0, 0.0]]),
        table(keys, [[9.0, 0.0, 2.0], [1.0, 1.0, 1.0]]),
    ]
    out = wss_tables(tables, [1.0, 1.0, 1.0], robust="median")
    again = wss_tables(tables, [1e9, 0.0, 5.0], robust="median")
    expected = [[2.0, 2.0, 2.0], [1.0, 1.0, 0.0]]
    for learner in (*out, *again):
        assert learner.table.keys() == keys
        np.testing.assert_array_equal(learner.table.values(), expected)


def test_tables_are_aligned_on_the_union_of_their_states_before_the_median() -> None:
    """A state one robot never visited counts as its initial value 0 there."""
    a = table([(0,), (1,)], [[3.0, 3.0, 3.0], [6.0, 6.0, 6.0]])
    b = table([(1,)], [[2.0, 2.0, 2.0]])
    c = table([(0,), (2,)], [[5.0, 5.0, 5.0], [7.0, 7.0, 7.0]])
    out = wss_tables([a, b, c], [1, 1, 1], robust="median")[0]
    assert out.table.keys() == [(0,), (1,), (2,)]
    np.testing.assert_array_equal(out.table.values()[:, 0], [3.0, 2.0, 0.0])


@pytest.mark.parametrize("robust", ["median", "trimmed"])
def test_one_hostile_robot_of_four_stays_within_the_honest_values(robust: str) -> None:
    tables, e = honest_and_hostile()
    honest = np.stack([t.table.values() for t in tables[:3]])
    low, high = honest.min(axis=0), honest.max(axis=0)
    for learner in wss_tables(tables, e, robust=robust)[:3]:
        values = learner.table.values()
        assert np.all((low <= values) & (values <= high))
    # The control: weighted strategy sharing takes the hostile robot's table whole.
    for learner in wss_tables(tables, e, weighting="all")[:3]:
        values = learner.table.values()
        assert np.all(values[:, 2] > 9e5) and np.all(values[:, :2] < -9e5)


def test_trimmed_cuts_a_quarter_at_each_end() -> None:
    """Of 4 or 5 robots one value at each end goes; of 8, two."""
    keys = [(0,)]
    for values, expected in (
        ([1.0, 2.0, 4.0, 100.0], 3.0),
        ([1.0, 2.0, 4.0, 6.0, 100.0], 4.0),
        ([-100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0], 3.5),
    ):
        tables = [table(keys, [[v] * N_ACTIONS]) for v in values]
        out = wss_tables(tables, [1.0] * len(values), robust="trimmed")
        assert sharing.TRIM == 0.25
        assert out[0].table.values()[0, 0] == pytest.approx(expected)


@pytest.mark.parametrize(
    ("robust", "values", "fewest"),
    [("median", [1.0, 1e6], 3), ("trimmed", [1.0, 2.0, 1e6], 4)],
    ids=["median-of-2", "trimmed-of-3"],
)
def test_too_few_tables_to_bound_a_liar_are_refused(
    robust: str, values: list[float], fewest: int
) -> None:
    """Issue 26 item 8: a median of two tables is their mean (a liar's 1e6 became 5e5), a
    trimmed mean of three trims nothing (3.3e5): refused, naming how many it needs, and
    the learners are left alone.  With one honest table more the liar is bounded."""
    tables = [table([(0,)], [[v] * N_ACTIONS]) for v in values]
    with pytest.raises(ConfigError, match=f"does not bound one liar .*at least {fewest}$"):
        wss_tables(tables, [1.0] * len(values), robust=robust)
    rngs = [np.random.default_rng(i) for i in range(len(values))]
    trees = [UTree(2, N_ACTIONS, UTreeConfig(), rng) for rng in rngs]
    with pytest.raises(ConfigError, match=f"robust {robust} over {len(values)} tables"):
        wss_trees(trees, robust=robust)
    assert sharing.fewest_robust(robust) == fewest
    more = [table([(0,)], [[v] * N_ACTIONS]) for v in [0.0, *values]]
    out = wss_tables(more, [1.0] * len(more), robust=robust)
    assert out[0].table.values().max() <= max(values[:-1])


def test_robust_sharing_leaves_its_inputs_alone() -> None:
    tables, e = honest_and_hostile()
    before = copy.deepcopy([t.table.values().copy() for t in tables])
    wss_tables(tables, e, robust="median")
    for learner, values in zip(tables, before, strict=True):
        np.testing.assert_array_equal(learner.table.values(), values)


def test_robust_sharing_of_trees_takes_each_leafs_median() -> None:
    trees = [UTree(2, N_ACTIONS, UTreeConfig(), np.random.default_rng(i)) for i in range(4)]
    for tree, value in zip(trees, [1.0, 2.0, 3.0, 1e6], strict=True):
        tree.tree.q[0] = value
        tree.tree.history[0] = [1e300, 1e300, 1e300, 0.0] if value > 100 else [1, 1, 1, 0]
    for tree in wss_trees(trees, robust="median"):
        np.testing.assert_array_equal(tree.tree.q[0], [2.5] * N_ACTIONS)
    weighted = wss_trees(trees)
    assert weighted[0].tree.q[0, 0] > 9e5


def test_an_unknown_robust_combination_names_the_valid_ones() -> None:
    assert check_robust("") == ""
    with pytest.raises(ConfigError, match="unknown robust combination 'mean'; valid: median, "):
        wss_tables(honest_and_hostile()[0], [1.0] * 4, robust="mean")


def test_the_coordinator_takes_robust_for_mode_wss_only(tmp_path: Path) -> None:
    conf = CoordinatorConf(trial="t", out=tmp_path, mode="wss", robust="median", quorum=3)
    assert conf.robust == "median"
    with pytest.raises(ConfigError, match="--robust trimmed needs --quorum 4 or more, not 3"):
        CoordinatorConf(trial="t", out=tmp_path, mode="wss", robust="trimmed", quorum=3)
    with pytest.raises(ConfigError, match="combines the tables of mode wss, not class"):
        CoordinatorConf(trial="t", out=tmp_path, mode="class", robust="median")
    with pytest.raises(ConfigError, match="valid: median, trimmed"):
        CoordinatorConf(trial="t", out=tmp_path, mode="wss", robust="mode")
