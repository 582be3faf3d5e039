"""Every relative link of the README and docs/ points at a file of the repository, and every
page of docs/ is linked from the README or another page (a clone has nothing else to read)."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)\s]*)?\)")


def _links(page: Path) -> list[str]:
    return [m.group(1) for m in LINK.finditer(page.read_text(encoding="utf-8"))
            if not m.group(1).startswith(("http://", "https://", "mailto:"))]


def test_every_relative_link_resolves() -> None:
    broken = [f"{p.relative_to(REPO)} -> {t}" for p in PAGES for t in _links(p)
              if not (p.parent / t).exists()]
    assert not broken, broken


def test_every_docs_page_is_linked() -> None:
    linked = {(p.parent / t).resolve() for p in PAGES for t in _links(p)}
    orphans = [p.name for p in PAGES[1:] if p.resolve() not in linked]
    assert not orphans, orphans
