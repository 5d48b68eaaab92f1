"""A simulated study's participants as the Results page's records (`app.results.records`).

A replicate of a power analysis is a study the server could have run: participants arrive one
after another and the study's own assignment rule (`app.study.assignment`: least-filled
robot x condition cell, ties at random; the robot order by `design.robot_order`; the
least-used random sequence) gives each their robots' order, conditions and sequences. Their
outcomes are drawn from the simulated pools, and the records built here are what
`app.results.compute.compute_results` reads from a database, so the power analysis runs the
dashboard's statistics, not a copy of them.
"""

from __future__ import annotations

import datetime as dt
import random
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from app.results.design import StudyDesign
from app.results.records import (
    DrawingRecord,
    GameRecord,
    ParticipantRecord,
    RobotRecord,
    StudyData,
)
from app.results.rules import evaluate
from app.study.assignment import Cell, choose_order, least_filled
from app.study.study_file import StudyConfig

EPOCH = dt.datetime(2026, 1, 1, tzinfo=dt.UTC)
"""When the simulated study "ran": the records need times; the statistics read none."""
MINUTES = 20.0
"""How long each simulated participant took (past any `min_completion_minutes` rule)."""


@dataclass(frozen=True)
class Assigned:
    """One robot of one simulated participant: what the assignment gave them."""

    position: int
    robot_id: str
    condition: str
    seed: int


def assign_arrivals(
    config: StudyConfig,
    n: int,
    ready_seeds: Mapping[str, Sequence[int]],
    rng: random.Random,
) -> list[list[Assigned]]:
    """`n` participants assigned one after another, each counted once assigned (all complete,
    none drop out), by the study's own rule: `app.study.assignment.choose_order` and
    `least_filled` on the counts the server would read."""
    cells: Counter[Cell] = Counter()
    seeds: dict[str, Counter[int]] = defaultdict(Counter)
    orders: Counter[tuple[str, ...]] = Counter()
    conditions = list(config.design.conditions)
    out: list[list[Assigned]] = []
    for _ in range(n):
        order = choose_order(config, orders, rng)
        mine: list[Assigned] = []
        for position, robot_id in enumerate(order, start=1):
            per_cond = {c: cells[robot_id, c] for c in conditions}
            condition = least_filled(conditions, per_cond, rng)
            seed = 0
            if condition == "random":
                seed = least_filled(list(ready_seeds[robot_id]), seeds[robot_id], rng)
                seeds[robot_id][seed] += 1
            cells[robot_id, condition] += 1
            mine.append(Assigned(position, robot_id, condition, seed))
        orders[tuple(order)] += 1
        out.append(mine)
    return out


@dataclass(frozen=True)
class Outcome:
    """What one simulated participant did with one robot."""

    assigned: Assigned
    mode: str
    iou: float
    reward: float


def study_data(
    design: StudyDesign, config: Mapping[str, object], people: Sequence[Sequence[Outcome]]
) -> StudyData:
    """The records `load_study` would give for these completed participants (live pool, no
    checks answered, no ratings: the Likert measures stay empty)."""
    started = EPOCH
    completed = EPOCH + dt.timedelta(minutes=MINUTES)
    rules = evaluate(
        design.exclusion,
        status="completed",
        checks=(),
        seconds_total=MINUTES * 60,
        ratings=[[] for _ in design.robots],
        browser_refused=None,
    )
    participants = []
    for i, robots in enumerate(people):
        records = tuple(
            RobotRecord(
                assignment_id=len(design.robots) * i + k,
                position=o.assigned.position,
                robot_id=o.assigned.robot_id,
                condition=o.assigned.condition,
                sequence_seed=o.assigned.seed,
                estimation_mode=o.mode,
                demonstrations=(),
                estimate=DrawingRecord(
                    id=len(design.robots) * i + k,
                    trial=None,
                    mode=o.mode,
                    iou=o.iou,
                    n_selected=0,
                    selected_points=None,
                    mask=None,
                    strokes=None,
                    seen=(),
                    seen_designs=(),
                    created_at=started,
                ),
                game=GameRecord(
                    id=len(design.robots) * i + k,
                    layout=(),
                    seed=0,
                    total_reward=o.reward,
                    n_steps=0,
                    started_at=started,
                    finished_at=completed,
                    moves=(),
                ),
                ratings=(),
                trials=(),
                seconds={},
            )
            for k, o in enumerate(sorted(robots, key=lambda o: o.assigned.position))
        )
        participants.append(
            ParticipantRecord(
                id=i + 1,
                public_id=f"sim{i + 1:05d}",
                pool="live",
                platform="none",
                external_id=None,
                status="completed",
                page_plan=(),
                page_index=0,
                started_at=started,
                consented_at=started,
                declined_at=None,
                completed_at=completed,
                last_seen_at=completed,
                completion_code=None,
                user_agent=None,
                dropped=False,
                exclusion=None,
                exclusions=(),
                robots=records,
                visits=(),
                checks=(),
                demographics=None,
                rules=rules,
                rules_recorded=None,
                browser_refused=None,
                platform_assignment_id=None,
            )
        )
    return StudyData(
        study_id=0,
        design=design,
        config=config,
        participants=tuple(participants),
        loaded_at=completed,
    )
