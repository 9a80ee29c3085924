"""No import circles anywhere in ridelab (issue 28).

The graph is grimp's (the one ``lint-imports`` checks): one node per module, a package's
``__init__`` included, one edge per import statement wherever it stands (inside a function,
under ``TYPE_CHECKING``). A package ``__init__`` that imports its own modules to re-export
them is no circle by itself; it becomes one when something below it imports the package
back (``controllers/__init__ -> _registry -> _robust -> simulation/_linear ->
controllers/__init__`` was one), and those are the ones this test finds, that the
``acyclic`` contract (siblings only) does not.
"""

from __future__ import annotations

import warnings
from collections import deque
from collections.abc import Iterable, Mapping

import grimp
import pytest

PACKAGE = "ridelab"

# Circles known and not yet cut, each with where it is being cut. Only exactly such a circle
# passes (one that grows is new); an entry that no longer is one is warned about: delete it.
ALLOWED_CYCLES: dict[frozenset[str], str] = {
    # none: the last two (studies._spec <-> _expand, envs <-> envs._evaluate) were cut in
    # issue 28. A new entry needs the issue that cuts it, as its value.
}


def import_graph() -> dict[str, set[str]]:
    """``{module: modules it imports}`` over ridelab's own modules."""
    graph = grimp.build_graph(PACKAGE, include_external_packages=False, cache_dir=None)
    return {m: set(graph.find_modules_directly_imported_by(m)) for m in graph.modules}


def cycles(graph: Mapping[str, Iterable[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (or a module importing
    itself): every circle lies inside one (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                members = set()
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    members.add(m)
                    if m == node:
                        break
                if len(members) > 1 or node in graph[node]:
                    found.append(frozenset(members))
    return found


def one_circle(graph: Mapping[str, Iterable[str]], members: frozenset[str]) -> list[str]:
    """A shortest circle through the first of ``members`` (breadth-first, inside them)."""
    start = min(members)
    came_from: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for child in sorted(graph[node]):
            if child == start:
                path = [node]
                while path[-1] != start:
                    path.append(came_from[path[-1]])
                return [start, *reversed(path[:-1]), start]
            if child in members and child not in came_from:
                came_from[child] = node
                queue.append(child)
    raise AssertionError(f"no circle through {start}")


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph()


def test_no_import_cycles(graph: dict[str, set[str]]) -> None:
    found = cycles(graph)
    for gone in sorted(sorted(c) for c in set(ALLOWED_CYCLES) - set(found)):
        # a warning, not a failure: the restructures that cut them land in any order
        warnings.warn(f"no longer a circle, delete it from ALLOWED_CYCLES: {gone}", stacklevel=1)
    unexpected = [c for c in found if c not in ALLOWED_CYCLES]
    shown = "\n".join(
        f"{' -> '.join(one_circle(graph, c))}   (all in the circle: {', '.join(sorted(c))})"
        for c in unexpected
    )
    assert unexpected == [], f"import circles in {PACKAGE}:\n{shown}"


def test_the_graph_sees_lazy_and_type_only_imports(graph: dict[str, set[str]]) -> None:
    """The premise of the test above: an import inside a function and one under
    TYPE_CHECKING are edges (the two ways the controllers' circles were hidden)."""
    # `from ridelab.synthesis import load_or_design` inside design_gain()
    assert "ridelab.synthesis" in graph["ridelab.controllers._design_gain"]
    # `from ridelab.sensors import SensorNoise` under TYPE_CHECKING
    assert "ridelab.sensors" in graph["ridelab.controllers._base"]


def test_cycles_finds_a_circle_through_a_package_init() -> None:
    """The finder on a made-up graph with the shape of issue 28's circle, a tail into it,
    a self-import and an acyclic part."""
    g = {
        "p": {"p._registry", "p._base"},
        "p._registry": {"p._robust"},
        "p._robust": {"q._linear", "p._base"},
        "q._linear": {"p"},
        "p._base": set(),
        "tail": {"p"},
        "selfish": {"selfish"},
    }
    found = cycles(g)
    assert sorted(map(sorted, found)) == [
        ["p", "p._registry", "p._robust", "q._linear"],
        ["selfish"],
    ]
    circle = one_circle(g, frozenset({"p", "p._registry", "p._robust", "q._linear"}))
    assert circle == ["p", "p._registry", "p._robust", "q._linear", "p"]
