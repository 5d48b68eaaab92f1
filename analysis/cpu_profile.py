"""Where a running server's CPU goes: py-spy samples of its processes, summed by library.

    python -m analysis.cpu_profile SAMPLES [--top 15]

`record` attaches py-spy (the sampling profiler named by the test extras) to a process and its
children without pausing them, for as long as its block runs; `python -m analysis.bench_server
--profile FILE` records the study server so while the participants run (start-up excluded).
The summary counts each sample where its innermost Python frame is: in SQLAlchemy, Starlette and
FastAPI, pydantic, uvicorn, the event loop, psycopg, JSON, logging, a module of the project
(`app/...`), or elsewhere. A C function (sqlite3's execute, httptools' parser) counts for the
Python frame that called it. Only samples of a busy thread are recorded, so the shares are
shares of the CPU the server used.
"""

from __future__ import annotations

import argparse
import contextlib
import re
import shutil
import signal
import subprocess
import sys
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from analysis._cli import run_cli

RATE_HZ = 100
"""py-spy's samples per second: enough for a run of minutes, little CPU of its own."""

_FRAME = re.compile(r"^(?P<func>.*) \((?P<file>.*):(?P<line>\d+)\)$")

GROUPS = (
    ("/sqlalchemy/", "SQLAlchemy"),
    ("/starlette/", "Starlette and FastAPI"),
    ("/fastapi/", "Starlette and FastAPI"),
    ("/pydantic", "pydantic"),
    ("/uvicorn/", "uvicorn (HTTP, access log)"),
    ("/anyio/", "anyio (threads for blocking work)"),
    ("/asyncio/", "event loop"),
    ("/uvloop/", "event loop"),
    ("/psycopg", "psycopg"),
    ("/json/", "JSON"),
    ("/msgspec/", "JSON"),
    ("/logging/", "logging"),
    ("/threading.py", "threads"),
    ("/concurrent/", "threads"),
)
"""(a part of the file's path, the group its frames count for), first match wins."""


def py_spy() -> str | None:
    """The py-spy executable beside this Python, else on PATH."""
    here = Path(sys.executable).with_name("py-spy")
    return str(here) if here.exists() else shutil.which("py-spy")


@contextlib.contextmanager
def record(pid: int, out: Path, rate: int = RATE_HZ) -> Iterator[None]:
    """Sample process `pid` and its children into `out` (py-spy's raw format) for the block.

    Raises:
        RuntimeError: py-spy is not installed, or it wrote no samples.
    """
    exe = py_spy()
    if exe is None:
        raise RuntimeError("py-spy is not installed: pip install -e '.[test]'")
    cmd = [exe, "record", "--pid", str(pid), "--subprocesses", "--nonblocking"]
    cmd += ["--format", "raw", "--rate", str(rate), "--output", str(out)]
    log = out.with_suffix(".log")
    with log.open("wb") as sink:
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT)
    try:
        yield
    finally:
        proc.send_signal(signal.SIGINT)  # py-spy writes its file when interrupted
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if not out.exists():
        raise RuntimeError(f"py-spy wrote no samples (see {log})")


def group_of(path: str) -> str:
    """The group a frame in file `path` counts for (py-spy names a file relative to the
    `sys.path` entry it was found in: `sqlalchemy/engine/base.py`, `app/study/flow.py`)."""
    path = "/" + path.lstrip("/")
    for part, name in GROUPS:
        if part in path:
            return name
    m = re.search(r"(?:^|/)(app|analysis)/(\w+)", path)
    if m:
        return f"{m.group(1)}/{m.group(2)}"
    return "other"


@dataclass(frozen=True)
class Profile:
    """Samples counted by where their innermost frame is."""

    samples: int
    by_group: list[tuple[str, int]]
    """(group, samples), most first."""
    by_function: list[tuple[str, int]]
    """("function (file:line)", samples) of innermost frames, most first."""

    def share(self, n: int) -> float:
        return n / self.samples if self.samples else 0.0


def read(path: Path) -> Profile:
    """Count the samples of a py-spy raw file (`frame;frame;... count` per line)."""
    groups: Counter[str] = Counter()
    functions: Counter[str] = Counter()
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue  # a line of a process header that spans lines
        frames = [f for f in stack.split(";") if not f.startswith(("process ", "thread "))]
        if not frames or not (m := _FRAME.match(frames[-1])):
            continue
        n = int(count)
        groups[group_of(m["file"])] += n
        short = re.sub(r"^.*/site-packages/", "", m["file"])
        functions[f"{m['func']} ({short}:{m['line']})"] += n
    return Profile(sum(groups.values()), groups.most_common(), functions.most_common())


def lines(profile: Profile, top: int = 15) -> list[str]:
    """The summary as Markdown tables."""
    out = [f"{profile.samples} samples of a busy server thread ({RATE_HZ} per second)", ""]
    out += ["| where the innermost frame is | samples | share |", "| --- | ---: | ---: |"]
    out += [f"| {g} | {n} | {profile.share(n):.1%} |" for g, n in profile.by_group]
    out += ["", "| function | samples | share |", "| --- | ---: | ---: |"]
    out += [f"| `{f}` | {n} | {profile.share(n):.1%} |" for f, n in profile.by_function[:top]]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m analysis.cpu_profile", description=__doc__)
    parser.add_argument("samples", type=Path, help="a py-spy raw file (bench_server --profile)")
    parser.add_argument("--top", type=int, default=15, help="functions listed")
    args = parser.parse_args(argv)
    if not args.samples.is_file():
        parser.error(f"samples: no file {args.samples}")
    profile = read(args.samples)
    if profile.samples == 0:
        parser.error(f"samples: {args.samples} holds no py-spy samples")
    print("\n".join(lines(profile, args.top)))
    return 0


if __name__ == "__main__":
    run_cli(main)
