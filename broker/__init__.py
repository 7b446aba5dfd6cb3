"""The edge of swarmtree: the ``swarmtree`` CLI, experiment runs and their files.

Everything that touches processes, files or (later) the Zenoh network lives
here; the mathematics stays in ``agents`` and ``env``.
"""
