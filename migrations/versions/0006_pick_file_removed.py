"""The pick index follows the files: when a pick's MCAP file is gone, its row is kept and marked
(``file_removed_ns``: when it was noticed; ``file_removed_by``: ``retention`` for the pick log's
own retention, ``missing`` for a file `review reindex` found gone).

Revision ID: 0006
Revises: 0005
Create Date: 2027-01-10
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("picks") as batch:
        batch.add_column(sa.Column("file_removed_ns", sa.BigInteger(), nullable=True))
        batch.add_column(sa.Column("file_removed_by", sa.String(16), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("picks") as batch:
        batch.drop_column("file_removed_by")
        batch.drop_column("file_removed_ns")
