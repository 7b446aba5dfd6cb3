"""Compiled loops of CLASS (numba): balance's search, tree rebuilding, prune, overlay, descent.

One CLASS round over four robots of about 2,000 leaves spent 31 of its 38 s in
balance's memoised search, nearly all of it numpy's per-call overhead on boxes
of a dozen leaves (issue 25).  These kernels compute exactly what the
pre-issue-25 pipeline (``agents.classtree.reference_pipeline``) computes: the
same boxes, the same cuts in the same order, the same tie-breaks, and the same
floating-point operations in the same order wherever a float is kept or
compared, so the result trees agree to the last bit (tested in
``tests/agents/classtree/test_class_speed_equal.py``).  The modules around them
(``balance``, ``merge``, ``prune``) own the documentation and the checks.

Coordinates reach the search as integer ranks (``coordinate_ranks``): the
search only compares coordinates, and ranks compare as the floats do.

numba compiles each kernel on its first call (about half a minute for all of
them on a busy 2-core machine; cached on disk after that, and loaded in about a
second), so the modules that call these import this one on first use.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

# ------------------------------------------------------------ growable arrays


@njit(cache=True)
def _longer(a: Any, size: int) -> Any:
    out = np.empty(size, a.dtype)
    out[: len(a)] = a
    return out


@njit(cache=True)
def _taller(a: Any, rows: int) -> Any:
    out = np.empty((rows, a.shape[1]), a.dtype)
    out[: a.shape[0]] = a
    return out


# ------------------------------------------------------------ boxes and descent


@njit(cache=True)
def node_boxes(feature: Any, threshold: Any, left: Any, right: Any, d: int) -> Any:
    """``(lo, hi)`` of every node (``agents.classtree.boxes.node_boxes``)."""
    n = len(feature)
    lo = np.full((n, d), -np.inf)
    hi = np.full((n, d), np.inf)
    for node in range(n):
        f = feature[node]
        if f < 0:
            continue
        a = threshold[node]
        lc, rc = left[node], right[node]
        lo[lc] = lo[node]
        hi[lc] = hi[node]
        lo[rc] = lo[node]
        hi[rc] = hi[node]
        hi[lc, f] = min(hi[node, f], a)
        lo[rc, f] = max(lo[node, f], a)
    return lo, hi


@njit(cache=True)
def leaves_of(feature: Any, threshold: Any, left: Any, right: Any, obs: Any) -> Any:
    """The leaf of each observation, from the root (``Tree.leaves_of``).

    Four observations descend side by side: their walks are independent, so the
    processor overlaps their memory reads (a third faster than one at a time).
    """
    m = obs.shape[0]
    out = np.empty(m, np.int64)
    i = 0
    while i + 4 <= m:
        a = b = c = e = 0
        fa = fb = fc = fe = feature[0]
        while fa >= 0 or fb >= 0 or fc >= 0 or fe >= 0:
            if fa >= 0:
                a = left[a] if obs[i, fa] <= threshold[a] else right[a]
                fa = feature[a]
            if fb >= 0:
                b = left[b] if obs[i + 1, fb] <= threshold[b] else right[b]
                fb = feature[b]
            if fc >= 0:
                c = left[c] if obs[i + 2, fc] <= threshold[c] else right[c]
                fc = feature[c]
            if fe >= 0:
                e = left[e] if obs[i + 3, fe] <= threshold[e] else right[e]
                fe = feature[e]
        out[i], out[i + 1], out[i + 2], out[i + 3] = a, b, c, e
        i += 4
    for j in range(i, m):
        node = 0
        f = feature[node]
        while f >= 0:
            node = left[node] if obs[j, f] <= threshold[node] else right[node]
            f = feature[node]
        out[j] = node
    return out


# ------------------------------------------------------------ balance: the search


@njit(cache=True, inline="always")
def _edge(f: int, side: int, rank: int) -> Any:
    """A well-mixed 64-bit code of one box edge (splitmix64's finaliser); a box's hash
    is the wrapping sum of its edges' codes, so a cut's sides are hashed in O(1)."""
    x = np.uint64(rank) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(2 * f + side + 1) * np.uint64(
        0xBF58476D1CE4E5B9
    )
    x ^= x >> np.uint64(31)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(29)
    return x


SMALL = 32
"""Boxes of at most this many leaves sort by insertion: numba's ``argsort`` costs about
1.7 us a call on a dozen values."""


@njit(cache=True)
def _sort_pairs(keys: Any, values: Any, m: int, sorted_keys: Any, sorted_values: Any) -> None:
    """The first ``m`` (key, value) pairs ordered by key into the two outputs."""
    if m > SMALL:
        order = np.argsort(keys[:m])
        for j in range(m):
            sorted_keys[j] = keys[order[j]]
            sorted_values[j] = values[order[j]]
        return
    for j in range(m):
        k, v = keys[j], values[j]
        i = j
        while i > 0 and sorted_keys[i - 1] > k:
            sorted_keys[i] = sorted_keys[i - 1]
            sorted_values[i] = sorted_values[i - 1]
            i -= 1
        sorted_keys[i] = k
        sorted_values[i] = v


@njit(cache=True)
def _sort_small(a: Any, m: int) -> None:
    """The first ``m`` values of ``a`` sorted in place."""
    if m > SMALL:
        a[:m] = np.sort(a[:m])
        return
    for j in range(1, m):
        v = a[j]
        i = j
        while i > 0 and a[i - 1] > v:
            a[i] = a[i - 1]
            i -= 1
        a[i] = v


@njit(cache=True, inline="always")
def _cuts_on(
    lo: Any,
    hi: Any,
    pool: Any,
    s: int,
    m: int,
    f: int,
    low: int,
    high: int,
    scratch: Any,
    flags: Any,
    found: Any,
) -> int:
    """The clean cuts of one box on feature ``f`` into ``found`` (ascending, distinct);
    their number.

    A leaf's upper edge c cuts the box cleanly when it lies strictly inside the box,
    some leaves start below it and some do not, and none of those below reaches past
    it (the reference's condition, leaf by leaf).
    """
    n_found = 0
    span = high - low + 1
    if span < 3:  # no edge strictly inside the box
        return 0
    if span <= 4 * m + 16:
        # Few distinct edges in the box (always, on integer features): count per
        # edge instead of sorting; the cuts come out ascending and distinct.
        starts, reach = scratch[0], scratch[1]
        for r in range(span):
            starts[r] = 0
            reach[r] = -1
            flags[r] = False
        for j in range(m):
            i = pool[s + j]
            r = lo[i, f] - low
            h = hi[i, f]
            starts[r] += 1
            if h > reach[r]:
                reach[r] = h
            flags[h - low] = True
        below = 0
        furthest = -1
        for r in range(span):
            c = low + r  # below, furthest: the leaves starting below c
            if flags[r] and low < c < high and 0 < below < m and furthest <= c:
                found[n_found] = c
                n_found += 1
            below += starts[r]
            if reach[r] > furthest:
                furthest = reach[r]
        return n_found
    member_lo, member_hi, sorted_lo, running = scratch[2], scratch[3], scratch[4], scratch[5]
    for j in range(m):
        i = pool[s + j]
        member_lo[j] = lo[i, f]
        member_hi[j] = hi[i, f]
    _sort_pairs(member_lo, member_hi, m, sorted_lo, running)
    best = -1
    for j in range(m):
        if running[j] > best:
            best = running[j]
        running[j] = best
    for j in range(m):
        c = member_hi[j]
        if low < c < high:
            k = np.searchsorted(sorted_lo[:m], c)
            if 0 < k < m and running[k - 1] <= c:
                found[n_found] = c
                n_found += 1
    _sort_small(found, n_found)
    distinct = 0
    for j in range(n_found):
        if j == 0 or found[j] != found[distinct - 1]:
            found[distinct] = found[j]
            distinct += 1
    return distinct


FULL_BOXES, FULL_POOL, FULL_CUTS, NOT_TILED = 1, 2, 3, 4
"""Why ``_explore`` stopped early: an array it was given is full, or a box of two or
more leaves has no clean cut (the leaves do not tile it)."""


@njit(cache=True)
def _explore(
    lo: Any,
    hi: Any,
    box_lo: Any,
    box_hi: Any,
    codes: Any,
    start: Any,
    count: Any,
    cut_start: Any,
    cut_count: Any,
    stack: Any,
    pool: Any,
    cut_feature: Any,
    cut_rank: Any,
    cut_left: Any,
    cut_right: Any,
    table: Any,
) -> Any:
    """``search`` into arrays of fixed sizes: ``(status, boxes, pool rows, cuts)``,
    status 0 when done.

    No array is replaced inside the loop: numba counts references to an array
    variable that a loop may rebind at every use, which cost a third of the time.
    """
    n, d = lo.shape
    cap, mask = len(count), len(table) - 1
    code = np.uint64(0)
    for f in range(d):
        box_lo[0, f] = lo[:, f].min()
        box_hi[0, f] = hi[:, f].max()
        code += _edge(f, 0, box_lo[0, f]) + _edge(f, 1, box_hi[0, f])
    codes[0] = code
    table[np.int64(code & np.uint64(mask))] = 0
    for i in range(n):
        pool[i] = i
    top = n
    start[0], count[0] = 0, n
    cut_start[0] = cut_count[0] = 0
    n_boxes = 1
    n_cuts = 0
    stack[0] = 0
    sp = 1
    widest = 0
    for f in range(d):
        widest = max(widest, box_hi[0, f] - box_lo[0, f] + 1)
    scratch = np.empty((6, max(n, min(widest, 4 * n + 17))), np.int64)
    flags = np.empty(scratch.shape[1], np.bool_)
    found = np.empty(n, np.int64)
    while sp > 0:
        sp -= 1
        b = stack[sp]
        m = count[b]
        if m == 1:
            continue
        s = start[b]
        cut_start[b] = n_cuts
        for f in range(d):
            n_found = _cuts_on(
                lo, hi, pool, s, m, f, box_lo[b, f], box_hi[b, f], scratch, flags, found
            )
            for j in range(n_found):
                c = found[j]
                if n_cuts == len(cut_feature):
                    return FULL_CUTS, n_boxes, top, n_cuts
                for side in range(2):
                    # the side's box: the parent's with one edge moved to c
                    old = box_hi[b, f] if side == 0 else box_lo[b, f]
                    code = codes[b] - _edge(f, 1 - side, old) + _edge(f, 1 - side, c)
                    slot = np.int64(code & np.uint64(mask))
                    child = -1
                    while table[slot] >= 0:
                        other = table[slot]
                        if codes[other] == code:
                            same = True
                            for g in range(d):
                                want_lo = c if (side == 1 and g == f) else box_lo[b, g]
                                want_hi = c if (side == 0 and g == f) else box_hi[b, g]
                                if box_lo[other, g] != want_lo or box_hi[other, g] != want_hi:
                                    same = False
                                    break
                            if same:
                                child = other
                                break
                        slot = (slot + 1) & mask
                    if child < 0:
                        if n_boxes == cap:
                            return FULL_BOXES, n_boxes, top, n_cuts
                        if top + m > len(pool):
                            return FULL_POOL, n_boxes, top, n_cuts
                        child = n_boxes
                        n_boxes += 1
                        for g in range(d):
                            box_lo[child, g] = box_lo[b, g]
                            box_hi[child, g] = box_hi[b, g]
                        if side == 0:
                            box_hi[child, f] = c
                        else:
                            box_lo[child, f] = c
                        codes[child] = code
                        table[slot] = child
                        start[child] = top
                        for j2 in range(m):
                            i = pool[s + j2]
                            if (hi[i, f] <= c) if side == 0 else (lo[i, f] >= c):
                                pool[top] = i
                                top += 1
                        count[child] = top - start[child]
                        cut_start[child] = 0
                        cut_count[child] = 0
                        stack[sp] = child
                        sp += 1
                    if side == 0:
                        cut_feature[n_cuts] = f
                        cut_rank[n_cuts] = c
                        cut_left[n_cuts] = child
                    else:
                        cut_right[n_cuts] = child
                        n_cuts += 1
        cut_count[b] = n_cuts - cut_start[b]
        if cut_count[b] == 0:
            return NOT_TILED, n_boxes, top, n_cuts
    return 0, n_boxes, top, n_cuts


@njit(cache=True)
def search(lo: Any, hi: Any) -> Any:
    """Every box reachable from the root box by cuts that split no leaf, and its cuts.

    ``lo``, ``hi``: ``(n, d)`` integer ranks of the leaves' boxes.  Box 0 is the
    root.  A box's cuts are listed by feature, then coordinate (ascending), each
    with its left and right boxes; a box's members (leaf indices, ascending) are
    ``pool[start:start + count]``.  ``ok`` is False when some box of two or more
    leaves has no cut (the leaves do not tile it).

    The arrays start at sizes learned trees need (at most about 10 boxes, 180
    member entries and 40 cuts per leaf); when one is too small the search starts again
    with it twice as large.

    Returns ``(n_boxes, count, start, pool, cut_start, cut_count, cut_feature,
    cut_rank, cut_left, cut_right, ok)``.
    """
    n, d = lo.shape
    cap, rows, cuts = 12 * n + 64, 192 * n + 1024, 48 * n + 64
    while True:
        size = 1
        while size < 2 * cap:
            size *= 2
        box_lo = np.empty((cap, d), np.int64)
        box_hi = np.empty((cap, d), np.int64)
        codes = np.empty(cap, np.uint64)
        start = np.empty(cap, np.int64)
        count = np.empty(cap, np.int64)
        cut_start = np.zeros(cap, np.int64)
        cut_count = np.zeros(cap, np.int64)
        stack = np.empty(cap, np.int64)
        pool = np.empty(rows, np.int64)
        cut_feature = np.empty(cuts, np.int64)
        cut_rank = np.empty(cuts, np.int64)
        cut_left = np.empty(cuts, np.int64)
        cut_right = np.empty(cuts, np.int64)
        table = np.full(size, -1, np.int64)
        status, n_boxes, top, n_cuts = _explore(
            lo,
            hi,
            box_lo,
            box_hi,
            codes,
            start,
            count,
            cut_start,
            cut_count,
            stack,
            pool,
            cut_feature,
            cut_rank,
            cut_left,
            cut_right,
            table,
        )
        if status == FULL_BOXES:
            cap *= 2
        elif status == FULL_POOL:
            rows *= 2
        elif status == FULL_CUTS:
            cuts *= 2
        else:
            break
    return (
        n_boxes,
        count[:n_boxes].copy(),
        start[:n_boxes].copy(),
        pool[:top].copy(),
        cut_start[:n_boxes].copy(),
        cut_count[:n_boxes].copy(),
        cut_feature[:n_cuts].copy(),
        cut_rank[:n_cuts].copy(),
        cut_left[:n_cuts].copy(),
        cut_right[:n_cuts].copy(),
        status != NOT_TILED,
    )


@njit(cache=True)
def score(
    count: Any,
    start: Any,
    pool: Any,
    cut_start: Any,
    cut_count: Any,
    cut_left: Any,
    cut_right: Any,
    weight: Any,
    weighted: Any,
    q: Any,
    similarity_first: bool,
) -> Any:
    """The best cut of every box (-1 for a leaf), with its similarity and depth cost.

    Boxes are solved in order of their leaf counts, so a box's sides come before
    it.  A box's greedy action is the argmax of its leaves' mass-weighted value
    sum, or of their plain sum when the box has no mass; both sums run over the
    leaves in ascending order, as numpy sums the rows of ``weighted[members]``.
    The box's mass is the sum of its leaves' weights, exact for integral weights
    (sample counts).  Ties between cuts go to the first, by feature and then
    coordinate; with ``similarity_first`` the larger similarity wins before the
    smaller cost.

    Returns ``(best_cut, similarity, cost, greedy)``, one entry per box.
    """
    n_boxes = len(count)
    n_actions = q.shape[1]
    order = np.argsort(count, kind="mergesort")
    best_cut = np.full(n_boxes, -1, np.int64)
    similarity = np.zeros(n_boxes, np.int64)
    cost = np.zeros(n_boxes)
    greedy = np.zeros(n_boxes, np.int64)
    qsum = np.empty(n_actions)
    for idx in range(n_boxes):
        b = order[idx]
        m = count[b]
        s = start[b]
        if m == 1:
            i = pool[s]
            greedy[b] = np.argmax(weighted[i]) if weight[i] > 0 else np.argmax(q[i])
            continue
        mass = 0.0
        for j in range(m):
            mass += weight[pool[s + j]]
        # Only the sum the greedy action is read from (the other is never used).
        values = weighted if mass > 0 else q
        first = pool[s]
        for a in range(n_actions):
            qsum[a] = values[first, a]
        for j in range(1, m):
            i = pool[s + j]
            for a in range(n_actions):
                qsum[a] += values[i, a]
        greedy[b] = np.argmax(qsum)
        best = -1
        best_similarity = -1
        best_cost = np.inf
        for c in range(cut_start[b], cut_start[b] + cut_count[b]):
            lb, rb = cut_left[c], cut_right[c]
            here = cost[lb] + cost[rb] + mass
            sim = similarity[lb] + similarity[rb] + (1 if greedy[lb] == greedy[rb] else 0)
            if best < 0:
                better = True
            elif similarity_first and sim != best_similarity:
                better = sim > best_similarity
            else:
                better = here < best_cost - 1e-12
            if better:
                best, best_similarity, best_cost = c, sim, here
        best_cut[b] = best
        similarity[b] = best_similarity
        cost[b] = best_cost
    return best_cut, similarity, cost, greedy


@njit(cache=True)
def build(
    best_cut: Any,
    cut_feature: Any,
    cut_value: Any,
    cut_left: Any,
    cut_right: Any,
    start: Any,
    pool: Any,
    n_nodes: int,
) -> Any:
    """The structure of the solved tree, numbered as ``Tree.split`` numbers it when the
    reference builds it (pop a node, give its two children the next ids, go on left
    first); and, for each new node, the leaf index it holds (-1 inside)."""
    feature = np.full(n_nodes, -1, np.int32)
    threshold = np.zeros(n_nodes)
    left = np.full(n_nodes, -1, np.int32)
    right = np.full(n_nodes, -1, np.int32)
    parent = np.full(n_nodes, -1, np.int32)
    holds = np.full(n_nodes, -1, np.int64)
    node_stack = np.empty(n_nodes + 1, np.int64)
    box_stack = np.empty(n_nodes + 1, np.int64)
    node_stack[0], box_stack[0] = 0, 0
    sp = 1
    used = 1
    while sp > 0:
        sp -= 1
        node, b = node_stack[sp], box_stack[sp]
        c = best_cut[b]
        if c < 0:
            holds[node] = pool[start[b]]
            continue
        lc, rc = used, used + 1
        used += 2
        feature[node] = cut_feature[c]
        threshold[node] = cut_value[c]
        left[node], right[node] = lc, rc
        parent[lc] = parent[rc] = node
        node_stack[sp], box_stack[sp] = rc, cut_right[c]
        node_stack[sp + 1], box_stack[sp + 1] = lc, cut_left[c]
        sp += 2
    return feature, threshold, left, right, parent, holds


@njit(cache=True)
def fill(
    feature: Any,
    left: Any,
    right: Any,
    holds: Any,
    leaves: Any,
    q_in: Any,
    visits_in: Any,
    history_in: Any,
    mass: Any,
    q: Any,
    visits: Any,
    history: Any,
    mapping: Any,
) -> None:
    """Values of the rebuilt tree into ``q``, ``visits``, ``history`` and ``mapping``
    (old leaf -> new leaf): leaves keep theirs; an internal node gets eq. 5.1's
    mass-weighted values (plain mean without mass) and the sums of visits and
    history, each from its two children as the reference adds them."""
    n = len(feature)
    n_actions = q.shape[1]
    mass_of = np.zeros(n)
    count_of = np.zeros(n)
    qsum = np.zeros((n, n_actions))
    usum = np.zeros((n, n_actions))
    for node in range(n):
        if feature[node] >= 0:
            continue
        old = leaves[holds[node]]
        q[node] = q_in[old]
        visits[node] = visits_in[old]
        history[node] = history_in[old]
        mapping[old] = node
        mass_of[node] = mass[old]
        count_of[node] = 1.0
        for a in range(n_actions):
            qsum[node, a] = q_in[old, a] * mass[old]
            usum[node, a] = q_in[old, a]
    for node in range(n - 1, -1, -1):  # children have larger ids
        if feature[node] < 0:
            continue
        lc, rc = left[node], right[node]
        mass_of[node] = mass_of[lc] + mass_of[rc]
        count_of[node] = count_of[lc] + count_of[rc]
        for a in range(n_actions):
            qsum[node, a] = qsum[lc, a] + qsum[rc, a]
            usum[node, a] = usum[lc, a] + usum[rc, a]
            if mass_of[node] > 0:
                q[node, a] = qsum[node, a] / mass_of[node]
            else:
                q[node, a] = usum[node, a] / count_of[node]
        for a in range(visits.shape[1]):
            visits[node, a] = visits[lc, a] + visits[rc, a]
        for h in range(history.shape[1]):
            history[node, h] = history[lc, h] + history[rc, h]


# ------------------------------------------------------------ prune


@njit(cache=True)
def fold(feature: Any, left: Any, right: Any, q: Any, visits: Any, history: Any, mass: Any) -> None:
    """Fold sibling leaves that agree, bottom-up, in place (``prune.prune``'s loop)."""
    n = len(feature)
    for node in range(n - 1, -1, -1):
        if feature[node] < 0:
            continue
        lc, rc = left[node], right[node]
        mass[node] = mass[lc] + mass[rc]
        if feature[lc] >= 0 or feature[rc] >= 0 or np.argmax(q[lc]) != np.argmax(q[rc]):
            continue
        total = mass[lc] + mass[rc]
        w1 = 0.5 if total == 0 else mass[lc] / total
        for a in range(q.shape[1]):
            q[node, a] = w1 * q[lc, a] + (1 - w1) * q[rc, a]
        for a in range(visits.shape[1]):
            visits[node, a] = visits[lc, a] + visits[rc, a]
        for h in range(history.shape[1]):
            history[node, h] = history[lc, h] + history[rc, h]
        feature[node] = -1


@njit(cache=True)
def renumber(feature: Any, left: Any, right: Any) -> Any:
    """The nodes reachable under ``feature`` renumbered as ``prune.compact`` numbers them
    (pop a node, give its two children the next ids, go on left first).

    Returns ``(old_of, new_left, new_right, new_parent)`` over the new nodes:
    each one's old node, and the new structure.
    """
    n = len(feature)
    old_of = np.full(n, -1, np.int64)
    new_left = np.full(n, -1, np.int32)
    new_right = np.full(n, -1, np.int32)
    new_parent = np.full(n, -1, np.int32)
    stack_old = np.empty(n + 1, np.int64)
    stack_new = np.empty(n + 1, np.int64)
    stack_old[0], stack_new[0] = 0, 0
    sp = 1
    used = 1
    while sp > 0:
        sp -= 1
        old, new = stack_old[sp], stack_new[sp]
        old_of[new] = old
        if feature[old] < 0:
            continue
        lo, hi = used, used + 1
        used += 2
        new_left[new], new_right[new] = lo, hi
        new_parent[lo] = new_parent[hi] = new
        stack_old[sp], stack_new[sp] = right[old], hi
        stack_old[sp + 1], stack_new[sp + 1] = left[old], lo
        sp += 2
    return old_of[:used], new_left[:used], new_right[:used], new_parent[:used]


@njit(cache=True)
def held_by(parent: Any, old_of: Any) -> Any:
    """For each old node, the new node holding it: its own if kept (``old_of``), else
    its nearest kept ancestor's (parents have smaller ids, so one pass)."""
    n = len(parent)
    out = np.full(n, -1, np.int64)
    for new in range(len(old_of)):
        out[old_of[new]] = new
    for node in range(1, n):
        if out[node] < 0:
            out[node] = out[parent[node]]
    return out


# ------------------------------------------------------------ merge


@njit(cache=True)
def overlay(
    feature1: Any,
    threshold1: Any,
    left1: Any,
    right1: Any,
    lo1: Any,
    hi1: Any,
    feature2: Any,
    threshold2: Any,
    left2: Any,
    right2: Any,
) -> Any:
    """The splits the overlay adds below T1's leaves (``merge.overlay``'s loop).

    For each leaf of T1, ascending, T2 is walked from its root: a split of T2
    that cuts the current box is added (its two new nodes take the next ids),
    left side first; one that does not leads into the side that overlaps.

    Returns ``(n_nodes, split_node, split_feature, split_threshold, source1,
    source2)``: the nodes split, in order (each split's children are
    ``n1 + 2k`` and ``n1 + 2k + 1``), and the source leaves of every node.
    """
    n1 = lo1.shape[0]
    cap = 2 * n1 + 16
    lo = _taller(lo1, cap)
    hi = _taller(hi1, cap)
    source1 = np.empty(cap, np.int64)
    source2 = np.full(cap, -1, np.int64)
    for node in range(n1):
        source1[node] = node
    split_node = np.empty(cap, np.int64)
    split_feature = np.empty(cap, np.int64)
    split_threshold = np.empty(cap)
    n = n1
    n_splits = 0
    stack_node = np.empty(64, np.int64)
    stack_other = np.empty(64, np.int64)
    for leaf in range(n1):
        if feature1[leaf] >= 0:
            continue
        stack_node[0], stack_other[0] = leaf, 0
        sp = 1
        while sp > 0:
            sp -= 1
            node, other = stack_node[sp], stack_other[sp]
            f = feature2[other]
            if f < 0:
                source2[node] = other
                continue
            a = threshold2[other]
            if sp + 2 > len(stack_node):
                stack_node = _longer(stack_node, 2 * len(stack_node))
                stack_other = _longer(stack_other, 2 * len(stack_other))
            if lo[node, f] < a < hi[node, f]:
                if n + 2 > cap:
                    cap *= 2
                    lo = _taller(lo, cap)
                    hi = _taller(hi, cap)
                    source1 = _longer(source1, cap)
                    grown = np.full(cap, -1, np.int64)
                    grown[:n] = source2[:n]
                    source2 = grown
                    split_node = _longer(split_node, cap)
                    split_feature = _longer(split_feature, cap)
                    split_threshold = _longer(split_threshold, cap)
                lc, rc = n, n + 1
                n += 2
                split_node[n_splits] = node
                split_feature[n_splits] = f
                split_threshold[n_splits] = a
                n_splits += 1
                lo[lc] = lo[node]
                hi[lc] = hi[node]
                hi[lc, f] = a
                lo[rc] = lo[node]
                hi[rc] = hi[node]
                lo[rc, f] = a
                source1[lc] = source1[rc] = leaf
                source2[lc] = source2[rc] = -1
                stack_node[sp], stack_other[sp] = rc, right2[other]
                stack_node[sp + 1], stack_other[sp + 1] = lc, left2[other]
                sp += 2
            elif a >= hi[node, f]:
                stack_node[sp], stack_other[sp] = node, left2[other]
                sp += 1
            else:
                stack_node[sp], stack_other[sp] = node, right2[other]
                sp += 1
    for node in range(n1):
        if feature1[node] >= 0:
            source1[node] = -1
    return (
        n,
        split_node[:n_splits],
        split_feature[:n_splits],
        split_threshold[:n_splits],
        source1[:n],
        source2[:n],
    )


@njit(cache=True)
def copy_down(parent: Any, q: Any, first: int) -> None:
    """Nodes from ``first`` on take their parent's values, in id order (what
    ``Tree.split`` does to each new pair)."""
    for node in range(first, len(parent)):
        q[node] = q[parent[node]]
