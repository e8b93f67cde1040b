"""Every relative link and image in the README and the manual (docs/) points to a file that
exists, so the front door and the manual stay navigable as files move."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _relative_links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:|#", t)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page: Path) -> None:
    missing = [t for t in _relative_links(page)
               if not (page.parent / t.split("#")[0]).exists()]
    assert not missing, f"{page.relative_to(ROOT)} links to missing files: {missing}"


def test_the_readme_is_the_front_door_and_links_every_manual_page() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    linked = set(_relative_links(ROOT / "README.md"))
    pages = {f"docs/{p.name}" for p in PAGES[1:] if p.name != "README.md"}
    assert pages <= linked, f"manual pages the README does not link: {sorted(pages - linked)}"


def test_a_broken_link_is_caught(tmp_path: Path) -> None:
    page = tmp_path / "x.md"
    page.write_text("see [here](nowhere.md) and ![fig](img/a.png) and [web](https://a.b)\n")
    assert _relative_links(page) == ["nowhere.md", "img/a.png"]
