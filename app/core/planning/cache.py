"""Planned sequences, computed once and kept on disk.

A sequence is keyed by everything that determines it: the robot's configuration and URDF, the
planner parameters, the condition, T, the seed, the planner version and, for static and random,
how that baseline is planned (`Baselines.identity`), so a plan of one variant is never served
for the other. Nothing is re-planned
when a participant asks for a demonstration; the server fills the cache before they arrive.
"""

from __future__ import annotations

import functools
import gzip
import hashlib
import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Any

from app.core.planning.baselines import DEFAULT_BASELINES, Baselines
from app.core.planning.demonstration import Condition
from app.core.planning.params import PlannerParams
from app.core.planning.remp import PLANNER_VERSION
from app.core.planning.sequence import DemonstrationSequence, plan_sequence
from app.core.robots.model import Robot

log = logging.getLogger(__name__)


def sequence_key(
    robot: Robot,
    condition: Condition,
    T: int,
    seed: int,
    params: PlannerParams,
    baselines: Baselines = DEFAULT_BASELINES,
) -> str:
    """A hex digest of every input that determines the planned sequence."""
    identity = {
        "robot": robot.config.model_dump(mode="json", exclude={"source_path"}),
        "urdf_sha256": _file_sha256(robot.urdf_path, robot.urdf_path.stat().st_mtime_ns),
        "params": params.model_dump(mode="json"),
        "condition": condition,
        "T": T,
        "seed": seed,
        "planner": PLANNER_VERSION,
        # belief's key has no such entry, so its cached sequences stay valid
        **baselines.identity(condition),
    }
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


@functools.lru_cache(maxsize=64)
def _file_sha256(path: Path, mtime_ns: int) -> str:
    """The file's digest, hashed again only when it changes (a pool looks it up per sequence)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


class SequenceCache:
    """Planned sequences under `cache_dir/sequences/<robot>/`, gzip-compressed JSON with
    `SIGNIFICANT_DIGITS` digits per number; plain JSON files of earlier versions are still
    read."""

    def __init__(self, cache_dir: Path) -> None:
        self.root = Path(cache_dir) / "sequences"

    def path(
        self,
        robot: Robot,
        condition: Condition,
        T: int,
        seed: int,
        params: PlannerParams,
        baselines: Baselines = DEFAULT_BASELINES,
    ) -> Path:
        """Where that sequence is (or would be) stored."""
        key = sequence_key(robot, condition, T, seed, params, baselines)
        return self.root / robot.id / f"{condition}-T{T}-seed{seed}-{key[:20]}.json.gz"

    def contains(
        self,
        robot: Robot,
        condition: Condition,
        T: int,
        seed: int,
        params: PlannerParams,
        baselines: Baselines = DEFAULT_BASELINES,
    ) -> bool:
        """Whether the sequence is already planned."""
        path = self.path(robot, condition, T, seed, params, baselines)
        return path.is_file() or _legacy(path).is_file()

    def get(
        self,
        robot: Robot,
        condition: Condition,
        T: int,
        seed: int,
        params: PlannerParams,
        baselines: Baselines = DEFAULT_BASELINES,
    ) -> DemonstrationSequence:
        """The stored sequence, planning and storing it first if needed."""
        path = self.path(robot, condition, T, seed, params, baselines)
        for stored, read in ((path, _read_gzip), (_legacy(path), Path.read_bytes)):
            if stored.is_file():
                try:
                    return DemonstrationSequence.from_dict(json.loads(read(stored)))
                except (OSError, EOFError, ValueError, KeyError, TypeError) as exc:
                    log.warning("re-planning %s: cached file unreadable (%s)", stored, exc)
        shared = condition == "static" and baselines.static_pairs == "shared"
        belief = self.get(robot, "belief", T, seed, params) if shared else None
        seq = plan_sequence(
            robot,
            condition,
            T,
            seed=seed,
            params=params,
            belief_sequence=belief,
            baselines=baselines,
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        # Write then rename, so a reader never sees half a file and concurrent planners of the
        # same key (which produce identical content) cannot corrupt it.
        stored = _significant(seq.to_dict())
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(gzip.compress(json.dumps(stored).encode(), mtime=0))
        os.replace(tmp, path)
        # What is stored is what a restart reads: hand out the same, so recordings named by
        # their content are the same before and after a restart.
        return DemonstrationSequence.from_dict(stored)


SIGNIFICANT_DIGITS = 9
"""Digits kept of every stored number: a nanoradian on a joint, a nanometre on the hand, far
below the planner's own tolerances, and what lets a pool of a hundred sequences per robot
compress to a few megabytes (full 17-digit floats barely compress)."""


def _significant(obj: Any) -> Any:
    if isinstance(obj, float):
        return float(f"{obj:.{SIGNIFICANT_DIGITS}g}")
    if isinstance(obj, dict):
        return {k: _significant(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_significant(v) for v in obj]
    return obj


def _legacy(path: Path) -> Path:
    """Where an uncompressed earlier version stored the same sequence."""
    return path.with_suffix("")


def _read_gzip(path: Path) -> bytes:
    return gzip.decompress(path.read_bytes())
