"""The exclusion rules applied as answers arrive: the study server calls `record_outcome` in
the transaction that stores each answer, so what the rules said of a participant, and under
which rules, is on record (`rule_outcomes`, and a `rules_evaluated` event for every change).

The outcome is evaluated by the same code the results use (`app.results.records`'s
`participant_rules`, from the study's stored rules), so the record and the dashboard agree
until the study file's rules change. It runs inside the write of every answer to a page the
rules read, so it reads only the rules' inputs, as columns, and writes only a change.
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError
from sqlalchemy import bindparam, insert, select, update
from sqlalchemy.orm import Session

from app.core.errors import ConfigError
from app.db import models as db
from app.db.direct import Direct
from app.results.records import participant_rules, rule_inputs
from app.results.rules import DEFAULT_RULES, ExclusionRules, RuleOutcome

# Built once, run on the driver's cursor (`app.db.direct`): it runs with most answers.
_studies, _outcomes, _events = (
    db.table_of(db.Study),
    db.table_of(db.RuleOutcome),
    db.table_of(db.Event),
)
_STUDY_RULES = Direct(
    select(_studies.c.config["exclusion"]).where(_studies.c.id == bindparam("sid"))
)
_OUTCOME = Direct(
    select(_outcomes.c.id, _outcomes.c.rules_sha256, _outcomes.c.fired).where(
        _outcomes.c.participant_id == bindparam("pid")
    )
)
_INSERT_OUTCOME = Direct(insert(_outcomes))
_UPDATE_OUTCOME = Direct(update(_outcomes).where(_outcomes.c.id == bindparam("row_id")))
"""Sets the columns its parameters name."""
_INSERT_EVENT = Direct(insert(_events))


def study_rules(session: Session, study_id: int) -> ExclusionRules:
    """The exclusion rules of the study's stored config, as `load_study` reads them
    (`app.results.design.design_from_snapshot`: the defaults when the snapshot has none).

    Raises:
        ConfigError: the stored rules cannot be read.
    """
    stored = _STUDY_RULES.run(session, {"sid": study_id}).scalar_one()
    if stored is None:
        return DEFAULT_RULES
    try:
        return ExclusionRules.model_validate(stored)
    except ValidationError as exc:
        raise ConfigError(f"study {study_id}: the stored rules cannot be read: {exc}") from exc


def record_outcome(session: Session, participant: db.Participant) -> RuleOutcome:
    """Evaluate the study's rules for one participant and store the outcome when it changed.

    The study server calls it only after an answer the rules read (a page kind that declares
    so, `app.study.pages.kinds.PageKind.read_by_rules`) or one that ended the participant's
    visit, so the other pages cost nothing.

    Returns:
        what the rules say of the participant.
    """
    rules = study_rules(session, participant.study_id)
    checks, ratings = rule_inputs(session, participant.id)
    outcome = participant_rules(rules, participant, checks, ratings)
    fired: list[dict[str, Any]] = [{"rule": r.rule, "reason": r.reason} for r in outcome.fired]
    row = _OUTCOME.run(session, {"pid": participant.id}).first()
    if row is not None and row.rules_sha256 == outcome.rules_sha256 and row.fired == fired:
        return outcome
    values = {
        "rules_sha256": outcome.rules_sha256,
        "fired": fired,
        "excluded": outcome.excluded,
        "evaluated_at": db.utcnow(),
    }
    if row is None:
        _INSERT_OUTCOME.run(session, {"participant_id": participant.id, **values})
    else:
        _UPDATE_OUTCOME.run(session, {"row_id": row.id, **values})
    _INSERT_EVENT.run(
        session,
        {
            "study_id": participant.study_id,
            "participant_id": participant.id,
            "kind": "rules_evaluated",
            "page_key": None,
            "data": {"rules_sha256": outcome.rules_sha256, "fired": fired},
            "created_at": values["evaluated_at"],
        },
    )
    return outcome
