"""Collective-choice statistics of simulated cockroach-InsBot societies (thesis sec. 2.5.2).

Pure functions over the runner's count tables: ``cockroaches`` and ``robots`` are
integer arrays ``(B, S, P)`` holding, per trial ``b``, snapshot ``s`` and shelter
``p``, how many individuals have their centre under the shelter.  A *rule* turns a
``(B, P)`` table of whole-group counts into one winner shelter per trial (``-1``:
no choice).  The thesis never says when a group "chose" a shelter, so two rules are
kept side by side (`RULES`); `get_rule` binds one to a group size.

References
----------
Thesis sec. 2.5.2, Table 2.1 and Figs 2.14-2.16 (text lines 685-753).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from swarmtree.errors import SwarmtreeError

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
Rule = Callable[[ArrayLike], IntArray]

#: Snapshots averaged by `final_counts`: the last 30 minutes at one snapshot a minute.
DEFAULT_WINDOW = 30
#: Fig. 2.14's bins of the share of the group under the winner shelter, in percent.
SHARE_BINS = ("0-19", "20-39", "40-59", "60-79", "80-100")


class SocietyDataError(SwarmtreeError):
    """Count tables of the wrong shape or with impossible values."""


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float, float]:
    """Proportion ``k / n`` with its Wilson score interval ``(p, lo, hi)``.

    ``n = 0`` gives NaNs.

    Examples
    --------
    >>> [round(v, 4) for v in wilson(5, 10)]
    [0.5, 0.2366, 0.7634]
    >>> wilson(0, 0)
    (nan, nan, nan)
    """
    if n <= 0:
        return math.nan, math.nan, math.nan
    if not 0 <= k <= n:
        raise SocietyDataError(f"wilson needs 0 <= k <= n, got k={k}, n={n}")
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return p, max(0.0, centre - half), min(1.0, centre + half)


def _counts2d(counts: ArrayLike) -> IntArray:
    table = np.asarray(counts)
    if table.ndim != 2:
        raise SocietyDataError(f"counts must be (trials, shelters), got shape {table.shape}")
    if np.any(table < 0):
        raise SocietyDataError("counts must be non-negative")
    return table.astype(np.int64)


def rule_half(counts: ArrayLike, group_size: int) -> IntArray:
    """Winner shelter per trial: the one holding more than half of the whole group.

    ``group_size`` counts cockroaches and robots; at most one shelter can hold a
    strict majority, so the winner is unique.  ``-1`` when no shelter does.

    Examples
    --------
    >>> rule_half([[9, 0], [8, 8], [0, 0], [3, 13]], 16).tolist()
    [0, -1, -1, 1]
    """
    table = _counts2d(counts)
    wins = 2 * table > group_size  # integers: exactly half is not a majority
    return np.where(wins.any(axis=1), wins.argmax(axis=1), -1).astype(np.int64)


def rule_75(counts: ArrayLike, group_size: int, min_sheltered: float = 0.25) -> IntArray:
    """Winner shelter per trial: the one holding at least 75% of the sheltered individuals.

    A trial with fewer than ``max(1, ceil(min_sheltered * group_size))`` individuals
    sheltered in all made no choice: with 16 individuals the default asks for at
    least 4 sheltered, so one lone resident is not a collective choice.
    At least 75% of the sheltered can sit under one shelter only, so the winner is
    unique.  ``-1`` for no choice.

    Examples
    --------
    >>> rule_75([[3, 1], [2, 1], [6, 2], [5, 5], [0, 0], [0, 4]], 16).tolist()
    [0, -1, 0, -1, -1, 1]
    """
    table = _counts2d(counts)
    sheltered = table.sum(axis=1)
    needed = max(1, math.ceil(min_sheltered * group_size - 1e-9))
    wins = (4 * table >= 3 * sheltered[:, None]) & (sheltered >= needed)[:, None]
    return np.where(wins.any(axis=1), wins.argmax(axis=1), -1).astype(np.int64)


RULES: dict[str, Callable[..., IntArray]] = {"half": rule_half, "75": rule_75}


def get_rule(name: str, group_size: int) -> Rule:
    """The rule registered as ``name``, bound to ``group_size``.

    Examples
    --------
    >>> get_rule("half", 4)([[3, 0]]).tolist()
    [0]
    """
    if name not in RULES:
        raise ValueError(f"unknown choice rule {name!r}; valid: {', '.join(RULES)}")
    if group_size < 1:
        raise SocietyDataError(f"group_size must be >= 1, got {group_size}")
    return partial(RULES[name], group_size=group_size)


def _stack(cockroaches: ArrayLike, robots: ArrayLike | None) -> IntArray:
    roaches = np.asarray(cockroaches)
    if roaches.ndim != 3:
        raise SocietyDataError(
            f"counts must be (trials, snapshots, shelters), got shape {roaches.shape}"
        )
    total = roaches.astype(np.int64)
    if robots is not None:
        bots = np.asarray(robots)
        if bots.shape != roaches.shape:
            raise SocietyDataError(
                f"robots {bots.shape} and cockroaches {roaches.shape} differ in shape"
            )
        total = total + bots.astype(np.int64)
    if np.any(total < 0):
        raise SocietyDataError("counts must be non-negative")
    return total


def final_counts(
    cockroaches: ArrayLike, robots: ArrayLike | None = None, window: int = DEFAULT_WINDOW
) -> IntArray:
    """Whole-group counts per shelter at the end of each trial, ``(B, P)``.

    The mean over the last ``window`` snapshots (all of them if fewer) of cockroaches
    plus robots, rounded half up.  Averaging the last 30 minutes (the default, at one
    snapshot a minute) keeps one individual stepping out at the last snapshot from
    turning a choice into none; the thesis's experiments end after 3 hours in the
    calm phase (thesis sec. 2.5.2, footnote 4), when the groups move little.

    Examples
    --------
    >>> c = np.array([[[4, 0], [5, 0], [6, 1]]])
    >>> final_counts(c, window=2).tolist()
    [[6, 1]]
    """
    total = _stack(cockroaches, robots)
    if window < 1:
        raise SocietyDataError(f"window must be >= 1 snapshot, got {window}")
    mean = total[:, -window:, :].mean(axis=1)
    rounded: IntArray = np.floor(mean + 0.5).astype(np.int64)
    return rounded


def outcomes(winners: ArrayLike, kinds: Sequence[str]) -> dict[str, Any]:
    """Counts and Wilson intervals of each collective outcome over trials.

    Keys ``"one"`` (some shelter chosen) and ``"none"``; when the shelters are of
    different kinds (``["dark", "bright"]``) also one key per kind.  Each value is
    ``{"k", "n", "p", "lo", "hi"}``.

    Examples
    --------
    >>> out = outcomes([0, 0, 1, -1], ["dark", "bright"])
    >>> out["dark"]["k"], out["bright"]["k"], out["none"]["k"], out["one"]["k"]
    (2, 1, 1, 3)
    >>> sorted(outcomes([0, 1], ["identical", "identical"]))
    ['n', 'none', 'one']
    """
    won = np.asarray(winners, dtype=np.int64)
    n = int(won.size)

    def entry(k: int) -> dict[str, Any]:
        p, lo, hi = wilson(k, n)
        return {"k": k, "n": n, "p": p, "lo": lo, "hi": hi}

    result: dict[str, Any] = {"n": n, "one": entry(int(np.sum(won >= 0)))}
    result["none"] = entry(int(np.sum(won < 0)))
    if len(set(kinds)) > 1:
        for kind in dict.fromkeys(kinds):
            ids = [i for i, k in enumerate(kinds) if k == kind]
            result[kind] = entry(int(np.isin(won, ids).sum()))
    return result


def winner_share_histogram(total_counts: ArrayLike, group_size: int) -> FloatArray:
    """Fractions of trials by the share of the group under the fullest shelter (Fig. 2.14).

    Bins `SHARE_BINS` are ``[0, 20)``, ``[20, 40)``, ``[40, 60)``, ``[60, 80)`` and
    ``[80, 100]`` percent: exactly 20% falls in "20-39", exactly 80% in "80-100".
    No trials gives NaNs.

    Examples
    --------
    >>> winner_share_histogram([[4, 0], [16, 0], [3, 12], [1, 2]], 20).tolist()
    [0.25, 0.25, 0.0, 0.25, 0.25]
    """
    table = _counts2d(total_counts)
    if table.shape[0] == 0:
        return np.full(len(SHARE_BINS), np.nan)
    # counts averaged over snapshots and rounded per shelter can exceed the group by
    # less than one per shelter (8.5 + 7.5 -> 9 + 8): allow that rounding, no more
    if np.any(table.sum(axis=1) > group_size + table.shape[1] - 1):
        raise SocietyDataError(f"more individuals sheltered than the group of {group_size}")
    top = np.minimum(table.max(axis=1), group_size)
    bins = np.minimum(5 * top // group_size, len(SHARE_BINS) - 1)
    counts = np.bincount(bins, minlength=len(SHARE_BINS))
    fractions: FloatArray = counts / table.shape[0]
    return fractions


def time_to_decision(
    cockroaches: ArrayLike, robots: ArrayLike | None, t_s: ArrayLike, rule: Rule
) -> FloatArray:
    """Per trial, the first snapshot time from which the rule's winner never changes.

    The rule is applied to every snapshot's whole-group counts; the decision time is
    the first snapshot of the final run of one winner (not ``-1``) lasting to the
    end.  NaN for a trial whose last snapshot shows no choice.

    Examples
    --------
    >>> c = np.array([[[9, 0], [0, 9], [9, 0], [9, 0]], [[9, 0], [9, 0], [9, 0], [0, 0]]])
    >>> time_to_decision(c, None, [0, 60, 120, 180], get_rule("half", 16)).tolist()
    [120.0, nan]
    """
    total = _stack(cockroaches, robots)
    times = np.asarray(t_s, dtype=float)
    trials, snapshots, shelters = total.shape
    if times.shape != (snapshots,):
        raise SocietyDataError(f"t_s has shape {times.shape}, expected ({snapshots},)")
    if snapshots == 0:
        return np.full(trials, np.nan)
    winners = rule(total.reshape(-1, shelters)).reshape(trials, snapshots)
    final = winners[:, -1]
    other = winners != final[:, None]
    changed = other.any(axis=1)
    last_other = snapshots - 1 - np.argmax(other[:, ::-1], axis=1)
    start = np.where(changed, last_other + 1, 0)
    result: FloatArray = np.where(final >= 0, times[start], np.nan)
    return result


def _follow_fractions(roaches: IntArray, bots: IntArray) -> tuple[float, float, float]:
    """(snapshot agreement, robots under the cockroach-majority shelter, and reverse)."""

    def unique_max(counts: IntArray) -> tuple[IntArray, NDArray[np.bool_]]:
        top = counts.max(axis=-1)
        ok = (top > 0) & ((counts == top[..., None]).sum(axis=-1) == 1)
        return counts.argmax(axis=-1), ok

    c_top, c_ok = unique_max(roaches)
    r_top, r_ok = unique_max(bots)
    both = c_ok & r_ok
    agree = float(np.mean(c_top[both] == r_top[both])) if both.any() else math.nan
    bots_there = np.take_along_axis(bots, c_top[..., None], axis=-1)[..., 0]
    bots_in = bots.sum(axis=-1)
    denom = bots_in[c_ok].sum()
    robots_follow = float(bots_there[c_ok].sum() / denom) if denom else math.nan
    roaches_there = np.take_along_axis(roaches, r_top[..., None], axis=-1)[..., 0]
    roaches_in = roaches.sum(axis=-1)
    denom = roaches_in[r_ok].sum()
    roaches_follow = float(roaches_there[r_ok].sum() / denom) if denom else math.nan
    return agree, robots_follow, roaches_follow


def who_follows_whom(
    cockroaches: ArrayLike,
    robots: ArrayLike,
    permutations: int = 200,
    rng: np.random.Generator | None = None,
) -> dict[str, Any]:
    """Do robots sit with the cockroach majority, and cockroaches with the robot majority?

    Over all snapshots of all trials of a mixed group, three measures (thesis sec.
    2.5.2: "InsBots are found more often under the shelter that contains most of the
    cockroaches. Cockroaches are found more often under the shelter that contains
    most of the InsBots."):

    - ``"agree"``: the fraction of snapshots where the shelter holding most robots is
      the shelter holding most cockroaches (snapshots with a tie for either maximum,
      or with no robot or no cockroach sheltered, left out);
    - ``"robots_follow"``: of the sheltered robots at snapshots with a unique
      cockroach-majority shelter, the fraction under that shelter;
    - ``"cockroaches_follow"``: of the sheltered cockroaches at snapshots with a
      unique robot-majority shelter, the fraction under that shelter.

    Each comes with its chance level: the same measure with the robots' trials
    paired at random with other trials' cockroaches (``permutations`` random
    permutations of the trials, snapshot times kept), which keeps both marginals
    over time (including a shared preference for the dark shelter) and breaks only
    the interaction within a trial.  Reported: the mean over permutations, its 2.5
    and 97.5 percentiles, and the one-sided p-value ``(1 + #{chance >= observed}) /
    (1 + permutations)``.  ``rng`` defaults to ``default_rng(0)`` so the result is
    reproducible.
    """
    roaches = _stack(cockroaches, None)
    bots = _stack(robots, None)
    if bots.shape != roaches.shape:
        raise SocietyDataError(f"robots {bots.shape} and cockroaches {roaches.shape} differ")
    gen = rng if rng is not None else np.random.default_rng(0)
    observed = _follow_fractions(roaches, bots)
    trials = roaches.shape[0]
    chance = np.full((permutations if trials > 1 else 0, 3), np.nan)
    for i in range(chance.shape[0]):
        chance[i] = _follow_fractions(roaches, bots[gen.permutation(trials)])
    result: dict[str, Any] = {"trials": trials, "permutations": int(chance.shape[0])}
    for j, key in enumerate(("agree", "robots_follow", "cockroaches_follow")):
        column = chance[:, j][np.isfinite(chance[:, j])]
        if column.size and math.isfinite(observed[j]):
            lo, hi = np.percentile(column, [2.5, 97.5])
            p_value = (1 + int(np.sum(column >= observed[j]))) / (1 + column.size)
            mean = float(column.mean())
        else:
            lo = hi = mean = p_value = math.nan
        result[key] = {
            "observed": observed[j],
            "chance": mean,
            "chance_lo": float(lo),
            "chance_hi": float(hi),
            "p_value": float(p_value),
        }
    return result


def residence_fit(
    durations: ArrayLike, censored: ArrayLike, confidence: float = 0.95
) -> dict[str, float]:
    """Leaving rate of an exponential residence time, right censoring allowed (Table 2.1).

    The maximum-likelihood rate is events over total exposure, ``d / T`` (a censored
    bout adds its time, not an event).  The interval is the exact Poisson
    (Garwood) chi-square interval for ``d`` events in exposure ``T``:
    ``chi2.ppf(a/2, 2d) / 2T`` to ``chi2.ppf(1 - a/2, 2d + 2) / 2T``, which stays valid
    with censoring and with no event (``lo = 0``).  ``ks_p`` is the Kolmogorov-Smirnov
    p-value of the uncensored bouts against the fitted exponential: indicative only,
    since the rate is fitted on the same data and censoring shortens the uncensored
    bouts.

    Returns ``rate`` (per second), ``lo``, ``hi``, ``mean_s`` (1 / rate), ``n`` (bouts),
    ``n_censored``, ``events``, ``exposure_s`` and ``ks_p``.

    Examples
    --------
    >>> fit = residence_fit([10.0, 20.0, 30.0, 40.0], [False, False, False, True])
    >>> fit["rate"], fit["mean_s"], fit["n_censored"]
    (0.03, 33.33..., 1)
    """
    times = np.asarray(durations, dtype=float).ravel()
    cut = np.asarray(censored, dtype=bool).ravel()
    if times.shape != cut.shape:
        raise SocietyDataError(f"{times.size} durations but {cut.size} censoring flags")
    if np.any(times < 0) or not np.all(np.isfinite(times)):
        raise SocietyDataError("durations must be finite and non-negative")
    events = int(np.sum(~cut))
    exposure = float(times.sum())
    alpha = 1 - confidence
    if exposure <= 0:
        rate = lo = hi = mean_s = math.nan
    else:
        rate = events / exposure
        lo = float(stats.chi2.ppf(alpha / 2, 2 * events)) / (2 * exposure) if events else 0.0
        hi = float(stats.chi2.ppf(1 - alpha / 2, 2 * events + 2)) / (2 * exposure)
        mean_s = 1 / rate if rate > 0 else math.inf
    ks_p = math.nan
    if events >= 2 and rate > 0:
        ks_p = float(stats.kstest(times[~cut], "expon", args=(0, 1 / rate)).pvalue)
    return {
        "rate": rate,
        "lo": lo,
        "hi": hi,
        "mean_s": mean_s,
        "n": int(times.size),
        "n_censored": int(cut.sum()),
        "events": events,
        "exposure_s": exposure,
        "ks_p": ks_p,
    }


def residence_table(bouts: Mapping[str, Sequence[Any]]) -> dict[tuple[str, str], dict[str, float]]:
    """`residence_fit` per ``(kind, shelter)`` of a table of residence bouts (O1).

    ``bouts`` maps the column names ``kind``, ``shelter``, ``duration_s`` and
    ``censored`` to equal-length sequences (a ``trial`` column may be present).

    Examples
    --------
    >>> table = {"kind": ["insbot"] * 2, "shelter": ["dark"] * 2,
    ...          "duration_s": [100.0, 50.0], "censored": [False, True]}
    >>> residence_table(table)[("insbot", "dark")]["events"]
    1
    """
    missing = {"kind", "shelter", "duration_s", "censored"} - set(bouts)
    if missing:
        raise SocietyDataError(f"residence bouts lack columns {sorted(missing)}")
    kind = np.asarray(bouts["kind"]).astype(str)
    shelter = np.asarray(bouts["shelter"]).astype(str)
    durations = np.asarray(bouts["duration_s"], dtype=float)
    cut = np.asarray(bouts["censored"], dtype=bool)
    result = {}
    for key in sorted(set(zip(kind.tolist(), shelter.tolist(), strict=True))):
        rows = (kind == key[0]) & (shelter == key[1])
        result[key] = residence_fit(durations[rows], cut[rows])
    return result


def _quartiles(values: FloatArray) -> dict[str, float]:
    finite = values[np.isfinite(values)]
    n = int(values.size)
    if finite.size == 0:
        q25 = median = q75 = math.nan
    else:
        q25, median, q75 = (float(v) for v in np.percentile(finite, [25, 50, 75]))
    return {
        "median_s": median,
        "q25_s": q25,
        "q75_s": q75,
        "decided": int(finite.size),
        "n": n,
        "fraction_decided": finite.size / n if n else math.nan,
    }


def summarise_condition(
    meta: Mapping[str, Any],
    t_s: ArrayLike,
    cockroaches: ArrayLike,
    robots: ArrayLike | None,
    window: int = DEFAULT_WINDOW,
    rng: np.random.Generator | None = None,
) -> dict[str, Any]:
    """Every statistic of one condition, as a JSON-serialisable dict.

    Keys: ``meta`` (copied), ``group_size``, ``window``, ``rules`` (per rule name:
    ``outcomes`` and ``time_to_decision`` quartiles), ``histogram`` (Fig. 2.14
    fractions with ``labels``), ``who_follows_whom`` (mixed groups only, else
    ``None``) and ``occupancy`` (``t_s`` and, per shelter, the mean over trials of the
    fraction of the group, of the cockroaches and of the robots under it).  Floats
    may be NaN.  ``rng`` defaults to ``default_rng(meta["seed"])`` (for the
    permutations of `who_follows_whom`).
    """
    roaches = _stack(cockroaches, None)
    bots = np.zeros_like(roaches) if robots is None else _stack(robots, None)
    if bots.shape != roaches.shape:
        raise SocietyDataError(f"robots {bots.shape} and cockroaches {roaches.shape} differ")
    n_roaches, n_robots = int(meta["n_cockroaches"]), int(meta["n_robots"])
    group = n_roaches + n_robots
    kinds = list(meta["shelters"])
    if roaches.shape[2] != len(kinds):
        raise SocietyDataError(f"{roaches.shape[2]} shelters in the counts, {len(kinds)} in meta")
    if np.any(roaches.sum(axis=2) > n_roaches) or np.any(bots.sum(axis=2) > n_robots):
        raise SocietyDataError("more individuals sheltered than are in the group")
    times = np.asarray(t_s, dtype=float)
    final = final_counts(roaches, bots, window)
    rules = {}
    for name in RULES:
        rule = get_rule(name, group)
        rules[name] = {
            "outcomes": outcomes(rule(final), kinds),
            "time_to_decision": _quartiles(time_to_decision(roaches, bots, times, rule)),
        }
    follow = None
    if n_robots > 0:
        gen = rng if rng is not None else np.random.default_rng(int(meta.get("seed", 0)))
        follow = who_follows_whom(roaches, bots, rng=gen)

    def mean_share(counts: IntArray, size: int) -> list[list[float]]:
        if size == 0 or counts.shape[0] == 0:
            return [[math.nan] * counts.shape[1] for _ in range(counts.shape[2])]
        return (counts.mean(axis=0) / size).T.tolist()  # type: ignore[no-any-return]

    return {
        "meta": dict(meta),
        "group_size": group,
        "window": int(min(window, roaches.shape[1])),
        "rules": rules,
        "histogram": {
            "labels": list(SHARE_BINS),
            "fractions": winner_share_histogram(final, group).tolist(),
            "n": int(final.shape[0]),
        },
        "who_follows_whom": follow,
        "occupancy": {
            "t_s": times.tolist(),
            "group": mean_share(roaches + bots, group),
            "cockroaches": mean_share(roaches, n_roaches),
            "robots": mean_share(bots, n_robots),
        },
    }
