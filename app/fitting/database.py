"""Participants' drawings read from the study app's database, as `DrawingSet`s per robot.

Two kinds of drawing are read, each with the hand paths of the demonstrations watched before
it, in order (`demonstrations_shown.hand_path`):

- pre-study trials (`trial_drawings`): drawn after each designed trajectory; `seen` lists the
  demonstrations watched so far, in order;
- main-study estimates in drawing mode (`estimates` with `mode = 'drawing'`): drawn after the
  whole sequence of the assignment (the calibration page requires every demonstration watched).

Demonstrations shown before hand paths were stored (no `hand_path`) cannot be fitted; drawings
that depend on them are skipped and counted.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
from sqlalchemy import Engine, create_engine, inspect, select
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session

from app.db.models import (
    Assignment,
    DemonstrationShown,
    Participant,
    Study,
)
from app.db.models import Drawing as DrawingRow
from app.errors import CalibrateError
from app.fitting.drawings import Drawing, DrawingDataError, DrawingSet, build_drawing_set
from app.robots.config import DEFAULT_CONFIG_DIR
from app.robots.model import load_robot

FloatArray = npt.NDArray[np.float64]
Pool = Literal["live", "pilot", "all"]


class DatabaseReadError(CalibrateError):
    """The database cannot be read as a study database, or holds nothing to fit."""


@dataclass
class LoadReport:
    """What was read.

    Attributes:
        studies: the studies' keys the drawings came from.
        skipped_without_paths: drawings skipped because a demonstration has no stored path.
        counts: per robot, (participants, drawings).
    """

    studies: list[str] = field(default_factory=list)
    skipped_without_paths: int = 0
    counts: dict[str, tuple[int, int]] = field(default_factory=dict)


def _mask(rows: Sequence[str]) -> npt.NDArray[np.bool_]:
    if not rows:
        return np.zeros((0, 0), dtype=bool)
    width = max(len(r) for r in rows)
    out = np.zeros((len(rows), width), dtype=bool)
    for i, r in enumerate(rows):
        out[i, : len(r)] = [ch == "1" for ch in r]
        if len(r) != width:  # ragged rows cannot be a grid's; make the shape check fail
            return np.zeros((len(rows), 0), dtype=bool)
    return out


def _engine_for(database_url: str) -> Engine:
    url = make_url(database_url)
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        path = Path(url.database or "")
        if not path.is_file():
            raise DatabaseReadError(f"database file {path} does not exist")
    return create_engine(database_url)


def load_drawing_sets(
    database_url: str,
    *,
    study: str | None = None,
    robots: Sequence[str] | None = None,
    pool: Pool = "live",
    config_dir: Path = DEFAULT_CONFIG_DIR,
) -> tuple[dict[str, DrawingSet], LoadReport]:
    """Every drawing of the chosen study (default: all studies) and robots, per robot.

    Args:
        database_url: the study app's database.
        study: a study's key (its config `id`), or None for every study in the database.
        robots: robot ids to read (default: every robot with drawings).
        pool: `live` participants (default), `pilot` ones (anonymous pilots and bots), or all.
        config_dir: where the robots' grids are read from.

    Raises:
        DatabaseReadError: not a study database, no studies, an unknown study, no drawings,
            or a requested robot without drawings.
        DrawingDataError: a drawing's mask does not fit its robot's grid.
    """
    engine = _engine_for(database_url)
    try:
        tables = set(inspect(engine).get_table_names())
        if "studies" not in tables:
            raise DatabaseReadError(
                f"{database_url} has no study tables: is it the study server's database?"
            )
        with Session(engine) as s:
            rows = s.execute(select(Study.id, Study.key).order_by(Study.id)).all()
            if not rows:
                raise DatabaseReadError(f"{database_url}: the database holds no study")
            keys = {int(i): str(k) for i, k in rows}
            if study is not None and study not in keys.values():
                raise DatabaseReadError(
                    f"unknown study '{study}'; studies in the database: "
                    + ", ".join(sorted(keys.values()))
                )
            study_ids = [i for i, k in keys.items() if study is None or k == study]
            drawings, report = _read(s, study_ids, pool)
            report.studies = [keys[i] for i in study_ids]
    except SQLAlchemyError as exc:
        raise DatabaseReadError(f"cannot read {database_url}: {exc.__class__.__name__}") from exc
    finally:
        engine.dispose()
    where = f"study '{study}'" if study else "the database"
    if not drawings:
        extra = (
            f" ({report.skipped_without_paths} without stored hand paths)"
            if report.skipped_without_paths
            else ""
        )
        raise DatabaseReadError(f"no drawings to fit in {where} (pool {pool}){extra}")
    wanted = list(robots) if robots else sorted(drawings)
    missing = [r for r in wanted if r not in drawings]
    if missing:
        raise DatabaseReadError(
            f"robot '{missing[0]}' has no drawings in {where} (pool {pool}); robots with "
            f"drawings: {', '.join(sorted(drawings))}"
        )
    out: dict[str, DrawingSet] = {}
    for rid in wanted:
        grid = load_robot(rid, config_dir).grid
        out[rid] = build_drawing_set(rid, grid, drawings[rid])
        report.counts[rid] = (out[rid].n_participants, out[rid].n_drawings)
    return out, report


def _read(
    s: Session, study_ids: list[int], pool: Pool
) -> tuple[dict[str, list[Drawing]], LoadReport]:
    report = LoadReport()
    who = select(Participant.id, Participant.public_id).where(Participant.study_id.in_(study_ids))
    if pool != "all":
        who = who.where(Participant.pool == pool)
    people = {int(i): str(p) for i, p in s.execute(who).all()}
    if not people:
        return {}, report
    asg = {
        int(a.id): a
        for a in s.scalars(select(Assignment).where(Assignment.participant_id.in_(people)))
    }
    shown: dict[int, list[DemonstrationShown]] = defaultdict(list)
    for d in s.scalars(
        select(DemonstrationShown)
        .where(DemonstrationShown.assignment_id.in_(asg))
        .order_by(DemonstrationShown.assignment_id, DemonstrationShown.index)
    ):
        shown[d.assignment_id].append(d)
    out: dict[str, list[Drawing]] = defaultdict(list)

    def history(
        aid: int, indices: Sequence[int]
    ) -> tuple[tuple[tuple[str, FloatArray], ...], tuple[str, ...]] | None:
        by_index = {d.index: d for d in shown[aid]}
        seen, names = [], []
        for i in indices:
            d = by_index.get(int(i))
            if d is None or not d.hand_path:
                return None
            seen.append((d.recording, np.asarray(d.hand_path, dtype=np.float64).reshape(-1, 2)))
            names.append(d.design_id or f"{asg[aid].condition} {d.index + 1}")
        return tuple(seen), tuple(names)

    for t in s.scalars(
        select(DrawingRow)
        .where(DrawingRow.assignment_id.in_(asg), DrawingRow.trial.is_not(None))
        .order_by(DrawingRow.assignment_id, DrawingRow.trial)
    ):
        a = asg[t.assignment_id]
        hist = history(t.assignment_id, [int(i) for i in t.seen or []])
        if hist is None:
            report.skipped_without_paths += 1
            continue
        out[a.robot_id].append(
            Drawing(
                participant=people[a.participant_id],
                mask=_mask(t.mask or []),
                seen=hist[0],
                seen_names=hist[1],
                label=f"trial drawing {t.id}, participant {people[a.participant_id]}, "
                f"{a.robot_id} trial {t.trial}",
            )
        )
    for e in s.scalars(
        select(DrawingRow).where(
            DrawingRow.assignment_id.in_(asg),
            DrawingRow.trial.is_(None),
            DrawingRow.mode == "drawing",
        )
    ):
        a = asg[e.assignment_id]
        hist = history(e.assignment_id, [d.index for d in shown[e.assignment_id]])
        if hist is None or e.mask is None:
            report.skipped_without_paths += 1
            continue
        out[a.robot_id].append(
            Drawing(
                participant=people[a.participant_id],
                mask=_mask(e.mask),
                seen=hist[0],
                seen_names=hist[1],
                label=f"estimate {e.id}, participant {people[a.participant_id]}, {a.robot_id}",
            )
        )
    return dict(out), report


__all__ = ["DatabaseReadError", "DrawingDataError", "LoadReport", "load_drawing_sets"]
