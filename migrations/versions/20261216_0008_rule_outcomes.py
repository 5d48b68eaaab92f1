"""each participant's exclusion-rule outcome, recorded as their answers arrive

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-16 05:10:00

`rule_outcomes`: one row per participant with the study's exclusion rules that fired (rule
and reason, JSON), whether they exclude, and the SHA-256 of the rules evaluated
(`app.results.rules`). Participants from before it have no row until they answer again; the
results evaluate the rules from their stored answers either way.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from app.db.models import UTCDateTime

revision: str = '0008'
down_revision: str | None = '0007'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        'rule_outcomes',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('participant_id', sa.Integer(), nullable=False),
        sa.Column('rules_sha256', sa.String(length=64), nullable=False),
        sa.Column('fired', sa.JSON(), nullable=False),
        sa.Column('excluded', sa.Boolean(), nullable=False),
        sa.Column('evaluated_at', UTCDateTime(), nullable=False),
        sa.ForeignKeyConstraint(['participant_id'], ['participants.id']),
        sa.PrimaryKeyConstraint('id'),
        sa.UniqueConstraint('participant_id'),
    )


def downgrade() -> None:
    op.drop_table('rule_outcomes')
