"""Environments: grid football (``football_v0``, and ``football_v1`` with teams), the
mixed society of cockroaches and InsBots (``society_v0``), the Alice robots and their
three learning tasks (``alice_v0``).

Importing ``env.football_v0`` registers it with PettingZoo as
``swarmtree/football-v0``; ``env.football_v1`` as ``swarmtree/football-v1``;
``env.society_v0`` as ``swarmtree/society-v0``; ``env.alice_v0`` as
``swarmtree/alice-v0``.
"""

from __future__ import annotations

from env import alice_v0, football_v0, football_v1, society_v0

__all__ = ["alice_v0", "football_v0", "football_v1", "society_v0"]
