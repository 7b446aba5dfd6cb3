"""The Alice micro-robot and its three learning tasks (thesis ch. 3): pure rules and
model (``params``, ``mazes``, ``sensors``, ``tasks``, ``sim``), drawn by ``render``."""
