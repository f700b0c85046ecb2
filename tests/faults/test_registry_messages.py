"""Fault suite: a wrong ``--db`` gets a message that says what is wrong and how to fix it.

Before, a malformed URL was an "internal error" (exit 3) and a SQLite path that does not exist
said "run `calwatch db upgrade`" even when its folder did not exist either.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.helpers import calwatch

READS = (["status"], ["list"], ["db", "current"], ["db", "upgrade"])


@pytest.mark.parametrize(
    "url",
    ["garbage", "postgresql://ops:s3cret@db.local:notaport/calwatch", "sqlite//x.db", "://"],
)
def test_a_malformed_url_says_so_redacted_with_the_forms_expected(url: str) -> None:
    """Fault: ``--db`` that is not a URL (no scheme, a port that is not a number). Must hold:
    exit 1 (not 3) with one line saying the URL is malformed, the password hidden, and the
    forms expected."""
    for args in READS:
        r = calwatch("--db", url, *args)
        assert r.code == 1, (args, r.err)
        assert r.err.startswith("calwatch: error: malformed database URL"), (args, r.err)
        assert "expected sqlite:///PATH" in r.err and "postgresql+psycopg://" in r.err
        assert "s3cret" not in r.err and "internal error" not in r.err
        assert len(r.err.splitlines()) == 1


def test_a_missing_file_names_it_and_the_command_that_creates_it(tmp_path: Path) -> None:
    """Fault: ``--db sqlite:///DIR/nope.db`` where DIR exists but the file does not. Must hold:
    exit 1 saying the file does not exist and that ``calwatch --db URL db upgrade`` creates a
    new registry; that command then does, and the read works."""
    url = f"sqlite:///{tmp_path}/nope.db"
    r = calwatch("--db", url, "status")
    assert r.code == 1
    assert f"the file {tmp_path}/nope.db does not exist" in r.err, r.err
    assert f"`calwatch --db {url} db upgrade` creates a new registry" in r.err
    assert "not migrated" not in r.err and not (tmp_path / "nope.db").exists()
    assert calwatch("--db", url, "db", "upgrade").code == 0
    assert calwatch("--db", url, "status").code == 0


def test_a_missing_folder_is_named_as_the_folder(tmp_path: Path) -> None:
    """Fault: ``--db sqlite:///DIR/sub/r.db`` where not even ``DIR/sub`` exists. Must hold:
    exit 1 saying the folder does not exist (``mkdir -p`` it, then ``db upgrade``), and
    ``db upgrade`` says the same instead of creating folders from a typo."""
    folder = tmp_path / "sub"
    url = f"sqlite:///{folder}/r.db"
    r = calwatch("--db", url, "list")
    assert r.code == 1
    assert f"the folder {folder} does not exist" in r.err, r.err
    assert f"`mkdir -p {folder}`, then run `calwatch db upgrade`" in r.err
    assert f"`calwatch --db {url} db upgrade` creates a new registry" in r.err
    r = calwatch("--db", url, "db", "upgrade")
    assert r.code == 1 and f"folder {folder} does not exist: create it first" in r.err, r.err
    assert not folder.exists()
