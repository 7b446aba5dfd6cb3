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
