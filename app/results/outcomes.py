"""The exclusion rules applied as answers arrive: the study server calls `record_outcome` in
the transaction that stores each answer, so what the rules said of a participant, and under
which rules, is on record (`rule_outcomes`, and a `rules_evaluated` event for every change).

The outcome is evaluated by the same code the results use (`app.results.data.load_study`), so
the record and the dashboard agree until the study file's rules change.
"""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db import models as db
from app.results.data import load_study

RULE_PAGES = frozenset({"browser_check", "consent", "instructions", "ratings"})
"""The page kinds whose answers the rules read (the browser check's verdict, a declined consent,
the comprehension and attention checks, the ratings); completion is seen by the status."""


def record_outcome(
    session: Session, participant: db.Participant, page_key: str | None = None
) -> db.RuleOutcome | None:
    """Evaluate the study's rules for one participant and store the outcome when it changed.

    With `page_key` (the page just answered), nothing is read unless that page's answers or
    the participant's status can change the outcome, so the other pages cost nothing.

    Returns:
        the participant's stored outcome (None when nothing was evaluated).
    """
    kind = page_key.rsplit(".", 1)[-1] if page_key is not None else None
    if kind is not None and kind not in RULE_PAGES and participant.status == "started":
        return None
    study_id, public_id = participant.study_id, participant.public_id
    data = load_study(session, study_id, public_id=public_id, hand_paths=False)
    p = data.participant(public_id)
    if p is None:
        return None
    outcome = p.rules
    fired = [{"rule": r.rule, "reason": r.reason} for r in outcome.fired]
    row = session.scalar(select(db.RuleOutcome).where(db.RuleOutcome.participant_id == p.id))
    if row is not None and row.rules_sha256 == outcome.rules_sha256 and row.fired == fired:
        return row
    now = db.utcnow()
    if row is None:
        row = db.RuleOutcome(participant_id=p.id)
        session.add(row)
    row.rules_sha256 = outcome.rules_sha256
    row.fired = fired
    row.excluded = outcome.excluded
    row.evaluated_at = now
    session.add(
        db.Event(
            study_id=study_id,
            participant_id=p.id,
            kind="rules_evaluated",
            data={"rules_sha256": outcome.rules_sha256, "fired": fired},
            created_at=now,
        )
    )
    return row
