"""The lab: learning runs, their folders, the thesis's reproductions and their reports.

``lab.config`` (what a run is), ``lab.runner`` (one run: train, evaluate,
save), ``lab.checkpoints`` (files), ``lab.jobs`` (many runs on several
processes), ``lab.chapter4`` / ``lab.chapter5`` (the reproductions),
``lab.report4`` / ``lab.report5`` (their reports), ``lab.optima`` (cached
exact optima), ``lab.stats``, ``lab.plots``, ``lab.thesis`` (the thesis's
tables).  The ``swarmtree`` command line calls it; nothing here touches the
network.
"""
