"""What a run is: its configuration, its random streams, its checkpoint, the InsBot's model.

``swarmtree.run.config`` (``RunConfig``, the tasks, the derived seeds),
``swarmtree.run.checkpoints`` (run checkpoints, from which a run continues exactly)
and ``swarmtree.run.insbot`` (the InsBot controller calibrated in a society arena).
Both the lab (``lab``) and the service's robot processes (``broker``) build on it.
"""
