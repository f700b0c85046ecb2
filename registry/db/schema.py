"""The whole registry database: :data:`metadata` with every table defined on it.

Importing the table modules registers their tables on the shared metadata; Alembic's environment
compares the database against this (one schema, one migration chain, ``alembic check`` sees
every table).
"""

from __future__ import annotations

from registry.db import monitor_tables, tables
from registry.db.metadata import metadata

__all__ = ["metadata"]

TABLE_MODULES = (tables, monitor_tables)
"""The modules whose tables make up the database (imported for their side effect on
:data:`metadata`)."""
