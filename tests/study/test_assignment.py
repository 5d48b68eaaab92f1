"""Assignment keeps robot x condition cells balanced, within a pool, with a cut-off."""

from __future__ import annotations

import copy
import datetime as dt
import random
import secrets
from collections import Counter
from collections.abc import Callable, Iterator, Sequence

import pytest
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.db.migrate import upgrade
from app.db.models import Assignment, Participant, Study, utcnow
from app.db.session import make_engine, make_sessionmaker, transaction
from app.study.assignment import assign
from app.study.study_file import StudyConfig, parse_study_config
from tests.conftest import small_study_data

pytestmark = pytest.mark.both_databases


@pytest.fixture
def db(database_url: str) -> Iterator[sessionmaker[Session]]:
    upgrade(database_url)
    engine = make_engine(database_url)
    sessions = make_sessionmaker(engine)
    with transaction(sessions) as s:
        s.add(Study(key="test-study", title="t", config_sha256="0" * 64, config={}))
    yield sessions
    engine.dispose()


def _config(**design: object) -> StudyConfig:
    data = copy.deepcopy(small_study_data())
    data["design"].update(design)
    return parse_study_config(data)


def _arrive(
    sessions: sessionmaker[Session],
    cfg: StudyConfig,
    rng: random.Random,
    *,
    pool: str = "live",
    status: str = "started",
    when: dt.datetime | None = None,
    ready_seeds: Callable[[str], Sequence[int]] | None = None,
) -> list[tuple[str, str, int]]:
    with transaction(sessions) as s:
        now = when or utcnow()
        p = Participant(
            public_id=secrets.token_hex(16),
            study_id=1,
            token_sha256=secrets.token_hex(32),
            pool=pool,
            platform="prolific" if pool == "live" else "anonymous",
            config_sha256="0" * 64,
            page_plan=[],
            started_at=now,
            consented_at=now,
        )
        s.add(p)
        s.flush()
        made = assign(s, cfg, p, rng=rng, now=now, ready_seeds=ready_seeds)
        p.status = status
        return [(a.robot_id, a.condition, a.sequence_seed) for a in made]


def _cells(sessions: sessionmaker[Session], pool: str = "live") -> Counter[tuple[str, str]]:
    with sessions() as s:
        rows = s.execute(
            select(Assignment.robot_id, Assignment.condition)
            .join(Participant)
            .where(Participant.pool == pool)
        ).all()
    return Counter((r, c) for r, c in rows)


def test_each_participant_meets_every_robot_once(db: sessionmaker[Session]) -> None:
    cfg = _config()
    made = _arrive(db, cfg, random.Random(1))
    assert sorted(r for r, _, _ in made) == ["robot_a", "robot_b"]
    assert all(c in cfg.design.conditions for _, c, _ in made)


@pytest.mark.parametrize("n", [7, 30])
def test_cells_stay_balanced(db: sessionmaker[Session], n: int) -> None:
    cfg = _config()
    rng = random.Random(n)
    for _ in range(n):
        _arrive(db, cfg, rng)
    cells = _cells(db)
    for robot in ("robot_a", "robot_b"):
        counts = [cells[(robot, c)] for c in cfg.design.conditions]
        assert sum(counts) == n
        assert max(counts) - min(counts) <= 1


def test_pilots_never_shift_the_live_cells(db: sessionmaker[Session]) -> None:
    cfg = _config(conditions=["belief", "static"])
    rng = random.Random(3)
    live = _arrive(db, cfg, rng)
    for _ in range(5):
        _arrive(db, cfg, rng, pool="pilot")
    # The second live participant fills the live cells the first one left empty.
    second = _arrive(db, cfg, rng)
    assert {(r, c) for r, c, _ in live}.isdisjoint({(r, c) for r, c, _ in second})


def test_dropouts_past_the_cutoff_free_their_cells(db: sessionmaker[Session]) -> None:
    cfg = _config(conditions=["belief", "static"], cutoff_minutes=30)
    rng = random.Random(5)
    old = utcnow() - dt.timedelta(minutes=45)
    stale = _arrive(db, cfg, rng, when=old)
    done = _arrive(db, cfg, rng, status="completed", when=old)
    # The stale participant no longer holds a cell; the completed one does, so the newcomer
    # gets the completed one's opposite for each robot.
    fresh = _arrive(db, cfg, rng)
    held = {r: c for r, c, _ in done}
    assert all(c != held[r] for r, c, _ in fresh)
    assert stale  # still stored, just not counted


def test_declined_participants_do_not_count(db: sessionmaker[Session]) -> None:
    cfg = _config(conditions=["belief", "static"])
    rng = random.Random(8)
    first = _arrive(db, cfg, rng, status="declined")
    for _ in range(3):
        _arrive(db, cfg, rng, status="declined")
    nxt = _arrive(db, cfg, rng)
    assert len(first) == len(nxt) == 2  # no crash; balance ignores declines entirely
    live_cells = _cells(db)
    assert sum(live_cells.values()) == 10


def test_the_random_pool_is_used_evenly(db: sessionmaker[Session]) -> None:
    cfg = _config(conditions=["random"], random_pool_size=3)
    rng = random.Random(2)
    seeds: Counter[int] = Counter()
    for _ in range(9):
        for robot, _, seed in _arrive(db, cfg, rng):
            if robot == "robot_a":
                seeds[seed] += 1
    assert seeds == Counter({0: 3, 1: 3, 2: 3})


def test_a_seed_left_out_of_the_pool_is_never_assigned(db: sessionmaker[Session]) -> None:
    """A random seed that could not be planned (`prepare._outcome`) leaves a gap in the ready
    seeds: the others are used evenly around it."""
    cfg = _config(conditions=["random"], random_pool_size=4)
    rng = random.Random(2)
    seeds: Counter[int] = Counter()
    for _ in range(9):
        for robot, _, seed in _arrive(db, cfg, rng, ready_seeds=lambda rid: [0, 1, 3]):
            if robot == "robot_a":
                seeds[seed] += 1
    assert seeds == Counter({0: 3, 1: 3, 3: 3})


def test_balanced_order_uses_each_order_equally(db: sessionmaker[Session]) -> None:
    cfg = _config(robot_order="balanced")
    rng = random.Random(4)
    orders = Counter(tuple(r for r, _, _ in _arrive(db, cfg, rng)) for _ in range(6))
    assert orders == Counter({("robot_a", "robot_b"): 3, ("robot_b", "robot_a"): 3})


def test_fixed_order_is_the_config_order(db: sessionmaker[Session]) -> None:
    cfg = _config(robot_order="fixed")
    assert [r for r, _, _ in _arrive(db, cfg, random.Random(0))] == ["robot_a", "robot_b"]
