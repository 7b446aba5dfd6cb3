"""Environments: grid football (``football_v0``), later the shelter society and Alice tasks.

Importing ``env.football_v0`` registers it with PettingZoo as
``swarmtree/football-v0``.
"""

from __future__ import annotations

from env import football_v0

__all__ = ["football_v0"]
