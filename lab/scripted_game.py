"""A football_v1 game of scripted players only, in-process: the scripted team's arm.

A PettingZoo env needs one learning player, so a game whose every slot is
scripted (the "scripted team" control of ``swarmtree trial --game``, when the
other team is scripted too) is played here with the env's own pure rules
(``env.football.team``: placement, resolution order, scripted policies, goals)
and written in the game host's ``episodes.csv`` and ``game.json`` formats, so
the report reads it like any hosted arm.  The generator is
``np.random.default_rng(seed)``: the same seed value as the hosted arms, not
their draws (those depend on the learners' actions).
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from env.football import rules, team


def play(
    out: Path,
    team_size: tuple[int, int],
    scripted: dict[str, str],
    field: tuple[int, int],
    episodes: int,
    max_cycles: int,
    seed: int,
    intelligent_error: float = 0.4,
) -> dict[str, Any]:
    """Play ``episodes`` episodes; write ``out/episodes.csv`` and ``out/game.json``."""
    names = team.slot_names(team_size)
    missing = [n for n in names if n not in scripted]
    if missing:
        raise ValueError(f"every slot must be scripted here; {', '.join(missing)} is not")
    layout = team.make_layout(team_size, [scripted[n] for n in names], field)
    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    goals: dict[str, int] = {}
    scorers: dict[str, int] = {}
    passes_by: dict[str, int] = dict.fromkeys(names, 0)
    started = time.time()
    total = 0
    idle = [team.STAY] * len(names)
    with (out / "episodes.csv").open("w", newline="") as stream:
        writer = csv.writer(stream, lineterminator="\n")
        writer.writerow(
            (
                "episode",
                "steps",
                "goal",
                "scorer",
                "passes_blue",
                "passes_red",
                "missed",
                "held_s",
                "time",
            )
        )
        for episode in range(1, episodes + 1):
            state = team.sample_start(layout, rng)
            goal_for = scorer = ""
            passes = {"blue": 0, "red": 0}
            steps = 0
            while steps < max_cycles:
                state, goal, who, made = team.play_step(state, idle, layout, intelligent_error, rng)
                steps += 1
                for giver, _ in made:
                    passes[team.TEAM_NAMES[layout.teams[giver]]] += 1
                    passes_by[names[giver]] += 1
                if goal != rules.NO_GOAL:
                    goal_for = team.TEAM_NAMES[team.goal_team(layout, goal, who)]
                    scorer = names[who]
                    goals[goal_for] = goals.get(goal_for, 0) + 1
                    scorers[scorer] = scorers.get(scorer, 0) + 1
                    break
            total += steps
            writer.writerow(
                (
                    episode,
                    steps,
                    goal_for,
                    scorer,
                    passes["blue"],
                    passes["red"],
                    0,
                    "0.000",
                    f"{time.time():.3f}",
                )
            )
    summary = {
        "trial": "in-process",
        "settings": {
            "team_size": list(team_size),
            "scripted": scripted,
            "field": list(field),
            "max_cycles": max_cycles,
            "seed": seed,
        },
        "players": [],
        "episodes": episodes,
        "steps": total,
        "goals": goals,
        "scorers": scorers,
        "passes": passes_by,
        "missed": {},
        "holds": 0,
        "held_s": 0.0,
        "seconds": time.time() - started,
    }
    (out / "game.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


__all__ = ["play"]
