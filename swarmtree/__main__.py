"""``python -m swarmtree``: the ``swarmtree`` command line."""

import sys

from broker.cli import main

sys.exit(main())
