"""The page kinds' interactive actions (`app.study.actions.PageAction`): a demonstration's
plays, the adaptive condition's estimates, the game's moves. One route each, made from what
the kinds declare (`router_for`); the page kind the participant is on decides whether it
takes the action."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from inspect import Parameter, Signature
from typing import Annotated, Any

from fastapi import APIRouter, Path, Request
from pydantic import BaseModel

from app.server.deps import MeDep
from app.study.actions import PageAction
from app.study.pages.registry import PageRegistry
from app.study.responses import ErrorOut


def _endpoint(action: PageAction) -> Callable[..., Awaitable[BaseModel]]:
    """The route's function: its signature says FastAPI's parameters (the participant, the
    path parameters with their bounds, the body)."""

    async def endpoint(*, request: Request, me: Any, body: BaseModel, **path: int) -> BaseModel:
        # an answer's earlier submission (a retry's) is read with the participant
        out = await me.answer(getattr(body, "submission_id", None), action.handler, body, **path)
        if action.wakes_planner is not None and action.wakes_planner(out):
            dispatcher = getattr(request.app.state, "adaptive", None)
            if dispatcher is not None:
                dispatcher.notify()  # committed: this process's dispatcher claims it at once
        return out

    def keyword(name: str, annotation: Any) -> Parameter:
        return Parameter(name, Parameter.KEYWORD_ONLY, annotation=annotation)

    endpoint.__signature__ = Signature(  # type: ignore[attr-defined]
        [
            keyword("request", Request),
            keyword("me", MeDep),
            *(keyword(n, Annotated[int, Path(ge=lo, le=hi)]) for n, lo, hi in action.path_params),
            keyword("body", action.request),
        ],
        return_annotation=action.response,
    )
    endpoint.__name__ = endpoint.__qualname__ = action.name
    endpoint.__doc__ = action.summary
    return endpoint


def router_for(pages: PageRegistry) -> APIRouter:
    """Every action of `pages`' kinds, at `POST /api/participant/<path>`."""
    router = APIRouter(prefix="/api/participant")
    for action in pages.actions:
        router.add_api_route(
            f"/{action.path}",
            _endpoint(action),
            methods=["POST"],
            name=action.name,
            tags=[action.tag],
            response_model=action.response,
            responses={s: {"model": ErrorOut} for s in action.errors},
        )
    return router
