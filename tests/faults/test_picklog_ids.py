"""Fault: control characters in ids. A newline, NUL or tab in ``pick_id`` (or the camera, part)
is refused at the HTTP and in-process boundary; an id that an older calwatch stored anyway is
rendered escaped by ``review list`` (one pick, one line)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import insert

from monitor.picklog import InvalidPick
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks
from tests.cli.helpers import calwatch
from tests.faults.picklog_kit import ingest, record
from tests.monitor.cellkit import migrated_sqlite
from tests.monitor.picklog import synth


@pytest.mark.parametrize("bad", ["a\nb", "nul\x00", "tab\there", "esc\x1b[31m"])
def test_control_characters_in_ids_are_refused(tmp_path: Path, bad: str) -> None:
    """Fault: POST a pick whose id (or part) holds a control character. Holds: 422 naming the
    field and the character; the in-process Pick refuses it too."""
    with ingest(tmp_path) as ing:
        for field in ("pick_id", "part"):
            r = ing.post(record(1, **{field: bad}))
            assert r.status_code == 422, r.text
            assert field in r.text and "control character" in r.text, r.text
        assert ing.post(record(2)).status_code == 202
    p = synth.pick(0, np.random.default_rng(0), with_frame=False)
    with pytest.raises(InvalidPick, match="control character"):
        dataclasses.replace(p, pick_id=bad)


def test_review_list_escapes_control_characters_of_old_rows(tmp_path: Path) -> None:
    """Fault: the index holds a pick id with a newline and one with an ANSI escape (stored by an
    older calwatch). Holds: ``review list`` prints each pick on one line, the characters
    escaped (``\\n``, ``\\x1b``); ``--json`` keeps the stored value exactly."""
    url = migrated_sqlite(tmp_path / "c.db")
    engine = make_engine(url)
    rows = [("good-1", 0), ("old\nforged row", 1), ("ansi\x1b[2J", 2)]
    with engine.begin() as conn:
        for pick_id, i in rows:
            conn.execute(
                insert(picks).values(
                    pick_id=pick_id,
                    camera="cam0",
                    time_ns=synth.T0_NS + i,
                    outcome="success",
                    inliers=4,
                    file=str(tmp_path / "picks-x.mcap"),
                    sequence=i + 1,
                )
            )
    engine.dispose()
    r = calwatch("--db", url, "review", "list")
    assert r.code == 0, r.err
    lines = r.out.strip("\n").splitlines()
    body = [ln for ln in lines if "cam0" in ln]
    assert len(body) == 3 and len(lines) <= 5, r.out
    assert any("old\\nforged row" in ln for ln in body)
    assert any("ansi\\x1b[2J" in ln for ln in body)
    assert "\x1b" not in r.out
    js = calwatch("--db", url, "review", "list", "--json")
    assert "old\\nforged row" in js.out  # JSON's own escape of the exact stored value
