"""Combining the knowledge of several learners, and each learner adopting its share.

The service's rounds (``broker.coordinator``) call these pure functions on
learners restored from the robots' snapshots:

* ``class_round``: CLASS folded over n U-Trees (``agents.classtree.pipeline``),
  leaf values blended by weighted strategy sharing with leaf expertness; every
  robot adopts the one result.
* ``wss_tables``: weighted strategy sharing over flat SARSA tables (the
  thesis's sec. 5.2.1, after Ahmadabadi and Asadpour): the tables are aligned
  on the union of their visited observations (an unvisited row holds the
  initial value, 0), and robot i adopts ``Q_i' = sum_j W_ij Q_j``.
* ``wss_tables(..., robust="median")`` (or ``"trimmed"``): every robot adopts
  the coordinate-wise median (or trimmed mean, ``agents.sharing.TRIM``) of the
  aligned tables instead, ignoring expertness: a weighting trusts the reward
  sums each robot reports, and one robot inflating them (or sending extreme
  values) takes the whole share; a median over four robots moves only within
  the honest robots' values.  Over fewer tables than bound one liar
  (``agents.sharing.fewest_robust``: 3 for the median, 4 for the trimmed mean)
  it refuses (``check_enough``) instead of silently being a mean.
* ``wss_trees``: the same over U-Trees of one structure (after a CLASS round,
  say), leaf by leaf, with per-leaf expertness from the trees' reward history.

``adopt(own, incoming)`` is what a robot does with what it receives: it takes
the incoming knowledge (table, or tree with its values and samples) and keeps
its own settings (criterion, threshold, hyper-parameters), exploration rate,
episode count and random stream.  Inputs are never changed.
"""

from __future__ import annotations

import copy
from collections.abc import Hashable, Sequence

import numpy as np
from numpy.typing import NDArray

from agents import sharing
from agents.classtree.pipeline import ClassResult, _learner, class_many, pooled_samples
from agents.ensemble import Ensemble
from agents.loop import Learner
from agents.sarsa import Sarsa
from agents.utree.learner import UTree
from swarmtree.errors import ConfigError

FloatArray = NDArray[np.float64]


def class_round(
    learners: Sequence[UTree],
    *,
    expertness: str = "absolute",
    weighting: str = "all",
    factor: str = "similarity",
    seed: int = 0,
) -> ClassResult:
    """CLASS over the robots' trees, folded in the order given (the coordinator sorts
    them by robot id); see ``agents.classtree.pipeline.class_many``."""
    for learner in learners:
        if not isinstance(learner, UTree):
            raise ConfigError(
                f"CLASS combines U-Trees; a {type(learner).__name__} cannot take part "
                "(use --mode wss for flat SARSA robots)"
            )
    return class_many(
        learners, expertness=expertness, weighting=weighting, factor=factor, seed=seed
    )


def weights(expertness: FloatArray, weighting: str, alpha: float = 0.5) -> FloatArray:
    """The ``(n, n)`` strategy-sharing matrix for these expertness values."""
    weigh = sharing.weighting(weighting)
    if weighting == "experts":
        return weigh(expertness, alpha)
    return weigh(expertness)


def check_robust(robust: str) -> str:
    """``robust`` if it names a robust combination (or is ``""``, none); ``ConfigError``
    naming the valid ones."""
    if robust not in ("", *sharing.ROBUST):
        raise ConfigError(
            f"unknown robust combination {robust!r}; valid: {', '.join(sharing.ROBUST)}"
        )
    return robust


def check_enough(robust: str, n: int) -> int:
    """``n`` if a ``robust`` combination of ``n`` learners bounds one liar
    (``agents.sharing.fewest_robust``); ``ConfigError`` saying how many it needs.

    Examples
    --------
    >>> check_enough("median", 3)
    3
    >>> check_enough("median", 2)
    Traceback (most recent call last):
    ...
    swarmtree.errors.ConfigError: robust median over 2 tables does not bound one liar \
(a median of two is their mean): it needs at least 3
    """
    fewest = sharing.fewest_robust(check_robust(robust), sharing.TRIM)
    if n < fewest:
        why = (
            "a median of two is their mean"
            if robust == "median"
            else f"a trimmed mean of {n} cuts floor({sharing.TRIM:g} x {n}) = 0 at each end"
        )
        raise ConfigError(
            f"robust {robust} over {n} tables does not bound one liar ({why}): it needs at"
            f" least {fewest}"
        )
    return n


def _combined(
    stacked: FloatArray, e: FloatArray, weighting: str, alpha: float, robust: str
) -> FloatArray:
    """Each learner's new values from the stacked ``(n, ...)`` values: its row of
    weighted strategy sharing, or (``robust``) the one robust combination for all."""
    if robust:
        check_enough(robust, len(stacked))
        one = sharing.robust(stacked, robust, trim=sharing.TRIM)
        spread: FloatArray = np.broadcast_to(one, stacked.shape)  # read-only: one result
        return spread
    return sharing.share(stacked, weights(e, weighting, alpha))


def wss_tables(
    learners: Sequence[Sarsa],
    expertness: Sequence[float],
    *,
    weighting: str = "all",
    alpha: float = 0.5,
    robust: str = "",
) -> list[Sarsa]:
    """Weighted strategy sharing over SARSA tables; robot i's learner with its new row.

    ``expertness[i]`` is robot i's expertness (a measure of its reward history,
    ``agents.sharing.expertness``).  With ``robust`` (``"median"`` or
    ``"trimmed"``) every robot adopts the coordinate-wise median or trimmed mean
    of the aligned tables (``agents.sharing.robust``; trimmed by
    ``agents.sharing.TRIM``), and expertness is ignored.

    Examples
    --------
    >>> from agents.sarsa import SarsaConfig
    >>> tables = [Sarsa(1, SarsaConfig(), np.random.default_rng(i)) for i in range(3)]
    >>> for table, value in zip(tables, [1.0, 2.0, 1e9]):
    ...     table.table.q[table.table.row((0,))] = value
    >>> [t.table.values().item() for t in wss_tables(tables, [1, 1, 1e9], robust="median")]
    [2.0, 2.0, 2.0]
    """
    check_robust(robust)
    if not learners:
        return []
    if any(not isinstance(learner, Sarsa) for learner in learners):
        raise ConfigError("weighted strategy sharing of tables needs flat SARSA robots")
    if len({t.n_actions for t in learners}) != 1:
        raise ConfigError("the tables have different action sets")
    keys: dict[Hashable, int] = {}
    for learner in learners:
        for key in learner.table.index:
            keys.setdefault(key, len(keys))
    n_actions = learners[0].n_actions
    stacked = np.zeros((len(learners), len(keys), n_actions))
    for i, learner in enumerate(learners):
        rows = [keys[k] for k in learner.table.index]
        stacked[i, rows] = learner.table.values()
    shared = _combined(stacked, np.asarray(expertness, float), weighting, alpha, robust)
    ordered = list(keys)
    out = []
    for i, learner in enumerate(learners):
        twin = copy.deepcopy(learner)
        twin.table.load(ordered, np.array(shared[i]))
        out.append(twin)
    return out


def same_structure(trees: Sequence[UTree]) -> bool:
    """Whether every tree has the same splits at the same node ids."""
    first = trees[0].tree
    n = first.n_nodes
    for other in trees[1:]:
        t = other.tree
        if t.n_nodes != n:
            return False
        for name in ("feature", "threshold", "left", "right"):
            if not np.array_equal(getattr(t, name)[:n], getattr(first, name)[:n]):
                return False
    return True


def wss_trees(
    learners: Sequence[UTree],
    *,
    measure: str = "absolute",
    weighting: str = "all",
    alpha: float = 0.5,
    robust: str = "",
) -> list[UTree]:
    """Weighted strategy sharing leaf by leaf over U-Trees of one structure.

    A leaf's expertness is its reward history's ``measure`` in each tree; robot i
    adopts ``Q_i'(leaf) = sum_j W_ij(leaf) Q_j(leaf)``, keeping its samples.  With
    ``robust`` every robot's leaf takes the leaf's robust combination instead (as
    ``wss_tables``).
    """
    check_robust(robust)
    if not learners:
        return []
    if any(not isinstance(learner, UTree) for learner in learners):
        raise ConfigError("weighted strategy sharing of trees needs U-Tree robots")
    if not same_structure(learners):
        raise ConfigError(
            "weighted strategy sharing needs a shared state space: these trees differ in "
            "structure (run a CLASS round first, or use --mode class)"
        )
    leaves = learners[0].tree.leaves()
    values = np.stack([t.tree.q[leaves] for t in learners])  # (n, L, A)
    history = np.stack([t.tree.history[leaves] for t in learners])  # (n, L, 4)
    out = [copy.deepcopy(t) for t in learners]
    for k in range(len(leaves)):
        e = sharing.expertness(measure, history[:, k])
        shared = _combined(values[:, k], e, weighting, alpha, robust)
        for i, twin in enumerate(out):
            twin.tree.q[leaves[k]] = shared[i]
    for twin in out:
        twin.reindex()
        twin.dirty = set(leaves.tolist())
    return out


def adopt(own: Learner, incoming: Learner) -> Learner:
    """``own`` with ``incoming``'s knowledge, keeping its settings, exploration rate,
    episode count and random stream.

    U-Tree from U-Tree: the incoming tree (structure, values, visits, history) and
    its samples, filed into ``own``'s sample store (biased or unbiased, as its
    criterion needs).  SARSA from SARSA: the incoming table.
    """
    if isinstance(own, Ensemble) or isinstance(incoming, Ensemble):
        raise ConfigError("ensembles do not take part in rounds (one tree or one table each)")
    if isinstance(own, Sarsa) and isinstance(incoming, Sarsa):
        twin = copy.deepcopy(own)
        twin.table.load(incoming.table.keys(), incoming.table.values().copy())
        return twin
    if isinstance(own, UTree) and isinstance(incoming, UTree):
        if (own.n_features, own.n_actions) != (incoming.n_features, incoming.n_actions):
            raise ConfigError("the incoming tree sees other features or actions")
        # Filing the samples draws from the robot's own stream (a copy: inputs stay).
        return _learner(
            own, copy.deepcopy(incoming.tree), pooled_samples([incoming]), copy.deepcopy(own.rng)
        )
    raise ConfigError(
        f"a {type(own).__name__} cannot adopt a {type(incoming).__name__}'s knowledge"
    )
