"""CLASS: Combining Layered Abstractions of State Space (thesis sec. 5.3.2).

Merge two abstraction trees (``merge``), restructure a tree without changing
its partition (``balance``), fold sibling leaves that agree (``prune``), and
the whole pipeline over two learners (``pipeline``).  All work on the array
trees of ``agents.utree.tree``.
"""
