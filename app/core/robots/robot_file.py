"""Robot descriptions in `study_config/robots/<id>.toml`, validated by pydantic.

A robot file says which URDF to load, which joints move and where the rest are held, the
study plane the person sees, the grid of cells on it, and the query points of the main study.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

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

    xyz: Vec3 = Field(
        default=(0.0, 0.0, 0.0), description="Position of the URDF root in the viewer's world (m)."
    )
    rpy: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="Roll, pitch, yaw of the URDF root in the viewer's world (rad).",
    )


class PlaneConfig(_Strict):
    """The study plane, in the URDF root frame.

    Plane coordinates (x, y) of a point p are ((p - origin) . u_axis, (p - origin) . v_axis).
    For the 2-link arms the plane is the arm's own plane. For the PR2 it is a horizontal plane
    `hover_height` above the table top: the gripper moves in it and its projection on the table
    is what a participant sees.
    """

    origin: Vec3 = Field(
        description="A point of the plane, in the URDF root frame (m): plane coordinates (0, 0)."
    )
    u_axis: Vec3 = Field(
        description="Unit vector of the plane's x axis, in the URDF root frame (the grid's "
        "columns run along it)."
    )
    v_axis: Vec3 = Field(
        description="Unit vector of the plane's y axis, orthogonal to u_axis (the grid's rows)."
    )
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

    x: list[float] = Field(min_length=1, description="Their x coordinates on the plane (m).")
    y: list[float] = Field(
        min_length=1,
        description="Their y coordinates (m): every x with every y, so len(x) * len(y) points.",
    )


class TruthConfig(_Strict):
    """How the ground-truth reachability map is computed (numeric IK per cell centre)."""

    seeds: PositiveInt = Field(default=8, description="IK starts per cell.")
    iterations: PositiveInt = Field(default=200, description="IK steps per start.")
    tolerance: float = Field(default=1e-4, gt=0.0, description="Accepted IK position error (m).")
    seed: int = Field(default=0, description="Random seed of the IK starts.")


class RobotConfig(_Strict):
    """One robot of the study."""

    id: str = Field(
        pattern=r"^[a-z][a-z0-9_]*$",
        description="Lower case letters, digits and _; the file is robots/<id>.toml and the "
        "study's [[robots]].id names it, as do the [<id>] tables of the parameter files.",
    )
    name: str = Field(description="Shown to participants and on the dashboard.")
    urdf: str = Field(
        description="The URDF: a path relative to the robot file (or absolute), or "
        "package://NAME/... inside an installed Python package (example-robot-data's robots: "
        "package://example-robot-data/robots/...)."
    )
    ee_link: str = Field(description="The URDF link whose origin is the hand.")
    moving_joints: list[str] = Field(
        min_length=1,
        description="The joints the planner moves, root to tip, all on the URDF chain from the "
        "root to ee_link.",
    )
    neutral: list[float] = Field(
        description="The rest pose: a value per moving joint (rad or m), within the limits. "
        "Every demonstration starts and ends here, so the hand must be on the plane (within "
        "plane.plane_tolerance when constrain_to_plane); analysis.new_robot solves for one.",
    )
    fixed_joints: dict[str, float] = Field(
        default_factory=dict, description="Values of the joints that do not move (rest pose)."
    )
    base_pose: BasePose = Field(
        default=BasePose(), description="Where the URDF root stands in the viewer's world."
    )
    plane: PlaneConfig = Field(
        description="The study plane the person sees, in the URDF root frame."
    )
    grid: GridConfig = Field(
        description="The cells of the plane a participant estimates; frame the reachable "
        "area with a margin of unreachable cells."
    )
    query_points: QueryPointsConfig = Field(
        description="The points a participant answers in estimation = 'query_points'; spread "
        "them over reachable and unreachable cells."
    )
    truth: TruthConfig = Field(
        default=TruthConfig(),
        description="How the true reachable cells are computed (`python -m analysis.workspace`).",
    )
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
        # resolved: the repository's own folder, however named, is DEFAULT_CONFIG_DIR
        return study_file.parent.resolve()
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


def _default(info: Any) -> str:
    if info.is_required():
        return "required"
    value = info.get_default(call_default_factory=True)
    if isinstance(value, BaseModel):
        return "see below"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, tuple):
        value = list(value)
    return f"`{value}`"


def docs_section() -> str:
    """The robot file's fields as the Markdown table of docs/own-robot.md, from the models'
    descriptions. `python -m app.core.robots.robot_file` prints it; a test keeps the copy."""
    lines = ["| field | default | meaning |", "| --- | --- | --- |"]

    def walk(model: type[BaseModel], prefix: str) -> None:
        nested = []
        for name, info in model.model_fields.items():
            if info.exclude:
                continue
            lines.append(f"| `{prefix}{name}` | {_default(info)} | {info.description} |")
            if isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel):
                nested.append((info.annotation, f"{prefix}{name}."))
        for sub, sub_prefix in nested:
            walk(sub, sub_prefix)

    walk(RobotConfig, "")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(docs_section(), end="")  # noqa: T201
