"""No import cycle inside ``crossover_twin``, between modules or between packages.

An edge A → B is any import of B that runs in A: at the top of the module or inside a function
(an import deferred into a function hides a cycle, it does not remove it). Imports under
``if TYPE_CHECKING:`` never run and are not edges. A package-level edge joins the units the two
modules belong to: a subpackage of ``core`` (``core.track``, ``core.solver``, ...) or a module
directly in ``core`` (``core.scenario``, ``core.degradation``, ...), and outside ``core`` the
top-level package (``io``, ``nodes``, ``analysis``, ``cli``).
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "crossover_twin"

KNOWN_PACKAGE_CYCLES: dict[frozenset[str], str] = {
    frozenset({"crossover_twin.analysis", "crossover_twin.cli"}):
        "analysis/sweep.py calls cli/campaign.py",
}
"""Package cycles still to be broken, each with the import that closes it. The test fails if
one is no longer a cycle, so the list can only shrink."""


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def import_edges(root: Path) -> dict[str, set[str]]:
    """Module → the package's modules it imports at run time (see the module docstring)."""
    files = {_module_name(p, root): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for mod, path in files.items():
        pkg = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        out: set[str] = set()

        def visit(node: ast.AST, pkg: list[str] = pkg, out: set[str] = out) -> None:
            for ch in ast.iter_child_nodes(node):
                if isinstance(ch, ast.If) and _is_type_checking(ch):
                    for c in ch.orelse:
                        visit(c)
                    continue
                if isinstance(ch, ast.Import):
                    out.update(a.name for a in ch.names)
                elif isinstance(ch, ast.ImportFrom):
                    base = ch.module or ""
                    if ch.level:
                        head = pkg[: len(pkg) - ch.level + 1]
                        base = ".".join(head + ([base] if base else []))
                    for a in ch.names:
                        full = f"{base}.{a.name}"
                        out.add(full if full in files else base)
                visit(ch)

        visit(ast.parse(path.read_text(encoding="utf-8")))
        graph[mod] = {t for t in out if t in files and t != mod}
    return graph


def unit_of(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:3] if len(parts) > 2 and parts[1] == "core" else parts[:2])


def strongly_connected(graph: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[set[str]] = []
    counter = 0
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        comps.append(comp)
    return comps


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for a, targets in graph.items():
        for b in targets:
            if unit_of(a) != unit_of(b):
                out.setdefault(unit_of(a), set()).add(unit_of(b))
    return out


def test_no_module_imports_itself_through_others() -> None:
    cycles = strongly_connected(import_edges(PKG))
    assert not cycles, "import cycles between modules: " + "; ".join(" ↔ ".join(sorted(c)) for c in cycles)


def test_no_package_cycle_beyond_the_known_ones() -> None:
    cycles = [frozenset(c) for c in strongly_connected(package_graph(import_edges(PKG)))]
    new = [c for c in cycles if c not in KNOWN_PACKAGE_CYCLES]
    assert not new, "import cycles between packages: " + "; ".join(" ↔ ".join(sorted(c)) for c in new)
    gone = [c for c in KNOWN_PACKAGE_CYCLES if c not in cycles]
    assert not gone, f"no longer a cycle, remove it from KNOWN_PACKAGE_CYCLES: {gone}"


def test_the_checker_sees_deferred_imports_and_ignores_type_checking(tmp_path: Path) -> None:
    root = tmp_path / "pkg"
    (root / "sub").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "sub" / "__init__.py").write_text("")
    (root / "a.py").write_text("from pkg.b import f\n")
    (root / "b.py").write_text("def f():\n    from pkg import a\n    return a\n")
    (root / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import d\n")
    (root / "d.py").write_text("from . import c\n")
    (root / "sub" / "e.py").write_text("from ..a import f\n")
    g = import_edges(root)
    assert g["pkg.b"] == {"pkg.a"} and g["pkg.d"] == {"pkg.c"} and g["pkg.c"] == set()
    assert g["pkg.sub.e"] == {"pkg.a"}
    assert [sorted(c) for c in strongly_connected(g)] == [["pkg.a", "pkg.b"]]
