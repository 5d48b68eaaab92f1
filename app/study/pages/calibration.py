"""Calibration: the robot's demonstrations in order, each watched to the end before the next."""

from __future__ import annotations

from sqlalchemy import select

from app.db.models import DemonstrationShown
from app.study.answers import EmptyAnswer
from app.study.context import paragraphs
from app.study.demonstrations import demonstration_views, ensure_demonstrations
from app.study.errors import NotReadyError
from app.study.pages.base import PageCall, PageType
from app.study.views import CalibrationContent


def content(call: PageCall) -> CalibrationContent:
    shown = ensure_demonstrations(call.session, call.ctx, call.assignment)
    return CalibrationContent(
        paragraphs=paragraphs(call.texts.calibration),
        viewer_url=call.ctx.viewer_url,
        min_watch_fraction=call.config.calibration.min_watch_fraction,
        demonstrations=demonstration_views(call.session, call.ctx, shown),
    )


def store(call: PageCall, a: EmptyAnswer) -> str | None:
    shown = ensure_demonstrations(call.session, call.ctx, call.assignment)
    unwatched = [d.index + 1 for d in shown if d.watched_at is None]
    if unwatched:
        raise NotReadyError(
            "please watch every motion to the end first (not yet: "
            + ", ".join(f"motion {i}" for i in unwatched)
            + ")"
        )
    return None


def missing(call: PageCall) -> list[str]:
    shown = call.session.scalars(
        select(DemonstrationShown).where(DemonstrationShown.assignment_id == call.assignment.id)
    ).all()
    n = call.config.design.demonstrations
    if len(shown) != n or any(d.watched_at is None for d in shown):
        return ["demonstrations watched"]
    return []


PAGE = PageType("calibration", EmptyAnswer, content, store, missing)
