"""Planner hyper-parameters per robot, from `study_config/params/remp.toml`."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from app.core.errors import ConfigError
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.core.toml_files import format_validation_error, read_toml

DEFAULT_PARAMS_PATH = DEFAULT_CONFIG_DIR / "params" / "remp.toml"


class PlannerParams(BaseModel):
    """REMP and sequence-planning parameters of one robot.

    alpha, beta, gamma, N, lam are the paper's (Table I). The cost is
    alpha * sum_i exp(beta * (b(x_i) - f(x_i))) + (1 / lam) * sum_i |xi_{i+1} - xi_i|^2.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    alpha: float = Field(ge=0.0, description="Weight of the expressiveness cost.")
    beta: float = Field(gt=0.0, description="Sharpness of exp(beta * (b - f)).")
    gamma: float = Field(gt=0.0, description="Belief fall-off with squared distance (1/cells²).")
    prior: float = Field(default=0.5, gt=0.0, lt=1.0, description="Uniform prior belief b_0.")
    belief_rule: Literal["accumulate", "product"] = Field(
        default="accumulate", description="How the planner's belief model updates (method §3)."
    )
    N: int = Field(ge=3, le=400, description="Waypoints per trajectory, start included.")
    lam: float = Field(gt=0.0, description="Smoothness weight is 1 / lam.")
    smoothing: float = Field(
        default=1.0, gt=0.0, description="Width (cells) of the Gaussian that smooths b and f."
    )
    start_radius: float = Field(
        gt=0.0, description="a1: starts lie within this max-norm distance of neutral (rad)."
    )
    n_starts: int = Field(default=8, ge=1, description="Size of the start set S.")
    target_min_distance: float = Field(
        ge=0.0, description="a2: targets lie farther than this from every start's hand (m)."
    )
    n_candidates: int = Field(
        default=10, ge=1, description="(target, start) pairs Algorithm 4 chooses among."
    )
    selection: Literal["greedy", "exhaustive"] = "greedy"
    exhaustive_max_solves: int = Field(
        default=400,
        ge=1,
        description="Exhaustive search only when it needs at most this many solves.",
    )
    stop_epsilon: float = Field(
        default=1.0,
        ge=0.0,
        description="Algorithm 3 stops when the mismatch improves less (cells).",
    )
    endpoint_tolerance: float = Field(gt=0.0, description="Largest accepted end-point error (m).")
    solver: Literal["newton", "slsqp", "augmented_lagrangian"] = Field(
        default="newton",
        description="newton: augmented Lagrangian with projected Gauss-Newton steps on the "
        "block-tridiagonal Hessian (one banded solve per step); slsqp: SciPy's SQP, dense, for "
        "small problems; augmented_lagrangian: the same outer loop with L-BFGS-B inside.",
    )
    max_iterations: int = Field(
        default=200,
        ge=1,
        description="SLSQP iterations, or (L-BFGS-B or Newton) iterations per "
        "augmented-Lagrangian step.",
    )
    newton_penalty: float = Field(
        default=1e4,
        gt=0.0,
        description="newton: initial augmented-Lagrangian penalty (1/m²); Newton steps do not "
        "slow down with a stiff penalty as L-BFGS-B does, so it starts high.",
    )
    newton_constraint_tolerance: float = Field(
        default=1e-3,
        gt=0.0,
        le=1.0,
        description="newton: the outer loop stops when every constraint is met to this "
        "fraction of the tolerances (end point, plane).",
    )
    newton_tolerance: float = Field(
        default=1e-10,
        gt=0.0,
        description="newton: an inner solve stops when a step lowers the augmented Lagrangian "
        "by less than this times (1 + its value).",
    )
    newton_exact_below: float = Field(
        default=1e-3,
        ge=0.0,
        description="newton: once a step lowers the augmented Lagrangian by less than this "
        "times (1 + its value), the inner solve takes the exact Hessian instead of the "
        "convexified one (0: never, e.g. where a stiff plane penalty's curvature dominates).",
    )
    ftol: float = Field(
        default=1e-5,
        gt=0.0,
        description="SLSQP's tolerance on the cost (1e-5 of a cost near 0.5 moves it by 0.01%).",
    )
    max_outer_iterations: int = Field(
        default=12, ge=1, description="Augmented-Lagrangian multiplier updates."
    )
    penalty: float = Field(
        default=100.0, gt=0.0, description="Initial augmented-Lagrangian penalty (1/m²)."
    )
    duration: float = Field(gt=0.0, description="Playback length of one demonstration (s).")
    path_upsampling: int = Field(
        default=4, ge=1, description="Samples per waypoint gap of the drawn/believed hand path."
    )
    onto_plane_max_step: float = Field(
        default=1.0,
        gt=0.0,
        description="Largest joint step (rad) moving the initial guess's waypoints onto the "
        "plane; a larger one can leap to another branch of the arm (inf: unlimited).",
    )


def load_planner_params(robot_id: str, path: Path = DEFAULT_PARAMS_PATH) -> PlannerParams:
    """The `[robot_id]` table of a parameters file (which file a robot plans with is
    `app.core.planning.provenance.resolve_planner_params`'s to decide)."""
    return planner_table(read_toml(path), robot_id, path)


def planner_table(tables: Mapping[str, Any], robot_id: str, path: Path) -> PlannerParams:
    """The `[robot_id]` table of the parsed parameters file `path`.

    Raises:
        ConfigError: it has no such table, or the table is invalid (naming the field).
    """
    if robot_id not in tables:
        raise ConfigError(f"{path}: no table [{robot_id}] (tables: {', '.join(sorted(tables))})")
    try:
        return PlannerParams.model_validate(tables[robot_id])
    except ValidationError as exc:
        raise ConfigError(format_validation_error(f"{path} [{robot_id}]", exc)) from exc
