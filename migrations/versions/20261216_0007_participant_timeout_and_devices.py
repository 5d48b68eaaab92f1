"""participants record a time-out and how often they changed device

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-16 05:10:00

`participants.timed_out_at`: when an unfinished visit ran past the study's
`recruitment.time_limit_minutes` (NULL: it did not). `participants.device_changes`: how often the
participant continued on another device with the same platform ids (0 before this revision).
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0007'
down_revision: str | None = '0006'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column('participants', sa.Column('timed_out_at', sa.DateTime(), nullable=True))
    op.add_column(
        'participants',
        sa.Column('device_changes', sa.Integer(), nullable=False, server_default='0'),
    )


def downgrade() -> None:
    with op.batch_alter_table('participants') as batch:
        batch.drop_column('device_changes')
        batch.drop_column('timed_out_at')
