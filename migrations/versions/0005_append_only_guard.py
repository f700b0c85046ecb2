"""Append-only without loopholes: streams and checks guarded too, no REPLACE, no TRUNCATE.

0003 guarded ``versions`` and ``events`` against UPDATE and DELETE. That left three ways round:
SQLite's ``INSERT OR REPLACE`` deletes the conflicting row without firing DELETE triggers (so a
version could be rewritten under its old hash and an event backdated); PostgreSQL's ``TRUNCATE``
fires no row triggers (so the registry could be emptied); and ``streams`` was not guarded at all
(``UPDATE streams SET camera = ...`` moved a history to another camera). This revision guards
every append-only table (``streams``, ``versions``, ``events`` and the monitor's ``checks``):

- SQLite: BEFORE UPDATE / BEFORE DELETE triggers on ``streams`` and ``checks`` (as 0003 did for
  the others), and on all four a BEFORE INSERT trigger that refuses a row whose key already
  exists, which is what REPLACE (and ``INSERT OR IGNORE``) would need: calwatch itself never
  inserts a conflicting key.
- PostgreSQL: row triggers on ``streams`` and ``checks`` (the function of 0003) and a
  statement-level BEFORE TRUNCATE trigger on all four (``TRUNCATE ... CASCADE`` fires it for
  each table it reaches). PostgreSQL has no REPLACE; its ``ON CONFLICT DO UPDATE`` is an UPDATE.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_NEWLY_GUARDED = ("streams", "checks")
_ALL = ("streams", "versions", "events", "checks")

# SQLite: the condition under which an INSERT would collide with a stored row (its primary key,
# or a unique key): REPLACE would delete that row, so the insert is refused before it happens.
_CONFLICT = {
    "streams": (
        "id = NEW.id OR (kind = NEW.kind AND camera = NEW.camera AND lens = NEW.lens "
        "AND part = NEW.part AND gripper = NEW.gripper)"
    ),
    "versions": "id = NEW.id OR (stream_id = NEW.stream_id AND version = NEW.version)",
    "events": "id = NEW.id",
    "checks": "id = NEW.id",
}


def _sqlite_upgrade() -> None:
    for table in _NEWLY_GUARDED:
        for action in ("UPDATE", "DELETE"):
            op.execute(
                f"CREATE TRIGGER {table}_no_{action.lower()} BEFORE {action} ON {table} "
                f"BEGIN SELECT RAISE(ABORT, 'calwatch registry: {table} rows are never "
                "updated or deleted'); END"
            )
    for table in _ALL:
        op.execute(
            f"CREATE TRIGGER {table}_no_replace BEFORE INSERT ON {table} "
            f"WHEN EXISTS (SELECT 1 FROM {table} WHERE {_CONFLICT[table]}) "
            f"BEGIN SELECT RAISE(ABORT, 'calwatch registry: {table} rows are never replaced "
            "(an insert with an existing key is refused)'); END"
        )


def _sqlite_downgrade() -> None:
    for table in _ALL:
        op.execute(f"DROP TRIGGER {table}_no_replace")
    for table in _NEWLY_GUARDED:
        for action in ("update", "delete"):
            op.execute(f"DROP TRIGGER {table}_no_{action}")


def _postgresql_upgrade() -> None:
    for table in _NEWLY_GUARDED:
        op.execute(
            f"CREATE TRIGGER {table}_append_only BEFORE UPDATE OR DELETE ON {table} "
            "FOR EACH ROW EXECUTE FUNCTION calwatch_append_only()"
        )
    op.execute(
        "CREATE FUNCTION calwatch_no_truncate() RETURNS trigger AS $$ BEGIN "
        "RAISE EXCEPTION 'calwatch registry: % is never truncated', TG_TABLE_NAME; "
        "END; $$ LANGUAGE plpgsql"
    )
    for table in _ALL:
        op.execute(
            f"CREATE TRIGGER {table}_no_truncate BEFORE TRUNCATE ON {table} "
            "FOR EACH STATEMENT EXECUTE FUNCTION calwatch_no_truncate()"
        )


def _postgresql_downgrade() -> None:
    for table in _ALL:
        op.execute(f"DROP TRIGGER {table}_no_truncate ON {table}")
    op.execute("DROP FUNCTION calwatch_no_truncate()")
    for table in _NEWLY_GUARDED:
        op.execute(f"DROP TRIGGER {table}_append_only ON {table}")


def upgrade() -> None:
    if op.get_context().dialect.name == "postgresql":
        _postgresql_upgrade()
    else:
        _sqlite_upgrade()


def downgrade() -> None:
    if op.get_context().dialect.name == "postgresql":
        _postgresql_downgrade()
    else:
        _sqlite_downgrade()
