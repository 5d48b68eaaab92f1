"""Consent: agreeing assigns the robots; declining keeps nothing that describes the person."""

from __future__ import annotations

from sqlalchemy import delete

from app.db.models import PageVisit, utcnow
from app.study.answers import Strict
from app.study.assignment import assign
from app.study.context import paragraphs
from app.study.pages.base import PageCall, PageType
from app.study.views import TextContent


class ConsentAnswer(Strict):
    """Agree or decline."""

    agree: bool


def content(call: PageCall) -> TextContent:
    return TextContent(paragraphs=paragraphs(call.texts.consent))


def store(call: PageCall, a: ConsentAnswer) -> str | None:
    session, ctx, p = call.session, call.ctx, call.participant
    now = utcnow()
    if not a.agree:
        # Only the decline is kept: nothing that describes the person stays behind.
        p.status = "declined"
        p.declined_at = now
        p.user_agent = None
        p.browser = None
        session.execute(delete(PageVisit).where(PageVisit.participant_id == p.id))
        call.log("consent_declined")
        return None
    p.consented_at = now
    made = assign(
        session, ctx.config, p, rng=ctx.rng, now=now, ready_seeds=ctx.prepared.ready_seeds
    )
    session.refresh(p, ["assignments"])
    call.log(
        "assigned",
        assignments=[
            {
                "position": x.position,
                "robot": x.robot_id,
                "condition": x.condition,
                "seed": x.sequence_seed,
            }
            for x in made
        ],
    )
    return None


def missing(call: PageCall) -> list[str]:
    return ["consent"] if call.participant.consented_at is None else []


PAGE = PageType("consent", ConsentAnswer, content, store, missing)
