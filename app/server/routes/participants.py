"""Entry, the current page, and page submissions of the participant holding the token.

The routes are made for a page registry (`router_for`): the page they answer with is
documented, and checked, as the union of its kinds' pages tagged by `kind`.
"""

from __future__ import annotations

import logging
import math
from typing import Annotated

from fastapi import APIRouter, Header, HTTPException, Path, Request

from app.server.deps import DbDep, EntryLimitDep, MeDep
from app.study.answers import EntryRequest, PageSubmission
from app.study.arrival import arrive
from app.study.entry import parse_entry
from app.study.flow import submit_page, view_page
from app.study.pages.registry import PageRegistry
from app.study.responses import EntryOut, ErrorOut, PageOut, SubmitOut

logger = logging.getLogger(__name__)

_ERRORS: dict[int | str, dict[str, object]] = {
    s: {"model": ErrorOut} for s in (401, 403, 404, 409, 413, 422, 429)
}
PageKey = Annotated[str, Path(pattern=r"^[a-z0-9_.]{1,64}$")]


def router_for(pages: PageRegistry) -> APIRouter:
    """The participant's entry, page and submission routes, answering with `pages`' pages."""
    router = APIRouter(prefix="/api", tags=["participants"])

    @router.post("/participants", responses=_ERRORS)
    async def create_participant(
        *,
        request: Request,
        db: DbDep,
        limit: EntryLimitDep,
        body: EntryRequest,
        user_agent: Annotated[str | None, Header()] = None,
    ) -> EntryOut:
        """Start the study from an entry link (a retried entry with the same token is the same; a
        known platform id returns as `app.study.arrival` says). An address that made
        `entry_limit_per_address` new participants within the window is answered 429."""
        # A link no entry can come of (bad platform ids, an MTurk preview) is refused before the
        # database: nobody is known yet, so nothing may be written for it.
        parse_entry(db.context.config, dict(body.params), bot=body.bot)
        client = request.client.host if request.client else "unknown"
        wait = limit.retry_after(client)
        if wait is not None:
            seconds = max(1, math.ceil(wait))
            raise HTTPException(
                status_code=429,
                detail=f"too many new entries from this address: try again in {seconds} s",
                headers={"Retry-After": str(seconds)},
            )
        participant, resumed = await db.write(arrive, body, user_agent)
        if not resumed:
            limit.count(client)
        return EntryOut(participant_id=participant.public_id, resumed=resumed)

    @router.get("/participant/page", responses=_ERRORS, response_model=pages.page_out)
    async def read_page(*, me: MeDep) -> PageOut:
        """The page the participant is on, as the server decides."""
        return await me.read(view_page)

    @router.post("/participant/pages/{key}", responses=_ERRORS, response_model=pages.submit_out)
    async def submit_answer(
        *,
        me: MeDep,
        key: PageKey,
        body: PageSubmission,
    ) -> SubmitOut:
        """Store the answer of the current page and move on; the answer carries the next page
        (as GET /api/participant/page returns it), so no second request is needed."""
        out = await me.answer(body.submission_id, submit_page, key, body)
        if out.advanced and out.page is None:
            # The answer's transaction locked the study (a consent) or could not show the page:
            # it is viewed in a transaction of its own. The answer is stored whatever happens
            # here, so a failure leaves the page to the browser, which reads it as after a reload.
            try:
                out = out.model_copy(update={"page": await me.read(view_page)})
            except Exception:
                logger.warning("could not show the page after %s's answer", key, exc_info=True)
        return out

    return router
