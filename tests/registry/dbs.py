"""Database fixtures shared by the registry and CLI tests: every test runs on SQLite (a real file)
and on the real PostgreSQL, each test in its own PostgreSQL schema, dropped afterwards (other
sessions' CI may use the same server)."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from functools import cache

import pytest
from sqlalchemy import Engine, create_engine, func, select, text
from sqlalchemy.exc import OperationalError

from registry.db import migrate
from registry.db.engine import make_engine
from registry.db.tables import events, streams, versions
from tests.conftest import require_service

PG_URL = os.environ.get("CALWATCH_TEST_PG_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test")


@cache
def pg_available() -> bool:
    try:
        engine = create_engine(PG_URL, connect_args={"connect_timeout": 3})
        with engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        engine.dispose()
    except OperationalError:
        return False
    return True


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def db_url(request: pytest.FixtureRequest, tmp_path: object) -> Iterator[str]:
    """URL of an empty (unmigrated) database on each engine."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path}/calwatch.db"
        return
    require_service(pg_available(), f"PostgreSQL not reachable at {PG_URL}")
    schema = f"calwatch_test_{uuid.uuid4().hex[:12]}"
    admin = create_engine(PG_URL)
    with admin.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    sep = "&" if "?" in PG_URL else "?"
    try:
        yield f"{PG_URL}{sep}options=-csearch_path%3D{schema}"
    finally:
        with admin.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


@pytest.fixture
def migrated_url(db_url: str) -> str:
    engine = make_engine(db_url)
    migrate.upgrade(engine)
    engine.dispose()
    return db_url


@pytest.fixture
def engine(migrated_url: str) -> Iterator[Engine]:
    eng = make_engine(migrated_url)
    yield eng
    eng.dispose()


def snapshot(engine_or_url: Engine | str) -> tuple[int, int, int]:
    """(streams, versions, events) row counts: what "nothing written" is checked against."""
    eng = make_engine(engine_or_url) if isinstance(engine_or_url, str) else engine_or_url
    try:
        with eng.connect() as conn:
            return tuple(  # type: ignore[return-value]
                int(conn.execute(select(func.count()).select_from(t)).scalar_one())
                for t in (streams, versions, events)
            )
    finally:
        if isinstance(engine_or_url, str):
            eng.dispose()
