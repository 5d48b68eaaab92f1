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
    reads = (
        "reading the study",
        "overview",
        "a participant's page",
        "decisions.csv",
        "results page with its two figures",
        "drawings page",
        "participants table",
        "tables.zip",
        "dump.json",
    )
    line = "; ".join(f"{re.escape(what)} [\\d.]+ s" for what in reads)
    runs = re.findall(rf"^run (\d): {line}$", out, flags=re.M)
    assert runs == ["1", "2"]


def test_what_it_cannot_time_is_a_clear_error(study: SyntheticStudy, tmp_path: Path) -> None:
    proc = run_module("analysis.bench_reports", "--db", study.url, "--repeats", "0")
    assert proc.returncode == 2 and "--repeats must be at least 1" in proc.stderr
    for args in (
        ("--db", study.url, "--study", "no-such-study"),
        ("--db", "not a url"),
        ("--db", f"sqlite:///{tmp_path / 'none.db'}"),
    ):
        proc = run_module("analysis.bench_reports", *args)
        assert proc.returncode == 2 and proc.stderr.startswith("error: "), (args, proc.stderr)
        assert "Traceback" not in proc.stderr
    assert not (tmp_path / "none.db").exists()
