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
    "vision": ("worlds", "trials", "pybullet"),
    "controllers": ("worlds", "trials", "pybullet", "robots", "vision"),
    "robots": ("worlds", "trials", "vision", "controllers"),
    "worlds": ("trials", "vision", "controllers"),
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
