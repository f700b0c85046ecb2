"""The one :data:`metadata` every table of the registry database is defined on.

A naming convention gives every constraint a stable name, so Alembic's batch mode on SQLite and
``alembic check`` see the same names on every database. The tables are defined beside their
concerns (:mod:`registry.db.tables`: streams, versions, events; :mod:`registry.db.monitor_tables`:
checks, picks); both import this module and neither imports the other.
:mod:`registry.db.schema` imports both, for whoever needs the whole database (Alembic).
"""

from __future__ import annotations

from sqlalchemy import MetaData

__all__ = ["NAMING_CONVENTION", "metadata"]

NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}

metadata = MetaData(naming_convention=NAMING_CONVENTION)
