"""Environments: grid football (``football_v0``, and ``football_v1`` with teams), the
mixed society of cockroaches and InsBots (``society_v0``), the Alice robots and their
three learning tasks (``alice_v0``); their pure rules and simulators in ``football/``,
``society/`` and ``alice/``; Gymnasium's Taxi-v4 as a task (``taxi``).

Importing ``env.football_v0`` registers it with PettingZoo as
``swarmtree/football-v0``; ``env.football_v1`` as ``swarmtree/football-v1``;
``env.society_v0`` as ``swarmtree/society-v0``; ``env.alice_v0`` as
``swarmtree/alice-v0``.  This package imports none of them itself: importing
PettingZoo costs about half a second and Gymnasium with it, and a robot process
loads only the rules of the game it plays (``env.football.game``, say).
"""
