"""Every page kind, by the name page keys use: the one place the kernel finds a page kind."""

from __future__ import annotations

from app.study.pages import (
    browser_check,
    calibration,
    collaboration,
    complete,
    consent,
    debrief,
    demographics,
    estimation,
    instructions,
    ratings,
    trial,
)
from app.study.pages.base import PageType

_BEFORE_ROBOTS = (browser_check, consent, demographics, instructions)
_PER_ROBOT = (calibration, estimation, collaboration, ratings, trial)
_AFTER_ROBOTS = (debrief, complete)

PAGES: dict[str, PageType] = {
    m.PAGE.kind: m.PAGE for m in (*_BEFORE_ROBOTS, *_PER_ROBOT, *_AFTER_ROBOTS)
}
