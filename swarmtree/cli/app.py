"""The ``swarmtree`` entry point: the top parser, the commands its groups register, the
chosen command's handler, and the user's errors in one line.
"""

# Lazy by design.  A robot process (swarmtree agent) loads the service and the one
# environment it plays, never the lab, and the broker loads no learner and no
# environment (STYLE.md, "The layout of the whole product").  So the group modules
# import only the standard library and swarmtree.cli at module level; a command
# imports what it needs where it adds its parser (choices, defaults) and in its
# handler; and main registers only the command named first in argv (all of them for
# --help, no command or an unknown one).  tests/cli/test_lazy.py checks it.

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from swarmtree.cli import reproduce, runs, security, service, trees, trials
from swarmtree.cli.flags import Parser
from swarmtree.errors import SwarmtreeError

DESCRIPTION = """\
swarmtree: hierarchical reinforcement learning under resource constraints.

Learners (flat SARSA, U-Tree state abstraction with seven splitting criteria,
ensembles, CLASS, Compact Q-learning) on the thesis's grid-football task, on
Gymnasium's Taxi-v4 and on simulated Alice robots; the thesis's reproductions
(chapters 2 to 5, and cooperation); and the service over Eclipse Zenoh, where
robots learn together: the broker, robot processes (agent), the coordinator of
a trial's rounds, the host of a shared game, whole trials with their solo
control, and their security (certificates, users).  Run 'swarmtree COMMAND
--help' for one command's flags.
"""

GROUPS = (runs, trees, reproduce, service, trials, security)
"""The command groups: each owns the commands in its ``COMMANDS`` and adds the parser
of command ``name`` with ``ADD[name](commands)``."""

LISTING = (
    "run",
    "show",
    "optimum",
    "reproduce",
    "pki",
    "users",
    "society",
    "class",
    "tree",
    "export",
    "broker",
    "agent",
    "coordinator",
    "game",
    "agents",
    "trial",
)
"""Every command, in the order ``swarmtree --help`` lists them."""

OWNERS = {name: group for group in GROUPS for name in group.COMMANDS}
"""The group that owns each command."""


def build_parser(names: Sequence[str] = LISTING) -> argparse.ArgumentParser:
    """The argument parser of the commands ``names`` (by default every command)."""
    parser = Parser(
        prog="swarmtree",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in names:
        OWNERS[name].ADD[name](commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swarmtree`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[:1] if argv[:1] and argv[0] in OWNERS else LISTING)
    args = parser.parse_args(argv)
    name = " ".join(a for a in (args.command, getattr(args, "chapter", None)) if a)
    try:
        code: int = args.handler(args, argv)
        return code
    except (SwarmtreeError, FileExistsError) as error:
        parser.exit(2, f"swarmtree {name}: error: {error}\n")
    except KeyboardInterrupt:
        parser.exit(130, f"swarmtree {name}: interrupted\n")
    except MemoryError:
        parser.exit(1, f"swarmtree {name}: error: out of memory\n")
    except BrokenPipeError:  # the reader went away (| head): stop quietly
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (Python's documented remedy)
        return 141
    except OSError as error:
        where = f" ({error.filename})" if error.filename else ""
        parser.exit(1, f"swarmtree {name}: error: {error.strerror or error}{where}\n")
    except Exception as error:
        if not _jobs_interrupted(error):
            raise
        parser.exit(130, f"swarmtree {name}: {error}\n")


def _jobs_interrupted(error: Exception) -> bool:
    """Whether ``error`` is the lab's ``JobsInterrupted`` (a reproduction was stopped)."""
    # Looked up, not imported: only a command that ran the lab's jobs can raise it, and
    # importing lab.jobs here would load the lab into every robot process.
    jobs = sys.modules.get("lab.jobs")
    return jobs is not None and isinstance(error, jobs.JobsInterrupted)
