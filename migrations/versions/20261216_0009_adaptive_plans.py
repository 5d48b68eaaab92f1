"""the adaptive condition: its plans, and where each demonstration shown came from

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-16 08:10:00

`adaptive_plans`: one row per demonstration the adaptive condition plans during the study
(assignment, index >= 1), with the planner's inputs (JSON), its status (pending, running,
ready, fallback, failed), the planned recording, length, hand path and predicted mismatch,
and when it was queued, claimed (by which server process), due and finished.
`demonstrations_shown.source` (prepared, adaptive, fallback; NULL on older rows) and
`demonstrations_shown.adaptive_plan_id`.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

from app.db.models import UTCDateTime

revision: str = '0009'
down_revision: str | None = '0008'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        'adaptive_plans',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('assignment_id', sa.Integer(), nullable=False),
        sa.Column('index', sa.Integer(), nullable=False),
        sa.Column('status', sa.String(length=16), nullable=False),
        sa.Column('drawing_id', sa.Integer(), nullable=False),
        sa.Column('inputs', sa.JSON(), nullable=False),
        sa.Column('candidate', sa.Integer(), nullable=True),
        sa.Column('recording', sa.String(length=256), nullable=True),
        sa.Column('duration_s', sa.Float(), nullable=True),
        sa.Column('hand_path', sa.JSON(), nullable=True),
        sa.Column('predicted_mismatch', sa.Float(), nullable=True),
        sa.Column('plan_seconds', sa.Float(), nullable=True),
        sa.Column('error', sa.Text(), nullable=True),
        sa.Column('created_at', UTCDateTime(), nullable=False),
        sa.Column('deadline_at', UTCDateTime(), nullable=False),
        sa.Column('claimed_at', UTCDateTime(), nullable=True),
        sa.Column('claimed_by', sa.String(length=64), nullable=True),
        sa.Column('finished_at', UTCDateTime(), nullable=True),
        sa.CheckConstraint(
            "status IN ('pending', 'running', 'ready', 'fallback', 'failed')",
            name='ck_adaptive_plan_status',
        ),
        sa.CheckConstraint('"index" >= 1', name='ck_adaptive_plan_index'),
        sa.ForeignKeyConstraint(['assignment_id'], ['assignments.id']),
        sa.ForeignKeyConstraint(['drawing_id'], ['drawings.id']),
        sa.PrimaryKeyConstraint('id'),
        sa.UniqueConstraint('assignment_id', 'index', name='uq_adaptive_plan_index'),
    )
    op.create_index('ix_adaptive_plans_status', 'adaptive_plans', ['status', 'id'])
    with op.batch_alter_table('demonstrations_shown') as batch:
        batch.add_column(sa.Column('source', sa.String(length=16), nullable=True))
        batch.add_column(sa.Column('adaptive_plan_id', sa.Integer(), nullable=True))
        batch.create_foreign_key(
            'fk_demonstration_adaptive_plan', 'adaptive_plans', ['adaptive_plan_id'], ['id']
        )


def downgrade() -> None:
    with op.batch_alter_table('demonstrations_shown') as batch:
        batch.drop_constraint('fk_demonstration_adaptive_plan', type_='foreignkey')
        batch.drop_column('adaptive_plan_id')
        batch.drop_column('source')
    op.drop_index('ix_adaptive_plans_status', table_name='adaptive_plans')
    op.drop_table('adaptive_plans')
