"""What every swarmtree package shares: the error hierarchy (``swarmtree.errors``).

The product's code lives in ``agents`` (learners), ``env`` (environments),
``lab`` (experiments and reports) and ``broker`` (the distributed service and
the ``swarmtree`` command line).  ``agents`` and ``env`` must not import each
other, so the exceptions both raise are defined here, below both.
"""
