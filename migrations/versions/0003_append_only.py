"""Versions immutable and events append-only in the database itself (triggers).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# Versions are immutable and events append-only, also against a hand-written UPDATE or DELETE.
_GUARDED = ("versions", "events")


def _append_only() -> None:
    if op.get_context().dialect.name == "postgresql":
        op.execute(
            "CREATE FUNCTION calwatch_append_only() RETURNS trigger AS $$ BEGIN "
            "RAISE EXCEPTION 'calwatch registry: % rows are never updated or deleted', "
            "TG_TABLE_NAME; END; $$ LANGUAGE plpgsql"
        )
        for table in _GUARDED:
            op.execute(
                f"CREATE TRIGGER {table}_append_only BEFORE UPDATE OR DELETE ON {table} "
                "FOR EACH ROW EXECUTE FUNCTION calwatch_append_only()"
            )
        return
    for table in _GUARDED:
        for action in ("UPDATE", "DELETE"):
            op.execute(
                f"CREATE TRIGGER {table}_no_{action.lower()} BEFORE {action} ON {table} "
                f"BEGIN SELECT RAISE(ABORT, 'calwatch registry: {table} rows are never "
                "updated or deleted'); END"
            )


def _drop_append_only() -> None:
    if op.get_context().dialect.name == "postgresql":
        for table in _GUARDED:
            op.execute(f"DROP TRIGGER {table}_append_only ON {table}")
        op.execute("DROP FUNCTION calwatch_append_only()")
        return
    for table in _GUARDED:
        for action in ("update", "delete"):
            op.execute(f"DROP TRIGGER {table}_no_{action}")


def upgrade() -> None:
    _append_only()


def downgrade() -> None:
    _drop_append_only()
