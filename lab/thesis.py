"""The thesis's published figures that reproductions print beside their own.

Chapter 4: Tables 4.1 to 4.4 are averages over the ten confidence thresholds
of each criterion (30 runs each); Tables A.1 to A.4 the best threshold.
Values are ``(mean, 95% half-width)``; SARSA's leaf counts are the sizes of
the full state spaces, and its offender and midfielder action counts are
those after 100,000 episodes (the thesis notes 14.72 after 10^6 episodes
against offenders and 18.92 after 1.5 x 10^7 against midfielders).
"""

from __future__ import annotations

Figure = tuple[float, float]

OPPONENTS = ("static", "offender", "midfielder")

# Table 4.3 / A.3: actions per episode in the test phase.
ACTIONS: dict[str, dict[str, Figure]] = {
    "static": {
        "sarsa": (10.85, 0.01),
        "ks": (11.25, 0.05),
        "igr": (11.52, 0.11),
        "uks": (11.52, 0.11),
        "uigr": (11.54, 0.10),
        "sands": (11.18, 0.02),
        "smgr": (11.18, 0.01),
        "var": (11.17, 0.02),
    },
    "offender": {
        "sarsa": (19.63, 0.06),
        "ks": (15.10, 0.14),
        "igr": (14.70, 0.10),
        "uks": (14.93, 0.18),
        "uigr": (14.66, 0.17),
        "sands": (14.46, 0.04),
        "smgr": (14.44, 0.03),
        "var": (14.59, 0.06),
    },
    "midfielder": {
        "sarsa": (668.0, 0.1),
        "ks": (18.90, 1.15),
        "igr": (18.00, 0.44),
        "uks": (17.76, 0.28),
        "uigr": (17.47, 0.64),
        "sands": (17.08, 0.07),
        "smgr": (17.07, 0.06),
        "var": (17.26, 0.09),
    },
}

# Table 4.4 / 4.2: leaves (SARSA: states of the full state space).
LEAVES: dict[str, dict[str, Figure]] = {
    "static": {
        "sarsa": (2452, 0),
        "ks": (719, 20.7),
        "igr": (650, 11.9),
        "uks": (579, 15.3),
        "uigr": (576, 16.8),
        "sands": (466, 4.1),
        "smgr": (505, 4.2),
        "var": (472, 4.9),
    },
    "offender": {
        "sarsa": (120052, 0),
        "ks": (1724, 113.2),
        "igr": (1563, 150.3),
        "uks": (1365, 52.2),
        "uigr": (1412, 115.8),
        "sands": (1231, 15.4),
        "smgr": (1194, 29.5),
        "var": (1288, 22.0),
    },
    "midfielder": {
        "sarsa": (3001252, 0),
        "ks": (1960, 141.1),
        "igr": (1947, 332.8),
        "uks": (1639, 61.2),
        "uigr": (1623, 102.9),
        "sands": (1406, 31.6),
        "smgr": (1498, 47.5),
        "var": (1523, 39.3),
    },
}

# Tables A.1 / A.3: actions at the best threshold.
ACTIONS_BEST: dict[str, dict[str, Figure]] = {
    "static": {
        "sarsa": (10.85, 0.01),
        "ks": (11.23, 0.2),
        "igr": (11.21, 0.05),
        "uks": (11.35, 0.22),
        "uigr": (11.23, 0.04),
        "sands": (11.10, 0.04),
        "smgr": (11.12, 0.03),
        "var": (11.10, 0.04),
    },
    "offender": {
        "sarsa": (19.63, 0.06),
        "ks": (14.97, 0.57),
        "igr": (14.55, 0.15),
        "uks": (14.91, 0.14),
        "uigr": (14.58, 0.5),
        "sands": (14.39, 0.09),
        "smgr": (14.28, 0.07),
        "var": (14.40, 0.08),
    },
    "midfielder": {
        "sarsa": (668.0, 0.1),
        "ks": (18.41, 1.2),
        "igr": (18.65, 1.73),
        "uks": (17.39, 0.21),
        "uigr": (17.39, 0.24),
        "sands": (16.95, 0.2),
        "smgr": (16.84, 0.06),
        "var": (17.04, 0.16),
    },
}

# Tables A.2 / A.4: leaves at the best threshold.
LEAVES_BEST: dict[str, dict[str, Figure]] = {
    "static": {
        "sarsa": (2452, 0),
        "ks": (692, 118.9),
        "igr": (703, 34.6),
        "uks": (596, 91.8),
        "uigr": (666, 27.6),
        "sands": (491, 7.4),
        "smgr": (516, 9.6),
        "var": (481, 7.0),
    },
    "offender": {
        "sarsa": (120052, 0),
        "ks": (1476, 403.8),
        "igr": (1536, 301.5),
        "uks": (1331, 78.5),
        "uigr": (1242, 23.2),
        "sands": (1282, 22.2),
        "smgr": (1259, 26.3),
        "var": (1330, 15.9),
    },
    "midfielder": {
        "sarsa": (3001252, 0),
        "ks": (1857, 253.3),
        "igr": (2263, 503.6),
        "uks": (1651, 140.6),
        "uigr": (1533, 47.7),
        "sands": (1313, 77.5),
        "smgr": (1436, 78.3),
        "var": (1310, 98.5),
    },
}

# Figure 4.7 gives computation times only as a chart: its ranking, fastest first.
TIME_RANKING = ("var", "sands", "smgr", "ks", "igr")


# Chapter 5 (one intelligent opponent, ch5 rewards).  Table 5.1: per method,
# (leaves per tree, actions learning, actions test, reward learning, reward test,
#  score ratio learning, score ratio test).
TABLE_5_1: dict[str, tuple[float, float, float, float, float, float, float]] = {
    "sands": (1723, 136.4, 43.2, 0.679, 0.894, 3.2, 13.9),
    "smgr": (1665, 123.6, 36.9, 0.718, 0.931, 4.3, 18.3),
    "var": (1827, 179.2, 54.7, 0.663, 0.919, 3.3, 17.9),
    "individual": (1738, 146.4, 44.9, 0.687, 0.915, 3.6, 16.7),
    "sands-sands": (1660, 42.8, 22.3, 0.798, 0.919, 5.0, 15.7),
    "smgr-smgr": (1729, 57.2, 23.9, 0.801, 0.942, 5.5, 22.1),
    "var-var": (1864, 61.5, 23.5, 0.784, 0.912, 4.7, 14.0),
    "homogeneous": (1751, 53.8, 23.2, 0.794, 0.924, 5.1, 17.3),
    "sands-smgr": (1666, 37.5, 21.4, 0.862, 0.956, 7.5, 27.3),
    "sands-var": (1740, 45.5, 21.2, 0.787, 0.920, 4.7, 15.4),
    "smgr-var": (1780, 40.1, 21.4, 0.837, 0.943, 6.4, 22.8),
    "heterogeneous": (1729, 41.0, 21.3, 0.829, 0.940, 6.2, 21.9),
}

# Table 5.2: CLASS on pairs of individually learned trees: (leaves after merge,
# after pruning, reduction %, actions, reward, score ratio) over 30,000 test episodes.
TABLE_5_2: dict[str, tuple[float, float, float, float, float, float]] = {
    "sands-sands": (4551, 2244, 50.7, 37.2, 0.904, 17.6),
    "smgr-smgr": (4629, 2254, 51.3, 32.9, 0.952, 30.3),
    "var-var": (4281, 2033, 52.5, 45.7, 0.929, 22.8),
    "homogeneous": (4487, 2177, 51.5, 38.6, 0.928, 23.6),
    "sands-smgr": (6794, 3175, 53.3, 33.6, 0.940, 25.4),
    "sands-var": (5584, 2454, 56.1, 39.5, 0.921, 20.1),
    "smgr-var": (7507, 2964, 60.5, 36.9, 0.941, 26.1),
    "heterogeneous": (6628, 2864, 56.6, 36.7, 0.934, 23.9),
}


# CHAPTER2: mixed cockroach-InsBot societies (thesis sec. 2.5.2).  Line numbers are
# those of the thesis text /work/shared/thesis/000_0111fb894cb5e5cb.txt.
CHAPTER2_SOURCE = "thesis text 000_0111fb894cb5e5cb.txt"

# Table 2.1 (lines 685-694): probability per second to leave a shelter when alone.
TABLE_2_1: dict[tuple[str, str], float] = {
    ("cockroach", "bright"): 0.030,
    ("cockroach", "dark"): 0.006,
    ("insbot", "bright"): 0.021,
    ("insbot", "dark"): 0.008,
}

# Fig. 2.14 legend (line 695): experiments without InsBots n=13, with InsBots n=21.
FIG_2_14_TRIALS = {"pure": 13, "mixed": 21}

# Line 722: "In more than 85% of the experiments, both pure cockroach and mixed groups
# choose only one shelter, out of two identical shelters (Fig. 2.14)."
O2_ONE_CHOSEN_MIN = 0.85

# Line 724 (Fig. 2.15): heterogeneous shelters, pure and mixed groups alike: dark
# "around 60%", bright "around 25%", no clear choice "around 15%".
O3_CHOICE = {"dark": 0.60, "bright": 0.25, "none": 0.15}

# Line 741 (Fig. 2.16): robots preferring the bright shelter: bright chosen in 59%,
# dark in 32%; bright "only in 38%" before the robots were modified (which disagrees
# with the ~25% of line 724).
O4_CHOICE = {"bright": 0.59, "dark": 0.32}
O4_BRIGHT_BEFORE = 0.38

# Line 730 (footnote 4): an experiment lasts 3 hours; the calm phase starts after 90 min.
CH2_DURATION_S = 3 * 3600.0
CH2_CALM_AFTER_S = 90 * 60.0

# Where each number comes from, for reports.
CH2_LINES = {
    "eqs 2.1-2.4": "366-386",
    "Table 2.1": "685-694",
    "Fig. 2.14 n": "695",
    "O2": "722",
    "O3": "724",
    "duration": "730",
    "O4": "741",
}
