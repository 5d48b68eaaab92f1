"""Migration 0004 carries a study's estimates and trial drawings into the one drawings table
(on SQLite and PostgreSQL)."""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable
from typing import Any

import pytest
from alembic import command
from sqlalchemy import Engine, create_engine, inspect, select, text
from sqlalchemy.exc import IntegrityError

from app.db.migrate import alembic_config
from app.db.models import Drawing
from app.db.session import make_sessionmaker

WHEN = "2026-12-14 10:00:00.000000"
MASK = ["0110", "1110", "0000"]
STROKES = [{"tool": "paint", "radius": 0.1, "points": [[0.1, 0.2]], "t_ms": 5}]


def _insert(engine: Engine, table: str, **row: Any) -> None:
    cols = ", ".join(f'"{k}"' for k in row)
    marks = ", ".join(f":{k}" for k in row)
    with engine.begin() as conn:
        conn.execute(text(f"INSERT INTO {table} ({cols}) VALUES ({marks})"), row)


def _study_at_0003(url: str) -> Engine:
    """A 0003 database with one participant, two robots, one estimate each, and two trials."""
    command.upgrade(alembic_config(url), "0003")
    engine = create_engine(url)
    _insert(engine, "studies", id=1, key="s", title="t", config_sha256="0" * 64,
            config="{}", created_at=WHEN, updated_at=WHEN)  # fmt: skip
    _insert(engine, "participants", id=1, public_id="p1", study_id=1, token_sha256="a" * 64,
            pool="live", platform="prolific", status="completed", config_sha256="0" * 64,
            page_plan="[]", page_index=0, started_at=WHEN, last_seen_at=WHEN)  # fmt: skip
    for a, mode in ((1, "query_points"), (2, "drawing"), (3, "drawing")):
        _insert(engine, "assignments", id=a, participant_id=1, position=a, robot_id=f"r{a}",
                condition="designed" if a == 3 else "belief", sequence_seed=0,
                estimation_mode=mode, created_at=WHEN)  # fmt: skip
    for d in (1, 2):
        _insert(engine, "demonstrations_shown", id=d, assignment_id=3, index=d - 1,
                recording=f"r3/{d}.viser", duration_s=2.0, target_x=0.1, target_y=0.2,
                design_id=f"d{d}", created_at=WHEN)  # fmt: skip
    _insert(engine, "estimates", id=1, assignment_id=1, mode="query_points",
            selected_points='["q1", "q3"]', iou=0.5, n_selected=2, created_at=WHEN)  # fmt: skip
    _insert(engine, "estimates", id=2, assignment_id=2, mode="drawing", mask=_json(MASK),
            strokes=_json(STROKES), iou=0.75, n_selected=5, created_at=WHEN)  # fmt: skip
    for trial in (1, 2):
        _insert(engine, "trial_drawings", id=trial, assignment_id=3, trial=trial,
                demonstration_id=trial, seen=_json(list(range(trial))),
                seen_designs=_json([f"d{k}" for k in range(1, trial + 1)]), mask=_json(MASK),
                strokes=_json(STROKES), iou=0.25 * trial, n_selected=5,
                created_at=WHEN)  # fmt: skip
    return engine


def _json(value: Any) -> str:
    return json.dumps(value)


@pytest.mark.both_databases
def test_upgrade_moves_every_estimate_and_trial_drawing_intact(
    new_database_url: Callable[[str], str],
) -> None:
    url = new_database_url("old")
    engine = _study_at_0003(url)
    command.upgrade(alembic_config(url), "0004")
    tables = set(inspect(engine).get_table_names())
    assert "drawings" in tables and not {"estimates", "trial_drawings"} & tables
    when = dt.datetime(2026, 12, 14, 10, tzinfo=dt.UTC)
    with make_sessionmaker(engine)() as s:
        rows = s.scalars(select(Drawing).order_by(Drawing.assignment_id, Drawing.trial)).all()
        got = [
            (d.assignment_id, d.trial, d.demonstration_id, d.mode, d.selected_points, d.mask,
             d.strokes, d.seen, d.seen_designs, d.iou, d.n_selected, d.created_at)
            for d in rows
        ]  # fmt: skip
    assert got == [
        (1, None, None, "query_points", ["q1", "q3"], None, None, None, None, 0.5, 2, when),
        (2, None, None, "drawing", None, MASK, STROKES, None, None, 0.75, 5, when),
        (3, 1, 1, "drawing", None, MASK, STROKES, [0], ["d1"], 0.25, 5, when),
        (3, 2, 2, "drawing", None, MASK, STROKES, [0, 1], ["d1", "d2"], 0.5, 5, when),
    ]
    engine.dispose()


@pytest.mark.both_databases
def test_one_estimate_per_assignment_and_one_drawing_per_trial(
    new_database_url: Callable[[str], str],
) -> None:
    url = new_database_url("old")
    engine = _study_at_0003(url)
    command.upgrade(alembic_config(url), "0004")
    base = {"mode": "drawing", "iou": 0.1, "n_selected": 1, "created_at": WHEN}
    _insert(engine, "drawings", assignment_id=1, trial=3, **base)  # a new trial is fine
    with pytest.raises(IntegrityError):
        _insert(engine, "drawings", assignment_id=1, **base)  # a second estimate is not
    with pytest.raises(IntegrityError):
        _insert(engine, "drawings", assignment_id=3, trial=2, **base)
    engine.dispose()


@pytest.mark.both_databases
def test_downgrade_splits_the_table_back(new_database_url: Callable[[str], str]) -> None:
    url = new_database_url("old")
    engine = _study_at_0003(url)
    cfg = alembic_config(url)
    command.upgrade(cfg, "0004")
    command.downgrade(cfg, "0003")
    assert "drawings" not in inspect(engine).get_table_names()
    with engine.connect() as conn:
        estimates = conn.execute(
            text("SELECT assignment_id, mode, selected_points, mask FROM estimates ORDER BY 1")
        ).all()
        trials = conn.execute(
            text("SELECT assignment_id, trial, demonstration_id, seen_designs FROM trial_drawings")
        ).all()
    assert [(a, m) for a, m, _, _ in estimates] == [(1, "query_points"), (2, "drawing")]
    mask = estimates[1][3]  # SQLite hands JSON back as text, PostgreSQL decoded
    assert (json.loads(mask) if isinstance(mask, str) else mask) == MASK
    assert [(a, t, d) for a, t, d, _ in trials] == [(3, 1, 1), (3, 2, 2)]
    engine.dispose()
