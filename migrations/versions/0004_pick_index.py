"""The pick index: where a pick's messages are in its file (MCAP message sequence), and an
index on the pick id alone (``review show PICK_ID`` without ``--camera``).

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-13
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("picks") as batch:
        batch.add_column(sa.Column("sequence", sa.Integer(), server_default="0", nullable=False))
    op.create_index("ix_picks_pick_id", "picks", ["pick_id"])


def downgrade() -> None:
    op.drop_index("ix_picks_pick_id", table_name="picks")
    with op.batch_alter_table("picks") as batch:
        batch.drop_column("sequence")
