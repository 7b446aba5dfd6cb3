"""The ``swarmtree`` command line (the top layer): flags in, typed configurations out,
one call each.

One module per command group, each owning the commands in its ``COMMANDS`` tuple;
its ``ADD`` maps each to the function that adds the command's parser with its handler
(``set_defaults(handler=...)``):

- ``app``: ``main`` and ``build_parser``; registers the commands, calls the chosen
  handler, turns the user's errors into one line (exit code 2; nothing is written).
- ``flags``: what several commands share: value parsers, the one-line-error parser,
  the service's connection, security and login flags and their reading.
- ``learner``: the learner and task flags of ``run`` and ``agent``, and the
  ``RunConfig`` they describe (``run_config``).
- ``runs``: local runs: ``run``, ``show``, ``optimum``, ``class``, ``export``.
- ``trees``: ``tree show`` and ``tree get`` (a service client, but an action of
  ``tree``).
- ``reproduce``: ``reproduce chapter2..5|cooperation`` and ``society`` (one condition
  of chapter 2, with its flags).
- ``service``: the service's processes ``broker``, ``agent``, ``coordinator``,
  ``game``, and ``agents`` (the live robots).
- ``trials``: ``trial`` (cooperative, or ``--game``).
- ``security``: ``pki init|issue`` and ``users add``.

Defaults and choices come from the frozen configurations and the registries
(``RunConfig``, ``SarsaConfig``, ``UTreeConfig``, ``RobotConf``, ``CoordinatorConf``,
``GameConf``, ``TrialConf``, ``agents.learners.KINDS``, ``CRITERIA``, ...), so help
texts cannot drift from what the code does.  The bodies live in the lab
(``lab.commands``, the reproductions and trials) and the service (``broker``).
A command loads only what it uses: ``swarmtree agent`` and ``swarmtree broker`` load
no lab module (``swarmtree.cli.app`` says how).
"""

from swarmtree.cli.app import build_parser, main
from swarmtree.cli.learner import run_config

__all__ = ["build_parser", "main", "run_config"]
