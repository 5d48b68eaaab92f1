"""`analysis.cpu_profile`: py-spy's samples of a running process, summed by library."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from analysis.cpu_profile import group_of, main, read, record


def test_samples_count_where_their_innermost_frame_is(tmp_path: Path) -> None:
    raw = tmp_path / "raw.txt"
    raw.write_text(
        'process 1:"python -m app";run (uvicorn/main.py:1);'
        "execute (sqlalchemy/engine/base.py:10) 7\n"
        'process 1:"python -m app";handle (app/study/flow.py:5) 2\n'
        'process 1:"python -m app";dumps (json/encoder.py:3) 1\n'
        "a header line of a process whose command spans lines\n"
    )
    profile = read(raw)
    assert profile.samples == 10
    assert profile.by_group == [("SQLAlchemy", 7), ("app/study", 2), ("JSON", 1)]
    assert profile.by_function[0] == ("execute (sqlalchemy/engine/base.py:10)", 7)
    assert group_of("starlette/routing.py") == "Starlette and FastAPI"
    assert group_of("/x/site-packages/starlette/routing.py") == "Starlette and FastAPI"
    assert group_of("/somewhere/else.py") == "other"


def test_it_records_a_running_process_and_its_children(tmp_path: Path) -> None:
    """A child busy encoding JSON shows up as JSON's, the parent (waiting) not at all."""
    code = (
        "import json, subprocess, sys\n"
        "subprocess.run([sys.executable, '-c', 'import json, time\\n"
        "t = time.time()\\nwhile time.time() - t < 60: json.dumps(list(range(20000)))'])\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code])
    out = tmp_path / "samples.txt"
    try:
        time.sleep(1.0)
        with record(proc.pid, out, rate=50):
            time.sleep(2.0)
    finally:
        proc.kill()
        proc.wait()
        subprocess.run(["pkill", "-f", "while time.time"], check=False)
    profile = read(out)
    assert profile.samples > 20
    assert profile.by_group[0][0] == "JSON", profile.by_group


def test_the_command_prints_the_tables_and_refuses_a_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    raw = tmp_path / "raw.txt"
    raw.write_text("f (pydantic/main.py:1) 3\n")
    assert main([str(raw)]) == 0
    printed = capsys.readouterr().out
    assert "| pydantic | 3 | 100.0% |" in printed and "3 samples" in printed
    with pytest.raises(SystemExit) as exit_:
        main([str(tmp_path / "none.txt")])
    assert exit_.value.code == 2 and "samples" in capsys.readouterr().err
