"""The distributed service on Eclipse Zenoh: robots as processes that serve their trees.

``broker`` (the broker, a Zenoh router: ``swarmtree broker``), ``agent`` (a learning
robot as a process: ``swarmtree agent``), ``coordinator`` (rounds that gather the
trees and combine them), ``game`` and ``player`` (one PettingZoo game hosted for many
robot processes, and a robot's side of it), ``client`` (what an operator asks of a
live service); underneath, ``keys`` (every key expression), ``wire/`` (the messages,
a module per kind), ``config`` (Zenoh settings), ``session`` (opening one),
``launch`` (the processes' command lines and ready lines) and security (``pki``,
``secure``, ``acl``, ``usrpwd``, ``ratelimit``).  It imports no lab module: the
command line (``swarmtree.cli``) and the trials (``lab``) sit above it.
"""
