"""The house without circles (issue 22): the import graph of ``meshverify`` and ``fem_reference``,
read from the source with ``ast``, has no circle, and no arrow runs against the layers.

Every ``import`` and ``from ... import`` anywhere in a module counts, inside functions and under
``if TYPE_CHECKING:`` too (a circle that only closes at run time, or only for a type checker, is
still a circle). ``from .x import y`` is an arrow to module ``x.y`` when that is a module, else to
``x``; a package's ``__init__`` is the package. Imports by string (``import_module``, entry
points: the registries loading their plug-ins) are not arrows.

The layers: a method (``meshverify.rk``, ``.sph``, ``.pd``, ``fem_reference``) imports no problem
of the library (``meshverify.problems``: what methods and problems share lives in neutral modules,
``meshverify.problem`` for the base classes and the registry, ``meshverify.indicators`` for shared
measures); a problem imports no method; ``meshverify.norms`` does not import the problem library;
methods do not import each other; only ``fem_reference`` imports scikit-fem. Circles are looked for
between modules and between packages (``meshverify.rk`` as one node, ``fem_reference`` as one node).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ROOTS = {"meshverify": REPO / "src" / "meshverify", "fem_reference": REPO / "fem_reference"}

METHODS = ("meshverify.rk", "meshverify.sph", "meshverify.pd", "fem_reference")
PROBLEM_LIBRARY = "meshverify.problems"

def _modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the two packages (a package's __init__ under the package's name)."""
    out = {}
    for top, root in ROOTS.items():
        for path in sorted(root.rglob("*.py")):
            parts = [top, *path.relative_to(root).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _arrows(name: str, path: Path, modules: dict[str, Path]) -> tuple[set[str], set[str]]:
    """(modules of ours that ``name`` imports, top-level names of the other packages it imports)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    ours, theirs = set(), set()

    def add(target: str) -> None:
        while target and target not in modules and "." in target:  # a name from a module: the module
            target = target.rpartition(".")[0]
        if target in modules:
            if target != name:
                ours.add(target)
        else:
            theirs.add(target.partition(".")[0])

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            for alias in node.names:
                sub = f"{origin}.{alias.name}"
                add(sub if sub in modules else origin)
    return ours, theirs


@pytest.fixture(scope="module")
def house() -> dict[str, tuple[set[str], set[str]]]:
    """Module -> (its arrows to our modules, the outside packages it imports)."""
    modules = _modules()
    return {name: _arrows(name, path, modules) for name, path in modules.items()}


def _unit(name: str, names: set[str]) -> str:
    """The package node of a module: its first-level subpackage (meshverify.rk), fem_reference, or itself."""
    if name.startswith("fem_reference"):
        return "fem_reference"
    parts = name.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 and ".".join(parts[:2]) in names else name


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan, iteratively), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for nxt in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph[nxt]))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        component.append(top)
                        if top == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return found


def _a_circle(component: list[str], graph: dict[str, set[str]]) -> str:
    """One circle through the first node of a component, as 'a -> b -> ... -> a' (breadth first)."""
    start, inside = component[0], set(component)
    came = {start: None}
    queue = [start]
    while queue:
        node = queue.pop(0)
        for nxt in sorted(graph[node] & inside):
            if nxt == start:
                path = [node]
                while came[path[-1]] is not None:
                    path.append(came[path[-1]])
                return " -> ".join([*reversed(path), start])
            if nxt not in came:
                came[nxt] = node
                queue.append(nxt)
    return " <-> ".join(component)


def _check_circles(graph: dict[str, set[str]], level: str) -> None:
    bad = [f"{_a_circle(c, graph)}   (all of: {', '.join(c)})" for c in _circles(graph)]
    assert not bad, f"import circles between {level}:\n  " + "\n  ".join(bad)


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _family(name: str) -> str | None:
    return next((m for m in METHODS if _under(name, m)), None)


def test_no_circle_between_modules(house):
    """No module reaches itself through its imports."""
    graph = {name: ours for name, (ours, _) in house.items()}
    _check_circles(graph, "modules")


def test_no_circle_between_packages(house):
    """No package (meshverify.rk, meshverify.integration, ..., fem_reference as one node each) reaches
    itself through the imports of its modules."""
    names = set(house)
    graph: dict[str, set[str]] = {}
    for name, (ours, _) in house.items():
        unit = _unit(name, names)
        graph.setdefault(unit, set()).update(u for u in (_unit(t, names) for t in ours) if u != unit)
    _check_circles(graph, "packages")


def test_no_arrow_against_the_layers(house):
    """Methods import no problem of the library, problems no method, the norms no problem, methods not
    each other; only fem_reference imports scikit-fem."""
    bad = []
    for name, (ours, theirs) in sorted(house.items()):
        family = _family(name)
        for target in sorted(ours):
            why = None
            if family and _under(target, PROBLEM_LIBRARY):
                why = "a method imports a problem of the library (share it through a neutral module)"
            elif _under(name, PROBLEM_LIBRARY) and _family(target):
                why = "a problem imports a method's internals (share it through a neutral module)"
            elif name == "meshverify.norms" and _under(target, PROBLEM_LIBRARY):
                why = "the norms import the problem library (meshverify.problem has the base class)"
            elif family and _family(target) not in (None, family):
                why = "a method imports another method"
            if why is not None:
                bad.append(f"{name} -> {target}: {why}")
        if "skfem" in theirs and not _under(name, "fem_reference"):
            bad.append(f"{name} -> skfem: only fem_reference imports scikit-fem")
    assert not bad, "arrows against the layers:\n  " + "\n  ".join(bad)


def test_the_graph_sees_every_kind_of_import(tmp_path, monkeypatch):
    """The reader counts imports in functions and under TYPE_CHECKING, resolves ``from . import x`` to
    module x and a package's own name to its __init__, and finds the circle they close."""
    pkg = tmp_path / "toy"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from . import a\n")
    (pkg / "a.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .sub.b import B\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("def f():\n    from .. import c\n    import numpy\n")
    (pkg / "c.py").write_text("from . import __version__\n")  # a name of the package: its __init__
    monkeypatch.setitem(ROOTS, "meshverify", pkg)
    monkeypatch.delitem(ROOTS, "fem_reference")
    modules = _modules()
    graph = {name: _arrows(name, path, modules)[0] for name, path in modules.items()}
    assert graph == {"meshverify": {"meshverify.a"}, "meshverify.a": {"meshverify.sub.b"}, "meshverify.sub": set(),
                     "meshverify.sub.b": {"meshverify.c"}, "meshverify.c": {"meshverify"}}
    assert _arrows("meshverify.sub.b", modules["meshverify.sub.b"], modules)[1] == {"numpy"}
    (circle,) = _circles(graph)
    assert circle == ["meshverify", "meshverify.a", "meshverify.c", "meshverify.sub.b"]
    assert _a_circle(circle, graph) == "meshverify -> meshverify.a -> meshverify.sub.b -> meshverify.c -> meshverify"
