"""The distributed service on Eclipse Zenoh, and the ``swarmtree`` command line.

Robots run as processes that expose their trees; a coordinator gathers them
for CLASS and weighted strategy sharing; ``broker.cli`` is the thin command
line over the service and the lab (``lab``).
"""
