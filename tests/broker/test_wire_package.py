"""The imports of the wire package: only ``broker.wire.learners`` imports ``agents``, and the
package's modules import each other one way (issue 23, item 5)."""

from __future__ import annotations

import ast
from pathlib import Path

import broker.wire

PACKAGE = "broker.wire"


def sources_of(directory: Path) -> dict[str, str]:
    """The source of each module of a package, by module name (``__init__`` included)."""
    return {path.stem: path.read_text() for path in sorted(directory.glob("*.py"))}


def imported(source: str) -> set[str]:
    """Every module a source imports, as ``module`` or ``module.name`` for each name taken
    from it: at module level, in functions and under TYPE_CHECKING alike (``ast.walk``
    sees them all)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: the package's modules sit one level down
                base = PACKAGE + (f".{node.module}" if node.module else "")
            else:
                base = node.module or ""
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def agents_importers(sources: dict[str, str]) -> list[str]:
    """The modules that import ``agents`` or any module of it."""
    return sorted(
        name
        for name, source in sources.items()
        if any(m == "agents" or m.startswith("agents.") for m in imported(source))
    )


def graph(sources: dict[str, str]) -> dict[str, set[str]]:
    """Each module's imports of the package's other modules: ``broker.wire.x`` (or a name
    from it) is module ``x``, and the package itself (``from broker import wire``, or a
    name that is no module of it) is ``__init__``."""
    edges: dict[str, set[str]] = {}
    for name, source in sources.items():
        targets = set()
        for module in imported(source):
            parts = module.split(".")
            if parts[:2] != PACKAGE.split("."):
                continue
            targets.add(parts[2] if len(parts) > 2 and parts[2] in sources else "__init__")
        edges[name] = targets - {name}
    return edges


def cycle(edges: dict[str, set[str]]) -> list[str]:
    """One cycle of ``edges`` as the path that closes it, or ``[]`` for none."""
    done: set[str] = set()

    def walk(node: str, path: list[str]) -> list[str]:
        if node in path:
            return [*path[path.index(node) :], node]
        if node in done:
            return []
        for target in sorted(edges[node]):
            found = walk(target, [*path, node])
            if found:
                return found
        done.add(node)
        return []

    for start in sorted(edges):
        found = walk(start, [])
        if found:
            return found
    return []


SOURCES = sources_of(Path(broker.wire.__file__).parent)


def test_only_the_learner_state_module_imports_agents() -> None:
    assert agents_importers(SOURCES) == ["learners"]


def test_the_modules_of_the_package_import_one_way() -> None:
    assert cycle(graph(SOURCES)) == []
    assert graph(SOURCES)["envelope"] == set()
    assert graph(SOURCES)["learners"] == {"envelope"}


def test_an_agents_import_under_type_checking_and_a_cycle_in_a_function_are_seen() -> None:
    # The control: the two bad imports the checks above exist to catch, hidden where a
    # module-level scan would miss them.
    bad = dict(SOURCES)
    bad["game"] += "\nif TYPE_CHECKING:\n    from agents.loop import Learner\n"
    bad["envelope"] += "\n\ndef late():\n    from . import snapshots\n"
    assert agents_importers(bad) == ["game", "learners"]
    assert cycle(graph(bad)) == ["envelope", "snapshots", "envelope"]
    bad["envelope"] = SOURCES["envelope"] + "\n\ndef late():\n    from broker import wire\n"
    assert cycle(graph(bad)) == ["__init__", "control", "envelope", "__init__"]
