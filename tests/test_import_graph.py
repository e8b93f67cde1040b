"""The one-way flow of imports: perception and control never reach into the simulator.

Every ``import`` and ``from ... import`` in the package's modules (lazy ones inside functions
included) is read with ``ast``; the test names the module and line of a forbidden import.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FORBIDDEN = {
    "contract": ("robots", "worlds", "controllers", "vision", "trials", "pybullet"),
    "vision": ("worlds", "trials", "pybullet"),
    "controllers": ("worlds", "trials", "pybullet", "robots", "vision"),
    "robots": ("worlds", "trials", "vision", "controllers"),
    "worlds": ("trials", "vision", "controllers"),
    "pathstats": ("pybullet", "robots", "worlds", "controllers", "vision", "trials"),
}


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, top-level module) of every import in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name.split(".")[0]) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module.split(".")[0]))
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_nothing_above_it(package: str) -> None:
    bad = [f"{p.relative_to(ROOT)}:{line} imports {mod}"
           for p in sorted((ROOT / package).rglob("*.py"))
           for line, mod in imports_of(p) if mod in FORBIDDEN[package]]
    assert not bad, bad


def test_the_reader_sees_lazy_imports(tmp_path: Path) -> None:
    f = tmp_path / "m.py"
    f.write_text("import numpy as np\ndef g():\n    from worlds.scene import build_scene\n")
    assert imports_of(f) == [(1, "numpy"), (3, "worlds")]


PACKAGES = ("robots", "worlds", "controllers", "vision", "trials", "contract", "pathstats")


def module_graph() -> dict[str, set[str]]:
    """Module name -> the project modules it imports (lazy and ``TYPE_CHECKING`` ones
    included; ``from p import m`` counts as importing ``p.m`` when ``m`` is a module)."""
    files = {".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p
             for pkg in PACKAGES if (ROOT / pkg).is_dir() for p in (ROOT / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name in files}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in files:
                subs = {f"{node.module}.{a.name}" for a in node.names} & files.keys()
                deps |= subs or {node.module}
        graph[name] = deps - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles() -> None:
    assert cycles(module_graph()) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
