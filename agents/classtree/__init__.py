"""CLASS: Combining Layered Abstractions of State Space (thesis sec. 5.3.2).

Merge two abstraction trees (``merge``), restructure a tree without changing
its partition (``balance``), fold sibling leaves that agree (``prune``), and
the whole pipeline over two learners (``pipeline``).  All work on the array
trees of ``agents.utree.tree``; their loops are compiled (``kernels``), and
``reference_pipeline`` keeps the numpy implementation they replaced.
"""

from __future__ import annotations

from types import ModuleType


def compiled() -> ModuleType:
    """``agents.classtree.kernels``, imported on first use: numba costs every process
    that imports ``agents`` (every robot of the service) about 60 MB and 0.4 s, and
    only a coordinator combining trees needs it."""
    from agents.classtree import kernels

    return kernels
