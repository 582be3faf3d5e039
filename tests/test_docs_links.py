"""Every relative link of the README and docs/ points at a file of the repository, and at a
heading of it when the link names one (``page.md#anchor``, also ``#anchor`` within a page);
every page of docs/ is linked from the README or another page (a clone has nothing else to
read).

Anchors are GitHub's: the heading's text lower-cased, every character that is not a letter,
digit, space, ``-`` or ``_`` removed, spaces made ``-``; a repeated heading gets ``-1``,
``-2``... (the rule of GitHub's Markdown renderer, github/cmark-gfm's ``anchor`` filter as
documented in "Basic writing and formatting syntax: Section links", docs.github.com).
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]*)(#[^)\s]*)?\)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
FENCE = re.compile(r"^\s*(```|~~~)")


def _links(page: Path) -> list[tuple[str, str]]:
    """(target, anchor) of every relative link; target '' is the page itself."""
    return [(m.group(1), (m.group(2) or "")[1:])
            for m in LINK.finditer(page.read_text(encoding="utf-8"))
            if not m.group(1).startswith(("http://", "https://", "mailto:"))]


def slug(heading: str) -> str:
    """GitHub's anchor of a heading's text (module docstring), before de-duplication."""
    text = re.sub(r"`|\*\*|__|\[([^\]]*)\]\([^)]*\)", lambda m: m.group(1) or "", heading)
    text = "".join(c for c in text.lower() if c.isalnum() or c in " -_")
    return text.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    """Every anchor of a page's headings (fenced code skipped), duplicates numbered."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    fenced = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        m = None if fenced else HEADING.match(line)
        if m is None:
            continue
        s = slug(m.group(2))
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    return out


def test_slug_follows_githubs_rule() -> None:
    # examples worked by GitHub's rule (module docstring)
    assert slug("Section links") == "section-links"
    assert slug("The winds below the sonde (`ground.predict.below`)") == \
        "the-winds-below-the-sonde-groundpredictbelow"
    assert slug("A/m = A*/m*: the scale") == "am--am-the-scale"
    assert slug("How good: **measured**") == "how-good-measured"


def test_every_relative_link_resolves() -> None:
    broken = [f"{p.relative_to(REPO)} -> {t}" for p in PAGES for t, _ in _links(p)
              if t and not (p.parent / t).exists()]
    assert not broken, broken


def test_every_anchor_names_a_heading() -> None:
    broken = []
    for p in PAGES:
        for t, a in _links(p):
            target = (p.parent / t) if t else p
            if a and target.suffix == ".md" and target.exists() and a not in anchors(target):
                broken.append(f"{p.relative_to(REPO)} -> {t}#{a}")
    assert not broken, broken


def test_every_docs_page_is_linked() -> None:
    linked = {(p.parent / t).resolve() for p in PAGES for t, _ in _links(p) if t}
    orphans = [p.name for p in PAGES[1:] if p.resolve() not in linked]
    assert not orphans, orphans
