"""Fault suite: the registry's history cannot be rewritten in the database, and a version
changed behind calwatch's back is detected when read and never served.

Each attack is raw SQL as a user with write access to the database would type it (the
``sqlite3`` shell, ``psql``), on both engines, outside calwatch's own engine and pragmas.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from sqlalchemy import create_engine, text

from monitor.check.calibration import load_snapshot
from registry.artefacts import canonical_json
from registry.errors import CorruptVersion
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.registry import factories as f
from tests.registry.dbs import snapshot

GUARDED = ("streams", "versions", "events", "checks")
KEYF = ["--camera", f.CAMERA, "--lens", f.LENS]


@contextmanager
def raw(url: str) -> Iterator[Any]:
    """A DB-API cursor outside calwatch (no foreign keys, no recursive triggers), committing."""
    if url.startswith("sqlite"):
        conn = sqlite3.connect(url.removeprefix("sqlite:///"), isolation_level=None)
        try:
            yield conn.cursor()
        finally:
            conn.close()
        return
    eng = create_engine(url)
    try:
        with eng.connect() as c:
            dbapi = c.connection.dbapi_connection
            assert dbapi is not None
            dbapi.autocommit = True  # type: ignore[attr-defined]
            yield dbapi.cursor()
    finally:
        eng.dispose()


def _refused(url: str, sql: str, params: tuple[Any, ...] = ()) -> str:
    """Run ``sql``; return the database's refusal (the test fails if it was accepted)."""
    with raw(url) as cur:
        try:
            cur.execute(sql.replace("?", "%s") if not url.startswith("sqlite") else sql, params)
        except (sqlite3.DatabaseError, Exception) as exc:  # psycopg's errors are its own tree
            return str(exc)
    raise AssertionError(f"the database accepted: {sql}")


@contextmanager
def _registry(url: str) -> Iterator[Registry]:
    """Intrinsics v1 and hand-eye v1 (X.t.x 0.05 m) and v2 (0.06 m, active)."""
    with Registry.open(url) as reg:
        reg.register(f.intrinsics())
        reg.register(f.hand_eye(tx=0.05))
        reg.register(f.hand_eye(tx=0.06))
        yield reg


def _moved_body(url: str) -> tuple[int, str]:
    """Hand-eye version 1's id and its body with X moved by 100 mm (the old hash kept)."""
    with raw(url) as cur:
        cur.execute("SELECT id, body FROM versions WHERE version = 1 AND body LIKE '%hand-eye%'")
        vid, body = cur.fetchone()
    doc = json.loads(body)
    doc["payload"]["transform"]["matrix"][0][3] += 0.1
    return int(vid), canonical_json(doc)


def test_insert_or_replace_cannot_rewrite_a_version_or_backdate_an_event(
    migrated_url: str,
) -> None:
    """Fault: SQLite ``INSERT OR REPLACE`` (which fires no DELETE trigger) rewrites hand-eye
    version 1 with X moved 100 mm under its old hash, and replaces an event with one a year
    older. Must hold: both statements are refused, the rows stay as registered."""
    if not migrated_url.startswith("sqlite"):
        pytest.skip("INSERT OR REPLACE is SQLite's (PostgreSQL's upsert is an UPDATE: next test)")
    with _registry(migrated_url) as reg:
        before = snapshot(reg.engine)
        vid, moved = _moved_body(migrated_url)
        with raw(migrated_url) as cur:
            cur.execute("SELECT * FROM versions WHERE id = ?", (vid,))
            row = dict(zip([d[0] for d in cur.description], cur.fetchone(), strict=True))
            cur.execute("SELECT * FROM events ORDER BY id LIMIT 1")
            event = dict(zip([d[0] for d in cur.description], cur.fetchone(), strict=True))
        row["body"] = moved
        event["at_ns"] -= 365 * 86400 * 10**9  # a year earlier
        for table, values, verb in (
            ("versions", row, "INSERT OR REPLACE"),
            ("events", event, "REPLACE"),
        ):
            cols = ", ".join(values)
            marks = ", ".join("?" * len(values))
            sql = f"{verb} INTO {table} ({cols}) VALUES ({marks})"
            assert "never replaced" in _refused(migrated_url, sql, tuple(values.values()))
        assert snapshot(reg.engine) == before
        v1 = reg.get(f.key("hand-eye"), 1)
        assert v1.artefact.payload.transform.t[0] == pytest.approx(0.05)  # type: ignore[union-attr]


@pytest.mark.parametrize("table", GUARDED)
def test_truncate_update_and_delete_are_refused_on_every_append_only_table(
    migrated_url: str, table: str
) -> None:
    """Fault: ``TRUNCATE`` (PostgreSQL, fires no row trigger), ``UPDATE streams SET camera``
    (moves a history to another camera), ``DELETE``, an upsert, on every append-only table.
    Must hold: each statement is refused and no row changes."""
    with _registry(migrated_url) as reg:
        with reg.engine.begin() as conn:
            conn.execute(
                text(
                    "INSERT INTO checks (camera, lens, trigger, started_ns, finished_ns, verdict) "
                    "VALUES ('21471234', 'kowa-lm8hc-f4', 'manual', 1, 2, 'ok')"
                )
            )
        before = snapshot(reg.engine)
        sqlite = migrated_url.startswith("sqlite")
        column = {"streams": "camera", "versions": "reason", "events": "reason", "checks": "lens"}
        attacks = [f"UPDATE {table} SET {column[table]} = 'other'", f"DELETE FROM {table}"]
        if sqlite:
            attacks.append(f"INSERT OR REPLACE INTO {table} SELECT * FROM {table}")
        else:
            attacks += [f"TRUNCATE {table} CASCADE", f"TRUNCATE {table}, streams CASCADE"]
            attacks.append(
                f"INSERT INTO {table} SELECT * FROM {table} ON CONFLICT (id) "
                f"DO UPDATE SET {column[table]} = 'other'"
            )
        for sql in attacks:
            err = _refused(migrated_url, sql)
            assert "calwatch registry" in err and table in err, (sql, err)
        assert snapshot(reg.engine) == before
        with raw(migrated_url) as cur:
            cur.execute("SELECT count(*) FROM checks")
            assert cur.fetchone()[0] == 1
        assert reg.get(f.key("hand-eye")).version == 2


def _bypass_guards(url: str, sql: str, params: tuple[Any, ...] = ()) -> None:
    """Run ``sql`` as someone who first switched the guards off (dropped the SQLite triggers /
    PostgreSQL replica mode): what the content hash must still catch."""
    with raw(url) as cur:
        if url.startswith("sqlite"):
            cur.execute("SELECT name FROM sqlite_master WHERE type = 'trigger'")
            for (name,) in cur.fetchall():
                cur.execute(f"DROP TRIGGER {name}")
            cur.execute(sql, params)
        else:
            cur.execute("SET session_replication_role = replica")
            cur.execute(sql.replace("?", "%s"), params)


def test_a_version_changed_behind_the_guards_is_never_served(migrated_url: str) -> None:
    """Fault: with the guards switched off, hand-eye version 2 (the active one) gets X moved by
    100 mm under its old content hash. Must hold: ``show``, ``export``, ``active``, ``diff``,
    ``history``, ``list``, ``activate`` and the daemon's calibration load all refuse with an
    error naming the stream and version 2; none prints the moved X."""
    with _registry(migrated_url):
        pass
    with raw(migrated_url) as cur:
        cur.execute("SELECT id, body FROM versions WHERE version = 2")
        vid, body = cur.fetchone()
    doc = json.loads(body)
    doc["payload"]["transform"]["matrix"][0][3] += 0.1
    _bypass_guards(
        migrated_url,
        "UPDATE versions SET body = ? WHERE id = ?",
        (
            canonical_json(doc),
            vid,
        ),
    )
    db = ["--db", migrated_url]
    commands = [
        ["show", "hand-eye", *KEYF],
        ["show", "hand-eye", *KEYF, "--version", "2", "--json"],
        ["export", "hand-eye", *KEYF, "--format", "tf"],
        ["active", "--camera", f.CAMERA, "--json"],
        ["diff", "hand-eye", *KEYF, "1", "2", "--json"],
        ["history", "hand-eye", *KEYF],
        ["list", "--json"],
        ["status"],
        ["activate", "hand-eye", *KEYF, "--version", "2", "--reason", "x"],
    ]
    for args in commands:
        r = calwatch(*db, *args)
        assert r.code == 1, (args, r.code, r.out, r.err)
        assert "hand-eye stream camera=21471234 lens=kowa-lm8hc-f4 version 2" in r.err, r.err
        assert "fails its integrity check" in r.err and "0.15" not in r.out, (args, r.out)
    with Registry.open(migrated_url) as again:
        assert again.get(f.key("hand-eye"), 1).version == 1  # the intact version is served
        with pytest.raises(CorruptVersion, match="version 2 fails its integrity check"):
            load_snapshot(again, f.CAMERA, f.LENS, 0)


def test_a_history_moved_to_another_camera_is_detected(migrated_url: str) -> None:
    """Fault: with the guards switched off, ``UPDATE streams SET camera = 'CAM-B'`` moves the
    hand-eye history to camera CAM-B. Must hold: reading it under CAM-B is an error (the
    versions' content names the camera they were registered for), never CAM-A's X."""
    with _registry(migrated_url):
        pass
    _bypass_guards(migrated_url, "UPDATE streams SET camera = 'CAM-B' WHERE kind = 'hand-eye'")
    r = calwatch("--db", migrated_url, "show", "hand-eye", "--camera", "CAM-B", "--lens", f.LENS)
    assert r.code == 1 and "fails its integrity check" in r.err, r.err
    assert "its content is of another hand-eye stream camera=21471234" in r.err


def test_guards_leave_calwatch_itself_working(migrated_url: str) -> None:
    """Must hold, with every guard in place: registering into an existing stream, activation,
    rollback and check rows still work (calwatch never needs what the guards refuse)."""
    with _registry(migrated_url) as reg:
        reg.rollback(f.key("hand-eye"), reason="back")
        reg.activate(f.key("hand-eye"), 2, reason="forward")
        reg.register(f.hand_eye(tx=0.07))
        assert [v.version for v in reg.versions(f.key("hand-eye"))] == [1, 2, 3]
        assert len(reg.history(f.key("hand-eye"))) == 5
