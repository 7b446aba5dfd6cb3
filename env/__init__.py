"""Environments: grid football (``football_v0``, and ``football_v1`` with teams), the
mixed society of cockroaches and InsBots (``society_v0``), later the Alice tasks.

Importing ``env.football_v0`` registers it with PettingZoo as
``swarmtree/football-v0``; ``env.football_v1`` as ``swarmtree/football-v1``;
``env.society_v0`` as ``swarmtree/society-v0``.
"""

from __future__ import annotations

from env import football_v0, football_v1, society_v0

__all__ = ["football_v0", "football_v1", "society_v0"]
