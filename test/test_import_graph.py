# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The package's import graph has no cycles: each module can be read after those it uses.

Read from the source with ``ast``: every import statement, also those inside functions,
except the ones under ``if TYPE_CHECKING:`` (annotations only, never run).
"""

from __future__ import annotations

import ast
import textwrap

from nodes_support import REPO

PACKAGE = REPO / "uav_ls_rl"


def module_name(path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(tree: ast.AST, known: set[str]) -> set[str]:
    """The package modules a module's code imports (``from pkg import mod`` counts mod)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            skip |= {id(inner) for branch in node.body for inner in ast.walk(branch)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
    return found & known


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def package_graph(files: dict[str, str]) -> dict[str, set[str]]:
    known = set(files)
    return {name: imported(ast.parse(source), known) - {name} for name, source in files.items()}


def test_the_package_has_no_import_cycle():
    files = {module_name(p): p.read_text() for p in PACKAGE.rglob("*.py")}
    assert {"uav_ls_rl.dqn", "uav_ls_rl.curriculum", "uav_ls_rl.scenario"} <= set(files)
    assert cycles(package_graph(files)) == []


def test_the_check_sees_a_cycle_through_a_lazy_import():
    files = {
        "pkg.a": "from pkg import b\n",
        "pkg.b": textwrap.dedent("""
            def later():
                import pkg.c
            """),
        "pkg.c": textwrap.dedent("""
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                from pkg.b import later
            from pkg.a import thing
            """),
        "pkg.d": textwrap.dedent("""
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                from pkg.a import thing
            """),
    }
    assert cycles(package_graph(files)) == [["pkg.a", "pkg.b", "pkg.c"]]
