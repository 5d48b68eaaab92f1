"""The last page: the completion code and the way back to the crowd platform; nothing to submit.

The terminal pages of those who declined or whose browser was refused (`declined`,
`refused_browser`) are of this kind too; their text is `terminal_text`.
"""

from __future__ import annotations

from app.db.models import Participant
from app.study.config import StudyConfig
from app.study.context import completion_links, paragraphs
from app.study.pages.base import PageCall, PageType
from app.study.views import CompleteContent, TextContent


def content(call: PageCall) -> CompleteContent:
    p = call.participant
    redirect, mturk = completion_links(call.ctx, p)
    return CompleteContent(
        paragraphs=paragraphs(call.texts.complete),
        completion_code=p.completion_code or "",
        redirect_url=redirect,
        mturk_submit_url=mturk,
        mturk_assignment_id=p.platform_assignment_id,
    )


def terminal_text(config: StudyConfig, p: Participant) -> TextContent:
    """What a participant who declined, or whose browser was refused, reads."""
    t = config.texts
    if p.status == "declined":
        text = t.declined
    elif (p.browser or {}).get("refused") == "webgl":
        text = t.refused_browser_webgl
    elif (p.browser or {}).get("refused") == "software_rendering":
        text = t.refused_browser_software
    else:
        text = t.refused_browser_phone
    return TextContent(paragraphs=paragraphs(text))


PAGE = PageType("complete", None, content, store=None)
