"""`python -m analysis.bench_reports` on a synthetic study database: every report timed, each
run on its own line, and a clear error for what it cannot time."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.analysis.cli import run_module
from tests.results.conftest import SyntheticStudy, make_synthetic


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> SyntheticStudy:
    return make_synthetic(tmp_path_factory.mktemp("bench_reports") / "study.db", n_completed=12)


def test_it_times_every_report_once_per_run(study: SyntheticStudy) -> None:
    proc = run_module("analysis.bench_reports", "--db", study.url, "--repeats", "2")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert f"study {study.data.design.key} (row {study.data.study_id}):" in out
    runs = re.findall(
        r"^run (\d): reading the study [\d.]+ s; overview [\d.]+ s; results page "
        r"with its two figures [\d.]+ s; drawings page [\d.]+ s; participants "
        r"table [\d.]+ s; decisions.csv [\d.]+ s; tables.zip [\d.]+ s; "
        r"dump.json [\d.]+ s$",
        out,
        flags=re.M,
    )
    assert runs == ["1", "2"]


def test_what_it_cannot_time_is_a_clear_error(study: SyntheticStudy, tmp_path: Path) -> None:
    proc = run_module("analysis.bench_reports", "--db", study.url, "--repeats", "0")
    assert proc.returncode == 2 and "--repeats must be at least 1" in proc.stderr
    proc = run_module("analysis.bench_reports", "--db", study.url, "--study", "no-such-study")
    assert (
        proc.returncode == 2
        and proc.stderr.startswith("error: ")
        and "Traceback" not in proc.stderr
    )
