"""The sample store as it stood before issue 25: every block's rows reserved at capacity.

Kept unchanged (``agents.utree.samples`` at commit 90ce9f1, the class only) as
the reference ``agents.utree.samples.SampleStore`` is tested against: a learner
given either store learns the same episodes and writes the same checkpoint
(``tests/agents/utree/test_samples_grow.py``).  Block ``b``'s segment ``s``
begins at row ``b * capacity + s * per_segment``, so a store of ``B`` blocks
holds ``B * capacity`` rows whatever it holds.  Nothing else should use it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from agents.utree.samples import _ROW_ARRAYS, block_rows, check_arrays, reverse_index


class SampleStore:
    """Sample blocks for the leaves of one tree.

    Parameters
    ----------
    n_features, n_actions
        Observation width and action-set size.
    capacity
        Samples per leaf in all (thesis: 360).
    unbiased
        One segment of ``capacity / n_actions`` per action (thesis: 60) if
        True, one list of ``capacity`` if False.
    """

    def __init__(
        self,
        n_features: int,
        n_actions: int,
        capacity: int = 360,
        unbiased: bool = True,
        track_refs: bool = False,
    ) -> None:
        if unbiased and capacity % n_actions:
            raise ValueError(
                f"the unbiased store splits capacity {capacity} evenly over {n_actions} actions"
            )
        self.n_features = n_features
        self.n_actions = n_actions
        self.unbiased = unbiased
        self.segments = n_actions if unbiased else 1
        self.per_segment = capacity // self.segments
        self.capacity = self.per_segment * self.segments
        self.n_blocks = 0
        self.free: list[int] = []
        self.track_refs = track_refs
        self.refs: dict[int, dict[int, int]] = {}
        """node -> {block: non-terminal samples of the block whose next_leaf is node}."""
        self._allocate_arrays(4)

    def _allocate_arrays(self, blocks: int) -> None:
        rows = blocks * self.capacity
        d = self.n_features
        self.obs = np.zeros((rows, d))
        self.next_obs = np.zeros((rows, d))
        self.action = np.zeros(rows, dtype=np.int64)
        self.reward = np.zeros(rows)
        self.done = np.zeros(rows, dtype=bool)
        self.next_leaf = np.zeros(rows, dtype=np.int64)
        self.fill = np.zeros((blocks, self.segments), dtype=np.int64)
        self.added = np.zeros(blocks, dtype=np.int64)

    def _grow(self) -> None:
        old = {name: getattr(self, name) for name in (*_ROW_ARRAYS, "fill", "added")}
        self._allocate_arrays(2 * len(old["added"]))
        for name, array in old.items():
            getattr(self, name)[: len(array)] = array

    def allocate(self) -> int:
        """A new, empty block."""
        if self.free:
            block = self.free.pop()
        else:
            if self.n_blocks == len(self.added):
                self._grow()
            block = self.n_blocks
            self.n_blocks += 1
        self.fill[block] = 0
        self.added[block] = 0
        return block

    def release(self, block: int) -> None:
        """Give ``block`` back (its leaf was split)."""
        self.fill[block] = 0
        self.added[block] = 0
        self.free.append(block)

    def add(
        self,
        block: int,
        obs: Sequence[float],
        action: int,
        reward: float,
        next_obs: Sequence[float],
        done: bool,
        next_leaf: int,
        rng: np.random.Generator,
    ) -> None:
        """Store one transition, replacing a random old one when the list is full."""
        segment = action if self.unbiased else 0
        n = int(self.fill[block, segment])
        if n < self.per_segment:
            slot = n
            self.fill[block, segment] = n + 1
            row = block * self.capacity + segment * self.per_segment + slot
        else:
            slot = int(rng.random() * self.per_segment)
            row = block * self.capacity + segment * self.per_segment + slot
            if self.track_refs and not self.done[row]:
                self._unref(int(self.next_leaf[row]), block, 1)
        if self.track_refs and not done:
            self._ref(next_leaf, block, 1)
        self.obs[row] = obs
        self.next_obs[row] = next_obs
        self.action[row] = action
        self.reward[row] = reward
        self.done[row] = done
        self.next_leaf[row] = next_leaf
        self.added[block] += 1

    def load_block(
        self,
        block: int,
        obs: NDArray[np.float64],
        next_obs: NDArray[np.float64],
        action: NDArray[np.int64],
        reward: NDArray[np.float64],
        done: NDArray[np.bool_],
        next_leaf: NDArray[np.int64],
        rng: np.random.Generator,
    ) -> None:
        """Fill an empty ``block`` with these samples; a list over capacity keeps a
        uniformly random subset (in the given order)."""
        segment = action if self.unbiased else np.zeros(len(action), dtype=np.int64)
        for seg in range(self.segments):
            mine = np.flatnonzero(segment == seg)
            if len(mine) > self.per_segment:
                mine = np.sort(rng.choice(mine, size=self.per_segment, replace=False))
            start = block * self.capacity + seg * self.per_segment
            target = np.arange(start, start + len(mine))
            self.obs[target] = obs[mine]
            self.next_obs[target] = next_obs[mine]
            self.action[target] = action[mine]
            self.reward[target] = reward[mine]
            self.done[target] = done[mine]
            self.next_leaf[target] = next_leaf[mine]
            self.fill[block, seg] = len(mine)
            if self.track_refs:
                self._ref_rows(target, block)
        self.added[block] = int(self.fill[block].sum())

    def size(self, block: int) -> int:
        """Samples held by ``block``."""
        return int(self.fill[block].sum())

    def rows(self, block: int) -> NDArray[np.int64]:
        """Row indices of the samples in ``block``, segment by segment."""
        base = block * self.capacity
        fill = self.fill[block]
        if self.segments == 1:
            return np.arange(base, base + fill[0])
        starts = base + np.arange(self.segments) * self.per_segment
        return np.concatenate([np.arange(s, s + n) for s, n in zip(starts, fill, strict=True)])

    def rows_of(self, blocks: NDArray[np.int64]) -> NDArray[np.int64]:
        """Row indices of the samples of ``blocks``, block by block (``rows`` of each, joined)."""
        blocks = np.asarray(blocks, dtype=np.int64)
        return block_rows(blocks, self.fill[blocks], self.capacity, self.per_segment)

    def split(self, block: int, go_left: NDArray[np.bool_]) -> tuple[int, int]:
        """Move ``block``'s samples into two new blocks by ``go_left`` (over ``rows``).

        Relative order within each segment is kept.  The old block is released.
        """
        rows = self.rows(block)
        children = []
        for mask in (go_left, ~go_left):
            child = self.allocate()
            chosen = rows[mask]
            segment = (chosen - block * self.capacity) // self.per_segment
            for seg in range(self.segments):
                mine = chosen[segment == seg]
                start = child * self.capacity + seg * self.per_segment
                target = np.arange(start, start + len(mine))
                for name in _ROW_ARRAYS:
                    array = getattr(self, name)
                    array[target] = array[mine]
                self.fill[child, seg] = len(mine)
                if self.track_refs:
                    self._ref_rows(target, child)
            children.append(child)
        if self.track_refs:
            self._unref_rows(rows, block)
        self.release(block)
        return children[0], children[1]

    # ------------------------------------------------------------ reverse index

    def _ref(self, node: int, block: int, count: int) -> None:
        entry = self.refs.get(node)
        if entry is None:
            self.refs[node] = {block: count}
        else:
            entry[block] = entry.get(block, 0) + count

    def _unref(self, node: int, block: int, count: int) -> None:
        entry = self.refs[node]
        left = entry[block] - count
        if left:
            entry[block] = left
        else:
            del entry[block]
            if not entry:
                del self.refs[node]

    def _counts(self, rows: NDArray[np.int64]) -> tuple[list[int], list[int]]:
        live = rows[~self.done[rows]]
        nodes, counts = np.unique(self.next_leaf[live], return_counts=True)
        return nodes.tolist(), counts.tolist()

    def _ref_rows(self, rows: NDArray[np.int64], block: int) -> None:
        for node, count in zip(*self._counts(rows), strict=True):
            self._ref(node, block, count)

    def _unref_rows(self, rows: NDArray[np.int64], block: int) -> None:
        for node, count in zip(*self._counts(rows), strict=True):
            self._unref(node, block, count)

    def retarget(self, rows: NDArray[np.int64], next_leaf: NDArray[np.int64]) -> None:
        """Set the cached ``next_leaf`` of ``rows`` (keeping ``refs`` in step)."""
        if self.track_refs:
            blocks = rows // self.capacity
            for block in np.unique(blocks).tolist():
                self._unref_rows(rows[blocks == block], block)
        self.next_leaf[rows] = next_leaf
        if self.track_refs:
            for block in np.unique(blocks).tolist():
                self._ref_rows(rows[blocks == block], block)

    def refs_from_rows(self) -> dict[int, dict[int, int]]:
        """``refs`` computed afresh from the rows (what ``refs`` must equal)."""
        rows = self.rows_of(np.arange(self.n_blocks))
        live = rows[~self.done[rows]]
        return reverse_index(self.next_leaf[live], live // self.capacity)

    # ------------------------------------------------------------ arrays

    def arrays(self, samples: bool = True) -> dict[str, NDArray[np.generic]]:
        """The store as arrays: per-block fill and counters, and the held rows.

        ``samples=False``: the same blocks holding no sample (no row copied), what a
        tree shown or sent without its samples needs.
        """
        if not samples:
            empty: dict[str, NDArray[np.generic]] = {
                name: getattr(self, name)[:0].copy() for name in _ROW_ARRAYS
            }
            empty["fill"] = np.zeros_like(self.fill[: self.n_blocks])
            empty["added"] = np.zeros_like(self.added[: self.n_blocks])
            empty["free"] = np.array(self.free, dtype=np.int64)
            return empty
        rows = self.rows_of(np.arange(self.n_blocks))
        # take copies, and gathers rows of a 2-D array twice as fast as indexing does
        out: dict[str, NDArray[np.generic]] = {
            name: np.take(getattr(self, name), rows, axis=0) for name in _ROW_ARRAYS
        }
        out["fill"] = self.fill[: self.n_blocks].copy()
        out["added"] = self.added[: self.n_blocks].copy()
        out["free"] = np.array(self.free, dtype=np.int64)
        return out

    def load(self, arrays: dict[str, NDArray[np.generic]]) -> None:
        """Replace the contents by ``arrays()`` output; ``ValueError`` if inconsistent
        (``check_arrays``)."""
        fill = check_arrays(
            arrays, self.n_features, self.n_actions, self.unbiased, self.per_segment
        )
        blocks = len(fill)
        self._allocate_arrays(max(4, blocks))
        self.n_blocks = blocks
        self.free = np.asarray(arrays["free"], dtype=np.int64).tolist()
        self.fill[:blocks] = fill
        self.added[:blocks] = np.asarray(arrays["added"], dtype=np.int64)
        rows = self.rows_of(np.arange(blocks))
        for name in _ROW_ARRAYS:
            getattr(self, name)[rows] = arrays[name]
        self.refs = self.refs_from_rows() if self.track_refs else {}
