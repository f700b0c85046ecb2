"""Fixtures of the fault suite: the database engines (SQLite and the real PostgreSQL) and the
independent MCAP reader (@mcap/core)."""

from tests.monitor.picklog.conftest import node_reader  # noqa: F401 (fixture)
from tests.registry.dbs import db_url, migrated_url  # noqa: F401 (fixtures)
