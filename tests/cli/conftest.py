from tests.registry.dbs import db_url, engine, migrated_url  # noqa: F401
