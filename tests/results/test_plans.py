"""The adaptive plans per robot: statuses, planning seconds and latency, in the summary, the
exports and the dump."""

from __future__ import annotations

import csv
import datetime as dt
import io

import numpy as np
import pytest

from app.results.data import Inclusion
from app.results.export import COLUMNS, Exporter, dump
from app.results.plans import PLAN_STATUSES, compute_plans
from app.results.tables import PLAN_COLUMNS, plan_csv, plan_markdown
from tests.results.conftest import SyntheticStudy


def test_the_plans_are_counted_per_robot_with_their_seconds(adaptive: SyntheticStudy) -> None:
    data = adaptive.data
    T = data.design.demonstrations
    summary = compute_plans(data, Inclusion())
    assert [x.robot_id for x in summary.robots] == [*data.design.robots, "all"]
    live = [p for p in data.participants if p.pool == "live"]
    for x in summary.robots:
        robots = [
            (p, r)
            for p in live
            for r in p.robots
            if r.condition == "adaptive" and x.robot_id in ("all", r.robot_id)
        ]
        plans = [pl for _, r in robots for pl in r.plans]
        # Every adaptive robot met (dropouts too) planned each demonstration after the first.
        assert x.n == len(plans) == sum(len(r.demonstrations) - 1 for _, r in robots)
        assert x.n == sum(x.statuses.values()) and tuple(x.statuses) == PLAN_STATUSES
        assert x.statuses["ready"] == sum(pl.status == "ready" for pl in plans)
        timed = [pl for pl in plans if pl.finished_at is not None]
        seconds = [pl.plan_seconds or 0.0 for pl in timed]
        latency = [pl.latency_s or 0.0 for pl in timed]
        assert x.n_timed == len(timed) > 0
        assert x.plan_seconds_p50 == pytest.approx(np.percentile(seconds, 50))
        assert x.plan_seconds_p95 == pytest.approx(np.percentile(seconds, 95))
        assert x.latency_p95 == pytest.approx(np.percentile(latency, 95))
        assert x.latency_p50 is not None and x.plan_seconds_p50 is not None
        assert x.latency_p50 >= x.plan_seconds_p50 > 0
        assert x.deadline_seconds == pytest.approx(5.0)
        assert x.participants == len({p.public_id for p, _ in robots})
    assert {r.plans and r.plans[0].index for p in live for r in p.robots if r.plans} == {1}
    assert all(
        [pl.index for pl in r.plans] == list(range(1, T))
        for p in data.participants
        for r in p.robots
        if r.condition == "adaptive" and len(r.demonstrations) == T
    )
    with_pilots = compute_plans(data, Inclusion(include_pilots=True))
    assert with_pilots.robots[-1].n > summary.robots[-1].n  # the pilots' plans ran too

    rows = list(csv.DictReader(io.StringIO(plan_csv(summary))))
    assert list(rows[0]) == list(PLAN_COLUMNS) and len(rows) == len(summary.robots)
    md = "\n".join(plan_markdown(summary))
    assert "| robot | plans | ready | fallback | failed |" in md and "All robots" in md


def test_a_study_without_adaptive_has_no_plans(synthetic: SyntheticStudy) -> None:
    assert compute_plans(synthetic.data, Inclusion()).robots == ()


def test_the_plans_and_demonstration_sources_are_exported(adaptive: SyntheticStudy) -> None:
    data, maps = adaptive.data, adaptive.maps
    ex = Exporter(data, maps)
    plans = list(csv.DictReader(io.StringIO("".join(ex.iter_csv("adaptive_plans")))))
    assert list(plans[0]) == list(COLUMNS["adaptive_plans"])
    assert len(plans) == sum(len(r.plans) for p in data.participants for r in p.robots)
    assert {r["status"] for r in plans} == {"ready", "fallback", "failed"}
    for r in plans:
        assert r["shown"] == ("adaptive" if r["status"] == "ready" else "fallback")
        assert float(r["deadline_s"]) == pytest.approx(5.0)
        if r["status"] == "failed":
            assert r["error"] and not r["finished_at"] and not r["latency_s"]
        else:
            assert float(r["latency_s"]) > float(r["plan_seconds"]) > 0
    demos = list(csv.DictReader(io.StringIO("".join(ex.iter_csv("demonstrations")))))
    assert {d["source"] for d in demos if d["condition"] != "adaptive"} == {"prepared"}
    assert {d["source"] for d in demos if d["demo_index"] == "0"} == {"prepared"}
    assert {d["source"] for d in demos if d["condition"] == "adaptive"} == {
        "prepared",
        "adaptive",
        "fallback",
    }
    steps = list(csv.DictReader(io.StringIO("".join(ex.iter_csv("iou_by_demonstration")))))
    shown = {(d["participant_id"], d["robot_id"], d["demo_index"]): d["source"] for d in demos}
    for r in steps:
        expected = (
            "" if r["estimate"] == "final" else shown[(r["participant_id"], r["robot_id"], r["k"])]
        )
        assert r["next_source"] == expected
    # The dump keeps each plan's inputs, to re-plan it.
    out = dump(data, [], key="k", title="t", exported_at=dt.datetime.now(dt.UTC))
    kept = [pl for p in out["participants"] for r in p["robots"] for pl in r["plans"]]
    assert kept and all(pl["inputs"]["index"] == pl["index"] for pl in kept)
