"""The U-Tree learner on one-step tasks where the answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from agents.loop import run_episode
from agents.utree.criteria import CRITERIA
from agents.utree.learner import UTree, UTreeConfig
from swarmtree.errors import ConfigError


class OneStep:
    """Three features uniform in 1..7; one step per episode; the reward rule is given."""

    feature_names = ("f0", "f1", "f2")
    n_actions = 2

    def __init__(self, reward, seed: int = 0) -> None:
        self.np_random = np.random.default_rng(seed)
        self.reward = reward
        self.obs: tuple[int, ...] = ()

    def reset(self) -> tuple[int, ...]:
        self.obs = tuple(int(v) for v in self.np_random.integers(1, 8, size=3))
        return self.obs

    def step(self, action: int) -> tuple[tuple[int, ...], float, bool, bool, str]:
        return (0, 0, 0), float(self.reward(self.obs, action, self.np_random)), True, False, ""


def best_action_by_f1(obs, action, rng) -> float:
    return 1.0 if action == int(obs[1] > 3) else 0.0


def value_by_f1(obs, action, rng) -> float:
    return 1.0 if obs[1] > 3 else 0.0


def noise(obs, action, rng) -> float:
    return float(rng.random() < 0.5)


# Thresholds between the 99th percentile of each criterion's best score on pure noise
# (0/1 rewards, 360 samples) and its smallest best score on the real structure, measured
# over 200 random leaves: the thresholds of football runs are tuned to football's values.
THRESHOLDS = {
    "ks": 3.0,
    "uks": 3.0,
    "igr": 0.2,
    "uigr": 0.2,
    "sands": 0.12,
    "smgr": 0.33,
    "var": 0.08,
}


def train(criterion: str, reward, episodes: int, seed: int = 0, process_every: int = 100) -> UTree:
    config = UTreeConfig(
        criterion=criterion,
        threshold=THRESHOLDS[criterion],
        process_every=process_every,
        capacity=360,
    )
    learner = UTree(3, 2, config, np.random.default_rng(seed))
    task = OneStep(reward, seed=seed + 1)
    for _ in range(episodes):
        run_episode(learner, task)
    return learner


def split_features(learner: UTree) -> list[int]:
    tree = learner.tree
    return [int(tree.feature[n]) for n in range(tree.n_nodes) if tree.feature[n] >= 0]


@pytest.mark.parametrize(
    ("criterion", "reward"),
    [
        ("sands", best_action_by_f1),
        ("smgr", best_action_by_f1),
        ("var", best_action_by_f1),
        ("var", value_by_f1),
        ("ks", value_by_f1),
        ("uks", value_by_f1),
        ("igr", value_by_f1),
        ("uigr", value_by_f1),
    ],
)
def test_splits_on_the_one_feature_that_decides_the_reward(criterion: str, reward) -> None:
    learner = train(criterion, reward, 1500)
    features = split_features(learner)
    assert features, "no split at all"
    assert set(features) == {1}
    # SMGR divides by the split information, which favours the purer, lopsided
    # x <= 1.5 (see test_criteria); the others find the boundary 3.5 itself.
    assert learner.tree.threshold[0] == (1.5 if criterion == "smgr" else 3.5)


@pytest.mark.parametrize("criterion", list(CRITERIA))
def test_does_not_split_where_no_feature_matters(criterion: str) -> None:
    learner = train(criterion, noise, 600)
    assert learner.size == 1, f"split on noise: features {split_features(learner)}"


def test_the_learned_policy_follows_the_split() -> None:
    learner = train("sands", best_action_by_f1, 3000)
    rng = np.random.default_rng(0)
    for f1 in range(1, 8):
        assert learner.greedy((4, f1, 4), rng) == int(f1 > 3)


def test_same_seed_same_tree() -> None:
    a, b = (train("smgr", best_action_by_f1, 800, seed=5) for _ in range(2))
    for name, array in a.tree.arrays().items():
        np.testing.assert_array_equal(b.tree.arrays()[name], array)
    for name, array in a.store.arrays().items():
        np.testing.assert_array_equal(b.store.arrays()[name], array)


def test_children_start_from_the_parent_values_and_share_its_samples() -> None:
    learner = train("sands", best_action_by_f1, 200, process_every=10_000)  # no processing
    assert learner.size == 1
    before = learner.tree.q[0].copy()
    rows = learner.store.rows(learner.block_of[0])
    left, right = learner.split(0, 1, 3.5)
    np.testing.assert_array_equal(learner.tree.q[left], before)
    assert learner.store.size(learner.block_of[left]) + learner.store.size(
        learner.block_of[right]
    ) == len(rows)
    assert np.all(learner.store.obs[learner.store.rows(learner.block_of[left]), 1] <= 3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"criterion": "gini"}, "valid: ks, igr"),
        ({"tau": 0.0}, "tau must be positive"),
        ({"min_side": 200}, "leaves no split"),
        ({"process_every": 0}, "positive integer"),
        ({"tie_tolerance": -0.1}, "tie_tolerance must be a number >= 0"),
        ({"tie_tolerance": float("nan")}, "tie_tolerance must be a number >= 0"),
        ({"value_resolution": -0.01}, "value_resolution must be a number >= 0"),
        # lists (a received configuration): np.isfinite([]) has no truth value
        ({"threshold": []}, "threshold must be a finite number"),
        ({"threshold": [0.5]}, "threshold must be a finite number"),
        ({"tie_tolerance": []}, "tie_tolerance must be a number >= 0"),
        ({"value_resolution": [0.1]}, "value_resolution must be a number >= 0"),
    ],
)
def test_bad_config(kwargs, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        UTreeConfig(**kwargs)


def trapped_leaf(tolerance: float) -> UTree:
    """A one-leaf tree whose values sit at the no-reward fixed point -0.01 / (1 - 0.95):
    the no-op (action 5) just above it, as SARSA leaves a self-loop, the rest just below."""
    learner = UTree(3, 6, UTreeConfig(tie_tolerance=tolerance), np.random.default_rng(0))
    learner.tree.q[0] = [-0.2001, -0.2003, -0.2002, -0.2001, -0.2004, -0.19999]
    learner.epsilon = 0.0
    return learner


def test_exact_greedy_repeats_the_no_op_at_the_fixed_point() -> None:
    learner = trapped_leaf(0.0)
    assert {learner._choose(0) for _ in range(200)} == {5}
    assert learner.policy(0) == [0.0] * 5 + [1.0]


def test_a_tie_tolerance_shares_the_greedy_choice_among_near_ties() -> None:
    learner = trapped_leaf(0.005)
    assert {learner._choose(0) for _ in range(200)} == set(range(6))
    assert learner.policy(0) == pytest.approx([1 / 6] * 6)
    learner.tree.q[0, 2] = 0.5  # a real difference is not a tie
    assert {learner._choose(0) for _ in range(50)} == {2}
    assert learner.greedy((1, 1, 1), np.random.default_rng(0)) == 2


class ExamineEveryLeaf(UTree):
    """The thesis's processing phase written literally: score every leaf, every time."""

    def process(self) -> int:
        self.dirty = set(self.tree.leaves().tolist())
        return super().process()


def football_utree(cls: type[UTree], criterion: str, examine: str, episodes: int) -> UTree:
    from env.football.game import FootballConfig, SingleLearnerTask

    task = SingleLearnerTask(FootballConfig(opponents="static"), seed=3)
    config = UTreeConfig(criterion=criterion, examine=examine)
    learner = cls(len(task.feature_names), task.n_actions, config, np.random.default_rng(4))
    for _ in range(episodes):
        run_episode(learner, task)
    return learner


@pytest.mark.slow
@pytest.mark.parametrize(("criterion", "episodes"), [("igr", 120), ("sands", 300)])
def test_examine_all_equals_scoring_every_leaf(criterion: str, episodes: int) -> None:
    """``examine="all"`` skips only leaves whose inputs did not change: the trees it
    grows are those of scoring every leaf after every episode.  The cheaper
    ``"changed"`` rule (the control) grows a different tree on the same stream."""
    fast = football_utree(UTree, criterion, "all", episodes)
    literal = football_utree(ExamineEveryLeaf, criterion, "changed", episodes)
    changed = football_utree(UTree, criterion, "changed", episodes)
    assert fast.size > 10
    for name, array in literal.tree.arrays().items():
        np.testing.assert_array_equal(fast.tree.arrays()[name], array)
    assert changed.size != fast.size or not np.array_equal(
        changed.tree.feature[: changed.tree.n_nodes], fast.tree.feature[: fast.tree.n_nodes]
    )
    assert fast.store.refs == fast.store.refs_from_rows()  # the reverse index kept in step
    assert fast.owner == {b: n for n, b in enumerate(fast.block_of) if b >= 0}


def test_examine_must_be_a_known_rule() -> None:
    with pytest.raises(ConfigError, match="valid: all, changed"):
        UTreeConfig(examine="some")
    with pytest.raises(ConfigError, match="valid: bins, distinct"):
        UTreeConfig(igr_values="dense")
