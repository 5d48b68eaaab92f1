"""What anyone may read about the study before entering it."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import ContextDep
from app.study.flow import study_info
from app.study.views import StudyInfo

router = APIRouter(prefix="/api/study", tags=["study"])


@router.get("")
def read_study(*, context: ContextDep) -> StudyInfo:
    """The study's title, welcome and preview texts, and browser requirements."""
    return study_info(context.config)
