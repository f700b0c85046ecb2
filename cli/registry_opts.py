"""What the registry commands share: the stream-key options and opening the registry."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import click
from pydantic import ValidationError
from sqlalchemy.engine import make_url

from cli.context import CliContext
from registry.artefacts import ArtefactKind, StreamKey, describe_validation_error
from registry.db.engine import make_engine
from registry.db.migrate import head_revision, upgrade
from registry.errors import InvalidInput, SchemaMismatch
from registry.settings import DbTarget, RegistrySettings, load_registry_settings, resolve_db
from registry.store import Registry

__all__ = ["db_target", "key_options", "make_key", "open_registry", "parse_kind", "sqlite_path"]

F = TypeVar("F", bound=Callable[..., Any])

KINDS = ", ".join(k.value for k in ArtefactKind)


def parse_kind(text: str) -> ArtefactKind:
    try:
        return ArtefactKind(text)
    except ValueError:
        raise InvalidInput(f"unknown kind {text!r}: expected one of {KINDS}") from None


def make_key(
    kind: str, camera: str, lens: str, part: str | None = None, gripper: str | None = None
) -> StreamKey:
    try:
        return StreamKey(
            kind=parse_kind(kind), camera=camera, lens=lens, part=part, gripper=gripper
        )
    except ValidationError as exc:
        raise InvalidInput(f"stream key: {describe_validation_error(exc)}") from exc


def key_options(fn: F) -> F:
    """KIND argument plus --camera, --lens, --part, --gripper."""
    for opt in reversed(
        [
            click.argument("kind", metavar="KIND"),
            click.option("--camera", required=True, help="Camera serial."),
            click.option("--lens", required=True, help="Lens and its fixed settings."),
            click.option("--part", default=None, help="Part (grasp streams)."),
            click.option("--gripper", default=None, help="Gripper (grasp streams, optional)."),
        ]
    ):
        fn = opt(fn)
    return fn


def db_target(ctx: CliContext) -> tuple[DbTarget, RegistrySettings]:
    """The resolved database and the ``[registry]`` settings."""
    settings = load_registry_settings(ctx.config_path)
    return resolve_db(ctx.db_url, settings), settings


def sqlite_path(url: str) -> Path | None:
    """The file of a SQLite URL (``None`` for other engines or in-memory)."""
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite" or not parsed.database:
        return None
    return None if parsed.database == ":memory:" else Path(parsed.database)


@contextmanager
def open_registry(ctx: CliContext, *, create_default: bool = False) -> Iterator[Registry]:
    """The registry of ``--db``/config; refuses an unmigrated DB with SchemaMismatch.

    ``create_default``: a brand-new embedded default SQLite file is created and migrated
    (``register`` only, when ``[registry] auto_migrate_default`` is on).
    """
    target, settings = db_target(ctx)
    path = sqlite_path(target.url)
    if path is not None and not path.exists():
        if create_default and target.embedded_default and settings.auto_migrate_default:
            engine = make_engine(target.url, create_dirs=True)
            try:
                upgrade(engine)
            finally:
                engine.dispose()
        else:
            # Never create an empty file as a side effect of a read or a typo in --db.
            raise SchemaMismatch(target.url, None, head_revision(), known=False)
    registry = Registry.open(target.url, gates=settings.gates())
    try:
        yield registry
    finally:
        registry.close()
