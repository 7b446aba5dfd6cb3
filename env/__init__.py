"""Environments: grid football (``football_v0``, and ``football_v1`` with teams), later the
shelter society and Alice tasks.

Importing ``env.football_v0`` registers it with PettingZoo as
``swarmtree/football-v0``; importing ``env.football_v1``, as ``swarmtree/football-v1``.
"""

from __future__ import annotations

from env import football_v0, football_v1

__all__ = ["football_v0", "football_v1"]
