"""A tree as indented text (like the thesis's Figure 4.6) and as Graphviz DOT.

Both walk the tree with an explicit stack, so any depth is safe.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from agents.utree.tree import Tree


def _threshold(value: float) -> str:
    return f"{value:g}"


def _leaf_label(tree: Tree, node: int, actions: Sequence[str]) -> str:
    q = tree.q[node]
    best = int(np.argmax(q))
    visits = int(tree.visits[node].sum())
    return f"{actions[best]} (Q {q[best]:.3f}, {visits} visits)"


def _walk(tree: Tree, max_depth: int | None) -> Iterator[tuple[int, int, str]]:
    """(depth, node, side) in pre-order; side is '<=' / '>' for non-root nodes."""
    stack: list[tuple[int, int, str]] = [(0, 0, "")]
    while stack:
        depth, node, side = stack.pop()
        yield depth, node, side
        if not tree.is_leaf(node) and (max_depth is None or depth < max_depth):
            stack.append((depth + 1, int(tree.right[node]), ">"))
            stack.append((depth + 1, int(tree.left[node]), "<="))


def text(
    tree: Tree,
    feature_names: Sequence[str],
    action_names: Sequence[str],
    max_depth: int | None = None,
) -> str:
    """The tree as indented text: each test, then each leaf's greedy action.

    Examples
    --------
    >>> t = Tree(2, 2)
    >>> _ = t.split(0, 1, 2.5)
    >>> t.q[2] = [0.0, 1.0]
    >>> print(text(t, ["x", "y"], ["Left", "Right"]))
    y <= 2.5: leaf 1: Left (Q 0.000, 0 visits)
    y > 2.5: leaf 2: Right (Q 1.000, 0 visits)
    """
    lines = []
    for depth, node, side in _walk(tree, max_depth):
        if depth == 0:
            if tree.is_leaf(node):
                lines.append(f"leaf {node}: {_leaf_label(tree, node, action_names)}")
            continue
        parent = int(tree.parent[node])
        test = f"{feature_names[int(tree.feature[parent])]} {side} "
        test += _threshold(float(tree.threshold[parent]))
        indent = "  " * (depth - 1)
        if tree.is_leaf(node):
            lines.append(f"{indent}{test}: leaf {node}: {_leaf_label(tree, node, action_names)}")
        elif max_depth is not None and depth == max_depth:
            lines.append(f"{indent}{test}: ... ({_count_leaves(tree, node)} leaves)")
        else:
            lines.append(f"{indent}{test}:")
    return "\n".join(lines)


def _count_leaves(tree: Tree, node: int) -> int:
    count, stack = 0, [node]
    while stack:
        n = stack.pop()
        if tree.is_leaf(n):
            count += 1
        else:
            stack += [int(tree.left[n]), int(tree.right[n])]
    return count


def dot(tree: Tree, feature_names: Sequence[str], action_names: Sequence[str]) -> str:
    """The tree in Graphviz DOT: tests as ellipses, leaves as boxes."""
    lines = ["digraph utree {", '  node [fontname="Helvetica"];']
    for _, node, _side in _walk(tree, None):
        if tree.is_leaf(node):
            label = _leaf_label(tree, node, action_names).replace('"', "'")
            lines.append(f'  n{node} [shape=box, label="{label}"];')
        else:
            f = feature_names[int(tree.feature[node])]
            lines.append(f'  n{node} [label="{f} <= {_threshold(float(tree.threshold[node]))}"];')
            lines.append(f'  n{node} -> n{int(tree.left[node])} [label="yes"];')
            lines.append(f'  n{node} -> n{int(tree.right[node])} [label="no"];')
    lines.append("}")
    return "\n".join(lines) + "\n"
