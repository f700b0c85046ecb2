"""The monitor: fiducial checks and the pick index.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "checks",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("camera", sa.String(length=128), nullable=False),
        sa.Column("lens", sa.String(length=128), nullable=False),
        sa.Column("trigger", sa.String(length=16), nullable=False),
        sa.Column("shift_ns", sa.BigInteger(), nullable=True),
        sa.Column("started_ns", sa.BigInteger(), nullable=False),
        sa.Column("finished_ns", sa.BigInteger(), nullable=False),
        sa.Column("verdict", sa.String(length=16), nullable=False),
        sa.Column("reason", sa.String(length=64), nullable=True),
        sa.Column("translation_drift_m", sa.Double(), nullable=True),
        sa.Column("rotation_drift_rad", sa.Double(), nullable=True),
        sa.Column("noise_translation_m", sa.Double(), nullable=True),
        sa.Column("noise_rotation_rad", sa.Double(), nullable=True),
        sa.Column("frames_used", sa.Integer(), server_default="0", nullable=False),
        sa.Column("reprojection_rms_px", sa.Double(), nullable=True),
        sa.Column("intrinsics_version", sa.Integer(), nullable=True),
        sa.Column("hand_eye_version", sa.Integer(), nullable=True),
        sa.Column("reference_version", sa.Integer(), nullable=True),
        sa.Column("detail", sa.Text(), server_default="{}", nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_checks"),
    )
    op.create_index("ix_checks_camera_finished", "checks", ["camera", "finished_ns"])
    op.create_table(
        "picks",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("pick_id", sa.String(length=128), nullable=False),
        sa.Column("camera", sa.String(length=128), nullable=False),
        sa.Column("time_ns", sa.BigInteger(), nullable=False),
        sa.Column("outcome", sa.String(length=32), nullable=False),
        sa.Column("inliers", sa.Integer(), nullable=True),
        sa.Column("reprojection_rms_px", sa.Double(), nullable=True),
        sa.Column("file", sa.String(length=512), nullable=False),
        sa.PrimaryKeyConstraint("id", name="pk_picks"),
        sa.UniqueConstraint("camera", "pick_id", name="uq_picks_camera_pick_id"),
    )
    op.create_index("ix_picks_time", "picks", ["time_ns"])
    op.create_index("ix_picks_camera_time", "picks", ["camera", "time_ns"])


def downgrade() -> None:
    op.drop_index("ix_picks_camera_time", table_name="picks")
    op.drop_index("ix_picks_time", table_name="picks")
    op.drop_table("picks")
    op.drop_index("ix_checks_camera_finished", table_name="checks")
    op.drop_table("checks")
