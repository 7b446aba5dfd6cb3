"""swarmtree: the base and the top of the product, with the thesis's packages between.

The core modules below everything (layer 0, no first-party import): ``errors`` (one
exception hierarchy), ``files`` (atomic writes, JSON lines), ``progress`` (long
loops).  ``swarmtree.run`` (layer 2) is what a run is; ``swarmtree.cli`` (layer 5)
the ``swarmtree`` command line.  Between them: ``agents`` and ``env`` (1), the
service ``broker`` (3) and the ``lab`` (4); ``docs/architecture.md`` draws it and
``tests/test_layers.py`` keeps it.
"""
