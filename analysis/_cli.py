"""Shared command-line plumbing: domain errors become one clear line and exit status 2; a
benchmark's JSON file, and the command, environment and free loopback port of the servers
benchmarks start."""

from __future__ import annotations

import argparse
import json
import os
import socket
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.core.errors import CalibrateError
from app.core.robots.robot_file import config_dir_for
from app.results.records import Inclusion


def run_cli(main: Callable[[], int]) -> None:
    """Run `main`, turning a `CalibrateError` into `error: <message>` on stderr, exit 2."""
    try:
        code = main()
    except CalibrateError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    sys.exit(code)


def add_config_dir_argument(parser: argparse.ArgumentParser) -> None:
    """`--config-dir`: the folder of robots/ and params/ (`config_dir`)."""
    parser.add_argument(
        "--config-dir",
        type=Path,
        help="the folder of robots/ and params/ (default: CALIBRATE_CONFIG_DIR, else the "
        "folder of CALIBRATE_STUDY_CONFIG when it has a robots/ folder, else study_config/)",
    )


def chosen_config_dir(args: argparse.Namespace) -> Path:
    """The config folder `--config-dir` (`add_config_dir_argument`) and the environment name,
    by the server's rule (`app.core.robots.robot_file.config_dir_for`)."""
    if args.config_dir is not None:
        return Path(args.config_dir)
    env = os.environ.get("CALIBRATE_CONFIG_DIR")
    study = os.environ.get("CALIBRATE_STUDY_CONFIG")
    return config_dir_for(Path(study) if study else None, Path(env) if env else None)


def config_dir_of_study(args: argparse.Namespace, study: Path | None) -> Path:
    """The config folder of a command that reads a study file: `--config-dir`, else
    CALIBRATE_CONFIG_DIR, else the study file's folder when it has a robots/ folder (the
    server's rule for the same file), else the repository's."""
    if getattr(args, "config_dir", None) is not None:
        return Path(args.config_dir)
    env = os.environ.get("CALIBRATE_CONFIG_DIR")
    return config_dir_for(study, Path(env) if env else None)


def add_inclusion_arguments(parser: argparse.ArgumentParser, verb: str) -> None:
    """The results' inclusion switches (`Inclusion`), e.g. `verb` "count" or "fit"."""
    parser.add_argument(
        "--include-pilots", action="store_true", help=f"{verb} pilot and bot participants too"
    )
    parser.add_argument(
        "--include-excluded",
        action="store_true",
        help=f"{verb} participants an experimenter excluded too",
    )
    parser.add_argument(
        "--include-rule-excluded",
        action="store_true",
        help=f"{verb} participants the study's exclusion rules exclude too",
    )


def inclusion_from(args: argparse.Namespace) -> Inclusion:
    """The `Inclusion` that `add_inclusion_arguments`' switches ask for."""
    return Inclusion(
        include_pilots=args.include_pilots,
        include_excluded=args.include_excluded,
        include_rule_excluded=args.include_rule_excluded,
    )


def write_json(path: Path, data: Any) -> None:
    """Write `data` as indented JSON to `path`, making its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2))


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def server_command(port: int, database_url: str, cache_dir: Path, *more: str) -> list[str]:
    """`python -m app` on 127.0.0.1:`port`, on `database_url` and `cache_dir`, with `more` of
    its options."""
    cmd = [sys.executable, "-m", "app", "--port", str(port), "--database-url", database_url]
    return [*cmd, "--cache-dir", str(cache_dir), *more]


def server_env(admin_password: str, **more: str) -> dict[str, str]:
    """The environment of a server a benchmark starts: its dashboard password, no progress bars,
    no science check, and `more` of its `CALIBRATE_*` settings. (The science check simulates
    the study's people in a child process at start-up: a benchmark of serving or preparing
    would count its CPU as the server's.)"""
    return {
        **os.environ,
        "CALIBRATE_ADMIN_PASSWORD": admin_password,
        "CALIBRATE_SHOW_PROGRESS": "false",
        "CALIBRATE_SCIENCE_CHECK": "false",
        **more,
    }
