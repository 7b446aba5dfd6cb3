"""Per-leaf transition samples T = (s, a, r, s', done), biased or unbiased.

All leaves share one set of row arrays; each leaf owns a *block* of at most
``capacity`` samples.  The biased store (U-Tree as in the literature) treats a
block as one list: when it is full, a uniformly random old sample is replaced.
The unbiased store (thesis sec. 4.4.3) divides a block into one segment per
action: a new sample replaces a random old one of its own action, so greedy
actions cannot crowd the exploratory ones out.

Rows are reserved as samples arrive, not at capacity (issue 25: a 2,000-leaf
tree held 116 MiB of rows for 12 MiB of samples).  Each segment of a block
owns a contiguous run of rows, its *room*, anywhere in the arrays; a segment
that fills its room moves to a run twice as long (up to its capacity) at the
end of the arrays, and the runs left behind are reclaimed by compacting when
they make up a quarter of the arrays.  Row indices (``rows``, ``rows_of``)
therefore hold only until the next ``add``, ``split`` or ``load_block``.
Which samples a block holds, their order, and which one a full block replaces
are what they were with rows reserved at capacity
(``agents.utree.samples_reference``, tested equal).

Besides the transition, a row caches ``next_leaf``, the leaf that ``s'`` fell
in when the sample was stored (or was last valued).  Trees only grow, so the
current leaf of ``s'`` lies below the cached one: valuing a sample descends
from there instead of from the root.

With ``track_refs`` the store also keeps the reverse of that cache, ``refs``:
for every node, the blocks holding non-terminal samples whose cached
``next_leaf`` is that node, with their counts.  A sample's value
``r + gamma max Q(s')`` can only change when the values of the leaf under its
cached node change, so ``refs`` tells a learner which leaves to re-examine.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from agents.utree.tree import distinct

_ROW_ARRAYS = ("obs", "next_obs", "action", "reward", "done", "next_leaf")


def run_rows(starts: NDArray[np.int64], counts: NDArray[np.int64]) -> NDArray[np.int64]:
    """The rows of runs that begin at ``starts`` and hold ``counts`` rows, run by run.

    Examples
    --------
    >>> run_rows(np.array([8, 2, 5]), np.array([2, 0, 1]))
    array([8, 9, 5])
    """
    counts = np.asarray(counts, dtype=np.int64).reshape(-1)
    starts = np.asarray(starts, dtype=np.int64).reshape(-1)
    # Row k of a run is its start plus k: subtract, from a running count of all the
    # rows before, the count before the run began.
    before = np.cumsum(counts) - counts
    rows: NDArray[np.int64] = np.repeat(starts - before, counts) + np.arange(
        int(counts.sum()), dtype=np.int64
    )
    return rows


def block_rows(
    blocks: NDArray[np.int64], fill: NDArray[np.int64], capacity: int, per_segment: int
) -> NDArray[np.int64]:
    """Row indices of the samples of many blocks at once, block by block, segment by segment,
    in a store whose block b's segment s begins at row ``b * capacity + s * per_segment``
    (``agents.utree.samples_reference``'s layout).

    Parameters
    ----------
    blocks
        The blocks, in the order their rows are wanted.
    fill
        ``(len(blocks), segments)``: the samples each of those blocks holds per segment.
    capacity, per_segment
        Rows per block and per segment.

    Examples
    --------
    >>> block_rows(np.array([2, 0]), np.array([[1, 2], [0, 1]]), capacity=4, per_segment=2)
    array([ 8, 10, 11,  2])
    """
    segments = fill.shape[1]
    starts = (
        np.asarray(blocks, dtype=np.int64)[:, None] * capacity
        + np.arange(segments, dtype=np.int64) * per_segment
    )
    return run_rows(starts, fill)


def reverse_index(nodes: NDArray[np.int64], blocks: NDArray[np.int64]) -> dict[int, dict[int, int]]:
    """``node -> {block: count}`` of the pairs ``(nodes[i], blocks[i])``; blocks ascending.

    Examples
    --------
    >>> reverse_index(np.array([5, 3, 5, 5]), np.array([1, 0, 0, 1]))
    {3: {0: 1}, 5: {0: 1, 1: 2}}
    """
    if not len(nodes):
        return {}
    low, high = int(nodes.min()), int(nodes.max())
    width = int(blocks.max()) + 1
    if (high - low + 1) * width < 2**62:
        # One int64 key per pair: sorting one array is several times faster than lexsort.
        keys, counts = np.unique((nodes - low) * width + blocks, return_counts=True)
        node, block = np.divmod(keys, width)
        node += low
    else:  # nodes far apart (a hostile state, refused later): no key fits in 64 bits
        order = np.lexsort((blocks, nodes))
        node, block = nodes[order], blocks[order]
        first = np.flatnonzero(np.r_[True, (node[1:] != node[:-1]) | (block[1:] != block[:-1])])
        counts = np.diff(np.r_[first, len(node)])
        node, block = node[first], block[first]
    starts = np.flatnonzero(np.r_[True, node[1:] != node[:-1]]).tolist()
    ends = [*starts[1:], len(node)]
    nodes_, blocks_, counts_ = node.tolist(), block.tolist(), counts.tolist()
    return {
        nodes_[s]: dict(zip(blocks_[s:e], counts_[s:e], strict=True))
        for s, e in zip(starts, ends, strict=True)
    }


def check_arrays(
    arrays: dict[str, NDArray[np.generic]],
    n_features: int,
    n_actions: int,
    unbiased: bool,
    per_segment: int,
) -> NDArray[np.int64]:
    """Check that ``arrays`` are the ``arrays()`` of a store of these settings; return
    its ``fill``.

    ``ValueError`` naming what is wrong: the fill counts, the shapes of the row
    arrays, the actions (each in its own segment in an unbiased store), the
    free blocks and the added counts.  Nothing is allocated by the sizes the
    arrays declare.
    """
    segments = n_actions if unbiased else 1
    fill = np.asarray(arrays["fill"], dtype=np.int64)
    if fill.ndim != 2 or fill.shape[1] != segments:
        raise ValueError(f"sample fill has shape {fill.shape}, expected (blocks, {segments})")
    if np.any(fill < 0) or np.any(fill > per_segment):
        raise ValueError(f"sample fill counts must lie in 0..{per_segment}")
    n_rows = int(fill.sum())
    for name in _ROW_ARRAYS:
        shape = np.shape(arrays[name])
        if not shape or shape[0] != n_rows:
            raise ValueError(
                f"sample array {name!r} holds {shape[0] if shape else 'no'} rows, not {n_rows}"
            )
        want = (n_rows, n_features) if name in ("obs", "next_obs") else (n_rows,)
        if shape != want:
            raise ValueError(f"sample array {name!r} has shape {shape}, expected {want}")
    blocks = len(fill)
    # The learners index by a sample's action: out of range, it would crash them later.
    action = np.asarray(arrays["action"])
    if unbiased:
        ok = np.array_equal(action, np.repeat(np.tile(np.arange(segments), blocks), fill.ravel()))
    else:
        ok = bool(np.all((action >= 0) & (action < n_actions) & (action % 1 == 0)))
    if not ok:
        raise ValueError(
            f"sample actions must lie in 0..{n_actions - 1}"
            + (", each in its own action's segment" if unbiased else "")
        )
    free = np.asarray(arrays["free"], dtype=np.int64)
    if free.ndim != 1 or np.shape(arrays["added"]) != (blocks,):
        raise ValueError(f"free blocks and added counts must be lists (of {blocks} counts)")
    if np.any((free < 0) | (free >= blocks)) or not distinct(free):
        raise ValueError("free sample blocks must be distinct blocks of the store")
    return fill


MIN_ROWS = 64
"""Rows a store reserves before its first sample."""
FIRST_ROOM = 2
"""Rows a segment's first run holds: one more relocation saved for at most one row left
empty (each relocation costs a handful of numpy calls)."""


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
    track_refs
        Keep ``refs``, the reverse index of the cached next leaves.

    Examples
    --------
    >>> store = SampleStore(2, 2, capacity=4)
    >>> block = store.allocate()
    >>> store.add(block, (0.0, 1.0), 1, 0.5, (1.0, 1.0), False, 0, np.random.default_rng(0))
    >>> store.size(block), store.obs[store.rows(block)].tolist()
    (1, [[0.0, 1.0]])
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
        self._refs: dict[int, dict[int, int]] | None = {}
        # None: not built yet (``load`` defers it), built from the rows when first needed
        self._allocate_blocks(4)
        self._allocate_rows(MIN_ROWS)
        self.top = 0
        """Rows in use or left behind: every run lies below ``top``."""
        self.waste = 0
        """Rows below ``top`` that no segment owns any more."""

    # ------------------------------------------------------------ the arrays

    def _allocate_blocks(self, blocks: int) -> None:
        self.fill = np.zeros((blocks, self.segments), dtype=np.int64)
        self.added = np.zeros(blocks, dtype=np.int64)
        self.start = np.zeros((blocks, self.segments), dtype=np.int64)
        """First row of each block's segment."""
        self.room = np.zeros((blocks, self.segments), dtype=np.int64)
        """Rows each block's segment owns from ``start`` on (at most ``per_segment``)."""

    def _allocate_rows(self, rows: int) -> None:
        d = self.n_features
        self.obs = np.zeros((rows, d))
        self.next_obs = np.zeros((rows, d))
        self.action = np.zeros(rows, dtype=np.int64)
        self.reward = np.zeros(rows)
        self.done = np.zeros(rows, dtype=bool)
        self.next_leaf = np.zeros(rows, dtype=np.int64)
        self.owner = np.full(rows, -1, dtype=np.int64)
        """The block each row belongs to (-1: none)."""
        self._columns = tuple(getattr(self, name) for name in _ROW_ARRAYS)

    def _grow_blocks(self) -> None:
        old = {name: getattr(self, name) for name in ("fill", "added", "start", "room")}
        self._allocate_blocks(2 * len(old["added"]))
        for name, array in old.items():
            getattr(self, name)[: len(array)] = array

    def _reserve(self, rows: int) -> int:
        """The first of ``rows`` new rows at the end of the arrays (which may move: every
        run keeps its block and segment, not its rows)."""
        size = len(self.owner)
        if self.top + rows > size:
            if 4 * self.waste >= size:
                self._compact(max(size, MIN_ROWS, 2 * (self.top - self.waste + rows)))
            if self.top + rows > len(self.owner):
                self._resize(max(2 * len(self.owner), self.top + rows))
        first = self.top
        self.top += rows
        return first

    def _resize(self, rows: int) -> None:
        old = {name: getattr(self, name) for name in (*_ROW_ARRAYS, "owner")}
        self._allocate_rows(rows)
        for name, array in old.items():
            getattr(self, name)[: self.top] = array[: self.top]

    def _compact(self, rows: int) -> None:
        """Move every run to the front, block by block, segment by segment, into arrays
        of ``rows`` rows (at least the rooms of all runs)."""
        room = self.room[: self.n_blocks].reshape(-1)
        fill = self.fill[: self.n_blocks].reshape(-1)
        old_start = self.start[: self.n_blocks].reshape(-1)
        new_start = np.cumsum(room) - room
        src = run_rows(old_start, fill)
        dst = run_rows(new_start, fill)
        old = {name: getattr(self, name) for name in (*_ROW_ARRAYS, "owner")}
        self._allocate_rows(max(rows, int(room.sum())))
        for name, array in old.items():
            getattr(self, name)[dst] = array[src]
        blocks = np.repeat(np.arange(self.n_blocks), self.segments)
        self.owner[: int(room.sum())] = np.repeat(blocks, room)
        self.start[: self.n_blocks] = new_start.reshape(self.n_blocks, self.segments)
        self.top = int(room.sum())
        self.waste = 0

    def _place(self, block: int, segment: int, room: int) -> int:
        """Give ``block``'s (empty) ``segment`` a run of ``room`` rows; its start."""
        held = int(self.room[block, segment])
        if held:  # a run the segment had: left behind
            start = int(self.start[block, segment])
            self.owner[start : start + held] = -1
            self.waste += held
        first = self._reserve(room) if room else 0
        self.start[block, segment] = first
        self.room[block, segment] = room
        self.owner[first : first + room] = block
        return first

    def _widen(self, block: int, segment: int, start: int, room: int) -> int:
        """Double a full run's room (``FIRST_ROOM`` for the first, at most
        ``per_segment``), moving it to the end of the arrays unless it is the last run
        already; its new start."""
        wider = min(self.per_segment, max(FIRST_ROOM, 2 * room))
        if room and start + room == self.top and start + wider <= len(self.owner):
            self.top = start + wider  # the last run grows where it is
        else:
            first = self._reserve(wider)
            if room:
                start = int(self.start[block, segment])  # reserving may have compacted
                # the new run lies past every old one: the slices do not overlap
                for array in self._columns:
                    array[first : first + room] = array[start : start + room]
                self.owner[start : start + room] = -1
                self.waste += room
            self.start[block, segment] = start = first
        self.owner[start : start + wider] = block
        self.room[block, segment] = wider
        return start

    def nbytes(self) -> int:
        """Bytes held by the store's arrays."""
        names = (*_ROW_ARRAYS, "owner", "fill", "added", "start", "room")
        return sum(getattr(self, name).nbytes for name in names)

    @property
    def refs(self) -> dict[int, dict[int, int]]:
        """node -> {block: non-terminal samples of the block whose next_leaf is node}.

        After ``load`` it is built from the rows when first read or before the rows
        first change (``refs_from_rows``): a store decoded only to be read (a gathered
        tree that CLASS merges) never pays for it.
        """
        if self._refs is None:
            self._refs = self.refs_from_rows()
        return self._refs

    @refs.setter
    def refs(self, value: dict[int, dict[int, int]]) -> None:
        self._refs = value

    def _settle(self) -> None:
        """Build a deferred ``refs`` from the rows before they change."""
        if self._refs is None:
            self._refs = self.refs_from_rows()

    # ------------------------------------------------------------ blocks

    def allocate(self) -> int:
        """A new, empty block."""
        if self.free:
            block = self.free.pop()
        else:
            if self.n_blocks == len(self.added):
                self._grow_blocks()
            block = self.n_blocks
            self.n_blocks += 1
        self._drop_runs(block)
        self.added[block] = 0
        return block

    def _drop_runs(self, block: int) -> None:
        held = self.room[block]
        if held.any():
            self.waste += int(held.sum())
            for start, room in zip(self.start[block].tolist(), held.tolist(), strict=True):
                self.owner[start : start + room] = -1
        self.fill[block] = 0
        self.room[block] = 0
        self.start[block] = 0

    def release(self, block: int) -> None:
        """Give ``block`` back (its leaf was split)."""
        self._settle()
        self._drop_runs(block)
        self.added[block] = 0
        self.free.append(block)

    def clear(self) -> None:
        """Forget every block (the arrays stay for the next ones)."""
        self.free.clear()
        self.n_blocks = 0
        self.refs = {}
        self.fill[:] = 0
        self.added[:] = 0
        self.start[:] = 0
        self.room[:] = 0
        self.owner[:] = -1
        self.top = 0
        self.waste = 0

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
        if self._refs is None:  # checked here, not in a call: add runs for every sample
            self._settle()
        segment = action if self.unbiased else 0
        n = int(self.fill[block, segment])
        if n < self.per_segment:
            start = int(self.start[block, segment])
            if n == self.room[block, segment]:
                start = self._widen(block, segment, start, n)
            row = start + n
            self.fill[block, segment] = n + 1
        else:
            slot = int(rng.random() * self.per_segment)
            row = int(self.start[block, segment]) + slot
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

    def _fill_segment(
        self, block: int, segment: int, columns: dict[str, NDArray[np.generic]]
    ) -> NDArray[np.int64]:
        """Put ``columns`` (one array per row array, in order) into ``block``'s empty
        ``segment``, a run of exactly their length; their rows."""
        count = len(columns["action"])
        first = self._place(block, segment, count)
        target = np.arange(first, first + count)
        for name in _ROW_ARRAYS:
            getattr(self, name)[target] = columns[name]
        self.fill[block, segment] = count
        return target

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
        self._settle()
        segment = action if self.unbiased else np.zeros(len(action), dtype=np.int64)
        given = {
            "obs": obs,
            "next_obs": next_obs,
            "action": action,
            "reward": reward,
            "done": done,
            "next_leaf": next_leaf,
        }
        for seg in range(self.segments):
            mine = np.flatnonzero(segment == seg)
            if len(mine) > self.per_segment:
                mine = np.sort(rng.choice(mine, size=self.per_segment, replace=False))
            target = self._fill_segment(
                block, seg, {name: np.asarray(v)[mine] for name, v in given.items()}
            )
            if self.track_refs:
                self._ref_rows(target, block)
        self.added[block] = int(self.fill[block].sum())

    def load_blocks(
        self,
        group: NDArray[np.int64],
        n_groups: int,
        obs: NDArray[np.float64],
        next_obs: NDArray[np.float64],
        action: NDArray[np.int64],
        reward: NDArray[np.float64],
        done: NDArray[np.bool_],
        next_leaf: NDArray[np.int64],
        rng: np.random.Generator,
    ) -> NDArray[np.int64]:
        """One new block for each group ``0 .. n_groups - 1``, filled with the samples of
        that group; the blocks.

        What ``allocate`` and ``load_block`` do group by group, at once: the same
        blocks, the same samples in the same order, and a list over capacity keeps
        the same random subset (drawn group by group, segment by segment).
        """
        self._settle()
        blocks = np.array([self.allocate() for _ in range(n_groups)], dtype=np.int64)
        segment = action if self.unbiased else np.zeros(len(action), dtype=np.int64)
        key = np.asarray(group, dtype=np.int64) * self.segments + segment
        # by group and segment, then as given (numpy's stable sort of 16-bit keys is a
        # radix sort, several times faster than on 64-bit ones: the same order)
        small = n_groups * self.segments <= 1 << 16
        order = np.argsort(key.astype(np.uint16) if small else key, kind="stable")
        counts = np.bincount(key, minlength=n_groups * self.segments)
        ends = np.cumsum(counts)
        keep = np.ones(len(key), dtype=bool)
        for pair in np.flatnonzero(counts > self.per_segment).tolist():
            mine = order[ends[pair] - counts[pair] : ends[pair]]
            keep[mine] = False
            keep[rng.choice(mine, size=self.per_segment, replace=False)] = True
        kept = order[keep[order]]
        room = np.minimum(counts, self.per_segment)
        first = self._reserve(int(room.sum()))
        starts = first + np.cumsum(room) - room
        self.start[blocks] = starts.reshape(n_groups, self.segments)
        self.room[blocks] = self.fill[blocks] = room.reshape(n_groups, self.segments)
        self.added[blocks] = self.fill[blocks].sum(axis=1)
        last = first + len(kept)
        self.owner[first:last] = np.repeat(np.repeat(blocks, self.segments), room)
        for name, values in (
            ("obs", obs),
            ("next_obs", next_obs),
            ("action", action),
            ("reward", reward),
            ("done", done),
            ("next_leaf", next_leaf),
        ):
            getattr(self, name)[first:last] = np.take(values, kept, axis=0)
        rows = np.arange(first, last)
        if self.track_refs:
            live = rows[~self.done[rows]]
            fresh = reverse_index(self.next_leaf[live], self.owner[live])
            for node, entry in fresh.items():  # the blocks are new: no entry holds them
                self.refs.setdefault(node, {}).update(entry)
        return blocks

    def size(self, block: int) -> int:
        """Samples held by ``block``."""
        return int(self.fill[block].sum())

    def rows(self, block: int) -> NDArray[np.int64]:
        """Row indices of the samples in ``block``, segment by segment."""
        if self.segments == 1:
            start = int(self.start[block, 0])
            return np.arange(start, start + int(self.fill[block, 0]))
        return run_rows(self.start[block], self.fill[block])

    def rows_of(self, blocks: NDArray[np.int64]) -> NDArray[np.int64]:
        """Row indices of the samples of ``blocks``, block by block (``rows`` of each, joined)."""
        blocks = np.asarray(blocks, dtype=np.int64)
        return run_rows(self.start[blocks], self.fill[blocks])

    def split(self, block: int, go_left: NDArray[np.bool_]) -> tuple[int, int]:
        """Move ``block``'s samples into two new blocks by ``go_left`` (over ``rows``).

        Relative order within each segment is kept.  The old block is released.
        """
        self._settle()
        rows = self.rows(block)
        # Copied out first: placing the children may move every run.
        held = {name: getattr(self, name)[rows] for name in _ROW_ARRAYS}
        segment = np.repeat(np.arange(self.segments), self.fill[block])
        children = []
        for mask in (go_left, ~go_left):
            child = self.allocate()
            for seg in range(self.segments):
                mine = mask & (segment == seg)
                target = self._fill_segment(
                    child, seg, {name: column[mine] for name, column in held.items()}
                )
                if self.track_refs:
                    self._ref_rows(target, child)
            children.append(child)
        if self.track_refs:
            self._unref_counts(held["done"], held["next_leaf"], block)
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
        self._unref_counts(self.done[rows], self.next_leaf[rows], block)

    def _unref_counts(
        self, done: NDArray[np.bool_], next_leaf: NDArray[np.int64], block: int
    ) -> None:
        nodes, counts = np.unique(next_leaf[~done], return_counts=True)
        for node, count in zip(nodes.tolist(), counts.tolist(), strict=True):
            self._unref(node, block, count)

    def retarget(self, rows: NDArray[np.int64], next_leaf: NDArray[np.int64]) -> None:
        """Set the cached ``next_leaf`` of ``rows`` (keeping ``refs`` in step)."""
        self._settle()
        if self.track_refs:
            blocks = self.owner[rows]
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
        return reverse_index(self.next_leaf[live], self.owner[live])

    # ------------------------------------------------------------ arrays

    def arrays(self, samples: bool = True) -> dict[str, NDArray[np.generic]]:
        """The store as arrays: per-block fill and counters, and the held rows.

        ``samples=False``: the same blocks holding no sample (no row copied), what a
        tree shown or sent without its samples needs.  The arrays do not depend on
        where the rows lie (the same samples give the same arrays).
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
        (``check_arrays``).  Each segment gets a run of exactly its samples."""
        fill = check_arrays(
            arrays, self.n_features, self.n_actions, self.unbiased, self.per_segment
        )
        blocks = len(fill)
        total = int(fill.sum())
        self._allocate_blocks(max(4, blocks))
        self._allocate_rows(max(MIN_ROWS, total))
        self.n_blocks = blocks
        self.free = np.asarray(arrays["free"], dtype=np.int64).tolist()
        self.fill[:blocks] = fill
        self.room[:blocks] = fill
        runs = fill.reshape(-1)
        self.start[:blocks] = (np.cumsum(runs) - runs).reshape(fill.shape)
        self.added[:blocks] = np.asarray(arrays["added"], dtype=np.int64)
        self.owner[:total] = np.repeat(np.arange(blocks), fill.sum(axis=1))
        self.top = total
        self.waste = 0
        for name in _ROW_ARRAYS:
            getattr(self, name)[:total] = arrays[name]
        self._refs = None if self.track_refs else {}
