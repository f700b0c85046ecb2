"""Open the registry the configuration names: the one place URL resolution, the embedded default
and the schema check meet (used by the CLI and the daemon alike)."""

from __future__ import annotations

from pathlib import Path

from registry.db.engine import make_engine, parse_url, redact_url
from registry.db.migrate import upgrade
from registry.errors import DatabaseNotFound
from registry.settings import DbTarget, RegistrySettings, load_registry_settings, resolve_db
from registry.store import Registry

__all__ = ["open_configured_registry", "registry_target", "sqlite_path"]


def sqlite_path(url: str) -> Path | None:
    """The file of a SQLite URL (``None`` for other engines or in-memory); a malformed URL is
    :class:`~registry.errors.InvalidInput` naming the forms expected."""
    parsed = parse_url(url)
    if parsed.get_backend_name() != "sqlite" or not parsed.database:
        return None
    return None if parsed.database == ":memory:" else Path(parsed.database)


def registry_target(
    db_url: str | None, config_path: str | Path | None
) -> tuple[DbTarget, RegistrySettings]:
    """The resolved database (``--db`` > config > embedded default) and ``[registry]``."""
    settings = load_registry_settings(config_path)
    return resolve_db(db_url, settings), settings


def open_configured_registry(
    db_url: str | None, config_path: str | Path | None, *, create_default: bool = False
) -> Registry:
    """A :class:`Registry` on the configured database, schema checked (close it when done).

    A SQLite file that does not exist is refused with :class:`DatabaseNotFound` (never created
    as a side effect of a read or a typo), except the embedded default with ``create_default`` and
    ``[registry] auto_migrate_default``: then it is created and migrated.
    """
    target, settings = registry_target(db_url, config_path)
    path = sqlite_path(target.url)
    if path is not None and not path.exists():
        if not (create_default and target.embedded_default and settings.auto_migrate_default):
            raise DatabaseNotFound(
                redact_url(target.url),
                str(path),
                str(path.parent),
                folder_missing=not path.parent.is_dir(),
            )
        engine = make_engine(target.url, create_dirs=True)
        try:
            upgrade(engine)
        finally:
            engine.dispose()
    return Registry.open(target.url, gates=settings.gates())
