"""``python -m swarmtree``: the ``swarmtree`` command line."""

import sys

from swarmtree.cli import main

sys.exit(main())
