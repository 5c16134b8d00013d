"""Every relative link in the README and docs/ points at a file of the repository and, when it names
a section, at a heading of that file (GitHub's anchors), so pages can move without leaving dead links."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^\s*```")


def anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation but hyphens and underscores
    dropped, spaces as hyphens."""
    text = heading.strip().lstrip("#").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _prose(path: Path) -> list[tuple[int, str]]:
    """(line number, line) of ``path`` outside fenced code blocks."""
    out, in_code = [], False
    for no, line in enumerate(path.read_text().splitlines(), 1):
        if _FENCE.match(line):
            in_code = not in_code
        elif not in_code:
            out.append((no, line))
    return out


def _anchors(path: Path) -> set[str]:
    return {anchor(line) for _, line in _prose(path) if line.startswith("#")}


def _links() -> list[tuple[str, Path, str]]:
    out = []
    for path in DOCS:
        for no, line in _prose(path):
            for target in _LINK.findall(line):
                if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                    continue
                out.append((f"{path.relative_to(ROOT)}:{no}", path, target))
    return out


LINKS = _links()


def test_the_anchor_rule_matches_github() -> None:
    assert anchor("### Speed: where the bars stand") == "speed-where-the-bars-stand"
    assert anchor("## Re-deciding while driving, and ending goals that were seen") == (
        "re-deciding-while-driving-and-ending-goals-that-were-seen"
    )
    assert anchor("# The learned selector (`learned`, `explorl.rl.learned`)") == (
        "the-learned-selector-learned-explorlrllearned"
    )
    assert len(LINKS) >= 50


@pytest.mark.parametrize(("where", "path", "target"), LINKS, ids=[w for w, _, _ in LINKS])
def test_relative_link_resolves(where: str, path: Path, target: str) -> None:
    file_part, _, section = target.partition("#")
    dest = (path.parent / file_part).resolve() if file_part else path
    assert dest.exists(), f"{where}: {target} names no file"
    if section and dest.suffix == ".md":
        assert section in _anchors(dest), f"{where}: {target} names no heading of {dest.name}"
