"""dashboard sessions and the login lock-out in the database, shared by every server process

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16 02:30:00

Also: on PostgreSQL the event log's append-only trigger raises an integrity error
(SQLSTATE 23001, restrict_violation), as SQLite's does, instead of a generic one.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

import app.db.models

revision: str = '0005'
down_revision: str | None = '0004'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_PG_FUNCTION = """
CREATE OR REPLACE FUNCTION events_append_only() RETURNS trigger AS $$
BEGIN RAISE EXCEPTION 'the event log is append-only'{errcode}; END
$$ LANGUAGE plpgsql;
"""


def upgrade() -> None:
    op.create_table(
        'dashboard_sessions',
        sa.Column('token_sha256', sa.String(length=64), nullable=False),
        sa.Column('expires_at', sa.Float(), nullable=False),
        sa.Column('created_at', app.db.models.UTCDateTime(), nullable=False),
        sa.PrimaryKeyConstraint('token_sha256'),
    )
    op.create_table(
        'login_failures',
        sa.Column('client', sa.String(length=64), nullable=False),
        sa.Column('count', sa.Integer(), nullable=False),
        sa.Column('locked_until', sa.Float(), nullable=False),
        sa.Column('updated_at', sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint('client'),
    )
    if op.get_bind().dialect.name == "postgresql":
        op.execute(_PG_FUNCTION.format(errcode=" USING ERRCODE = 'restrict_violation'"))


def downgrade() -> None:
    if op.get_bind().dialect.name == "postgresql":
        op.execute(_PG_FUNCTION.format(errcode=""))
    op.drop_table('login_failures')
    op.drop_table('dashboard_sessions')
