"""``calwatch db upgrade | current``: schema migrations of the registry database."""

from __future__ import annotations

import click

from cli.context import CliContext
from cli.registry_opts import db_target, sqlite_path
from cli.render import emit, json_option
from registry.db.engine import make_engine, redact_url
from registry.db.migrate import current_revision, head_revision, is_known_revision, upgrade

__all__ = ["db"]


@click.group()
def db() -> None:
    """Registry database schema (Alembic migrations)."""


@db.command("upgrade")
@json_option
@click.pass_obj
def db_upgrade(obj: CliContext, as_json: bool) -> None:
    """Create or migrate the registry database to this calwatch's schema."""
    target, _ = db_target(obj)
    path = sqlite_path(target.url)
    engine = make_engine(target.url, create_dirs=target.embedded_default)
    try:
        before = current_revision(engine) if path is None or path.exists() else None
        upgrade(engine)
        after = current_revision(engine)
    finally:
        engine.dispose()
    url = redact_url(target.url)
    data = {"url": url, "from": before, "to": after}
    emit(
        data,
        as_json,
        lambda: (
            f"{url}: already at {after}"
            if before == after
            else f"{url}: upgraded {before or 'empty'} -> {after}"
        ),
    )


@db.command("current")
@json_option
@click.pass_obj
def db_current(obj: CliContext, as_json: bool) -> None:
    """Show the database's schema revision and the one this calwatch needs."""
    target, _ = db_target(obj)
    path = sqlite_path(target.url)
    current = None
    if path is None or path.exists():
        engine = make_engine(target.url)
        try:
            current = current_revision(engine)
        finally:
            engine.dispose()
    head = head_revision()
    url = redact_url(target.url)
    state = "up to date" if current == head else "needs `calwatch db upgrade`"
    if current is not None and not is_known_revision(current):
        state = "newer than this calwatch"
    data = {"url": url, "current": current, "head": head, "up_to_date": current == head}
    emit(data, as_json, lambda: f"{url}: revision {current or 'none'} (head {head}): {state}")
