"""The monitor's tables in the registry database: fiducial checks and the pick index.

They live on the registry's :data:`~registry.db.tables.metadata` so that one Alembic chain
migrates the whole database and ``alembic check`` sees every table; the code that reads and
writes them is in :mod:`monitor`. Times are int nanoseconds UTC; lengths metres, angles radians.
"""

from __future__ import annotations

from sqlalchemy import (
    BigInteger,
    Column,
    Double,
    Index,
    Integer,
    String,
    Table,
    Text,
    UniqueConstraint,
)

from registry.db.tables import metadata

__all__ = ["checks", "picks"]

checks = Table(
    "checks",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("camera", String(128), nullable=False),
    Column("lens", String(128), nullable=False),
    # What started it: schedule, catch-up (a missed shift run at start-up), manual, api.
    Column("trigger", String(16), nullable=False),
    # The scheduled shift start this check belongs to (NULL for manual/api checks).
    Column("shift_ns", BigInteger, nullable=True),
    Column("started_ns", BigInteger, nullable=False),
    Column("finished_ns", BigInteger, nullable=False),
    # ok, warn, alarm, failed, uncommissioned; reason says why when failed/uncommissioned.
    Column("verdict", String(16), nullable=False),
    Column("reason", String(64), nullable=True),
    Column("translation_drift_m", Double, nullable=True),
    Column("rotation_drift_rad", Double, nullable=True),
    # 1-sigma noise of this measurement (the floor a drift is compared against).
    Column("noise_translation_m", Double, nullable=True),
    Column("noise_rotation_rad", Double, nullable=True),
    Column("frames_used", Integer, nullable=False, server_default="0"),
    Column("reprojection_rms_px", Double, nullable=True),
    Column("intrinsics_version", Integer, nullable=True),
    Column("hand_eye_version", Integer, nullable=True),
    Column("reference_version", Integer, nullable=True),
    # JSON: T_base_fid {parent, child, matrix}, thresholds, per-frame figures, message.
    Column("detail", Text, nullable=False, server_default="{}"),
)
# "last check of camera X" and "checks of X between t0 and t1": one index range scan.
Index("ix_checks_camera_finished", checks.c.camera, checks.c.finished_ns)

picks = Table(
    "picks",
    metadata,
    Column("id", Integer, primary_key=True),
    Column("pick_id", String(128), nullable=False),
    Column("camera", String(128), nullable=False),
    Column("time_ns", BigInteger, nullable=False),
    Column("outcome", String(32), nullable=False),
    Column("inliers", Integer, nullable=True),
    Column("reprojection_rms_px", Double, nullable=True),
    # The MCAP file: its absolute path as finished after rotation (``*.mcap``).
    Column("file", String(512), nullable=False),
    # The MCAP message ``sequence`` shared by the pick's messages in that file (migration 0004).
    Column("sequence", Integer, nullable=False, server_default="0"),
    # The file is gone (migration 0006): when that was noticed (ns UTC) and by what: "retention"
    # (the pick log deleted it) or "missing" (`review reindex` found it gone). The row stays.
    Column("file_removed_ns", BigInteger, nullable=True),
    Column("file_removed_by", String(16), nullable=True),
    UniqueConstraint("camera", "pick_id", name="uq_picks_camera_pick_id"),
)
Index("ix_picks_time", picks.c.time_ns)
Index("ix_picks_camera_time", picks.c.camera, picks.c.time_ns)
# "review show PICK_ID" without the camera (the unique key leads with the camera; migration 0004).
Index("ix_picks_pick_id", picks.c.pick_id)
