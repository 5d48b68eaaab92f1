"""`python -m analysis.bench_statements`: one statement's CPU three ways, on both databases."""

from __future__ import annotations

import pytest
from sqlalchemy import create_engine, text

from analysis.bench_statements import main


@pytest.mark.both_databases
def test_it_prints_each_statement_three_ways_and_leaves_no_row(
    database_url: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["--database-url", database_url, "--statements", "20"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(("sqlite", "postgresql"))
    rows = {r.split()[0]: [float(v) for v in r.split()[1:]] for r in lines[2:]}
    assert set(rows) == {"lookup", "event"}
    assert all(len(v) == 5 and min(v) > 0 for v in rows.values())
    engine = create_engine(database_url)
    with engine.connect() as conn:  # the events were rolled back
        assert conn.execute(text("SELECT count(*) FROM events")).scalar() == 0
    engine.dispose()


def test_bad_input_names_the_option(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--statements", "0"])
    assert exit_.value.code == 2 and "--statements" in capsys.readouterr().err
