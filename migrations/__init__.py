"""Alembic environment and versions of the registry schema (run through ``registry.db.migrate``)."""
