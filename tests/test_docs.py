"""The documentation's links and the code's citations of the design notes resolve."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), ROOT / "meshes" / "README.md"]
DESIGN = ROOT / "docs" / "design.md"

# [text](target) and ![alt](target), outside code; the target ends at whitespace or ")"
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", flags=re.M | re.S)
CODE = re.compile(r"`[^`\n]*`")


def _anchors(page: Path) -> set[str]:
    """GitHub's heading ids: lower case, punctuation dropped, spaces to hyphens, repeats numbered."""
    seen: dict[str, int] = {}
    for heading in re.findall(r"^#+ (.+)$", FENCE.sub("", page.read_text()), flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        if count:
            seen[f"{slug}-{count}"] = 1
    return set(seen)


def _links(page: Path) -> list[str]:
    text = CODE.sub("", FENCE.sub("", page.read_text()))
    return [target for target in LINK.findall(text) if not re.match(r"[a-z]+:", target)]


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page: Path) -> None:
    for target in _links(page):
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        assert linked.exists(), f"{target} (from {page.name})"
        assert linked.is_relative_to(ROOT), f"{target} leaves the repository"
        if anchor and linked.suffix == ".md":
            assert anchor in _anchors(linked), f"{target}: no heading with that id"


def test_design_citations_name_a_section() -> None:
    # docstrings cite the design notes as "docs/design.md §1.6": section 1, item 6
    numbers = {m.group(1) for m in re.finditer(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", DESIGN.read_text(), flags=re.M)}
    found = [
        (path.relative_to(ROOT).as_posix(), m.group(0), m.group(1))
        for folder in ("rfvol", "service")
        for path in sorted((ROOT / folder).rglob("*.py"))
        for m in re.finditer(r"(?:DESIGN|docs/design\.md) §(\d+(?:\.\d+)?)", path.read_text())
    ]
    assert found, "no citation found: has the wording changed?"
    assert not [(path, text) for path, text, _ in found if not text.startswith("docs/design.md")], (
        "cite docs/design.md §, the file"
    )
    assert not {(path, number) for path, _, number in found if number not in numbers}
