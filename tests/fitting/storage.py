"""A pre-study database filled by synthetic participants through the study's own flow."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.bench_fit import bench_runtime, populate
from app.human.params import HumanParams


def stored_prestudy(
    workdir: Path,
    cache_dir: Path,
    *,
    truth: HumanParams,
    n_participants: int,
    n_drawings: int,
    seed: int = 0,
) -> str:
    """Robot A's bench pre-study with `n_participants` synthetic people; its database URL."""
    rt = bench_runtime(workdir, "robot_a", n_drawings, cache_dir)
    try:
        populate(rt, n_participants, truth, np.random.default_rng(seed))
    finally:
        rt.engine.dispose()
    return rt.settings.database_url
