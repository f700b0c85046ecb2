"""Fixtures of the fault suite: the database engines (SQLite and the real PostgreSQL)."""

from tests.registry.dbs import db_url, migrated_url  # noqa: F401 (fixtures)
