"""Alembic environment: in-process only (no alembic.ini, so no logging config that would disable
the application's loggers). ``registry.db.migrate`` passes an open connection in
``config.attributes["connection"]``; SQLite uses batch mode and transactional DDL (the engine's
BEGIN recipe), PostgreSQL takes an advisory transaction lock so several daemons migrating at once
run one after the other.
"""

from __future__ import annotations

from alembic import context
from sqlalchemy import text
from sqlalchemy.engine import Connection

from registry.db.schema import metadata

# Any constant shared by every calwatch migrator: "calwatch" in ASCII.
MIGRATION_LOCK_KEY = 0x63616C7761746368


def _run(connection: Connection) -> None:
    sqlite = connection.dialect.name == "sqlite"
    context.configure(
        connection=connection,
        target_metadata=metadata,
        render_as_batch=sqlite,
        transactional_ddl=True,
        compare_type=True,
    )
    with context.begin_transaction():
        if connection.dialect.name == "postgresql":
            connection.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": MIGRATION_LOCK_KEY})
        context.run_migrations()


def run_migrations_online() -> None:
    connection = context.config.attributes.get("connection")
    if connection is None:
        raise SystemExit("calwatch migrations run through `calwatch db upgrade` only")
    _run(connection)


if context.is_offline_mode():
    raise SystemExit("calwatch migrations run online only (calwatch db upgrade)")
run_migrations_online()
