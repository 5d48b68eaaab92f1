"""The study's last power analysis (`python -m analysis.power`), for the dashboard.

Each run of the power analysis also leaves its `power.json` as the study's latest under the
server's cache folder (`power_report_path`). The dashboard's overview shows from it, before
launch, the predicted power at the planned N and the N needed for 80 % power, with the run's
date and inputs; Results shows its predicted effects beside the observed ones. A run made for
another version of the study file is shown with that said, and a file that cannot be read is
reported as such instead of breaking the page.
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from pydantic import BaseModel, ConfigDict, ValidationError

from app.core.toml_files import format_validation_error
from app.results.compute import Results

POWER_FOLDER = "power"


def power_report_path(cache_dir: Path, study_key: str) -> Path:
    """Where the latest power run of study `study_key` (its study file's `id`) is kept."""
    return cache_dir / POWER_FOLDER / f"{study_key}.json"


class _Loose(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True)


class _Interval(_Loose):
    mean: float | None
    low: float | None
    high: float | None


class _Needed(_Loose):
    grid: int | None
    interpolated: float | None


class _Effect(_Loose):
    difference: _Interval
    power_at_planned_n: float
    needed_n: _Needed


class _Study(_Loose):
    id: str
    sha256: str
    T: int


class _N(_Loose):
    planned: int
    source: str


class _Variance(_Loose):
    source: str
    description: str


class _Pool(_Loose):
    robot: str
    condition: str
    near_deterministic: bool


class _Report(_Loose):
    generated_at: dt.datetime
    settings: Mapping[str, object]
    study: _Study
    n: _N
    variance: _Variance
    pools: tuple[_Pool, ...] = ()
    effects: Mapping[str, Mapping[str, Mapping[str, _Effect]]]


@dataclass(frozen=True)
class PredictedEffect:
    """One hypothesis test as the power run predicts it, and (on Results) as observed.

    Attributes:
        scope: a robot id, or "all".
        measure: "iou" (H1) or "reward" (H2).
        other: the condition belief is compared with.
        difference, low, high: the predicted belief - other difference at the planned N (mean
            and 95 % interval over the simulated studies).
        power: the share of simulated studies of the planned N whose test supports it.
        needed_n: the smallest N searched with 80 % power (None: none of them).
        observed: the observed difference of the conditions' means (Results only).
    """

    scope: str
    measure: str
    other: str
    difference: float | None
    low: float | None
    high: float | None
    power: float
    needed_n: int | None
    observed: float | None = None


@dataclass(frozen=True)
class PowerSummary:
    """The latest power run of the study, as the dashboard shows it.

    Attributes:
        file: where it was read.
        error: why it could not be read (everything else empty then).
        generated_at: when it ran.
        replicates: simulated studies.
        planned_n, n_source: the N it predicted for, and where that N came from.
        variance_source, variance_description: "simulated" (the simulated human's spread) or
            "pilot" (the pilots' spread), and what that means.
        study_changed: the study file is not the one the run analysed (its SHA-256 differs).
        near_deterministic: robot x condition pools whose simulated people hardly differ: the
            power there is not a prediction of people.
        effects: every scope x hypothesis x comparison.
    """

    file: str
    error: str | None = None
    generated_at: dt.datetime | None = None
    replicates: int | None = None
    planned_n: int | None = None
    n_source: str | None = None
    variance_source: str | None = None
    variance_description: str | None = None
    study_changed: bool = False
    near_deterministic: tuple[str, ...] = ()
    effects: tuple[PredictedEffect, ...] = ()


def load_power(path: Path, study_sha256: str) -> PowerSummary | None:
    """The power run kept at `path`, or None if there is none."""
    if not path.is_file():
        return None
    try:
        report = _Report.model_validate(json.loads(path.read_text()))
    except (OSError, ValueError) as exc:
        why = (
            format_validation_error(str(path), exc)
            if isinstance(exc, ValidationError)
            else f"{path}: {exc}"
        )
        return PowerSummary(file=str(path), error=f"unreadable power analysis: {why}")
    replicates = report.settings.get("replicates")
    effects = tuple(
        PredictedEffect(
            scope=scope,
            measure=measure,
            other=other,
            difference=e.difference.mean,
            low=e.difference.low,
            high=e.difference.high,
            power=e.power_at_planned_n,
            needed_n=e.needed_n.grid,
        )
        for scope, measures in report.effects.items()
        for measure, others in measures.items()
        for other, e in others.items()
    )
    return PowerSummary(
        file=str(path),
        generated_at=report.generated_at,
        replicates=replicates if isinstance(replicates, int) else None,
        planned_n=report.n.planned,
        n_source=report.n.source,
        variance_source=report.variance.source,
        variance_description=report.variance.description,
        study_changed=report.study.sha256 != study_sha256,
        near_deterministic=tuple(
            f"{p.robot} {p.condition}" for p in report.pools if p.near_deterministic
        ),
        effects=effects,
    )


def with_observed(summary: PowerSummary, results: Results) -> PowerSummary:
    """The summary with each effect's observed difference of means from `results`."""
    scopes = {s.scope: s for s in results.scopes}
    out = []
    for e in summary.effects:
        observed = None
        scope = scopes.get(e.scope)
        if scope is not None and e.measure in {m.key for m in scope.measures}:
            by = scope.measure(e.measure).by_condition
            mine, theirs = by.get("belief"), by.get(e.other)
            if mine and theirs and mine.mean is not None and theirs.mean is not None:
                observed = mine.mean - theirs.mean
        out.append(replace(e, observed=observed))
    return replace(summary, effects=tuple(out))
