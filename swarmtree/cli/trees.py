"""Learned trees: ``tree show`` (a tree of a run folder or checkpoint) and ``tree get``
(a live robot's tree, fetched from the running service).

``tree get`` is a service client; it lives beside ``tree show`` because both are
actions of the one ``tree`` command and print a tree the same way.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from swarmtree.cli.flags import (
    add_connect,
    add_reader,
    connect,
    login,
    path,
    positive_int,
    reader,
    sub,
)

if TYPE_CHECKING:
    from swarmtree.cli.flags import Commands

TREE_HELP = """\
Print a learned tree as indented text with feature names (like the thesis's
Figure 4.6) and write Graphviz DOT beside it (tree.dot in a run folder, or
the checkpoint's name with .dot).
"""

TREE_GET_HELP = """\
Fetch one robot's tree from the running service (the robot keeps learning)
and print it as 'swarmtree tree show' does; --out writes a checkpoint that
'tree show', 'class' and 'run --resume' accept.
"""


def add_tree(commands: Commands) -> None:
    """``swarmtree tree show SOURCE`` and ``swarmtree tree get ID --trial TRIAL``."""
    tree = sub(commands, "tree", "inspect learned trees", TREE_HELP)
    actions = tree.add_subparsers(dest="tree_command", metavar="ACTION", required=True)
    show_ = sub(actions, "show", "print a tree and write its DOT file", TREE_HELP, show)
    show_.add_argument("source", type=path, help="a run folder or a checkpoint file")
    show_.add_argument(
        "--depth",
        type=positive_int,
        default=None,
        help="print only this many levels (DOT always holds the whole tree)",
    )
    get_ = sub(actions, "get", "fetch a robot's tree from the service", TREE_GET_HELP, get)
    get_.add_argument("robot", metavar="ID", help="the robot's id")
    get_.add_argument("--trial", required=True, help="its trial")
    get_.add_argument("--out", type=path, default=None, help="write a checkpoint file here")
    get_.add_argument("--samples", action="store_true", help="fetch its samples too (larger)")
    get_.add_argument(
        "--depth", type=positive_int, default=None, help="print only this many levels"
    )
    add_connect(get_)
    add_reader(get_)


ADD: dict[str, Callable[[Commands], None]] = {"tree": add_tree}
"""The commands this group owns, each with the function that adds its parser."""
COMMANDS = tuple(ADD)


def show(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree tree show``: print the tree, write its DOT file."""
    from lab import commands

    return commands.tree_show(args.source, args.depth)


def get(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """``swarmtree tree get``: fetch a robot's tree, print it, and with ``--out`` save it."""
    from agents.utree import render
    from broker import keys
    from broker.client import fetch_tree
    from broker.session import open_client

    keys.check_name(args.robot, "robot id")
    keys.check_name(args.trial, "trial name")
    identity, login_ = reader(args), login(args)
    with open_client(
        connect(args), config_file=args.config, identity=identity, login=login_
    ) as session:
        snap = fetch_tree(session, args.trial, args.robot, samples=args.samples)
    learner = snap.restored  # decode_snapshot restored it: restoring again doubled the decode
    assert learner is not None
    print(
        f"robot {snap.robot} of trial {snap.trial}: {snap.learner} "
        f"({snap.criterion or 'table'}), episode {snap.episode}, version {snap.version}, "
        f"round {snap.round}, {learner.size} {learner.size_name}"
    )
    for k, member in enumerate(learner.members):
        if len(learner.members) > 1:
            print(f"member {k + 1} ({member.config.criterion}):")
        print(render.text(member.tree, snap.feature_names, snap.action_names, max_depth=args.depth))
    if args.out is not None:
        import sys

        import numpy as np

        from swarmtree.run.checkpoints import run_state, save
        from swarmtree.run.config import RunConfig

        config = RunConfig.from_dict(snap.run) if snap.run else RunConfig(learner=snap.learner)
        state = run_state(
            config,
            learner,
            snap.episode,
            snap.feature_names,
            snap.action_names,
            np.random.default_rng(0),
        )
        state["fetched"] = {"robot": snap.robot, "trial": snap.trial, "version": snap.version}
        save(args.out, state)
        print(f"checkpoint written to {args.out}", file=sys.stderr)
    return 0
