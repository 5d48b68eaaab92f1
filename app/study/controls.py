"""The experimenter's switches over a study, read by the participant entry.

Plain functions on a SQLAlchemy session (the caller's transaction); every change is logged to
the append-only event log, so when recruitment was closed can be read back. The entry consults
`entry_pool`: a closed study turns new participants away, and pilot mode records every
newcomer as a pilot.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Literal

from sqlalchemy.orm import Session

from app.db.models import Event, StudyControl, utcnow
from app.study.errors import RecruitmentClosedError

Pool = Literal["live", "pilot"]


@dataclass(frozen=True)
class Controls:
    """A study's switches (`updated_at` None: never changed, the defaults)."""

    recruitment_open: bool
    pilot_mode: bool
    updated_at: dt.datetime | None


def read_controls(session: Session, study_id: int) -> Controls:
    """The study's switches."""
    row = session.get(StudyControl, study_id)
    if row is None:
        return Controls(recruitment_open=True, pilot_mode=False, updated_at=None)
    return Controls(row.recruitment_open, row.pilot_mode, row.updated_at)


def set_controls(
    session: Session,
    study_id: int,
    *,
    recruitment_open: bool | None = None,
    pilot_mode: bool | None = None,
) -> Controls:
    """Change the switches given (None: leave as is) and log the change."""
    row = session.get(StudyControl, study_id)
    if row is None:
        row = StudyControl(study_id=study_id, recruitment_open=True, pilot_mode=False)
        session.add(row)
    before = {"recruitment_open": row.recruitment_open, "pilot_mode": row.pilot_mode}
    if recruitment_open is not None:
        row.recruitment_open = recruitment_open
    if pilot_mode is not None:
        row.pilot_mode = pilot_mode
    after = {"recruitment_open": row.recruitment_open, "pilot_mode": row.pilot_mode}
    row.updated_at = utcnow()
    if after != before:
        session.add(
            Event(
                study_id=study_id, kind="study_controls_changed", data={"from": before, "to": after}
            )
        )
    session.flush()
    return Controls(row.recruitment_open, row.pilot_mode, row.updated_at)


def entry_pool(session: Session, study_id: int, pool: Pool) -> Pool:
    """The pool a new participant joins, as the switches decide.

    Raises:
        RecruitmentClosedError: recruitment is closed.
    """
    c = read_controls(session, study_id)
    if not c.recruitment_open:
        raise RecruitmentClosedError(
            "this study is not taking new participants at the moment; thank you for your interest"
        )
    return "pilot" if c.pilot_mode else pool
