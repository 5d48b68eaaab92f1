"""Robot descriptions in `study_config/robots/<id>.toml`, validated by pydantic.

A robot file says which URDF to load, which joints move and where the rest are held, the
study plane the person sees, the grid of cells on it, and the query points of the main study.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from app.core.errors import ConfigError, UnknownRobotError
from app.core.toml_files import format_validation_error, read_toml

DEFAULT_CONFIG_DIR = Path(__file__).resolve().parents[3] / "study_config"
"""The repository's `study_config/` folder."""

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
PositiveInt = Annotated[int, Field(gt=0)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BasePose(_Strict):
    """Where the URDF's root frame stands in the viewer's world frame."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


class PlaneConfig(_Strict):
    """The study plane, in the URDF root frame.

    Plane coordinates (x, y) of a point p are ((p - origin) . u_axis, (p - origin) . v_axis).
    For the 2-link arms the plane is the arm's own plane. For the PR2 it is a horizontal plane
    `hover_height` above the table top: the gripper moves in it and its projection on the table
    is what a participant sees.
    """

    origin: Vec3
    u_axis: Vec3
    v_axis: Vec3
    constrain_to_plane: bool = Field(
        default=False,
        description="Hold the end effector on the plane during motion (true for the PR2's "
        "hover; false when the arm cannot leave the plane anyway).",
    )
    hover_height: float = Field(
        default=0.0, ge=0.0, description="Height of the plane above the table top (m)."
    )
    plane_tolerance: float = Field(
        default=1e-3,
        gt=0.0,
        description="Largest accepted distance of the hand from the plane (m).",
    )

    @model_validator(mode="after")
    def _orthonormal(self) -> PlaneConfig:
        u = np.asarray(self.u_axis)
        v = np.asarray(self.v_axis)
        if abs(np.linalg.norm(u) - 1) > 1e-9 or abs(np.linalg.norm(v) - 1) > 1e-9:
            raise ValueError("u_axis and v_axis must be unit vectors")
        if abs(float(u @ v)) > 1e-9:
            raise ValueError("u_axis and v_axis must be orthogonal")
        return self


class GridConfig(_Strict):
    """A regular grid of square cells on the study plane.

    Row index runs along the plane's y axis, column index along x.
    """

    origin: Vec2 = Field(description="Centre of cell [0][0] in plane coordinates (m).")
    shape: tuple[PositiveInt, PositiveInt] = Field(description="[rows, cols].")
    cell_size: float = Field(gt=0.0, description="Side of a cell (m).")


class QueryPointsConfig(_Strict):
    """Query points of the main study: the product of the listed x and y coordinates (m)."""

    x: list[float] = Field(min_length=1)
    y: list[float] = Field(min_length=1)


class TruthConfig(_Strict):
    """How the ground-truth reachability map is computed (numeric IK per cell centre)."""

    seeds: PositiveInt = Field(default=8, description="IK starts per cell.")
    iterations: PositiveInt = Field(default=200)
    tolerance: float = Field(default=1e-4, gt=0.0, description="Accepted IK position error (m).")
    seed: int = Field(default=0, description="Random seed of the IK starts.")


class RobotConfig(_Strict):
    """One robot of the study."""

    id: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    name: str
    urdf: str = Field(
        description="Path relative to the robot file, or a package://example-robot-data/... URI."
    )
    ee_link: str
    moving_joints: list[str] = Field(min_length=1)
    neutral: list[float]
    fixed_joints: dict[str, float] = Field(
        default_factory=dict, description="Values of the joints that do not move (rest pose)."
    )
    base_pose: BasePose = BasePose()
    plane: PlaneConfig
    grid: GridConfig
    query_points: QueryPointsConfig
    truth: TruthConfig = TruthConfig()
    planner_params: str = Field(
        default="../params/remp.toml",
        description="The planner's parameter file (relative to the robot file); point it at a "
        "file `analysis.fit_belief` wrote to plan with fitted parameters.",
    )
    human_params: str = Field(
        default="../params/simulated_human.toml",
        description="The simulated human's parameter file (relative to the robot file).",
    )
    source_path: Path | None = Field(default=None, exclude=True)

    def resolve(self, relative: str) -> Path:
        """A path given relative to this robot file."""
        path = Path(relative)
        if path.is_absolute():
            return path
        base = self.source_path.parent if self.source_path else DEFAULT_CONFIG_DIR / "robots"
        return (base / path).resolve()

    @model_validator(mode="after")
    def _neutral_matches_joints(self) -> RobotConfig:
        if len(self.neutral) != len(self.moving_joints):
            raise ValueError(
                f"neutral has {len(self.neutral)} values but moving_joints names "
                f"{len(self.moving_joints)} joints"
            )
        if len(set(self.moving_joints)) != len(self.moving_joints):
            raise ValueError("moving_joints lists a joint twice")
        overlap = set(self.moving_joints) & set(self.fixed_joints)
        if overlap:
            raise ValueError(f"joints both moving and fixed: {sorted(overlap)}")
        return self


def config_dir_for(study_file: Path | None, config_dir: Path | None = None) -> Path:
    """The folder a study's robots and parameter tables are read from: `config_dir` when
    given, else the study file's folder when it has a robots/ folder, else the repository's."""
    if config_dir is not None:
        return config_dir
    if study_file is not None and (study_file.parent / "robots").is_dir():
        return study_file.parent
    return DEFAULT_CONFIG_DIR


def load_robot_config(path: Path) -> RobotConfig:
    """Read and validate one robot file."""
    data = read_toml(path)
    try:
        cfg = RobotConfig.model_validate({**data, "source_path": path})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(str(path), exc)) from exc
    if cfg.id != path.stem:
        raise ConfigError(f"{path}: field 'id': '{cfg.id}' must match the file name '{path.stem}'")
    return cfg


def robot_config_path(robot_id: str, config_dir: Path = DEFAULT_CONFIG_DIR) -> Path:
    """The file that defines `robot_id`, or `UnknownRobotError` listing the known ids."""
    path = config_dir / "robots" / f"{robot_id}.toml"
    if not path.is_file():
        folder = config_dir / "robots"
        known = sorted(p.stem for p in folder.glob("*.toml"))
        raise UnknownRobotError(
            f"unknown robot '{robot_id}': no file {robot_id}.toml in {folder.resolve()}; known "
            f"robots: {', '.join(known) or 'none'} (the folder is --config-dir or "
            "CALIBRATE_CONFIG_DIR when set, else the study file's folder when it has a robots/ "
            "folder, else study_config/: docs/own-robot.md)"
        )
    return path
