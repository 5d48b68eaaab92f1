"""The collaboration game (method §7) as stored: its table, and the moves of human and robot."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Literal

import numpy as np
from sqlalchemy import bindparam, insert, select, update
from sqlalchemy.orm import Session

from app.core.game.policies import UniformRobot
from app.core.game.runner import step as game_step
from app.core.game.state import TableState
from app.db.direct import Direct
from app.db.models import Assignment, Game, Move, Participant, table_of, utcnow
from app.db.session import is_read
from app.study.actions import PageAction
from app.study.answers import MoveSubmission
from app.study.context import StudyContext, log
from app.study.errors import ConflictError, InvalidAnswerError, WrongPageError
from app.study.responses import MoveOut
from app.study.state import assignment_for, current_page, once

# Built once (building and keying a statement per call costs more than running it). The game
# is read and written as Core statements, a move's on the driver's cursor (`app.db.direct`):
# its layout, a JSON column, is never read back (the prepared robot has the objects), and the
# ORM's unit of work cost more than the statements.
_games, _moves = table_of(Game), table_of(Move)
_GAME_STATE = select(_games.c.id, _games.c.seed, _games.c.n_steps, _games.c.finished_at).where(
    _games.c.assignment_id == bindparam("aid")
)
_assignments = table_of(Assignment)
_GAME_AT = Direct(
    select(_assignments.c.robot_id, *_GAME_STATE.selected_columns)
    .join_from(_games, _assignments, _assignments.c.id == _games.c.assignment_id)
    .where(_assignments.c.participant_id == bindparam("pid"))
    .where(_assignments.c.position == bindparam("pos"))
)
"""The game by participant and robot position: a move needs no assignment objects."""
_MOVES = Direct(
    select(_moves.c.step, _moves.c.actor, _moves.c.object_id, _moves.c.step_reward)
    .where(_moves.c.game_id == bindparam("gid"))
    .order_by(_moves.c.id)
)
_INSERT_GAME = insert(_games)
_INSERT_MOVE = Direct(insert(_moves))
_UPDATE_GAME = Direct(update(_games).where(_games.c.id == bindparam("gid")))
"""Sets the columns its parameters name."""


@dataclass(frozen=True)
class GameState:
    """What the page and a move need of an assignment's game."""

    id: int
    seed: int
    n_steps: int
    finished_at: dt.datetime | None


@dataclass(frozen=True)
class MoveState:
    """One move of a game (the human's, then the robot's answer, per step)."""

    step: int
    actor: str
    object_id: str | None
    step_reward: float | None


def game_state(session: Session, assignment_id: int) -> GameState | None:
    """The assignment's game, if it was set up."""
    row = session.execute(_GAME_STATE, {"aid": assignment_id}).first()
    return None if row is None else GameState(*row)


def ensure_game(session: Session, ctx: StudyContext, asg: Assignment) -> GameState:
    """The assignment's game, set up the first time it is needed."""
    game = game_state(session, asg.id)
    if game is None:
        pr = ctx.prepared.robots[asg.robot_id]
        values = {
            "assignment_id": asg.id,
            "layout": [
                {"id": o.id, "x": o.x, "y": o.y, "cell": list(o.cell), "reachable": o.reachable}
                for o in pr.objects
            ],
            "seed": ctx.rng.randrange(2**31),
            "n_steps": 0,
        }
        if is_read(session):  # the pending row makes the read run again as a write
            session.add(Game(**values))
            session.flush()
        else:
            session.connection().execute(_INSERT_GAME, values)
        game = GameState(*session.execute(_GAME_STATE, {"aid": asg.id}).one())
    return game


def as_actor(actor: str) -> Literal["human", "robot"]:
    return "human" if actor == "human" else "robot"


def game_moves(session: Session, game: GameState) -> list[MoveState]:
    """The game's moves in order."""
    return [MoveState(*r) for r in _MOVES.run(session, {"gid": game.id})]


def move_views(moves: list[MoveState]) -> list[MoveOut]:
    out: list[MoveOut] = []
    total = 0.0
    for human, robot in zip(moves[::2], moves[1::2], strict=False):
        total += robot.step_reward or 0.0
        out.append(
            MoveOut(
                step=human.step,
                human_object=human.object_id or "",
                robot_object=robot.object_id,
                step_reward=robot.step_reward or 0.0,
                total_reward=total,
                done=False,
            )
        )
    return out


def make_move(
    session: Session, ctx: StudyContext, p: Participant, object_id: str, client_id: str
) -> MoveOut:
    """The participant takes `object_id`; the robot answers by its uniform policy."""

    def action() -> MoveOut:
        page = current_page(p)
        if not ctx.pages[page.kind].takes(MOVE):
            raise WrongPageError(
                "objects are taken on the collaboration page; you are on " + page.key,
                current_page=page.key,
            )
        found = None
        if "assignments" not in p.__dict__ and page.robot_position is not None:
            # one statement instead of loading the assignments first (the page's view set the
            # game up; none found: the way below, which sets it up or refuses)
            at = {"pid": p.id, "pos": page.robot_position}
            found = _GAME_AT.run(session, at).first()
        if found is not None:
            robot_id, game = found[0], GameState(*found[1:])
        else:
            asg = assignment_for(p, page)
            robot_id = asg.robot_id
            game = ensure_game(session, ctx, asg)
        pr = ctx.prepared.robots[robot_id]
        moves = game_moves(session, game)
        taken = {m.object_id for m in moves if m.object_id}
        by_id = {o.id: o for o in pr.objects}
        if object_id not in by_id:
            raise InvalidAnswerError(
                f"field 'object_id': unknown object {object_id!r}; objects: {sorted(by_id)}"
            )
        if game.finished_at is not None:
            raise ConflictError("the table is already clear")
        if object_id in taken:
            raise ConflictError(f"object {object_id} has already been taken")
        state = TableState(objects=frozenset(o.cell for o in pr.objects if o.id not in taken))
        step_no = game.n_steps + 1
        rng = np.random.default_rng([game.seed, step_no])
        assert pr.layout is not None  # a collaboration page implies a layout (config check)
        res = game_step(pr.layout, state, by_id[object_id].cell, UniformRobot(), rng, ctx.game)
        by_cell = {o.cell: o.id for o in pr.objects}
        robot_obj = by_cell[res.robot] if res.robot is not None else None
        now = utcnow()
        _INSERT_MOVE.run_many(
            session,
            [
                {
                    "game_id": game.id,
                    "step": step_no,
                    "actor": actor,
                    "object_id": obj,
                    "step_reward": reward,
                    "created_at": now,
                }
                for actor, obj, reward in (
                    ("human", object_id, None),
                    ("robot", robot_obj, res.reward),
                )
            ],
        )
        total = sum((m.step_reward or 0.0) for m in moves) + res.reward
        done = {"finished_at": now, "total_reward": total} if res.done else {}
        _UPDATE_GAME.run(session, {"gid": game.id, "n_steps": step_no, **done})
        log(
            session,
            "move",
            study_id=ctx.study_id,
            participant=p,
            page_key=page.key,
            step=step_no,
            human=object_id,
            robot=robot_obj,
            reward=res.reward,
        )
        return MoveOut(
            step=step_no,
            human_object=object_id,
            robot_object=robot_obj,
            step_reward=res.reward,
            total_reward=total,
            done=res.done,
        )

    return once(session, p, client_id, "move", {"object_id": object_id}, action, MoveOut)


def _move(session: Session, ctx: StudyContext, p: Participant, body: MoveSubmission) -> MoveOut:
    return make_move(session, ctx, p, body.object_id, body.submission_id)


MOVE = PageAction(
    path="game/moves",
    name="create_move",
    summary="Take an object; the robot answers by its uniform policy (stored with the move).",
    tag="games",
    request=MoveSubmission,
    response=MoveOut,
    handler=_move,
)
"""A move of the game, taken by the pages that list it (the collaboration page)."""
