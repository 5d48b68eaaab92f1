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

_JSON = ('selected_points', 'mask', 'strokes', 'seen', 'seen_designs')
_ESTIMATE = ('assignment_id', 'mode', 'selected_points', 'mask', 'strokes', 'iou', 'n_selected')
_TRIAL = (
    'assignment_id', 'trial', 'demonstration_id', 'seen', 'seen_designs', 'mask', 'strokes',
    'iou', 'n_selected',
)
_INDEXES = (
    ('uq_drawing_trial', ['assignment_id', 'trial'], 'trial IS NOT NULL'),
    ('uq_drawing_estimate', ['assignment_id'], 'trial IS NULL'),
)
_ESTIMATE_COLUMNS = ", ".join((*_ESTIMATE, 'created_at'))
_TRIAL_COLUMNS = ", ".join((*_TRIAL, 'created_at'))


def _table(name: str, columns: Sequence[str], nullable: Sequence[str], *extra: object) -> None:
    """Create table `name` with an id, `columns` (of their one type each) and created_at."""
    types = {'mode': sa.String(length=16), 'iou': sa.Float(), **{c: sa.JSON() for c in _JSON}}
    cols = [sa.Column(c, types.get(c, sa.Integer()), nullable=c in nullable) for c in columns]
    targets = {'assignment_id': 'assignments.id', 'demonstration_id': 'demonstrations_shown.id'}
    fks = [sa.ForeignKeyConstraint([c], [t]) for c, t in targets.items() if c in columns]
    op.create_table(
        name,
        sa.Column('id', sa.Integer(), nullable=False),
        *cols,
        sa.Column('created_at', app.db.models.UTCDateTime(), nullable=False),
        *fks,
        sa.PrimaryKeyConstraint('id'),
        *extra,
    )


def upgrade() -> None:
    columns = ('assignment_id', 'trial', 'demonstration_id', 'mode', *_JSON, 'iou', 'n_selected')
    _table('drawings', columns, ('trial', 'demonstration_id', *_JSON))
    with op.batch_alter_table('drawings', schema=None) as batch_op:
        # one estimate per assignment, one drawing per trial: partial unique indexes
        for name, columns, where in _INDEXES:
            batch_op.create_index(
                name, columns, unique=True,
                sqlite_where=sa.text(where), postgresql_where=sa.text(where),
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
    _table('estimates', _ESTIMATE, _JSON, sa.UniqueConstraint('assignment_id'))
    unique = sa.UniqueConstraint('assignment_id', 'trial', name='uq_trial_drawing')
    _table('trial_drawings', _TRIAL, (), unique)
    op.execute(
        f"INSERT INTO estimates ({_ESTIMATE_COLUMNS}) "
        f"SELECT {_ESTIMATE_COLUMNS} FROM drawings WHERE trial IS NULL ORDER BY id"
    )
    op.execute(
        f"INSERT INTO trial_drawings ({_TRIAL_COLUMNS}) "
        f"SELECT {_TRIAL_COLUMNS} FROM drawings WHERE trial IS NOT NULL ORDER BY id"
    )
    with op.batch_alter_table('drawings', schema=None) as batch_op:
        for name, _, _ in _INDEXES:
            batch_op.drop_index(name)
    op.drop_table('drawings')
