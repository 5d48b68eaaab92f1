"""How the two baselines are planned (method §1, §4): a study setting, not a robot's parameter.

- `static_pairs`: `own` (default, the paper's static) runs Algorithm 4 with the belief frozen
  at the prior: every candidate pair is scored by the mismatch its prior-optimised trajectory
  leaves from the prior, and the T best are shown in that order; `shared` shows belief's pairs,
  each optimised against the prior, so that only the cost differs from belief.
- `random`: `traversal` (the paper's) sends the hand to waypoints not yet covered by the hand
  paths shown so far (`covered_cells`); `uniform` draws the T waypoints uniformly from the
  reachable cells.

A study file gives them as its `[planning]` table (`app.study.study_file`), `analysis.simulate`
as `--static-pairs` and `--random`; the sequence cache keys a static or random sequence by its
setting, so a plan of one variant is never served for the other.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

StaticPairs = Literal["own", "shared"]
RandomWaypoints = Literal["traversal", "uniform"]
STATIC_PAIRS: tuple[StaticPairs, ...] = ("own", "shared")
RANDOM_WAYPOINTS: tuple[RandomWaypoints, ...] = ("traversal", "uniform")
DEFAULT_RANDOM: RandomWaypoints = "traversal"
"""The default reading of the random baseline: the stronger one in simulation
(docs/benchmarks.md, "The baselines")."""


class Baselines(BaseModel):
    """How the static and random conditions are planned."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    static_pairs: StaticPairs = Field(
        default="own",
        description="own: static's own T best pairs under the prior (the paper's static); "
        "shared: belief's pairs, each optimised against the prior.",
    )
    random: RandomWaypoints = Field(
        default=DEFAULT_RANDOM,
        description="traversal: each next waypoint among the reachable cells the hand paths "
        "shown so far have not covered (the paper's); uniform: uniform over the reachable cells.",
    )

    def identity(self, condition: str) -> dict[str, str]:
        """What of the setting determines a `condition` sequence (empty for the others), for
        its cache key and its stored record."""
        if condition == "static":
            return {"static_pairs": self.static_pairs}
        if condition == "random":
            return {"random": self.random}
        return {}


DEFAULT_BASELINES = Baselines()
