"""Camera and style of the demonstration viewer, per robot, from `params/viewer.toml`.

The file has one table per robot (`[robot_a]`, `[robot_b]`, `[pr2]`); every robot of the
study needs one, and a table for a robot that no robot file defines is an error, so a typo
cannot silently fall back to defaults. Angles are in degrees, lengths in metres, colours are
RGB 0..255. "Plane coordinates" are the study plane's (x, y) of
`app.core.robots.robot_file.PlaneConfig`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, RootModel, ValidationError, model_validator

from app.core.errors import ConfigError
from app.core.robots.model import Robot, robot_ids
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.core.toml_files import format_validation_error, read_toml

VIEWER_FILE = Path("params") / "viewer.toml"
"""Where the viewer file lives inside a study config folder."""

Channel = Annotated[int, Field(ge=0, le=255)]
Rgb = tuple[Channel, Channel, Channel]
Vec2 = tuple[float, float]
NonNegative = Annotated[float, Field(ge=0.0)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CameraConfig(_Strict):
    """A fixed perspective camera looking down at the study plane at a slight angle.

    The camera sits on the side of the look-at point given by `azimuth_deg` (measured in the
    plane from +x towards +y) and `elevation_deg` above the plane. Unless `distance` is given,
    it is pulled back just far enough that the surface (and the robot, with `frame_robot`) fits a
    view of aspect `aspect` with `margin` to spare; unless `look_at` is given, the view is
    centred on what it frames.
    """

    azimuth_deg: float = Field(description="Side of the scene the camera looks from.")
    elevation_deg: float = Field(
        ge=10.0, le=89.0, description="Angle above the plane; 90 would be straight down."
    )
    fov_deg: float = Field(default=45.0, gt=5.0, lt=120.0, description="Vertical field of view.")
    aspect: float = Field(
        default=1.5, gt=0.2, lt=5.0, description="Width / height of the view the framing fits."
    )
    margin: float = Field(
        default=0.05, ge=0.0, lt=0.5, description="Fraction of the view kept free at each edge."
    )
    frame_robot: bool = Field(
        default=True, description="Keep the robot (at its neutral pose) in view too."
    )
    robot_frame_height: float | None = Field(
        default=None,
        description="With frame_robot, keep the robot in view only up to this height above the "
        "study plane, so a tall robot's head does not shrink the workspace; default: all of it.",
    )
    look_at: Vec2 | None = Field(
        default=None, description="Point looked at, plane coordinates; default: auto-centred."
    )
    distance: float | None = Field(
        default=None, gt=0.0, description="Camera distance from look_at; default: auto-fit."
    )


class SurfaceConfig(_Strict):
    """What the robot works over: a table (with legs to the floor) or a flat board."""

    kind: Literal["table", "board"]
    below_plane: NonNegative | None = Field(
        default=None,
        description="Depth of the surface's top below the study plane; default: the robot's "
        "plane.hover_height.",
    )
    margin: tuple[NonNegative, NonNegative, NonNegative, NonNegative] = Field(
        default=(0.02, 0.02, 0.02, 0.02),
        description="How far the surface extends beyond the grid at -x, +x, -y, +y.",
    )
    thickness: float = Field(default=0.03, gt=0.0)
    color: Rgb = (222, 204, 170)
    outline_color: Rgb | None = Field(
        default=(150, 150, 150), description="Outline of the grid's extent; none when absent."
    )
    outline_thickness: float = Field(default=0.002, gt=0.0, description="Its line width (m).")


class TargetConfig(_Strict):
    """The object marking the demonstration's target: an upright cylinder on the surface."""

    radius: float = Field(gt=0.0)
    height: float = Field(gt=0.0)
    color: Rgb = (214, 39, 40)


class TrailConfig(_Strict):
    """A fading trail of the hand, drawn on the surface under the hand."""

    enabled: bool = True
    seconds: float = Field(default=2.0, gt=0.0, description="How long a point stays visible.")
    thickness: float = Field(default=0.004, gt=0.0, description="Line width (m).")
    color: Rgb = (31, 119, 180)
    drop_line: bool = Field(
        default=False, description="A line from the hand down to its trail point."
    )
    head_radius: float | None = Field(
        default=None,
        gt=0.0,
        description="A disc of this radius (m) on the surface under the hand, so a hand that is "
        "small on screen is easy to follow; none when absent.",
    )


class RobotViewerConfig(_Strict):
    """How one robot's demonstrations are recorded."""

    fps: int = Field(default=30, ge=5, le=60, description="Frames per second of the motion.")
    hold_start: float = Field(default=0.8, ge=0.0, le=10.0, description="Still start (s).")
    hold_end: float = Field(default=1.2, ge=0.0, le=10.0, description="Still end (s).")
    camera: CameraConfig
    surface: SurfaceConfig
    target: TargetConfig
    trail: TrailConfig = TrailConfig()
    hidden_query_points: list[Vec2] = Field(
        default=[],
        description="Query points (x, y) the robot at rest may hide from the camera, each named "
        "on purpose (a planar arm's links lie on its board: no camera sees under them); the "
        "start-up check refuses any other hidden one, and a named point that is not hidden.",
    )

    @model_validator(mode="after")
    def _drop_line_needs_trail(self) -> RobotViewerConfig:
        if self.trail.drop_line and not self.trail.enabled:
            raise ValueError("trail.drop_line needs trail.enabled")
        return self


class ViewerConfig(RootModel[dict[str, RobotViewerConfig]]):
    """The whole viewer file: robot id -> its table."""


def viewer_config_path(config_dir: Path = DEFAULT_CONFIG_DIR) -> Path:
    """The viewer file of the study config folder `config_dir`."""
    return config_dir / VIEWER_FILE


def load_viewer_config(config_dir: Path = DEFAULT_CONFIG_DIR) -> dict[str, RobotViewerConfig]:
    """Read and validate `config_dir/params/viewer.toml` against the robots of `config_dir`.

    Raises:
        ConfigError: naming the file and the field, when the file is missing or invalid, names
            a robot no robot file defines, or lacks a robot's table.
    """
    path = viewer_config_path(config_dir)
    data = read_toml(path)
    known = robot_ids(config_dir)
    # Robot ids first: a table for an unknown robot is a typo, whatever its contents say.
    for rid in data:
        if rid not in known:
            raise ConfigError(
                f"{path}: field '{rid}': no robot file defines '{rid}'; known robots: "
                f"{', '.join(known)}"
            )
    for rid in known:
        if rid not in data:
            raise ConfigError(f"{path}: field '{rid}': missing; every robot needs a [{rid}] table")
    try:
        tables = ViewerConfig.model_validate(data).root
    except ValidationError as exc:
        raise ConfigError(format_validation_error(str(path), exc)) from exc
    return tables


def study_config_dir(robot: Robot) -> Path:
    """The study config folder `robot` was loaded from (its file is `<dir>/robots/<id>.toml`)."""
    src = robot.config.source_path
    return src.resolve().parents[1] if src is not None else DEFAULT_CONFIG_DIR


def viewer_style(robot: Robot) -> RobotViewerConfig:
    """The viewer table of `robot`, from the same study config folder as the robot itself."""
    return load_viewer_config(study_config_dir(robot))[robot.id]
