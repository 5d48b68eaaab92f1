"""one drawings table for the main study's estimates and the pre-study's trial drawings

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16 01:50:00

`estimates` rows arrive with `trial` NULL, `trial_drawings` rows with mode 'drawing'; ids are
renumbered (nothing refers to them). The downgrade splits the table back by `trial`.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.db.models

revision: str = '0004'
down_revision: str | None = '0003'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_ESTIMATE_COLUMNS = "assignment_id, mode, selected_points, mask, strokes, iou, n_selected, created_at"
_TRIAL_COLUMNS = (
    "assignment_id, trial, demonstration_id, seen, seen_designs, mask, strokes, iou, "
    "n_selected, created_at"
)


def _timestamps() -> sa.Column[object]:
    return sa.Column('created_at', app.db.models.UTCDateTime(), nullable=False)


def upgrade() -> None:
    op.create_table(
        'drawings',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('assignment_id', sa.Integer(), nullable=False),
        sa.Column('trial', sa.Integer(), nullable=True),
        sa.Column('demonstration_id', sa.Integer(), nullable=True),
        sa.Column('mode', sa.String(length=16), nullable=False),
        sa.Column('selected_points', sa.JSON(), nullable=True),
        sa.Column('mask', sa.JSON(), nullable=True),
        sa.Column('strokes', sa.JSON(), nullable=True),
        sa.Column('seen', sa.JSON(), nullable=True),
        sa.Column('seen_designs', sa.JSON(), nullable=True),
        sa.Column('iou', sa.Float(), nullable=False),
        sa.Column('n_selected', sa.Integer(), nullable=False),
        _timestamps(),
        sa.ForeignKeyConstraint(['assignment_id'], ['assignments.id']),
        sa.ForeignKeyConstraint(['demonstration_id'], ['demonstrations_shown.id']),
        sa.PrimaryKeyConstraint('id'),
    )
    with op.batch_alter_table('drawings', schema=None) as batch_op:
        batch_op.create_index(
            'uq_drawing_trial',
            ['assignment_id', 'trial'],
            unique=True,
            sqlite_where=sa.text('trial IS NOT NULL'),
            postgresql_where=sa.text('trial IS NOT NULL'),
        )
        batch_op.create_index(
            'uq_drawing_estimate',
            ['assignment_id'],
            unique=True,
            sqlite_where=sa.text('trial IS NULL'),
            postgresql_where=sa.text('trial IS NULL'),
        )
    op.execute(
        f"INSERT INTO drawings ({_ESTIMATE_COLUMNS}) "
        f"SELECT {_ESTIMATE_COLUMNS} FROM estimates ORDER BY id"
    )
    op.execute(
        f"INSERT INTO drawings (mode, {_TRIAL_COLUMNS}) "
        f"SELECT 'drawing', {_TRIAL_COLUMNS} FROM trial_drawings ORDER BY id"
    )
    op.drop_table('trial_drawings')
    op.drop_table('estimates')


def downgrade() -> None:
    op.create_table(
        'estimates',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('assignment_id', sa.Integer(), nullable=False),
        sa.Column('mode', sa.String(length=16), nullable=False),
        sa.Column('selected_points', sa.JSON(), nullable=True),
        sa.Column('mask', sa.JSON(), nullable=True),
        sa.Column('strokes', sa.JSON(), nullable=True),
        sa.Column('iou', sa.Float(), nullable=False),
        sa.Column('n_selected', sa.Integer(), nullable=False),
        _timestamps(),
        sa.ForeignKeyConstraint(['assignment_id'], ['assignments.id']),
        sa.PrimaryKeyConstraint('id'),
        sa.UniqueConstraint('assignment_id'),
    )
    op.create_table(
        'trial_drawings',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('assignment_id', sa.Integer(), nullable=False),
        sa.Column('trial', sa.Integer(), nullable=False),
        sa.Column('demonstration_id', sa.Integer(), nullable=False),
        sa.Column('seen', sa.JSON(), nullable=False),
        sa.Column('seen_designs', sa.JSON(), nullable=False),
        sa.Column('mask', sa.JSON(), nullable=False),
        sa.Column('strokes', sa.JSON(), nullable=False),
        sa.Column('iou', sa.Float(), nullable=False),
        sa.Column('n_selected', sa.Integer(), nullable=False),
        _timestamps(),
        sa.ForeignKeyConstraint(['assignment_id'], ['assignments.id']),
        sa.ForeignKeyConstraint(['demonstration_id'], ['demonstrations_shown.id']),
        sa.PrimaryKeyConstraint('id'),
        sa.UniqueConstraint('assignment_id', 'trial', name='uq_trial_drawing'),
    )
    op.execute(
        f"INSERT INTO estimates ({_ESTIMATE_COLUMNS}) "
        f"SELECT {_ESTIMATE_COLUMNS} FROM drawings WHERE trial IS NULL ORDER BY id"
    )
    op.execute(
        f"INSERT INTO trial_drawings ({_TRIAL_COLUMNS}) "
        f"SELECT {_TRIAL_COLUMNS} FROM drawings WHERE trial IS NOT NULL ORDER BY id"
    )
    with op.batch_alter_table('drawings', schema=None) as batch_op:
        batch_op.drop_index('uq_drawing_estimate')
        batch_op.drop_index('uq_drawing_trial')
    op.drop_table('drawings')
