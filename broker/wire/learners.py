"""Learner states on the wire, and the document codec every message goes through.

The one module of ``broker.wire`` that imports ``agents``.  It holds what the
wire knows of learners: their kinds and criteria (``_kind``, ``_criterion``),
how large one received may be (``Limits``, ``state_size``, ``samples_held``,
``check_trees``), how one is restored from a received state and refused if
invalid (``restore_state``), a state without its samples (``without_samples``)
and its digest (``digest_of``), and the checks of a state's trees that do not
build a learner (``_trees_of_state``).  It also holds the bridge to the codec
(``agents.codec``) that packs every message's document into its envelope and
unpacks and checks it (``_encode``, ``_document``), so that the other modules
reach ``agents`` only through this one.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np
from numpy.typing import NDArray

from agents import codec
from agents.checkpoint import require, rng_from_state
from agents.ensemble import Ensemble
from agents.learners import KINDS, restore

# Re-exported (``as``): the other modules of the package type their learners and trees
# with these, imported from here, so that this module stays the only one importing agents.
from agents.loop import Learner as Learner
from agents.sarsa import Sarsa, SarsaConfig
from agents.utree.criteria import CRITERIA
from agents.utree.learner import UTree, UTreeConfig, check_block_map
from agents.utree.samples import check_arrays
from agents.utree.tree import Tree as Tree
from broker.wire.envelope import (
    COMMAND,
    MAX_ACTIONS,
    MAX_CAPACITY,
    MAX_FEATURES,
    MAX_LEAVES,
    MAX_MEMBERS,
    MAX_SAMPLES,
    MAX_TREE_DEPTH,
    MAX_VISITS,
    SNAPSHOT,
    Format,
    _show,
    check_size,
)
from swarmtree.errors import CheckpointError, ConfigError, TreeError, WireError

# ---------------------------------------------------------------- kinds and criteria


def _criterion(kind: str, criterion: Any) -> str | None:
    """Check that ``criterion`` suits a learner of ``kind`` (None for a flat table)."""
    if kind == "sarsa":
        if criterion is not None:
            raise WireError(f"a sarsa learner has no criterion, not {_show(criterion)}")
        return None
    if not isinstance(criterion, str):
        raise WireError(f"a {kind} learner names its criterion, not {_show(criterion)}")
    parts = criterion.split("+")
    if (kind == "utree" and len(parts) != 1) or len(parts) > MAX_MEMBERS:
        raise WireError(f"criterion {_show(criterion)} does not suit a {kind} learner")
    for part in parts:
        if part not in CRITERIA:
            raise WireError(f"unknown criterion {_show(part)}; valid: {', '.join(CRITERIA)}")
    return criterion


def _kind(value: Any, what: str = "learner kind") -> str:
    if not isinstance(value, str) or value not in KINDS:
        raise WireError(f"{what} {_show(value)} is not one of {', '.join(KINDS)}")
    return value


# ---------------------------------------------------------------- documents

LEARNER_BOUNDS = codec.Bounds(
    containers=16_384,
    items=1 << 18,
    map_len=256,
    array_len=4 * max(MAX_FEATURES, MAX_ACTIONS),
    str_len=4096,
)
"""What msgpack may build of a message carrying a learner's state (a snapshot, an adopt
command) before it is checked.  A U-Tree's state holds about 70 maps and lists, whatever
its size (its nodes and samples are arrays: bytes fields), so that an ensemble of
``MAX_MEMBERS`` trees holds about 4,500; the longest lists are the feature and action
names; the largest map a snapshot's ``run`` (``MAX_RUN_FIELDS``)."""
SMALL_BOUNDS = codec.Bounds(
    containers=4096, items=16_384, map_len=256, array_len=1024, str_len=4096
)
"""The same for the small messages (acks, heartbeats, turns, moves, game descriptions:
at most ``MAX_PLAYERS`` players of a few fields each)."""
BOUNDS = {SNAPSHOT.name: LEARNER_BOUNDS, COMMAND.name: LEARNER_BOUNDS}
"""Bounds by format name; any other format: ``SMALL_BOUNDS``."""


def _document(data: Any, fmt: Format, max_bytes: int, copy: bool = True) -> dict[str, Any]:
    """The checked document of a message of format ``fmt``; ``WireError`` for anything else
    (also for a document larger than its kind's ``BOUNDS``, refused before it is built).

    Without ``copy`` its arrays may be read-only views of ``data`` (``agents.codec.decode``).
    """
    if not isinstance(data, bytes | bytearray | memoryview):
        raise WireError(f"a message is bytes, not {type(data).__name__}")
    check_size(data, max_bytes, fmt.name)
    return codec.decode(
        bytes(data),
        format=fmt.name,
        version=fmt.version,
        error=WireError,
        max_payload=max_bytes,
        bounds=BOUNDS.get(fmt.name, SMALL_BOUNDS),
        copy=copy,
    )


def _encode(doc: dict[str, Any], fmt: Format, max_bytes: int, compression: str = "none") -> bytes:
    """The bytes of ``doc`` as a message of format ``fmt``; ``WireError`` over ``max_bytes``."""
    data = codec.encode(
        doc,
        format=fmt.name,
        version=fmt.version,
        compression=compression,
        compact=True,
        error=WireError,
    )
    check_size(data, max_bytes, fmt.name)
    return data


# ---------------------------------------------------------------- learner states


@dataclass(frozen=True)
class Limits:
    """How large a learner received over the wire may be."""

    leaves: int = MAX_LEAVES
    """Most leaves (states of a flat table), all trees together."""
    samples: int = MAX_SAMPLES
    """Most stored samples, all trees together."""


def _rows(value: Any) -> int:
    return int(value.shape[0]) if isinstance(value, np.ndarray) and value.ndim else 0


def _bound_tree(state: Mapping[str, Any]) -> tuple[int, int]:
    """Check what a tree state makes a restore allocate; return its (nodes, samples)."""
    for key, most in (("n_features", MAX_FEATURES), ("n_actions", MAX_ACTIONS)):
        if isinstance(state.get(key), int) and state[key] > most:
            raise WireError(f"a tree of {state[key]:,} {key[2:]} is larger than {most:,}")
    config = state.get("config")
    capacity = config.get("capacity") if isinstance(config, dict) else None
    if isinstance(capacity, int) and capacity > MAX_CAPACITY:
        raise WireError(f"sample capacity {capacity:,} per leaf is larger than {MAX_CAPACITY:,}")
    tree, store = state.get("tree"), state.get("store")
    nodes = _rows(tree.get("feature")) if isinstance(tree, dict) else 0
    if not isinstance(store, dict):
        return nodes, 0
    if nodes and _rows(store.get("fill")) > (nodes + 1) // 2 + 1:
        raise WireError("a tree has more sample blocks than leaves")
    return nodes, _rows(store.get("obs"))


def _bound(state: Mapping[str, Any], limits: Limits) -> None:
    """Refuse, before restoring it, a state whose sizes exceed ``limits``: restoring
    allocates by the sizes a state declares."""
    kind = state.get("kind")
    if kind == "sarsa":
        n_actions = state.get("n_actions")
        if isinstance(n_actions, int) and n_actions > MAX_ACTIONS:
            raise WireError(f"a table of {n_actions:,} actions is larger than {MAX_ACTIONS:,}")
        if _rows(state.get("keys")) > limits.leaves:
            raise WireError(f"a table of more than {limits.leaves:,} states")
        return
    members = state.get("members") if kind == "ensemble" else [state]
    if not isinstance(members, list) or len(members) > MAX_MEMBERS:
        raise WireError(f"an ensemble has a list of at most {MAX_MEMBERS} members")
    nodes = samples = 0
    for member in members:
        if isinstance(member, dict):
            more_nodes, more_samples = _bound_tree(member)
            nodes, samples = nodes + more_nodes, samples + more_samples
    if (nodes + len(members)) // 2 > limits.leaves:
        raise WireError(f"trees of more than {limits.leaves:,} leaves")
    if samples > limits.samples:
        raise WireError(f"trees holding {samples:,} samples, more than {limits.samples:,}")


def state_size(state: Mapping[str, Any]) -> int:
    """The size of the learner ``state`` holds (as ``Learner.size``), read off its arrays.

    Examples
    --------
    >>> from agents.learners import build
    >>> state_size(build("utree", 2, 3, np.random.default_rng(0)).state())
    1
    """
    if state.get("kind") == "sarsa":
        return _rows(state.get("keys"))
    members = state.get("members") if state.get("kind") == "ensemble" else [state]
    trees = [m.get("tree") for m in members or [] if isinstance(m, dict)]
    return sum((_rows(t.get("feature")) + 1) // 2 for t in trees if isinstance(t, dict))


def samples_held(learner: Learner) -> int:
    """Samples stored in all the learner's trees (0 for a flat table)."""
    return sum(int(t.store.fill[: t.store.n_blocks].sum()) for t in learner.members)


def criterion_of(learner: Learner) -> str | None:
    """The learner's criterion: None for a flat table, the members' joined by ``+``.

    Examples
    --------
    >>> from agents.learners import build
    >>> from agents.utree.learner import UTreeConfig
    >>> rng = np.random.default_rng(0)
    >>> members = [UTreeConfig(criterion="sands"), UTreeConfig(criterion="smgr")]
    >>> criterion_of(build("ensemble", 2, 3, rng, members=members))
    'sands+smgr'
    """
    return "+".join(t.config.criterion for t in learner.members) or None


def learner_shape(learner: Learner) -> tuple[int | None, int]:
    """``(features, actions)`` of a learner; features None for a table with no states."""
    if isinstance(learner, UTree | Ensemble):
        tree = learner.members[0]
        return tree.n_features, tree.n_actions
    if isinstance(learner, Sarsa):
        keys_ = learner.table.keys()
        return (len(keys_[0]) if keys_ else None), learner.n_actions  # type: ignore[arg-type]
    raise WireError(f"a learner of class {type(learner).__name__} is not one of the service's")


def tree_depth(parent: NDArray[np.integer[Any]]) -> int:
    """The longest root-to-leaf path of a valid tree (root 0) from its parent links.

    By pointer doubling: each pass adds the distance to a node's current ancestor and
    jumps to that ancestor's, so ``log2(depth) + 1`` passes over the nodes suffice
    (``Tree.depth`` walks the nodes one by one).

    Examples
    --------
    >>> tree_depth(np.array([-1])), tree_depth(np.array([-1, 0, 0, 1, 1, 3, 3]))
    (0, 3)
    """
    up = np.asarray(parent, dtype=np.int64).copy()
    dist = (up >= 0).astype(np.int64)
    climbing = np.flatnonzero(up > 0)
    while climbing.size:
        above = up[climbing]
        dist[climbing] += dist[above]
        up[climbing] = up[above]
        climbing = climbing[up[climbing] > 0]
    return int(dist.max())


def check_trees(trees: Sequence[Tree]) -> None:
    """Refuse trees deeper than ``MAX_TREE_DEPTH`` or with a visit count over
    ``MAX_VISITS`` (``WireError``): valid trees, but hostile ones."""
    for tree in trees:
        n = tree.n_nodes
        most = int(tree.visits[:n].max(initial=0))
        if most > MAX_VISITS:
            raise WireError(f"a visit count of {most:,} is larger than {MAX_VISITS:,}")
        depth = tree_depth(tree.parent[:n])
        if depth > MAX_TREE_DEPTH:
            raise WireError(f"a tree {depth:,} levels deep is deeper than {MAX_TREE_DEPTH:,}")


def restore_state(state: Any, limits: Limits = Limits()) -> Learner:
    """The learner of a state received over the wire; ``WireError`` for anything invalid.

    Sizes are checked against ``limits`` before restoring (which allocates by
    them) and again after it.
    """
    if not isinstance(state, dict):
        raise WireError("a learner state must be a map")
    _kind(state.get("kind"))
    _bound(state, limits)
    try:
        learner = restore(state)
    except CheckpointError as error:
        raise WireError(f"invalid learner state: {error}") from None
    except MemoryError:
        # Sizes within the limits can still ask more than this host has (a deep ensemble).
        raise WireError("restoring the learner needs more memory than this process has") from None
    if learner.size > limits.leaves:
        raise WireError(f"a learner of {learner.size:,} {learner.size_name}, more than allowed")
    if samples_held(learner) > limits.samples:
        raise WireError(f"a learner holding more than {limits.samples:,} samples")
    check_trees([member.tree for member in learner.members])
    return learner


def _empty_store(store: Mapping[str, Any]) -> dict[str, Any]:
    """A sample store's arrays holding no sample: empty rows, zero counts, the same blocks."""
    emptied = {name: array[:0].copy() for name, array in store.items()}
    emptied["fill"] = np.zeros_like(store["fill"])
    emptied["added"] = np.zeros_like(store["added"])
    emptied["free"] = store["free"].copy()
    return emptied


def without_samples(state: Mapping[str, Any]) -> dict[str, Any]:
    """A learner state with its trees' sample stores emptied (the blocks kept, empty).

    What remains restores (``agents.learners.restore``) to the same trees with
    no samples: enough to act and to show, not to split or to be merged by
    CLASS (which pools the samples).  The input is not changed.

    Examples
    --------
    >>> from agents.learners import build
    >>> tree = build("utree", 2, 3, np.random.default_rng(0))
    >>> tree.store.add(0, (1.0, 2.0), 0, 0.5, (1.0, 3.0), False, 0, np.random.default_rng(1))
    >>> empty = without_samples(tree.state())
    >>> empty["store"]["obs"].shape, int(empty["store"]["fill"].sum()), restore(empty).size
    ((0, 2), 0, 1)
    """
    kind = state.get("kind")
    if kind == "utree":
        return {**state, "store": _empty_store(state["store"])}
    if kind == "ensemble":
        return {**state, "members": [without_samples(m) for m in state["members"]]}
    return dict(state)


def digest_of(state: Mapping[str, Any]) -> str:
    """The hex sha256 of a learner state: of its msgpack as the codec packs it (plain
    arrays, no compression); the ``digest`` of an adopt command.

    Examples
    --------
    >>> digest_of({"kind": "demo", "q": np.zeros(2)})[:12]
    '8fa31fb622c4'
    """
    packed: bytes = msgpack.packb(codec.pack_value(dict(state), WireError), use_bin_type=True)
    return hashlib.sha256(packed).hexdigest()


Member = tuple[Tree, UTreeConfig, int]
"""A tree checked by ``_tree_of_state``, its configuration and the samples its store holds."""


def _trees_of_state(state: dict[str, Any]) -> list[Member]:
    """The trees of a U-Tree or ensemble state, checked in the order of
    ``UTree.from_state`` and ``Ensemble.from_state``; ``CheckpointError``."""
    if state.get("kind") == "utree":
        return [_tree_of_state(state)]
    members = require(state, "members", list)
    if not members or not all(isinstance(m, dict) for m in members):
        raise CheckpointError("an ensemble checkpoint needs a list of member states")
    checked = [_tree_of_state(m) for m in members]
    if len({(t.n_features, t.n_actions) for t, _, _ in checked}) != 1:
        raise CheckpointError("ensemble members disagree on features or actions")
    rng_from_state(require(state, "rng", dict))
    return checked


def _tree_of_state(state: dict[str, Any]) -> Member:
    """One U-Tree state's tree, with every check of ``UTree.from_state`` (same order,
    same messages) but the range of the samples' next leaves; its sample store's
    arrays are checked (``check_arrays``), the store is not built."""
    try:
        config = UTreeConfig.from_dict(require(state, "config", dict))
        SarsaConfig(**require(state, "sarsa", dict))
    except (TypeError, ConfigError) as error:
        raise CheckpointError(f"invalid U-Tree configuration ({error})") from None
    n_features = require(state, "n_features", int)
    n_actions = require(state, "n_actions", int)
    if n_features < 1 or n_actions < 1:
        raise CheckpointError("a U-Tree needs at least one feature and one action")
    rng_from_state(require(state, "rng", dict))
    unbiased = config.spec.unbiased
    if config.capacity % n_actions and unbiased:  # what UTree's constructor refuses
        raise CheckpointError(
            f"invalid U-Tree configuration (capacity {config.capacity} must divide evenly over "
            f"{n_actions} actions for the unbiased store of {config.spec.name})"
        )
    arrays = (require(state, "tree", dict), require(state, "store", dict))
    if not all(isinstance(a, np.ndarray) for part in arrays for a in part.values()):
        raise CheckpointError("tree and sample fields must be arrays")
    per_segment = config.capacity // (n_actions if unbiased else 1)
    try:
        tree = Tree.from_arrays(n_features, n_actions, arrays[0])
        fill = check_arrays(arrays[1], n_features, n_actions, unbiased, per_segment)
    except (TreeError, ValueError, KeyError) as error:
        raise CheckpointError(f"invalid U-Tree arrays ({error})") from None
    free = set(np.asarray(arrays[1]["free"], dtype=np.int64).tolist())
    check_block_map(state, tree, len(fill), free)
    if "vmax" in state:
        vmax = require(state, "vmax", np.ndarray)
        if vmax.shape != (tree.n_nodes,) or vmax.dtype.kind != "f":
            raise CheckpointError("examined values must be one number per node")
    require(state, "epsilon", (float, int))
    require(state, "episodes", int)
    require(state, "splits", int)
    return tree, config, int(fill.sum())
