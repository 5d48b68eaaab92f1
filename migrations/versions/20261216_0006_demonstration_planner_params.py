"""each demonstration shown records the planner parameter file it was planned with

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16 03:30:00

`demonstrations_shown.planner_params_sha256`: the SHA-256 of the planner parameter file
(a robot file's `planner_params`, or the study's `design.planner_params`, e.g. a fitted
`remp.toml`). Rows from before it have NULL.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = '0006'
down_revision: str | None = '0005'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column(
        'demonstrations_shown',
        sa.Column('planner_params_sha256', sa.String(length=64), nullable=True),
    )


def downgrade() -> None:
    with op.batch_alter_table('demonstrations_shown') as batch:
        batch.drop_column('planner_params_sha256')
