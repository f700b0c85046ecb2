"""Every relative link of README.md and docs/ reaches a file and, with ``#anchor``, a heading
of that file; anchors are the same on every forge."""

from __future__ import annotations

from collections import Counter

from tests.conftest import REPO
from tests.docs.markdown import DOCS, README, Link, anchors, github_anchor, headings, links, pages


def _broken(link: Link) -> str | None:
    path, anchor = link.resolve()
    where = f"{link.page.relative_to(REPO)}: ({link.target})"
    if not path.exists():
        return f"{where} names a file that does not exist"
    if anchor and (path.suffix != ".md" or anchor not in anchors(path)):
        return f"{where}: {path.name} has no heading with anchor #{anchor}"
    return None


def test_every_relative_link_resolves() -> None:
    checked = [link for page in pages() for link in links(page) if not link.external]
    assert len(checked) > 50, "the link scan found almost no links: is the pattern broken?"
    broken = [b for link in checked if (b := _broken(link))]
    assert not broken, "\n".join(broken)


def test_links_stay_inside_the_repository() -> None:
    for page in pages():
        for link in links(page):
            if not link.external:
                path, _ = link.resolve()
                assert path.is_relative_to(REPO), f"{page.name}: {link.target} leaves the repo"


def test_anchors_agree_across_forges() -> None:
    """GitLab and Gitea collapse ``--`` and number repeats differently from GitHub: a page's
    headings are unique and their anchors have no double hyphen."""
    for page in pages():
        a = [github_anchor(h) for h in headings(page)]
        repeated = [x for x, n in Counter(a).items() if n > 1]
        assert not repeated, f"{page.name}: repeated headings {repeated}"
        doubled = [x for x in a if "--" in x]
        assert not doubled, f"{page.name}: anchors with '--' {doubled}"


def test_the_readme_links_every_reference_page() -> None:
    linked = {link.resolve()[0] for link in links(README)}
    unlinked = [p.name for p in sorted(DOCS.rglob("*.md")) if p.resolve() not in linked]
    assert not unlinked, f"README links no {unlinked}"
