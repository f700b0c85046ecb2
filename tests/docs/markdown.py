"""Reading the project's Markdown as a forge renders it: headings, their anchors, links.

Anchors follow GitHub's rule (lowercase; every character but letters, digits, ``_``, ``-`` and
spaces dropped; spaces become ``-``; a repeated heading gets ``-1``, ``-2``). Pages keep their
headings unique and free of ``--`` so that GitLab and Gitea, which collapse hyphens, agree.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from tests.conftest import REPO

README = REPO / "README.md"
DOCS = REPO / "docs"

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", flags=re.M | re.S)
_HEADING = re.compile(r"^(#{1,6})[ \t]+(.+?)[ \t]*$", flags=re.M)
_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
_CODE_SPAN = re.compile(r"`[^`\n]*`")


def pages() -> list[Path]:
    """README.md and every page under docs/."""
    return [README, *sorted(DOCS.rglob("*.md"))]


def _blank(pattern: re.Pattern[str], text: str) -> str:
    """``text`` with every match of ``pattern`` replaced by spaces (newlines kept), so offsets
    into the result are offsets into ``text``."""
    return pattern.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)


def prose(path: Path) -> str:
    """The page with its fenced code blocks blanked (``#`` and ``[x](y)`` there are not
    Markdown); offsets are those of the file."""
    return _blank(_FENCE, path.read_text(encoding="utf-8"))


def headings(path: Path) -> list[str]:
    return [m.group(2) for m in _HEADING.finditer(prose(path))]


def github_anchor(heading: str) -> str:
    text = heading.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> list[str]:
    """The anchors of ``path``'s headings in order, repeated ones suffixed as GitHub does."""
    seen: dict[str, int] = {}
    out = []
    for h in headings(path):
        a = github_anchor(h)
        n = seen.get(a, 0)
        seen[a] = n + 1
        out.append(a if n == 0 else f"{a}-{n}")
    return out


@dataclass(frozen=True)
class Link:
    page: Path
    target: str

    @property
    def external(self) -> bool:
        return re.match(r"^[a-z][a-z0-9+.-]*:", self.target) is not None

    def resolve(self) -> tuple[Path, str]:
        """The file the link points at and its anchor ('' for none)."""
        path, _, anchor = self.target.partition("#")
        return (self.page.parent / path).resolve() if path else self.page, anchor


def links(path: Path) -> list[Link]:
    """Inline links and images of ``path`` outside code (fenced blocks and code spans)."""
    text = _blank(_CODE_SPAN, prose(path))
    return [Link(path, m.group(1)) for m in _LINK.finditer(text)]


def section(path: Path, heading: str) -> str:
    """The file's text under ``heading`` (code blocks included) up to the next heading of the
    same or a higher level."""
    raw = path.read_text(encoding="utf-8")
    found = [m for m in _HEADING.finditer(prose(path))]
    for i, m in enumerate(found):
        if m.group(2) == heading:
            level = len(m.group(1))
            end = next((n.start() for n in found[i + 1 :] if len(n.group(1)) <= level), len(raw))
            return raw[m.end() : end]
    raise AssertionError(f"{path.relative_to(REPO)} has no heading {heading!r}")
