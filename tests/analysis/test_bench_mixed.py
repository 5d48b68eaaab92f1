"""`python -m analysis.bench_mixed`: the mixed model's fit beside statsmodels' on the same data."""

from __future__ import annotations

import pytest

from analysis.bench_mixed import main


def test_it_prints_both_fits_and_their_agreement(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--n", "12", "30", "--repeats", "1"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    assert [r[0] for r in rows] == ["12", "30"]
    for row in rows:
        assert float(row[1]) > 0 and float(row[2]) > 0 and row[3].endswith("x")
        assert float(row[4]) < 1e-5 and float(row[5]) < 1e-4  # the same maximum


def test_bad_input_names_the_option(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--n", "2"])
    assert exit_.value.code == 2 and "--n" in capsys.readouterr().err
