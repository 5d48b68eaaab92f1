"""Power analysis of a study file (issue #30): how likely is the study to show its effects?

python -m analysis.power --study FILE [--replicates 200] [--n N] [--n-grid N ...]
                         [--pool 200] [--games 4] [--seed 0] [--jobs J]
                         [--scheduler tcp://HOST:8786] [--pilot-db URL] [--quick] [--out DIR]

It simulates the study as the server runs it, R times (`--replicates`):
- participants arrive one after another and are assigned their robots' order, conditions and
  random sequences by the study's own rule (`app.study.assignment`); every one completes;
- each watches the study's T demonstrations, planned through the server's cache
  (`app.core.planning.cache`, the same sequences `app.preparation` prepares), and gives the
  estimate of a simulated person (method §6) in the robot's estimation mode, scored as the
  server scores it; they play the study's own table with the simulated human's policy
  (method §7). Outcomes are drawn with replacement from a pool of `--pool` simulated people
  per robot x condition (`app.preparation.population`), planned and sampled once;
- each simulated dataset is analysed by the dashboard's own code: the records
  (`analysis.power_data`) go to `app.results.compute.compute_results`.

Hypotheses: H1, belief's demonstrations give a higher estimate IoU than static's and than
random's; H2, a higher team reward. Per robot, a replicate supports "belief > other" when the
dashboard's Kruskal-Wallis test across conditions is significant, the Holm-corrected
Mann-Whitney test of belief against the other is, and belief's mean is the higher; over all
robots, when the mixed model's Holm-corrected Wald test of the belief-vs-other contrast is
significant and belief's mean is the higher. Power = the share of replicates that support it.
The first N participants of a replicate are its study of size N, so one arrival sequence gives
every N of the grid (the power curve's points share their randomness).

`--n`: the planned N (default: the study's `recruitment.max_participants`, else the paper's
202). `--n-grid`: the N searched for 80 % power (default: a quarter, half, once and one and
a half times the planned N). `--pilot-db URL`: the between-person spread comes from the pilot
pool of that database (the dashboard's pilots): a participant's value is the simulated cell's
mean plus a residual drawn from the pilots' (value minus their robot x condition mean), so the
means stay the model's and the variance is the pilots'. Without it the spread is the simulated
human's, and where that is (nearly) deterministic the report says so: such a power is not a
prediction.

Replicates run through joblib: local processes (`--jobs`, default every core), or with
`--scheduler` the workers of an existing Dask cluster (joblib's dask backend; the workers must
import this project). Each replicate is seeded from (`--seed`, its index) only, so the numbers
are the same whoever runs them.

Outputs in --out: `power.json` (settings, sources, pools' spread, effects, power per N, needed
N), `power.png` (power against N for H1 and H2, each robot and all robots) and
`preregistration.md` (a draft answering AsPredicted's questions). `power.json` is also kept as
the study's latest run in the cache folder (`<cache-dir>/power/<study id>.json`), from which
the dashboard's overview and Results show it.
"""

from __future__ import annotations

import os

# One BLAS thread per process (as analysis.simulate): many small fits per core.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import datetime as dt
import json
import random
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from joblib import Parallel, delayed, parallel_config  # type: ignore[import-untyped]
from tqdm import tqdm

from analysis._cli import add_config_dir_argument, config_dir_of_study, run_cli
from analysis.power_data import Outcome, assign_arrivals, study_data
from app.core.errors import ConfigError
from app.core.robots.robot_file import config_dir_for
from app.core.simulated_human.estimate import DEFAULT_BURN_IN
from app.core.simulated_human.science import NEAR_DETERMINISTIC_SD, NEAR_DETERMINISTIC_SHARE
from app.preparation.population import Pool, build_pool, study_conditions
from app.results.compute import ALL, Results, compute_results
from app.results.design import StudyDesign, design_from_snapshot
from app.results.power import power_report_path
from app.results.records import DEFAULT_INCLUSION, Inclusion, StudyData
from app.settings import Settings as AppSettings
from app.study.study_file import StudyConfig, load_study_config

FloatArray = npt.NDArray[np.float64]

PAPER_N = 202
"""The paper's sample (method §8): the planned N of a study file without
`recruitment.max_participants`."""
ALPHA = 0.05
TARGET_POWER = 0.8
MEASURES = {"iou": "H1: estimate IoU", "reward": "H2: team reward"}
QUICK = {"replicates": 4, "pool": 12, "games": 2, "n": 24, "n_grid": (12, 24)}
"""--quick: a smoke run (any option given explicitly wins)."""
INTERVAL = (2.5, 97.5)
"""Percentiles of the effects' intervals over replicates."""


@dataclass(frozen=True)
class Settings:
    """One run's settings (what `power.json` records)."""

    study: Path
    replicates: int = 200
    n: int | None = None
    n_grid: tuple[int, ...] | None = None
    pool: int = 200
    games: int = 4
    seed: int = 0
    jobs: int = -1
    scheduler: str | None = None
    cache_dir: Path = field(default_factory=lambda: AppSettings().cache_dir)
    config_dir: Path | None = None
    """The folder of the study's robots (None: the study file's rule, `config_dir_for`)."""
    pilot_db: str | None = None
    burn_in: int = DEFAULT_BURN_IN
    quick: bool = False

    def __post_init__(self) -> None:
        for name in ("replicates", "pool", "games"):
            if getattr(self, name) < 1:
                raise ConfigError(f"--{name} must be at least 1")
        if self.n is not None and self.n < 3:
            raise ConfigError("--n must be at least 3")
        if self.n_grid is not None and (not self.n_grid or min(self.n_grid) < 3):
            raise ConfigError("--n-grid: every N must be at least 3")
        if self.jobs == 0 or self.jobs < -1:
            raise ConfigError("--jobs must be at least 1 (or -1: every core)")
        if self.burn_in < 0:
            raise ConfigError("--burn-in must be >= 0")
        if self.scheduler is not None and "://" not in self.scheduler:
            raise ConfigError(
                f"--scheduler {self.scheduler!r}: give the scheduler's address, e.g. "
                "tcp://HOST:8786"
            )


def planned_n(config: StudyConfig) -> tuple[int, str]:
    """The study's planned N and where it comes from."""
    cap = config.recruitment.max_participants
    if cap is not None:
        return cap, "the study file's recruitment.max_participants"
    return PAPER_N, "the paper's sample (the study file sets no recruitment.max_participants)"


GRID_FACTORS = (0.25, 0.5, 1.0, 1.5)
"""The default N grid, as multiples of the planned N: every N costs each replicate a fit of
the dashboard's mixed model, which grows with N (docs/benchmarks.md)."""


def default_grid(n: int) -> tuple[int, ...]:
    """A quarter of the planned N to one and a half times it."""
    return tuple(sorted({max(3, round(f * n)) for f in GRID_FACTORS}))


# ----------------------------------------------------------------------------- pilot spread


@dataclass(frozen=True)
class PilotSpread:
    """The pilots' residuals (value minus their robot x condition mean), per robot and measure.

    Attributes:
        residuals: robot id -> measure -> residuals; a robot with fewer than `MIN_PILOTS`
            values of a measure takes every robot's residuals of it.
        n_participants: pilots whose values were used.
        n_bots: of those, how many were bots (`analysis.bots`): their answers are scripted, so
            their spread is no person's.
        source: the database and study.
    """

    residuals: Mapping[str, Mapping[str, tuple[float, ...]]]
    n_participants: int
    n_bots: int
    source: str

    def sd(self) -> dict[str, dict[str, float]]:
        """Each robot's residual standard deviation per measure."""
        return {
            r: {m: float(np.std(v, ddof=1)) if len(v) > 1 else 0.0 for m, v in by.items()}
            for r, by in self.residuals.items()
        }


MIN_PILOTS = 3


def pilot_spread(url: str, config: StudyConfig) -> PilotSpread:
    """The between-person spread of the pilot pool of the study `config.id` in `url`: the
    completed pilots the dashboard counts when pilots are included (not excluded by an
    experimenter or the rules).

    Raises:
        DatabaseError: no such database; StudyNotFoundError: no such study in it;
        ConfigError: too few pilots to estimate a spread.
    """
    from sqlalchemy.orm import Session

    from app.results.access import open_results_database
    from app.results.compute import measure_value
    from app.results.records import find_study, load_study

    engine = open_results_database(url)
    try:
        with Session(engine) as s, s.begin():
            row = find_study(s, config.id)
            key = row.key
            data = load_study(s, row.id, hand_paths=False)
    finally:
        engine.dispose()
    pilots = [p for p in data.included(Inclusion(include_pilots=True)) if p.is_pilot]
    values: dict[tuple[str, str, str], list[float]] = {}
    for p in pilots:
        for r in p.robots:
            for m in MEASURES:
                v = measure_value(r, m)
                if v is not None:
                    values.setdefault((r.robot_id, r.condition, m), []).append(v)
    pooled: dict[str, dict[str, list[float]]] = {}
    for (robot, _, m), vs in values.items():
        mean = float(np.mean(vs))
        pooled.setdefault(robot, {}).setdefault(m, []).extend(v - mean for v in vs)
    everyone = {m: [x for by in pooled.values() for x in by.get(m, [])] for m in MEASURES}
    for m, xs in everyone.items():
        if len(xs) < MIN_PILOTS:
            raise ConfigError(
                f"--pilot-db: study {config.id} has {len(pilots)} completed pilots with "
                f"{len(xs)} values of {m}; at least {MIN_PILOTS} are needed for a spread"
            )
    residuals = {
        robot: {
            m: tuple(pooled.get(robot, {}).get(m, []))
            if len(pooled.get(robot, {}).get(m, [])) >= MIN_PILOTS
            else tuple(everyone[m])
            for m in MEASURES
        }
        for robot in (r.id for r in config.robots)
    }
    return PilotSpread(
        residuals=residuals,
        n_participants=len(pilots),
        n_bots=sum(p.is_bot for p in pilots),
        source=f"{url} (study {key})",
    )


# ----------------------------------------------------------------------------- replicates


@dataclass(frozen=True)
class Plan:
    """What every replicate needs (sent to each worker)."""

    config: StudyConfig
    design: StudyDesign
    snapshot: Mapping[str, Any]
    pool: Pool
    grid: tuple[int, ...]
    seed: int
    pilot: Mapping[str, Mapping[str, tuple[float, ...]]] | None


def _seed(*keys: int) -> int:
    return int(np.random.SeedSequence(list(keys)).generate_state(1)[0])


def simulated_study(plan: Plan, replicate: int, n: int) -> StudyData:
    """Replicate `replicate`'s first `n` participants as the Results page's records."""
    arrivals = assign_arrivals(
        plan.config, n, plan.pool.ready_seeds, random.Random(_seed(plan.seed, replicate, 1))
    )
    rng = np.random.default_rng([plan.seed, replicate, 2])
    people = []
    for robots in arrivals:
        mine = []
        for a in robots:
            cell = plan.pool.cells[(a.robot_id, a.condition)]
            who = cell.people_of_seed(a.seed) if a.condition == "random" else None
            k = int(rng.choice(who)) if who is not None else int(rng.integers(len(cell.iou)))
            g = int(rng.integers(cell.rewards.shape[1]))
            value = {"iou": float(cell.iou[k]), "reward": float(cell.rewards[k, g])}
            if plan.pilot is not None:
                # the model's mean, the pilots' spread
                means = {"iou": float(cell.iou.mean()), "reward": float(cell.rewards.mean())}
                for m in MEASURES:
                    res = plan.pilot[a.robot_id][m]
                    value[m] = means[m] + float(res[int(rng.integers(len(res)))])
                value["iou"] = min(1.0, max(0.0, value["iou"]))
            mine.append(Outcome(a, cell.mode, value["iou"], value["reward"]))
        people.append(mine)
    return study_data(plan.design, plan.snapshot, people)


def statistics(results: Results, conditions: Sequence[str]) -> dict[str, Any]:
    """What a power analysis reads of the dashboard's results: per scope (each robot, "all")
    and measure, each condition's mean, and per baseline the test's verdict on belief > it."""
    out: dict[str, Any] = {}
    others = [c for c in conditions if c != "belief"]
    for scope in results.scopes:
        out[scope.scope] = {}
        for key in MEASURES:
            m = scope.measure(key)
            means = {c: s.mean for c, s in m.by_condition.items() if c in conditions}
            tests: dict[str, Any] = {}
            for other in others:
                pair = next(p for p in m.pairs if {p.a, p.b} == {"belief", other})
                b, o = means.get("belief"), means.get(other)
                higher = b is not None and o is not None and b > o
                omnibus = scope.scope == ALL or (m.omnibus.p is not None and m.omnibus.p < ALPHA)
                sig = pair.p_holm is not None and pair.p_holm < ALPHA
                tests[other] = {
                    "omnibus_p": m.omnibus.p,
                    "p_holm": pair.p_holm,
                    "supports": bool(omnibus and sig and higher),
                }
            out[scope.scope][key] = {"means": means, "vs": tests}
    return out


def analyse(
    data: StudyData, conditions: Sequence[str], inclusion: Inclusion = DEFAULT_INCLUSION
) -> dict[str, Any]:
    """The dashboard's Results of a study (`compute_results`), read as `statistics` does: the
    same function for a simulated replicate and for a real database."""
    return statistics(compute_results(data, inclusion), conditions)


def run_replicate(plan: Plan, replicate: int, n: int) -> dict[str, Any]:
    """Replicate `replicate`'s statistics with its first `n` participants."""
    return analyse(simulated_study(plan, replicate, n), plan.pool.conditions)


CONNECT_SECONDS = 20


@contextmanager
def _backend(scheduler: str | None) -> Iterator[None]:
    """Local processes, or the Dask cluster at `scheduler` (joblib's dask backend)."""
    if scheduler is None:
        yield
        return
    from distributed import Client

    try:
        client = Client(scheduler, timeout=CONNECT_SECONDS)  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as exc:
        raise ConfigError(
            f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})"
        ) from exc
    try:
        with parallel_config(backend="dask"):
            yield
    finally:
        client.close()  # type: ignore[no-untyped-call]


def run_replicates(
    plan: Plan, replicates: int, jobs: int, scheduler: str | None, quiet: bool = False
) -> list[dict[int, dict[str, Any]]]:
    """Every replicate at every N of the grid, on local processes or (inside `_backend`) the
    Dask cluster: one task per replicate and N, the largest N first, so the workers finish
    together."""
    tasks = [(r, n) for n in sorted(plan.grid, reverse=True) for r in range(replicates)]
    n_jobs = -1 if scheduler is not None else jobs
    results = Parallel(n_jobs=n_jobs, return_as="generator")(
        delayed(run_replicate)(plan, r, n) for r, n in tasks
    )
    done: list[dict[str, Any]] = list(
        tqdm(results, total=len(tasks), desc="replicates x N", unit="study", disable=quiet)
    )
    runs: list[dict[int, dict[str, Any]]] = [{} for _ in range(replicates)]
    for (r, n), stats in zip(tasks, done, strict=True):
        runs[r][n] = stats
    return [{n: run[n] for n in sorted(run)} for run in runs]


# ----------------------------------------------------------------------------- summaries


def _interval(x: Sequence[float]) -> dict[str, float | None]:
    a = np.array([v for v in x if v is not None and np.isfinite(v)], dtype=np.float64)
    if not len(a):
        return {"mean": None, "low": None, "high": None}
    lo, hi = np.percentile(a, INTERVAL)
    return {"mean": float(a.mean()), "low": float(lo), "high": float(hi)}


def needed_n(grid: Sequence[int], power: Sequence[float]) -> dict[str, float | int | None]:
    """The smallest N of the grid with power >= 80 %, and N interpolated linearly between the
    grid points either side of 80 % (both None: no N of the grid reaches it; interpolated
    None: the grid's smallest N already does, so the N needed is at most that)."""
    for i, (n, p) in enumerate(zip(grid, power, strict=True)):
        if p >= TARGET_POWER:
            if i == 0:
                return {"grid": n, "interpolated": None}
            n0, p0 = grid[i - 1], power[i - 1]
            return {"grid": n, "interpolated": n0 + (TARGET_POWER - p0) * (n - n0) / (p - p0)}
    return {"grid": None, "interpolated": None}


def summarise(
    runs: Sequence[Mapping[int, Mapping[str, Any]]], pool: Pool, grid: Sequence[int], n: int
) -> dict[str, Any]:
    """Per scope and measure and baseline: the pool's effect, the effect at the planned N over
    replicates (difference and ratio), power at every N of the grid, and the N needed."""
    scopes = [*pool.robots, ALL]
    others = [c for c in pool.conditions if c != "belief"]
    out: dict[str, Any] = {}
    for scope in scopes:
        out[scope] = {}
        for key in MEASURES:
            out[scope][key] = {}
            for other in others:
                at_n = [r[n][scope][key]["means"] for r in runs]
                diffs = [
                    m["belief"] - m[other]
                    for m in at_n
                    if m.get("belief") is not None and m.get(other) is not None
                ]
                ratios = [
                    m["belief"] / m[other]
                    for m in at_n
                    if m.get("belief") is not None and m.get(other) not in (None, 0.0)
                ]
                power = [
                    float(np.mean([r[g][scope][key]["vs"][other]["supports"] for r in runs]))
                    for g in grid
                ]
                out[scope][key][other] = {
                    "population": population_effect(pool, scope, key, other),
                    "difference": _interval(diffs),
                    "ratio": _interval(ratios),
                    "power_by_n": dict(zip((str(g) for g in grid), power, strict=True)),
                    "power_at_planned_n": power[list(grid).index(n)],
                    "needed_n": needed_n(grid, power),
                }
    return out


def population_effect(pool: Pool, scope: str, key: str, other: str) -> dict[str, float | None]:
    """The simulated population's belief and `other` means (all robots: averaged over robots,
    as a balanced study weighs them), their difference and ratio."""
    robots = pool.robots if scope == ALL else (scope,)

    def mean(c: str) -> float:
        cells = [pool.cells[(r, c)] for r in robots]
        return float(np.mean([(x.iou if key == "iou" else x.rewards).mean() for x in cells]))

    b, o = mean("belief"), mean(other)
    return {"belief": b, other: o, "difference": b - o, "ratio": b / o if o != 0 else None}


# ----------------------------------------------------------------------------- outputs


SCOPE_STYLES = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")


def plot(
    summary: Mapping[str, Any], grid: Sequence[int], n: int, names: Mapping[str, str], path: Path
) -> None:
    """Power against N: H1 and H2, a line per scope, solid vs static and dashed vs random."""
    fig, axes = plt.subplots(1, len(MEASURES), figsize=(6.0 * len(MEASURES), 4.2), squeeze=False)
    for ax, (key, title) in zip(axes[0], MEASURES.items(), strict=True):
        for k, scope in enumerate(summary):
            for other, style in zip(summary[scope][key], ("-", "--", ":"), strict=False):
                power = [summary[scope][key][other]["power_by_n"][str(g)] for g in grid]
                label = f"{names.get(scope, scope)}, belief vs {other}"
                ax.plot(
                    grid, power, style, marker="o", ms=3.5, color=SCOPE_STYLES[k % 6], label=label
                )
        ax.axhline(TARGET_POWER, color="k", lw=0.8, ls=":")
        ax.axvline(n, color="grey", lw=0.8)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("participants N")
        ax.set_xticks(list(grid))
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(f"power (share of replicates, alpha {ALPHA})")
    handles, labels = axes[0][0].get_legend_handles_labels()
    # below the panels: inside one it hides the lines at power 0 or 1
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=7)
    rows = -(-len(labels) // 4)
    fig.tight_layout(rect=(0, 0.05 + 0.045 * rows, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def power_table(report: Mapping[str, Any], names: Mapping[str, str]) -> list[str]:
    """The Markdown table of effects, power at the planned N and the N needed."""
    n = report["n"]["planned"]
    lines = [
        f"| measure | scope | belief vs | effect (population) | effect at N = {n} (95 % of "
        f"replicates) | ratio | power at N = {n} | N for 80 % |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, title in MEASURES.items():
        for scope, by in report["effects"].items():
            for other, e in by[key].items():
                d, r = e["difference"], e["ratio"]
                need = e["needed_n"]
                if need["grid"] is None:
                    needed = f"> {max(report['n']['grid'])}"
                elif need["interpolated"] is None:
                    needed = f"≤ {need['grid']}"
                else:
                    needed = f"{need['grid']} (≈ {need['interpolated']:.0f})"
                lines.append(
                    f"| {title} | {names.get(scope, scope)} | {other} | "
                    f"{_fmt(e['population']['difference'])} | {_fmt(d['mean'])} "
                    f"[{_fmt(d['low'])}, {_fmt(d['high'])}] | {_fmt(r['mean'], 2)} | "
                    f"{e['power_at_planned_n']:.2f} | {needed} |"
                )
    return lines


def spread_lines(report: Mapping[str, Any], names: Mapping[str, str]) -> list[str]:
    """What the report says of the variance's source and of deterministic pools."""
    src = report["variance"]
    lines = [f"Variance: {src['description']}."]
    flat = [
        f"{names.get(c['robot'], c['robot'])} {c['condition']} (IoU SD {c['iou_sd']:.3f}, "
        f"{c['distinct_answers']} different answers among {c['people']})"
        for c in report["pools"]
        if c["near_deterministic"]
    ]
    if flat and src["source"] == "simulated":
        lines.append(
            "Warning: the simulated human gives (nearly) the same estimate to everyone in "
            + "; ".join(flat)
            + ". Its power reflects a model without person-to-person variation, not a "
            "prediction of the study: run again with --pilot-db once pilots have taken part."
        )
    return lines


def preregistration(
    report: Mapping[str, Any], config: StudyConfig, names: Mapping[str, str]
) -> str:
    """A pre-registration draft in AsPredicted's questions, from the study file and this run."""
    d = config.design
    ex = config.exclusion
    robots = ", ".join(
        f"{names.get(r.id, r.id)} ({r.estimation.replace('_', ' ')})" for r in config.robots
    )
    others = [c for c in d.conditions if c != "belief"]
    n = report["n"]["planned"]
    needs = [
        e["needed_n"]["grid"]
        for by in report["effects"].values()
        for key in MEASURES
        for e in by[key].values()
    ]
    reached = [x for x in needs if x is not None]
    rules = []
    if ex.attention_failures:
        rules.append(f"failing {ex.attention_failures} or more attention checks")
    if ex.max_comprehension_attempts:
        rules.append(
            f"more than {ex.max_comprehension_attempts} answers to the comprehension question"
        )
    if ex.min_completion_minutes:
        rules.append(f"completing in less than {ex.min_completion_minutes:g} minutes")
    if ex.straightlining:
        rules.append("the same answer to every rating statement of every robot")
    if ex.refused_browser:
        rules.append("a browser the study's browser check refuses (screened out before consent)")
    table = power_table(report, names)
    lines = [
        f"# Pre-registration draft: {config.title}",
        "",
        f"Drafted by `python -m analysis.power` from `{report['settings']['study']}` (study "
        f"`{config.id}`, SHA-256 {config.sha256[:12]}) on {report['generated_at'][:10]}. "
        "Edit before submitting; the numbers are the power run's.",
        "",
        "## 1. Data collection",
        "",
        "Have any data been collected for this study already? State here: no data have been "
        "collected (pilot sessions, if any, are kept apart as the dashboard's pilot pool and "
        "are not analysed).",
        "",
        "## 2. Hypotheses",
        "",
        f"Participants watch T = {d.demonstrations} demonstrations of each robot before "
        "estimating where it can reach and clearing a table together with it.",
        "",
        "- H1: demonstrations planned against a model of the observer's belief (belief) lead "
        "to more accurate estimates of the robot's reachable workspace than "
        f"{' and '.join(others)} demonstrations.",
        f"- H2: belief demonstrations lead to a higher team reward in the collaboration task "
        f"than {' and '.join(others)} demonstrations.",
        "",
        "## 3. Dependent variables",
        "",
        "- Estimate accuracy (H1): the intersection over union (IoU) of the participant's "
        "estimate with the robot's true reachable workspace, computed by the study server "
        "when the estimate is stored: over the query points in query-point mode (the points "
        "selected against those reachable), over the grid cells in drawing mode.",
        "- Team reward (H2): the total reward of the table-clearing game after the estimate "
        "(each step: 1.5 per object removed minus 2).",
        "- Secondary: the four 7-point Likert statements per robot: "
        + "; ".join(f'"{s}"' for s in config.likert.statements)
        + ".",
        "",
        "## 4. Conditions",
        "",
        f"{len(d.conditions)} demonstration conditions ({', '.join(d.conditions)}), between "
        f"subjects per robot; every participant meets each of {len(config.robots)} robots "
        f"({robots}) once, in {d.robot_order} order, under one condition per robot (within "
        "subjects across robots). Conditions are assigned by the least-filled robot x "
        "condition cell, ties at random; a random-condition participant watches one of "
        f"{d.random_pool_size} pre-planned random sequences.",
        "",
        "## 5. Analyses",
        "",
        "Per robot: Kruskal-Wallis H test of the condition on each dependent variable; if "
        "significant, pairwise two-sided Mann-Whitney U tests, Holm-corrected over the pairs; "
        "H1 and H2 are supported for a robot and baseline when belief's mean is the higher and "
        "its Holm-corrected test is significant. All robots: a linear mixed model per "
        "dependent variable, value ~ condition + robot + (1 | participant), fitted by maximum "
        "likelihood; condition by the likelihood-ratio test; belief against each baseline by "
        "the Wald z-test of the contrast, Holm-corrected. Pearson's r between estimate IoU and "
        f"team reward. Alpha = {ALPHA}, two-sided. These are the study dashboard's Results "
        "(`app/results/compute.py`), the same code the power analysis ran.",
        "",
        "## 6. Exclusions",
        "",
        "Analysed: participants who completed the study, in the live pool (not pilots or "
        "bots), not excluded by the experimenter"
        + (
            " and not excluded by these rules of the study file: " + "; ".join(rules)
            if rules
            else ""
        )
        + ". Excluded participants are listed with the reason on the dashboard and "
        "in the exports; no observation is removed as an outlier.",
        "",
        "## 7. Sample size",
        "",
        f"N = {n} participants who count after the exclusions ({report['n']['source']}); "
        "recruitment continues until that many have completed and count. Power analysis: "
        f"{report['settings']['replicates']} simulated replicates of the study "
        "(`python -m analysis.power`), each analysed by the dashboard's statistics. "
        + " ".join(spread_lines(report, names)),
        "",
        *table,
        "",
        (
            f"Across the hypotheses, the largest N needed for 80 % power on the grid is "
            f"{max(reached)}."
            if reached and len(reached) == len(needs)
            else "Some hypotheses do not reach 80 % power on the N grid searched."
        ),
        "",
        "## 8. Other",
        "",
        "Exploratory: the Likert statements by condition (the same tests), and the estimate "
        "after each demonstration where the study collects it.",
        "",
    ]
    return "\n".join(lines)


def run(settings: Settings, out: Path) -> dict[str, Any]:
    """The power analysis; writes `power.json`, `power.png` and `preregistration.md`."""
    started = time.perf_counter()
    config = load_study_config(settings.study)
    study_conditions(config, str(settings.study))
    config_dir = settings.config_dir or config_dir_for(settings.study)
    n, n_source = (settings.n, "--n") if settings.n is not None else planned_n(config)
    grid = tuple(sorted({*(settings.n_grid or default_grid(n)), n}))
    pilot = pilot_spread(settings.pilot_db, config) if settings.pilot_db else None
    # The cluster first, so that a wrong address fails before minutes of planning; the pool
    # is planned on local processes all the same (the planner's cache is a local folder).
    with _backend(settings.scheduler):
        with parallel_config(backend="loky"):
            pool = build_pool(
                config,
                people=settings.pool,
                games=settings.games,
                seed=settings.seed,
                cache_dir=settings.cache_dir,
                burn_in=settings.burn_in,
                jobs=settings.jobs,
                config_dir=config_dir,
            )
        pooled = time.perf_counter()
        snapshot = config.model_dump(mode="json")
        plan = Plan(
            config=config,
            design=design_from_snapshot(snapshot, str(settings.study)),
            snapshot=snapshot,
            pool=pool,
            grid=grid,
            seed=settings.seed,
            pilot=pilot.residuals if pilot else None,
        )
        runs = run_replicates(plan, settings.replicates, settings.jobs, settings.scheduler)
    from app.results.design import robot_names

    names = {**robot_names(plan.design, config_dir), ALL: "All robots"}
    spreads = [
        {"robot": r, "condition": c, **pool.cells[(r, c)].spread()}
        for r in pool.robots
        for c in pool.conditions
    ]
    variance: dict[str, Any]
    if pilot is None:
        variance = {
            "source": "simulated",
            "description": "the simulated human's person-to-person spread (method §6), with "
            "each person's game drawn from their own",
        }
    else:
        variance = {
            "source": "pilot",
            "description": f"the spread of {pilot.n_participants} pilots' values around "
            f"their robot x condition means, from {pilot.source}"
            + (
                f" ({pilot.n_bots} of them bots, whose answers are scripted)"
                if pilot.n_bots
                else ""
            ),
            "pilots": pilot.n_participants,
            "bots": pilot.n_bots,
            "residual_sd": pilot.sd(),
        }
    report: dict[str, Any] = {
        "settings": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(settings).items()},
        "generated_at": dt.datetime.now(dt.UTC).isoformat(),
        "study": {"id": config.id, "sha256": config.sha256, "T": config.design.demonstrations},
        "n": {"planned": n, "source": n_source, "grid": list(grid)},
        "alpha": ALPHA,
        "target_power": TARGET_POWER,
        "variance": variance,
        "near_deterministic_rule": {
            "iou_sd_below": NEAR_DETERMINISTIC_SD,
            "or_most_common_iou_share_at_least": NEAR_DETERMINISTIC_SHARE,
        },
        "pools": spreads,
        "planner": pool.planner,
        "random_seeds": {
            r: {"ready": len(pool.ready_seeds[r]), "failed": list(pool.failed_seeds[r])}
            for r in pool.robots
        },
        "effects": summarise(runs, pool, grid, n),
        "seconds": {"total": time.perf_counter() - started, "pool": pooled - started},
    }
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(report, indent=1)
    (out / "power.json").write_text(text)
    # The dashboard's overview and Results show the study's latest run from here.
    latest = power_report_path(settings.cache_dir, config.id)
    latest.parent.mkdir(parents=True, exist_ok=True)
    tmp = latest.with_name(latest.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(latest)
    plot(report["effects"], grid, n, names, out / "power.png")
    (out / "preregistration.md").write_text(preregistration(report, config, names))
    report["names"] = names
    return report


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, required=True, help="the study file")
    parser.add_argument("--replicates", type=int, help="simulated studies (default 200)")
    parser.add_argument("--n", type=int, help="planned N (default: the study's, else 202)")
    parser.add_argument("--n-grid", type=int, nargs="+", help="N searched for 80 %% power")
    parser.add_argument("--pool", type=int, help="simulated people per robot x condition (200)")
    parser.add_argument("--games", type=int, help="games per simulated person (default 4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=-1, help="local processes (-1: every core)")
    parser.add_argument("--scheduler", help="a Dask scheduler, e.g. tcp://HOST:8786")
    parser.add_argument("--cache-dir", type=Path, help="planned-sequence cache (the app's)")
    parser.add_argument("--pilot-db", help="database URL whose pilots give the variance")
    parser.add_argument("--burn-in", type=int, default=DEFAULT_BURN_IN)
    parser.add_argument("--quick", action="store_true", help="a smoke run in under a minute")
    parser.add_argument("--out", type=Path, default=Path("power_out"))
    add_config_dir_argument(parser)
    args = parser.parse_args(argv)
    if not args.study.is_file():
        parser.error(f"--study {args.study}: no such file")
    q = args.quick

    def pick(value: Any, name: str, full: Any) -> Any:
        return value if value is not None else (QUICK[name] if q else full)

    grid = pick(tuple(args.n_grid) if args.n_grid else None, "n_grid", None)
    try:
        settings = Settings(
            study=args.study,
            replicates=pick(args.replicates, "replicates", 200),
            n=pick(args.n, "n", None),
            n_grid=grid,
            pool=pick(args.pool, "pool", 200),
            games=pick(args.games, "games", 4),
            seed=args.seed,
            jobs=args.jobs,
            scheduler=args.scheduler,
            cache_dir=args.cache_dir or AppSettings().cache_dir,
            config_dir=config_dir_of_study(args, args.study),
            pilot_db=args.pilot_db,
            burn_in=args.burn_in,
            quick=q,
        )
    except ConfigError as exc:
        parser.error(str(exc))
    report = run(settings, args.out)
    names = report["names"]
    for line in [*spread_lines(report, names), "", *power_table(report, names)]:
        print(line)
    print(f"wrote {args.out} in {report['seconds']['total']:.0f} s")
    return 0


if __name__ == "__main__":
    run_cli(main)
