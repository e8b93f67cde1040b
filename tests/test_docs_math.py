"""docs/math.md (the page the code cites) exists and names only code that exists.

Every dotted loomlab name written in backticks on the page (``vision.geometry.virtual_loom``,
``controllers.laws.Following``, ...) must resolve by import + getattr, so the page cannot drift
from the code silently.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "math.md"
ROOTS = ("robots", "vision", "controllers", "worlds", "trials")
# A dotted name starting with a loomlab package, not part of a path (``bench/trials.py``).
_ROOTS = "|".join(ROOTS)
_NAME = re.compile(rf"(?<![\w./-])(?:{_ROOTS})(?:\.[A-Za-z_]\w*)+(?![\w/])")
_FENCE = re.compile(r"^```.*?^```", re.S | re.M)
_SPAN = re.compile(r"`([^`\n]+)`")
LAST_HEADING = "## Vision-corrected pose (memory corrected by the images)"


def _text() -> str:
    return PAGE.read_text(encoding="utf-8")


def backticked_names(text: str) -> list[str]:
    """Dotted loomlab names inside inline code spans and fenced code blocks, in page order."""
    chunks = [m.group(0) for m in _FENCE.finditer(text)]
    chunks += _SPAN.findall(_FENCE.sub("", text))
    names: list[str] = []
    for chunk in chunks:
        for name in _NAME.findall(chunk):
            if not name.endswith(".py") and name not in names:
                names.append(name)
    return names


def _attribute(obj: object, attr: str) -> object:
    """``getattr``, also accepting a dataclass field that has no class attribute (a field with
    a ``default_factory`` exists only on instances)."""
    if isinstance(obj, type) and dataclasses.is_dataclass(obj) and not hasattr(obj, attr):
        for f in dataclasses.fields(obj):
            if f.name == attr:
                return f
    return getattr(obj, attr)


def resolve(name: str) -> object:
    """Import the longest importable module prefix of ``name``, then getattr the rest."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError as exc:
            # Only "this prefix is not a module" may be skipped, not a broken import inside it.
            if exc.name is None or not ".".join(parts[:cut]).startswith(exc.name):
                raise
            continue
        for attr in parts[cut:]:
            obj = _attribute(obj, attr)
        return obj
    raise ModuleNotFoundError(name)


def test_page_exists_and_ends_with_the_pose_section() -> None:
    assert PAGE.is_file(), f"{PAGE} is missing"
    text = _text()
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings and headings[-1] == LAST_HEADING


def test_page_names_no_machine_paths() -> None:
    found = re.findall(r"/(?:work|home|tmp|Users)/\S*", _text())
    assert not found, f"docs/math.md mentions absolute paths: {found}"


def test_extractor() -> None:
    text = ("`vision.geometry.loom` and `u = f(vision.view.CameraView.f)`, not `bench/trials.py`"
            " nor `trials.py`\n```\nx = robots.kinematics.step_arc(...)\n```\n")
    assert backticked_names(text) == [
        "robots.kinematics.step_arc", "vision.geometry.loom", "vision.view.CameraView.f"]


def test_page_cites_enough_code() -> None:
    assert len(backticked_names(_text())) >= 30


@pytest.mark.parametrize("name", backticked_names(_text()) if PAGE.is_file() else [])
def test_backticked_name_resolves(name: str) -> None:
    try:
        resolve(name)
    except (ImportError, AttributeError) as exc:
        pytest.fail(f"docs/math.md names `{name}`, which does not resolve: {exc}")
