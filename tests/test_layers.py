"""The product's layers, kept: every import goes down a layer or stays in its package.

The layers, lowest first (``docs/architecture.md``; ``shared/STYLE.md``, "The
layout of the whole product"):

0. ``swarmtree`` core: errors, atomic files, progress (no first-party import);
1. ``agents`` and ``env`` (never each other);
2. ``swarmtree.run``: what a run is (its configuration, checkpoint, the InsBot model);
3. ``broker``: the service;
4. ``lab``: runs, reproductions, trials and studies, reports;
5. ``swarmtree.cli`` (and ``python -m swarmtree``): the command line.

Every import is counted: at module level, inside functions and under
``TYPE_CHECKING`` alike.  Besides the layers: no module imports itself back
through others (a cycle), the lab uses no private name of the service, and no
product module imports the tests, the benchmarks or the docs (and no test the
benchmarks).  The checks are pure functions over (importer, imported) edges, so
the controls below feed them one bad edge each and watch them fail.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PRODUCT = ("swarmtree", "agents", "env", "broker", "lab")
OUTSIDE = ("tests", "benchmarks", "docs")

LAYERS: tuple[tuple[str, int, str], ...] = (
    # (module prefix, layer, unit); the longest matching prefix decides
    ("swarmtree", 0, "swarmtree core"),
    ("agents", 1, "agents"),
    ("env", 1, "env"),
    ("swarmtree.run", 2, "swarmtree.run"),
    ("broker", 3, "broker"),
    ("lab", 4, "lab"),
    ("swarmtree.cli", 5, "swarmtree.cli"),
    ("swarmtree.__main__", 5, "swarmtree.cli"),
)


@dataclass(frozen=True)
class Edge:
    """One import: ``importer`` imports ``imported`` (``name`` from it, if a from-import)."""

    importer: str
    imported: str
    line: int
    name: str = ""


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(root: Path, tops: Iterable[str]) -> dict[str, Path]:
    """Every module of the packages ``tops`` under ``root``, by dotted name."""
    found = {}
    for top in tops:
        for path in sorted((root / top).rglob("*.py")):
            found[module_name(path, root)] = path
    return found


def edges_of(name: str, source: str, known: set[str], is_package: bool = False) -> Iterator[Edge]:
    """The first-party imports of module ``name`` (its text ``source``), wherever they are."""
    tops = {k.split(".")[0] for k in known}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in tops:
                    yield Edge(name, alias.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            if target.split(".")[0] not in tops:
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                # ``from broker import launch`` imports the module broker.launch
                yield Edge(name, sub if sub in known else target, node.lineno, alias.name)


def all_edges(root: Path = REPO) -> list[Edge]:
    """Every first-party import of the product, the tests and the benchmarks."""
    found = modules(root, (*PRODUCT, "tests", "benchmarks"))
    known = set(found) | set(modules(root, ("docs",)))
    out: list[Edge] = []
    for name, path in found.items():
        out += edges_of(name, path.read_text(), known, path.name == "__init__.py")
    return out


def layer_of(module: str) -> tuple[int, str] | None:
    """(layer, unit) of a product module; None outside the product."""
    best: tuple[str, int, str] | None = None
    for prefix, layer, unit in LAYERS:
        if (module == prefix or module.startswith(prefix + ".")) and (
            best is None or len(prefix) > len(best[0])
        ):
            best = (prefix, layer, unit)
    return None if best is None else (best[1], best[2])


def layer_violations(edges: Iterable[Edge]) -> list[str]:
    """Imports that go up a layer or sideways into another package of the same layer."""
    bad = []
    for e in edges:
        a, b = layer_of(e.importer), layer_of(e.imported)
        if a is None or b is None:
            continue
        if b[1] != a[1] and b[0] >= a[0]:
            bad.append(
                f"{e.importer}:{e.line} (layer {a[0]}, {a[1]}) imports {e.imported}"
                f" (layer {b[0]}, {b[1]})"
            )
    return bad


def outside_imports(edges: Iterable[Edge]) -> list[str]:
    """Product modules importing tests, benchmarks or docs; tests importing benchmarks."""
    bad = []
    for e in edges:
        top, into = e.importer.split(".")[0], e.imported.split(".")[0]
        if (top in PRODUCT and into in OUTSIDE) or (top == "tests" and into == "benchmarks"):
            bad.append(f"{e.importer}:{e.line} imports {e.imported}")
    return bad


def private_service_names(edges: Iterable[Edge], sources: dict[str, str]) -> list[str]:
    """Names of the service starting with ``_`` that the lab imports or reaches into."""
    bad = []
    aliases: dict[str, dict[str, str]] = {}
    for e in edges:
        if not (e.importer.startswith("lab") and e.imported.startswith("broker")):
            continue
        parts = e.imported.split(".")
        if any(p.startswith("_") for p in parts[1:]) or e.name.startswith("_"):
            bad.append(f"{e.importer}:{e.line} imports {e.imported} {e.name}".rstrip())
        if e.name and e.imported.endswith("." + e.name):
            aliases.setdefault(e.importer, {})[e.name] = e.imported
    for importer, names in aliases.items():
        for node in ast.walk(ast.parse(sources[importer])):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in names
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                bad.append(f"{importer}:{node.lineno} uses {names[node.value.id]}.{node.attr}")
    return bad


def cycles(edges: Iterable[Edge]) -> list[list[str]]:
    """Module cycles: the strongly connected components of more than one module
    (or a module importing itself), found by Tarjan's algorithm without recursion."""
    graph: dict[str, set[str]] = {}
    for e in edges:
        graph.setdefault(e.importer, set()).add(e.imported)
        graph.setdefault(e.imported, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 or node in graph[node]:
                    found.append(sorted(component))
    return found


@pytest.fixture(scope="module")
def edges() -> list[Edge]:
    return all_edges()


def test_every_product_module_has_a_layer() -> None:
    missing = [m for m in modules(REPO, PRODUCT) if layer_of(m) is None]
    assert missing == []


def test_imports_go_down_a_layer_or_stay_in_their_package(edges: list[Edge]) -> None:
    assert layer_violations(edges) == []


def test_no_module_cycle(edges: list[Edge]) -> None:
    assert cycles(edges) == []


def test_the_product_imports_no_tests_benchmarks_or_docs(edges: list[Edge]) -> None:
    assert outside_imports(edges) == []


def test_the_lab_uses_no_private_name_of_the_service(edges: list[Edge]) -> None:
    sources = {m: p.read_text() for m, p in modules(REPO, ("lab",)).items()}
    assert private_service_names(edges, sources) == []


def test_the_service_imports_no_lab_module(edges: list[Edge]) -> None:
    into_lab = [e for e in edges if e.importer.startswith("broker") and e.imported == "lab"]
    into_lab += [e for e in edges if e.importer.startswith("broker") and e.imported[:4] == "lab."]
    assert into_lab == []


# ---------------------------------------------------------------- controls: one bad edge each


def _added(
    check: Callable[[list[Edge]], list[str]], edges: list[Edge], bad: list[Edge]
) -> set[str]:
    """What ``check`` finds in the real edges plus ``bad`` and not in the real edges."""
    return set(check([*edges, *bad])) - set(check(edges))


def test_control_an_import_up_a_layer_is_found(edges: list[Edge]) -> None:
    bad = [Edge("broker.agent", "lab.runner", 1)]
    assert _added(layer_violations, edges, bad) == {
        "broker.agent:1 (layer 3, broker) imports lab.runner (layer 4, lab)"
    }


def test_control_agents_and_env_may_not_import_each_other(edges: list[Edge]) -> None:
    bad = [Edge("agents.sarsa", "env.football.rules", 7), Edge("env.taxi", "agents.loop", 8)]
    assert len(_added(layer_violations, edges, bad)) == 2


def test_control_an_import_under_type_checking_or_in_a_function_counts() -> None:
    source = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from lab.runner import train\n"
        "def f():\n    import lab.jobs\n"
    )
    found = list(edges_of("broker.agent", source, {"lab.runner", "lab.jobs", "broker.agent"}))
    assert [(e.imported, e.line) for e in found] == [("lab.runner", 3), ("lab.jobs", 5)]
    assert len(layer_violations(found)) == 2


def test_control_a_cycle_is_found(edges: list[Edge]) -> None:
    back = Edge("agents.sarsa", "agents.utree.learner", 1)  # the learner imports sarsa
    assert ["agents.sarsa", "agents.utree.learner"] in cycles([*edges, back])


def test_control_a_private_service_name_is_found() -> None:
    source = "from broker import launch\nfrom broker.launch import _x\nlaunch._y()\n"
    known = {"broker", "broker.launch", "lab.trial"}
    found = list(edges_of("lab.trial", source, known))
    bad = private_service_names(found, {"lab.trial": source})
    assert bad == [
        "lab.trial:2 imports broker.launch _x",
        "lab.trial:3 uses broker.launch._y",
    ]


def test_control_the_product_importing_the_tests_is_found(edges: list[Edge]) -> None:
    bad = [Edge("lab.chaos", "tests.broker.service", 3), Edge("tests.x", "benchmarks.chaos", 4)]
    assert _added(outside_imports, edges, bad) == {
        "lab.chaos:3 imports tests.broker.service",
        "tests.x:4 imports benchmarks.chaos",
    }
