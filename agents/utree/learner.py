"""The U-Tree learner: SARSA on the leaves, splitting where a criterion says so.

Thesis sec. 4.4.  The *sampling phase* is SARSA with decaying epsilon-greedy
on abstract states (the leaves); every transition is stored, at the end of its
episode, in the sample list of the leaf of its current state.  The
*processing phase* runs after every ``process_every`` episodes on each leaf
that gained samples since it was last examined (and on new leaves): every
sample gets its value ``V(T) = r + gamma max_b Q(leaf(s'), b)`` (``r`` alone
when terminal), the criterion scores every candidate split, and the best is
taken when its score exceeds the confidence threshold.  A split's children
start from the parent's action values and share its samples.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.checkpoint import require, rng_from_state, rng_state
from agents.observation import Observation
from agents.policy import epsilon_greedy, greedy
from agents.sarsa import SarsaConfig
from agents.utree.criteria import (
    CRITERIA,
    IGR_VALUES,
    CriterionParams,
    CriterionSpec,
    get_criterion,
)
from agents.utree.samples import SampleStore
from agents.utree.tree import Tree, distinct
from swarmtree.errors import CheckpointError, ConfigError, TreeError

LEGACY: dict[str, Any] = {"tie_tolerance": 0.0, "value_resolution": 0.0, "examine": "changed"}
"""How a U-Tree behaved before each of these settings existed."""

EXAMINE = ("all", "changed")
"""Rules for the leaves a processing phase examines (``UTreeConfig.examine``)."""


def _finite(value: Any) -> bool:
    """Whether ``value`` is one finite number: a list is not (``np.isfinite`` of an empty
    one has no truth value, which a received configuration must not turn into a crash).

    Examples
    --------
    >>> _finite(0.5), _finite(float("inf")), _finite([]), _finite([1.0])
    (True, False, False, False)
    """
    return np.ndim(value) == 0 and bool(np.isfinite(value))


@dataclass(frozen=True)
class UTreeConfig:
    """Hyper-parameters of U-Tree (defaults: thesis sec. 4.6 where it gives them)."""

    criterion: str = "sands"
    """Splitting criterion, a key of ``agents.utree.criteria.CRITERIA``."""
    threshold: float | None = None
    """Confidence threshold; None takes the criterion's default."""
    tau: float = 0.1
    """Softmax temperature of SANDS and SMGR (the thesis leaves it open)."""
    min_side: int = 10
    """Fewest samples on each side of a split."""
    capacity: int = 360
    """Samples per leaf (thesis: 360, i.e. 60 per action in the unbiased store)."""
    igr_bins: int = 10
    """Equal-width bins of the sample values for IGR and UIGR (``igr_values="bins"``)."""
    igr_values: str = "bins"
    """IGR and UIGR: ``"bins"`` (``igr_bins`` equal-width bins of the sample values
    per leaf; the chapter-4 reproduction's setting) or ``"distinct"`` (one class
    per distinct value, eq. 4.4 as written; degenerate on real values, every
    split scoring 1, unless ``value_resolution`` rounds them)."""
    examine: str = "all"
    """Which leaves a processing phase examines, one of ``EXAMINE``: ``"all"``
    (thesis: "this procedure is repeated for all leaves"; every leaf with enough
    samples is scored, or is skipped only when nothing it is scored on changed
    since its last examination, which gives the same result) or ``"changed"``
    (only leaves that gained samples; cheaper and inexact: a leaf's sample values
    ``r + gamma max Q(s')`` move as the values of other leaves move)."""
    process_every: int = 1
    """Episodes between processing phases (thesis: 1)."""
    tie_tolerance: float = 0.005
    """Action values within this of a leaf's best count as tied for the greedy
    choice (thesis: 0, exact ties only; ``UTreeConfig.thesis()``).  The tolerance keeps
    the sampling phase out of the *no-op trap* (docs/results/README.md): before
    any reward is found, every value drifts to the no-reward fixed point
    ``step / (1 - gamma)``, and an action that leaves the state unchanged
    approaches it from above, so exact greedy repeats it for good."""
    value_resolution: float = 0.01
    """KS, UKS, IGR, UIGR: sample values closer than this count as equal
    (thesis: 0; ``UTreeConfig.thesis()``).  Without it they split on rounding noise.
    See ``CriterionParams.resolution``."""

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ConfigError(f"unknown criterion {self.criterion!r}; valid: {', '.join(CRITERIA)}")
        if self.threshold is not None and not _finite(self.threshold):
            raise ConfigError(f"threshold must be a finite number, got {self.threshold!r}")
        if not (_finite(self.tie_tolerance) and self.tie_tolerance >= 0):
            raise ConfigError(f"tie_tolerance must be a number >= 0, got {self.tie_tolerance!r}")
        if not (_finite(self.value_resolution) and self.value_resolution >= 0):
            raise ConfigError(
                f"value_resolution must be a number >= 0, got {self.value_resolution!r}"
            )
        if self.igr_values not in IGR_VALUES:
            raise ConfigError(
                f"unknown igr_values {self.igr_values!r}; valid: {', '.join(IGR_VALUES)}"
            )
        if self.examine not in EXAMINE:
            raise ConfigError(f"unknown examine {self.examine!r}; valid: {', '.join(EXAMINE)}")
        if not self.tau > 0:
            raise ConfigError(f"tau must be positive, got {self.tau!r}")
        for name in ("min_side", "capacity", "igr_bins", "process_every"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        if 2 * self.min_side > self.capacity:
            raise ConfigError(
                f"min_side {self.min_side} leaves no split of a leaf of {self.capacity} samples"
            )

    @classmethod
    def thesis(cls, **fields: Any) -> UTreeConfig:
        """The thesis's settings where they differ from our defaults (exact ties, every
        difference of sample values counting), as the reproductions use them.

        The defaults are the settings that learn reliably (docs/results/README.md,
        *The no-op trap* and *Splits on noise*).
        """
        return cls(**{"tie_tolerance": 0.0, "value_resolution": 0.0, **fields})

    @classmethod
    def from_dict(cls, fields: dict[str, Any]) -> UTreeConfig:
        """Rebuild from ``asdict``; a field missing from a configuration saved before
        it existed takes the value that configuration ran with (``LEGACY``), not
        today's default."""
        return cls(**{**LEGACY, **fields})

    @property
    def spec(self) -> CriterionSpec:
        """The registered criterion."""
        return get_criterion(self.criterion)

    @property
    def resolved_threshold(self) -> float:
        """The threshold in use."""
        return self.spec.default_threshold if self.threshold is None else self.threshold


Pending = tuple[int, Observation, int, float, Observation, bool, int]


class UTree:
    """U-Tree over ``n_features`` integer or real features.

    Parameters
    ----------
    n_features, n_actions
        Observation width and action-set size.
    config
        Tree hyper-parameters.
    rng
        The learner's generator (exploration, tie-breaking, sample replacement).
    sarsa
        The sampling phase's SARSA (thesis: alpha 0.1, gamma 0.95, epsilon 0.2
        decayed by 0.99999 per episode).
    """

    size_name = "leaves"

    def __init__(
        self,
        n_features: int,
        n_actions: int,
        config: UTreeConfig,
        rng: np.random.Generator,
        sarsa: SarsaConfig | None = None,
    ) -> None:
        spec = config.spec
        if config.capacity % n_actions and spec.unbiased:
            raise ConfigError(
                f"capacity {config.capacity} must divide evenly over {n_actions} actions "
                f"for the unbiased store of {spec.name}"
            )
        self.n_features = n_features
        self.n_actions = n_actions
        self.config = config
        self.sarsa = sarsa if sarsa is not None else SarsaConfig()
        self.rng = rng
        self.threshold = config.resolved_threshold
        self.params = CriterionParams(
            n_actions=n_actions,
            tau=config.tau,
            min_side=config.min_side,
            bins=config.igr_bins,
            igr_values=config.igr_values,
            resolution=config.value_resolution,
        )
        self.tree = Tree(n_features, n_actions)
        self.store = SampleStore(
            n_features,
            n_actions,
            config.capacity,
            spec.unbiased,
            track_refs=config.examine == "all",
        )
        self.block_of: list[int] = [self.store.allocate()]
        self.owner: dict[int, int] = {self.block_of[0]: 0}
        """Sample block -> the leaf that owns it (the inverse of ``block_of``)."""
        self.vmax: dict[int, float] = {0: 0.0}
        """Leaf -> its largest action value when last examined (``examine="all"``)."""
        self.dirty: set[int] = {0}
        self.pending: list[Pending] = []
        self.epsilon = self.sarsa.epsilon
        self._step_decay = (
            self.sarsa.epsilon_decay if self.sarsa.epsilon_decay_per == "step" else 1.0
        )
        self.episodes = 0
        self.splits = 0
        self._obs: Observation = ()
        self._leaf = 0
        self._action = 0

    @property
    def size(self) -> int:
        """Leaves of the tree."""
        return self.tree.n_leaves

    @property
    def members(self) -> tuple[UTree]:
        """The tree itself."""
        return (self,)

    def summary(self) -> dict[str, Any]:
        """Figures for a run's summary: leaves, criterion, threshold, depth, splits."""
        return {
            "leaves": self.size,
            "criterion": self.config.criterion,
            "threshold": self.threshold,
            "depth": self.tree.depth(),
            "splits": self.splits,
        }

    # ------------------------------------------------------------ sampling phase
    #
    # begin/step/end choose actions themselves.  An ensemble chooses for all
    # its trees and drives each through locate/start/update/finish instead.

    def _values(self, leaf: int) -> list[float]:
        """The leaf's action values, those within ``tie_tolerance`` of the best raised to it."""
        q: list[float] = self.tree.q[leaf].tolist()
        tolerance = self.config.tie_tolerance
        if tolerance:
            best = max(q)
            q = [best if v >= best - tolerance else v for v in q]
        return q

    def _choose(self, leaf: int) -> int:
        return epsilon_greedy(self._values(leaf), self.epsilon, self.rng)

    def locate(self, obs: Observation) -> int:
        """The leaf of ``obs``."""
        return self.tree.leaf(obs)

    def policy(self, leaf: int, epsilon: float | None = None) -> list[float]:
        """The epsilon-greedy action distribution in ``leaf`` (ties share the greedy mass).

        ``epsilon`` defaults to the learner's current exploration rate.
        """
        eps = self.epsilon if epsilon is None else epsilon
        q = self._values(leaf)
        best = max(q)
        ties = [a for a, v in enumerate(q) if v == best]
        probs = [eps / self.n_actions] * self.n_actions
        for a in ties:
            probs[a] += (1.0 - eps) / len(ties)
        return probs

    def start(self, obs: Observation, leaf: int, action: int) -> None:
        """Begin an episode in ``leaf`` with ``action``."""
        self._obs, self._leaf, self._action = obs, leaf, action

    def update(self, reward: float, obs: Observation, leaf: int, action: int) -> None:
        """SARSA update of the last step toward ``Q(leaf, action)``; queue its sample."""
        target = reward + self.sarsa.gamma * self.tree.q[leaf, action]
        self._learn(reward, target, obs, False, leaf)
        self._obs, self._leaf, self._action = obs, leaf, action
        self.epsilon *= self._step_decay

    def finish(
        self, reward: float, obs: Observation, terminated: bool, leaf: int, action: int
    ) -> None:
        """Final update (bootstrapping from ``Q(leaf, action)`` unless terminated), then
        store the episode's samples, decay epsilon and maybe process."""
        if terminated:
            self._learn(reward, reward, obs, True, 0)
        else:
            target = reward + self.sarsa.gamma * self.tree.q[leaf, action]
            self._learn(reward, target, obs, False, leaf)
        self._close_episode()

    def begin(self, obs: Observation) -> int:
        """First observation of an episode; return the first action."""
        leaf = self.tree.leaf(obs)
        self.start(obs, leaf, self._choose(leaf))
        return self._action

    def step(self, reward: float, obs: Observation) -> int:
        """SARSA update on the leaves; queue the sample; return the next action."""
        leaf = self.tree.leaf(obs)
        action = self._choose(leaf)
        self.update(reward, obs, leaf, action)
        return action

    def end(self, reward: float, obs: Observation, terminated: bool) -> None:
        """Final update, store the episode's samples, decay epsilon, maybe process."""
        if terminated:
            self.finish(reward, obs, True, 0, 0)
        else:
            leaf = self.tree.leaf(obs)
            self.finish(reward, obs, False, leaf, self._choose(leaf))

    def _learn(self, reward: float, target: float, obs: Observation, done: bool, leaf: int) -> None:
        q = self.tree.q
        old = q[self._leaf, self._action]
        q[self._leaf, self._action] = old + self.sarsa.alpha * (target - old)
        self.tree.visits[self._leaf, self._action] += 1
        self.pending.append((self._leaf, self._obs, self._action, reward, obs, done, leaf))

    def _close_episode(self) -> None:
        store, block_of, rng = self.store, self.block_of, self.rng
        for leaf, s, a, r, s2, done, next_leaf in self.pending:
            store.add(block_of[leaf], s, a, r, s2, done, next_leaf, rng)
            self.dirty.add(leaf)
        leaves = np.fromiter((p[0] for p in self.pending), dtype=np.int64, count=len(self.pending))
        rewards = np.fromiter(
            (p[3] for p in self.pending), dtype=np.float64, count=len(self.pending)
        )
        np.add.at(
            self.tree.history,
            leaves,
            np.column_stack(
                [rewards, np.abs(rewards), np.maximum(rewards, 0.0), np.maximum(-rewards, 0.0)]
            ),
        )
        self.pending.clear()
        self.epsilon *= self.sarsa.epsilon_decay
        self.episodes += 1
        if self.episodes % self.config.process_every == 0:
            self.process()

    def greedy(self, obs: Observation, rng: np.random.Generator) -> int:
        """Greedy action in ``obs``'s leaf (ties at random), without learning."""
        return greedy(self.tree.q[self.tree.leaf(obs)].tolist(), rng)

    # ------------------------------------------------------------ processing phase

    def affected(self) -> set[int]:
        """Leaves whose sample values may have moved since they were last examined.

        A sample's value ``r + gamma max_b Q(leaf(s'), b)`` moves only when the
        largest action value of the leaf under its cached ``next_leaf`` moves.
        Values change only in leaves that were visited, and every visited leaf
        is dirty; so the dirty leaves whose largest value differs from the one
        they had when last examined are the only sources, and the store's
        reverse index (``SampleStore.refs``) names the blocks whose samples point
        at them or at an ancestor (a cached ``next_leaf`` split since).
        """
        dirty = list(self.dirty)
        if not dirty:
            return set()
        now = self.tree.q[dirty].max(axis=1).tolist()
        vmax, refs, owner = self.vmax, self.store.refs, self.owner
        parent = self.tree.parent
        seen: set[int] = set()
        out: set[int] = set()
        for leaf, value in zip(dirty, now, strict=True):
            if vmax.get(leaf) == value:
                continue
            vmax[leaf] = value
            node = leaf
            while node >= 0 and node not in seen:
                seen.add(node)
                for block in refs.get(node, ()):
                    out.add(owner[block])
                node = int(parent[node])
        return out

    def process(self) -> int:
        """Examine the leaves (``config.examine``); return the number of splits made.

        ``"all"``: every leaf whose samples or sample values changed since it was
        last examined (``affected``): scoring the others again would repeat
        their last verdict, no split, so this is the thesis's "all leaves".
        ``"changed"``: the leaves that gained samples (and new leaves) only.
        The leaves are scored in one call of the criterion (``segments``), then
        each leaf whose best candidate beats the threshold is split on it (ties:
        the smaller feature, then the smaller threshold).
        """
        store, block_of = self.store, self.block_of
        examined = self.dirty | self.affected() if self.config.examine == "all" else self.dirty
        leaves = sorted(examined)
        self.dirty = set()
        blocks = np.array([block_of[leaf] for leaf in leaves], dtype=np.int64)
        store.added[blocks] = 0
        sizes = store.fill[blocks].sum(axis=1)
        keep = sizes >= 2 * self.config.min_side
        eligible = [leaf for leaf, k in zip(leaves, keep.tolist(), strict=True) if k]
        if not eligible:
            return 0
        rows = store.rows_of(blocks[keep])  # every eligible leaf's rows, leaf by leaf
        segments = np.repeat(np.arange(len(eligible)), sizes[keep])
        found = self.config.spec.score(
            store.obs[rows],
            store.action[rows],
            self.values(rows),
            self.params,
            self.tree.q[eligible],
            segments=segments,
        )
        passing = np.flatnonzero(found.score > self.threshold)
        if passing.size == 0:
            return 0
        ranked = passing[
            np.lexsort(
                (
                    found.threshold[passing],
                    found.feature[passing],
                    -found.score[passing],
                    found.segment[passing],
                )
            )
        ]
        seg = found.segment[ranked]
        winners = ranked[np.concatenate([[True], seg[1:] != seg[:-1]])]
        for c in winners:
            leaf = eligible[int(found.segment[c])]
            children = self.split(leaf, int(found.feature[c]), float(found.threshold[c]))
            self.dirty.update(children)
        return len(winners)

    def values(self, rows: np.ndarray) -> np.ndarray:
        """Sample values V(T) = r + gamma max_b Q(leaf(s'), b) of store ``rows`` (eq. 4.3).

        Refreshes the cached next leaves that were split since.
        """
        store, tree = self.store, self.tree
        next_leaf = store.next_leaf[rows]
        stale = tree.feature[next_leaf] >= 0
        if stale.any():
            fresh = tree.leaves_of(store.next_obs[rows[stale]], next_leaf[stale])
            next_leaf[stale] = fresh
            store.retarget(rows[stale], fresh)
        bootstrap = tree.q[next_leaf].max(axis=1)
        values: np.ndarray = store.reward[rows] + self.sarsa.gamma * np.where(
            store.done[rows], 0.0, bootstrap
        )
        return values

    def split(self, leaf: int, feature: int, threshold: float) -> tuple[int, int]:
        """Split ``leaf`` and its samples on ``obs[feature] <= threshold``.

        The children share the leaf's visits (per action) and reward history in
        proportion to the samples each receives, so a region keeps its record.
        """
        block = self.block_of[leaf]
        rows = self.store.rows(block)
        go_left = self.store.obs[rows, feature] <= threshold
        lo, hi = self.tree.split(leaf, feature, threshold)
        tree = self.tree
        actions = self.store.action[rows]
        per_action = np.bincount(actions, minlength=self.n_actions)
        left_action = np.bincount(actions[go_left], minlength=self.n_actions)
        share = np.where(per_action > 0, left_action / np.maximum(per_action, 1), 0.5)
        tree.visits[lo] = np.floor(tree.visits[leaf] * share).astype(np.int64)
        tree.visits[hi] = tree.visits[leaf] - tree.visits[lo]
        fraction = go_left.mean() if len(rows) else 0.5
        tree.history[lo] = tree.history[leaf] * fraction
        tree.history[hi] = tree.history[leaf] - tree.history[lo]
        left_block, right_block = self.store.split(block, go_left)
        self.block_of[leaf] = -1
        self.block_of += [left_block, right_block]
        del self.owner[block]
        self.owner[left_block], self.owner[right_block] = lo, hi
        self.vmax[lo] = self.vmax[hi] = float(tree.q[leaf].max())  # children copy the values
        self.vmax.pop(leaf, None)
        self.splits += 1
        return lo, hi

    def reindex(self, refs: bool = False) -> None:
        """Rebuild what is derived from ``block_of``: the block owners and the examined
        values (taken as the current ones); with ``refs`` also the store's reverse
        index (``SampleStore.load`` and ``load_block`` keep it already)."""
        blocks = np.asarray(self.block_of, dtype=np.int64)
        leaves_owning = np.flatnonzero(blocks >= 0)
        self.owner = dict(zip(blocks[leaves_owning].tolist(), leaves_owning.tolist(), strict=True))
        leaves = self.tree.leaves()
        self.vmax = dict(
            zip(leaves.tolist(), self.tree.q[leaves].max(axis=1).tolist(), strict=True)
        )
        if refs:
            self.store.refs = self.store.refs_from_rows() if self.store.track_refs else {}

    # ------------------------------------------------------------ checkpoints

    def state(self, samples: bool = True) -> dict[str, Any]:
        """The whole learner as checkpoint values (between episodes only);
        ``samples=False`` leaves the sample store's blocks empty (``SampleStore.arrays``)."""
        if self.pending:
            raise RuntimeError("a U-Tree is checkpointed between episodes, not during one")
        return {
            "kind": "utree",
            "n_features": self.n_features,
            "n_actions": self.n_actions,
            "config": asdict(self.config),
            "sarsa": asdict(self.sarsa),
            "tree": self.tree.arrays(),
            "store": self.store.arrays(samples),
            "block_of": np.array(self.block_of, dtype=np.int64),
            "dirty": np.array(sorted(self.dirty), dtype=np.int64),
            "vmax": self._vmax_array(),
            "epsilon": self.epsilon,
            "episodes": self.episodes,
            "splits": self.splits,
            "rng": rng_state(self.rng),
        }

    def _vmax_array(self) -> np.ndarray:
        out = np.zeros(self.tree.n_nodes)
        if self.vmax:
            out[np.fromiter(self.vmax, np.int64, len(self.vmax))] = list(self.vmax.values())
        return out

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> UTree:
        """Rebuild a learner from ``state()``; ``CheckpointError`` if it is invalid.

        A checkpoint written before a setting existed continues with the value it
        was learned with (``UTreeConfig.from_dict``).
        """
        try:
            config = UTreeConfig.from_dict(require(state, "config", dict))
            sarsa = SarsaConfig(**require(state, "sarsa", dict))
        except (TypeError, ConfigError) as error:
            raise CheckpointError(f"invalid U-Tree configuration ({error})") from None
        n_features = require(state, "n_features", int)
        n_actions = require(state, "n_actions", int)
        if n_features < 1 or n_actions < 1:
            raise CheckpointError("a U-Tree needs at least one feature and one action")
        rng = rng_from_state(require(state, "rng", dict))
        try:
            learner = cls(n_features, n_actions, config, rng, sarsa)
        except (ValueError, MemoryError) as error:  # ConfigError; sizes numpy cannot allocate
            raise CheckpointError(f"invalid U-Tree configuration ({error})") from None
        arrays = (require(state, "tree", dict), require(state, "store", dict))
        if not all(isinstance(a, np.ndarray) for part in arrays for a in part.values()):
            raise CheckpointError("tree and sample fields must be arrays")
        try:
            learner.tree = Tree.from_arrays(n_features, n_actions, arrays[0])
            learner.store.load(arrays[1])
        except (TreeError, ValueError, KeyError) as error:
            raise CheckpointError(f"invalid U-Tree arrays ({error})") from None
        tree, store = learner.tree, learner.store
        block_of, dirty, blocks = check_block_map(state, tree, store.n_blocks, set(store.free))
        next_leaf = store.next_leaf[store.rows_of(blocks)]
        if next_leaf.size and (next_leaf.min() < 0 or next_leaf.max() >= tree.n_nodes):
            raise CheckpointError("samples refer to nodes outside the tree")
        learner.block_of = block_of.tolist()
        learner.reindex()
        if "vmax" in state:
            vmax = require(state, "vmax", np.ndarray)
            if vmax.shape != (tree.n_nodes,) or vmax.dtype.kind != "f":
                raise CheckpointError("examined values must be one number per node")
            kept = np.fromiter(learner.vmax, dtype=np.int64, count=len(learner.vmax))
            learner.vmax = dict(zip(kept.tolist(), vmax[kept].astype(float).tolist(), strict=True))
        learner.dirty = set(dirty.tolist())
        learner.epsilon = float(require(state, "epsilon", (float, int)))
        learner.episodes = require(state, "episodes", int)
        learner.splits = require(state, "splits", int)
        return learner


def check_block_map(
    state: dict[str, Any], tree: Tree, n_blocks: int, free: set[int]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Check a U-Tree state's ``block_of`` and ``dirty`` against its tree and a store of
    ``n_blocks`` blocks (``free`` among them); return both and the leaves' blocks.

    ``CheckpointError`` naming what is wrong: every leaf owns a distinct, used block
    of the store, internal nodes none, and only leaves are marked for examination.
    """
    block_of = require(state, "block_of", np.ndarray).astype(np.int64)
    dirty = require(state, "dirty", np.ndarray).astype(np.int64)
    if block_of.ndim != 1 or dirty.ndim != 1:
        raise CheckpointError("the leaf-to-block map and the marked leaves must be lists")
    leaves = tree.feature[: tree.n_nodes] < 0
    blocks = block_of[leaves] if len(block_of) == tree.n_nodes else np.zeros(0, dtype=np.int64)
    if (
        len(block_of) != tree.n_nodes
        or np.any(block_of[~leaves] != -1)
        or not distinct(blocks)
        or np.any(blocks < 0)
        or np.any(blocks >= n_blocks)
        or (free and not free.isdisjoint(blocks.tolist()))  # no free block: no set to build
    ):
        raise CheckpointError("leaf-to-sample-block map does not match the tree")
    if np.any(dirty < 0) or np.any(dirty >= tree.n_nodes) or not np.all(leaves[dirty]):
        raise CheckpointError("nodes marked for examination must be leaves")
    return block_of, dirty, blocks
