"""Engines for the registry: SQLite (embedded default) and PostgreSQL (psycopg 3).

SQLite is opened in WAL mode with foreign keys on and a busy timeout, and with SQLAlchemy's
transactional-DDL recipe (the driver's own implicit BEGIN is switched off and SQLAlchemy emits
``BEGIN``): this makes failed migrations roll back and lets write transactions start with
``BEGIN IMMEDIATE`` (connection option ``calwatch_write=True``), which serialises two processes
writing at once instead of failing one with "database is locked" on lock upgrade.
"""

from __future__ import annotations

import logging
import re
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import URL, Connection, make_url
from sqlalchemy.exc import ArgumentError, InterfaceError, OperationalError

from registry.errors import DatabaseUnavailable, InvalidInput

__all__ = [
    "BUSY_TIMEOUT_S",
    "WRITE_OPTION",
    "is_sqlite",
    "make_engine",
    "parse_url",
    "redact_url",
    "unavailable",
]

log = logging.getLogger(__name__)

BUSY_TIMEOUT_S = 30.0
"""How long a SQLite writer waits for another process's write transaction to finish."""

WRITE_OPTION = "calwatch_write"
"""Connection execution option: the next transaction writes (SQLite: ``BEGIN IMMEDIATE``)."""


def is_sqlite(engine: Engine) -> bool:
    return engine.dialect.name == "sqlite"


URL_FORMS = (
    "sqlite:///PATH (e.g. sqlite:////var/lib/calwatch/calwatch.db, four slashes for an "
    "absolute path) or postgresql+psycopg://USER[:PASSWORD]@HOST[:PORT]/DB"
)
"""The database URL forms calwatch takes, for messages."""

# user:password@ in a URL that does not parse: hide the password all the same.
_CREDENTIALS = re.compile(r"(?P<head>://[^/?#@]*?:)[^/?#@]*@")


def redact_url(url: str) -> str:
    """The URL with any password hidden, for messages (also when the URL is malformed)."""
    try:
        return make_url(url).render_as_string(hide_password=True)
    except (ArgumentError, ValueError):
        return _CREDENTIALS.sub(r"\g<head>***@", url)


def parse_url(url: str) -> URL:
    """``url`` parsed; raise :class:`InvalidInput` naming it (redacted) and the forms expected."""
    try:
        return make_url(url)
    except (ArgumentError, ValueError) as exc:
        # ValueError: a port that is not a number (int() of it fails inside make_url).
        raise InvalidInput(
            f"malformed database URL {redact_url(url)!r} (--db, CALWATCH_DB or [registry] "
            f"db_url): expected {URL_FORMS}"
        ) from exc


@contextmanager
def unavailable(engine: Engine) -> Iterator[None]:
    """Turn the driver's connection/lock failures into one-line :class:`DatabaseUnavailable`."""
    try:
        yield
    except (OperationalError, InterfaceError) as exc:
        lines = str(exc.orig or exc).strip().splitlines()
        problem = lines[0] if lines else type(exc).__name__
        raise DatabaseUnavailable(redact_url(str(engine.url)), problem) from exc


def make_engine(url: str, *, create_dirs: bool = False) -> Engine:
    """An engine for ``url`` (``sqlite:///PATH`` or ``postgresql+psycopg://...``).

    ``create_dirs`` creates the parent folder of a SQLite file (only for the embedded default).
    """
    parsed = parse_url(url)
    backend = parsed.get_backend_name()
    if backend == "sqlite":
        return _sqlite_engine(url, parsed.database, create_dirs=create_dirs)
    if backend == "postgresql":
        if parsed.get_driver_name() != "psycopg":
            parsed = parsed.set(drivername="postgresql+psycopg")
        return create_engine(parsed, pool_pre_ping=True)
    raise InvalidInput(
        f"unsupported database {backend!r} in {redact_url(url)}: expected {URL_FORMS}"
    )


def _sqlite_engine(url: str, database: str | None, *, create_dirs: bool) -> Engine:
    if database and database != ":memory:":
        path = Path(database)
        if create_dirs:
            path.parent.mkdir(parents=True, exist_ok=True)
        elif not path.parent.is_dir():
            raise InvalidInput(
                f"SQLite database folder {path.parent} does not exist: create it first "
                f"(mkdir -p {path.parent})"
            )
    engine = create_engine(url, connect_args={"timeout": BUSY_TIMEOUT_S})

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn: sqlite3.Connection, _record: Any) -> None:
        dbapi_conn.isolation_level = None  # SQLAlchemy emits BEGIN itself (see _on_begin)
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute(f"PRAGMA busy_timeout={int(BUSY_TIMEOUT_S * 1000)}")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Connection) -> None:
        write = conn.get_execution_options().get(WRITE_OPTION, False)
        conn.exec_driver_sql("BEGIN IMMEDIATE" if write else "BEGIN")

    return engine
