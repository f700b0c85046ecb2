"""The registry schema: streams, versions (immutable) and events (append-only).

SQLAlchemy Core tables on the shared :data:`~registry.db.metadata.metadata` (its naming
convention gives Alembic stable constraint names). Times are int nanoseconds UTC
(BigInteger). Optional key parts (``part``, ``gripper``) are stored as ``''`` so the unique key
works the same on SQLite and PostgreSQL (NULLs are distinct in a UNIQUE constraint).
"""

from __future__ import annotations

from sqlalchemy import (
    BigInteger,
    Boolean,
    Column,
    ForeignKey,
    Index,
    Integer,
    String,
    Table,
    Text,
    UniqueConstraint,
)

from registry.db.metadata import metadata

__all__ = ["events", "streams", "versions"]

streams = Table(
    "streams",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("kind", String(32), nullable=False),
    Column("camera", String(128), nullable=False),
    Column("lens", String(128), nullable=False),
    Column("part", String(128), nullable=False, server_default=""),
    Column("gripper", String(128), nullable=False, server_default=""),
    Column("created_ns", BigInteger, nullable=False),
    UniqueConstraint("kind", "camera", "lens", "part", "gripper", name="uq_streams_key"),
)
Index("ix_streams_camera", streams.c.camera, streams.c.lens)

versions = Table(
    "versions",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("stream_id", Integer, ForeignKey("streams.id"), nullable=False),
    Column("version", Integer, nullable=False),
    Column("content_hash", String(71), nullable=False),
    # Gate verdict at registration, immutable: "" when every gate passed, else "; "-joined.
    Column("gate_failures", Text, nullable=False, server_default=""),
    Column("author", String(128), nullable=False),
    Column("reason", Text, nullable=False),
    Column("created_ns", BigInteger, nullable=False),
    Column("software_version", String(64), nullable=False),
    Column("opencv_version", String(64), nullable=False),
    Column("dataset_hash", String(128), nullable=True),
    Column("lineage_intrinsics_version", Integer, nullable=True),
    Column("lineage_hand_eye_version", Integer, nullable=True),
    # The canonical JSON of the Artefact (key, payload, residuals, lineage): what the hash covers.
    Column("body", Text, nullable=False),
    UniqueConstraint("stream_id", "version", name="uq_versions_stream_version"),
)

events = Table(
    "events",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("stream_id", Integer, ForeignKey("streams.id"), nullable=False),
    Column("action", String(16), nullable=False),
    # The version the action concerns, and the active version before and after it. A register
    # that does not activate has from_version == to_version.
    Column("version", Integer, nullable=False),
    Column("from_version", Integer, nullable=True),
    Column("to_version", Integer, nullable=True),
    Column("forced", Boolean, nullable=False),
    Column("author", String(128), nullable=False),
    Column("reason", Text, nullable=False),
    Column("at_ns", BigInteger, nullable=False),
)
# active_at(stream, t): the last event of the stream at or before t, one index probe.
Index("ix_events_stream_at", events.c.stream_id, events.c.at_ns, events.c.id)
