"""Write a new robot into a config folder from a URDF: robot file, parameter tables, study.

`scaffold_robot` decides what can be computed (the moving joints on the URDF chain from the
root to the hand, a rest pose with the hand on the plane by the project's own IK, a grid over
the reachable area, query points and a game table half of whose objects are reachable) and
refuses, naming the option, what it cannot decide. `analysis.new_robot` is its command line.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from pydantic import ValidationError

from app.core.errors import ConfigError
from app.core.robots.ik import solve_ik
from app.core.robots.model import Robot, build_robot
from app.core.robots.robot_file import (
    DEFAULT_CONFIG_DIR,
    BasePose,
    GridConfig,
    PlaneConfig,
    QueryPointsConfig,
    RobotConfig,
    TruthConfig,
    load_robot_config,
)
from app.core.robots.truth import reach_points
from app.core.robots.urdf import PACKAGE_PREFIX, load_urdf, resolve_uri
from app.core.toml_files import format_validation_error

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

PARAM_FILES = ("remp.toml", "simulated_human.toml", "viewer.toml")
_MOVABLE = ("revolute", "continuous", "prismatic")
_CELL_SIZES = (0.005, 0.01, 0.02, 0.025, 0.04, 0.05, 0.1)
_CELLS_ACROSS = 40  # the default robots' grids are 31-48 cells along their longer side
_PLANE_TOLERANCE = 0.002  # the PR2's: the hover plane is held to 2 mm
_N_QUERY = 6
_N_OBJECTS = 4
_COUNT_WORDS = r"(two|three|four|five|six|several|\d+)"


@dataclass(frozen=True)
class ScaffoldRequest:
    """What the researcher says about the new robot.

    Attributes:
        urdf: a URDF file or a `package://NAME/...` URI of an installed package.
        hand: the link whose origin is the hand.
        robot_id: the new robot's id (file name of its robot file).
        out_dir: the config folder written (robots/, params/, study.toml).
        table_height: height (m) of the table top in the URDF root frame (z up); or
        plane: instead, the study plane's origin, u axis and v axis (9 numbers, root frame),
            e.g. a planar arm's own plane.
        hover_height: the hand moves this far above the table (m).
        name: the robot's name shown to participants (default: the id).
        cell_size: side of a grid cell (m); default chosen from the reachable area.
        source_dir: the config folder whose study and parameter tables are copied.
        study: the study file copied (default `source_dir/study.toml`).
    """

    urdf: str
    hand: str
    robot_id: str
    out_dir: Path
    table_height: float | None
    hover_height: float = 0.10
    plane: tuple[float, ...] | None = None
    name: str | None = None
    cell_size: float | None = None
    source_dir: Path = DEFAULT_CONFIG_DIR
    study: Path | None = None


@dataclass
class ScaffoldResult:
    """What was written and why: `choices` and `checks` are lines for the researcher."""

    robot_file: Path
    study_file: Path
    template: str
    choices: list[str] = field(default_factory=list)
    checks: list[str] = field(default_factory=list)


def _refuse(option: str, message: str) -> ConfigError:
    return ConfigError(f"{option}: {message}")


def scaffold_robot(req: ScaffoldRequest) -> ScaffoldResult:
    """Write `req.robot_id` into `req.out_dir`; see the module docstring.

    Raises:
        ConfigError: naming the option (`--hand`, `--table-height`, ...) that is missing or
            cannot work, before anything is written.
    """
    if not re.fullmatch(r"[a-z][a-z0-9_]*", req.robot_id):
        raise _refuse("--id", f"'{req.robot_id}' must be lower case letters, digits and _")
    if req.table_height is None and req.plane is None:
        raise _refuse(
            "--table-height",
            "not given: the height of the table top in the URDF's root frame (m) cannot be "
            "read from a URDF (or give the study plane as --plane)",
        )
    if req.table_height is not None and req.plane is not None:
        raise _refuse("--plane", "give --table-height or --plane, not both")
    where = "--plane" if req.plane is not None else "--table-height"
    if req.hover_height < 0:
        raise _refuse("--hover-height", f"{req.hover_height} is below the table")
    robots_dir = req.out_dir / "robots"
    robot_path = robots_dir / f"{req.robot_id}.toml"
    if robot_path.exists():
        raise _refuse("--id", f"{robot_path} exists already; remove it or choose another id")
    study_src = req.study or req.source_dir / "study.toml"
    study_out = req.out_dir / "study.toml"
    if study_out.exists():
        raise _refuse("--out", f"{study_out} exists already; choose a new folder")
    result = ScaffoldResult(robot_file=robot_path, study_file=study_out, template="")

    urdf_uri = _urdf_reference(req.urdf, robots_dir)
    urdf_path = resolve_uri(urdf_uri, robots_dir)
    urdf = load_urdf(urdf_path)
    if req.hand not in urdf.link_map:
        links = ", ".join(sorted(urdf.link_map))
        raise _refuse("--hand", f"the URDF has no link '{req.hand}'; its links: {links}")
    by_child = {j.child: j for j in urdf.robot.joints}
    path = []
    link = req.hand
    while link in by_child:
        path.append(by_child[link])
        link = by_child[link].parent
    path.reverse()
    movable = [j for j in path if j.type in _MOVABLE and j.mimic is None]
    if not movable:
        raise _refuse("--hand", f"no joint moves '{req.hand}' (chain from '{link}')")

    def zero_in_limits(j: Any) -> float:
        if j.type == "continuous" or j.limit is None:
            return 0.0
        return float(np.clip(0.0, j.limit.lower, j.limit.upper))

    plane = _plane(req)
    plane_text = (
        f"the hover plane z = {plane.origin[2]:g} m (table {req.table_height:g} m + hover "
        f"{req.hover_height:g} m)"
        if req.table_height is not None
        else f"the plane through {plane.origin} spanned by {plane.u_axis} and {plane.v_axis}"
    )
    truth = TruthConfig(seeds=12, iterations=300, tolerance=0.001)

    def robot_with(moving: list[Any], neutral: list[float], grid: GridConfig) -> Robot:
        fixed = {j.name: zero_in_limits(j) for j in movable if j not in moving}
        cfg = RobotConfig(
            id=req.robot_id,
            name=req.name or req.robot_id,
            urdf=urdf_uri,
            ee_link=req.hand,
            moving_joints=[j.name for j in moving],
            neutral=neutral,
            fixed_joints=fixed,
            base_pose=BasePose(),
            plane=plane,
            grid=grid,
            query_points=QueryPointsConfig(x=[0.0], y=[0.0]),
            truth=truth,
            source_path=robot_path,
        )
        return build_robot(cfg)

    unit = GridConfig(origin=(0.0, 0.0), shape=(1, 1), cell_size=0.01)
    probe = robot_with(movable, [zero_in_limits(j) for j in movable], unit)
    # A joint that never moves the hand's position (a wrist roll about the hand's own axis)
    # only slows the planner: it is held at its rest value.
    rng = np.random.default_rng(0)
    lo, hi = probe.chain.lower, probe.chain.upper
    _, J = probe.chain.position_jacobian(rng.uniform(lo, hi, size=(64, probe.n_joints)))
    moves = np.linalg.norm(J, axis=1).max(axis=0) > 1e-9
    moving = [j for j, m in zip(movable, moves, strict=True) if m]
    held = [j.name for j, m in zip(movable, moves, strict=True) if not m]
    result.choices.append(
        f"moving_joints: {[j.name for j in moving]} (the chain '{link}' -> '{req.hand}')"
        + (f"; held at rest because they never move the hand: {held}" if held else "")
    )
    probe = robot_with(moving, [zero_in_limits(j) for j in moving], unit)
    # A planar arm cannot leave its plane: holding it there would only slow the planner.
    lo, hi = probe.chain.lower, probe.chain.upper
    heights = probe.hand_plane(rng.uniform(lo, hi, size=(64, probe.n_joints)))[:, 2]
    if float(np.abs(heights).max()) < 1e-9:
        plane = plane.model_copy(update={"constrain_to_plane": False, "plane_tolerance": 1e-3})
        probe = robot_with(moving, [zero_in_limits(j) for j in moving], unit)
    result.choices.append(
        "plane.constrain_to_plane: "
        + (
            "true (the hand can leave the plane: the planner holds it there)"
            if plane.constrain_to_plane
            else "false (the hand never leaves the plane)"
        )
    )

    # Reach bound: the hand is at most the sum of the link offsets from the first moving joint.
    joints, ee = probe.chain.joint_frames(probe.neutral[None])
    pts = np.concatenate([joints[0, :, :3, 3], ee[:, :3, 3]])
    first = probe.to_plane(pts[:1])[0]
    reach = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    for j in path[path.index(moving[0]) + 1 :]:
        if j.type == "prismatic" and j.limit is not None:
            reach += max(abs(j.limit.lower), abs(j.limit.upper))
    if abs(first[2]) > reach:
        raise _refuse(
            where,
            f"{plane_text} is {abs(first[2]):.2f} m from the first moving joint, beyond the "
            f"arm's {reach:.2f} m reach",
        )
    coarse_step = reach / 15
    n = 31
    coarse_xs = first[0] + coarse_step * (np.arange(n) - n // 2)
    coarse_ys = first[1] + coarse_step * (np.arange(n) - n // 2)
    cxy = np.stack(np.meshgrid(coarse_xs, coarse_ys), axis=-1).reshape(-1, 2)
    ok, witness, _ = reach_points(probe, cxy)
    if not ok.any():
        raise _refuse(where, f"the hand reaches no point of {plane_text}")
    reach_xy = cxy[ok]

    # Rest pose: half the largest reach in front (+x) of the first joint, solved tightly.
    radial = np.linalg.norm(reach_xy - first[:2], axis=1)
    aim = first[:2] + np.array([0.5 * radial.max(), 0.0])
    k = int(np.argmin(np.linalg.norm(reach_xy - aim, axis=1)))
    rest_xy = reach_xy[k]
    neutral = _solve_rest(probe, rest_xy, [probe.neutral, witness[ok][k]])
    result.choices.append(
        f"neutral: {neutral} (hand on the plane at ({rest_xy[0]:.3f}, {rest_xy[1]:.3f}) "
        "m, half the reach in front of the first joint, by the project's IK)"
    )

    # Grid: the reachable cells' bounding box with a margin of a tenth of its size.
    lo_xy = reach_xy.min(axis=0) - coarse_step / 2
    hi_xy = reach_xy.max(axis=0) + coarse_step / 2
    margin = 0.1 * float((hi_xy - lo_xy).max())
    lo_xy, hi_xy = lo_xy - margin, hi_xy + margin
    size = hi_xy - lo_xy
    if req.cell_size is not None:
        if req.cell_size <= 0:
            raise _refuse("--cell-size", f"{req.cell_size} is not positive")
        cell = req.cell_size
    else:
        wanted = float(size.max()) / _CELLS_ACROSS
        cell = min(_CELL_SIZES, key=lambda c: abs(math.log(c / wanted)))
    cols, rows = (math.ceil(float(s) / cell) for s in size)
    origin = (round(float(lo_xy[0]) + cell / 2, 4), round(float(lo_xy[1]) + cell / 2, 4))
    grid = GridConfig(origin=origin, shape=(rows, cols), cell_size=cell)
    result.choices.append(
        f"grid: {rows} x {cols} cells of {cell * 100:g} cm from {origin} (the reachable area "
        f"and a {margin:.2f} m margin)"
    )
    robot = robot_with(moving, neutral, grid)
    centres = robot.grid.centres()
    cell_ok, _, _ = reach_points(robot, centres.reshape(-1, 2))
    reachable = cell_ok.reshape(rows, cols)

    qx, qy = _query_coordinates(grid)
    qxy = np.array([(x, y) for y in qy for x in qx])
    q_ok, _, _ = reach_points(robot, qxy)
    result.choices.append(
        f"query_points: {_N_QUERY} x {_N_QUERY}, {int(q_ok.sum())} reachable and "
        f"{int((~q_ok).sum())} not"
    )
    if q_ok.all() or not q_ok.any():
        result.checks.append("query_points: all of one kind; edit [query_points] by hand")

    objects = _game_objects(reachable, centres)
    result.choices.append(
        f"game table: {_N_OBJECTS} objects, 2 reachable (deep inside the reachable area) and "
        "2 not (deep outside it)"
    )

    template = _template(req.source_dir, float(size.max()), plane.constrain_to_plane)
    result.template = template
    result.choices.append(
        f"parameter tables: copied from '{template}' of {req.source_dir / 'params'} (the "
        "existing robot that holds its hand on the plane alike, with the workspace nearest in "
        "size: its planner distances, simulated-human distances and camera are in metres of "
        "that scale)"
    )

    # Everything is decided: write.
    robots_dir.mkdir(parents=True, exist_ok=True)
    robot_path.write_text(
        _robot_file_text(req, urdf_uri, moving, held, neutral, plane, grid, qx, qy, truth, link)
    )
    _copy_tables(req.source_dir, req.out_dir, template, req.robot_id)
    text_checks = _write_study(study_src, study_out, req.robot_id, objects)
    result.checks += text_checks
    result.checks += [
        f"the picture: the green area is where the hand reaches on {plane_text}; the grid "
        "should frame it and the arm's rest pose should look natural",
        "no collisions are modelled: a hand reaching through the robot's own base or the "
        "table counts as reachable",
        f"params/viewer.toml [{req.robot_id}]: the camera and the table ('surface') were the "
        f"{template}'s; watch a demonstration as a participant does (start the server and "
        "open the study's link) to see that the camera shows the arm, the table and the target",
        f"{study_out}: consent, texts, completion codes and the game's objects",
    ]
    # The truth just computed is the one the study will compute from the written file.
    if load_robot_config(robot_path).grid != grid:
        raise ConfigError(f"{robot_path}: written grid does not read back")
    return result


def _plane(req: ScaffoldRequest) -> PlaneConfig:
    if req.table_height is not None:
        return PlaneConfig(
            origin=(0.0, 0.0, req.table_height + req.hover_height),
            u_axis=(1.0, 0.0, 0.0),
            v_axis=(0.0, 1.0, 0.0),
            constrain_to_plane=True,
            hover_height=req.hover_height,
            plane_tolerance=_PLANE_TOLERANCE,
        )
    assert req.plane is not None
    if len(req.plane) != 9:
        raise _refuse("--plane", "give 9 numbers: origin x y z, u axis x y z, v axis x y z")
    values = [float(v) for v in req.plane]
    try:
        return PlaneConfig(
            origin=(values[0], values[1], values[2]),
            u_axis=(values[3], values[4], values[5]),
            v_axis=(values[6], values[7], values[8]),
            constrain_to_plane=True,
            plane_tolerance=_PLANE_TOLERANCE,
        )
    except ValidationError as exc:
        raise _refuse("--plane", format_validation_error("plane", exc)) from exc


def _urdf_reference(urdf: str, robots_dir: Path) -> str:
    if urdf.startswith(PACKAGE_PREFIX):
        return urdf
    path = Path(urdf).expanduser().resolve()
    if not path.is_file():
        raise _refuse("--urdf", f"no file {path}")
    return str(path)


def _solve_rest(robot: Robot, xy: FloatArray, starts: list[FloatArray]) -> list[float]:
    """A configuration with the hand at `xy` on the plane, from the first start that gets
    there (the joints' zeros first: the URDF's own pose is usually the natural one)."""
    target = np.zeros((1, robot.task_dim))
    target[0, :2] = xy
    lo, hi = robot.chain.lower, robot.chain.upper
    for q0 in starts:
        q, _ = solve_ik(robot.task, target, q0[None], lo, hi, iterations=500, converged=1e-9)
        neutral = [round(float(v), 5) for v in np.clip(q[0], lo, hi)]
        task, _ = robot.task(np.asarray(neutral)[None])
        if float(np.linalg.norm(task[0] - target[0])) < _PLANE_TOLERANCE / 10:
            return neutral
    raise _refuse("--table-height", f"the IK finds no rest pose with the hand at {xy.tolist()}")


def _query_coordinates(grid: GridConfig) -> tuple[list[float], list[float]]:
    rows, cols = grid.shape
    c = grid.cell_size
    out = []
    for origin, n in ((grid.origin[0], cols), (grid.origin[1], rows)):
        lo, hi = origin, origin + c * (n - 1)
        inset = 0.08 * (hi - lo)
        out.append([round(float(v), 3) for v in np.linspace(lo + inset, hi - inset, _N_QUERY)])
    return out[0], out[1]


def _erode(mask: BoolArray, steps: int) -> BoolArray:
    out = mask.copy()
    for _ in range(steps):
        padded = np.pad(out, 1, constant_values=False)
        nxt = out.copy()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nxt &= padded[1 + dr : 1 + dr + out.shape[0], 1 + dc : 1 + dc + out.shape[1]]
        out = nxt
    return out


def _spread(candidates: FloatArray, k: int) -> FloatArray:
    """`k` of `candidates` (M, 2) far apart (greedy farthest points from the first)."""
    chosen = [int(np.argmin(np.linalg.norm(candidates - candidates.mean(axis=0), axis=1)))]
    while len(chosen) < k:
        d = np.min(np.linalg.norm(candidates[:, None] - candidates[chosen][None], axis=2), axis=1)
        chosen.append(int(np.argmax(d)))
    return candidates[chosen]


def _game_objects(reachable: BoolArray, centres: FloatArray) -> list[dict[str, float]]:
    objects = []
    for mask, what in ((reachable, "reachable"), (~reachable, "unreachable")):
        for steps in (2, 1, 0):
            deep = _erode(mask, steps)
            if deep.sum() >= _N_OBJECTS // 2:
                break
        else:
            raise _refuse(
                "--table-height", f"the grid has fewer than {_N_OBJECTS // 2} {what} cells"
            )
        for x, y in _spread(centres[deep], _N_OBJECTS // 2):
            objects.append({"x": round(float(x), 4), "y": round(float(y), 4)})
    return objects


def _template(source_dir: Path, size: float, constrained: bool) -> str:
    """The existing robot whose tables suit a hand (`constrained`: held) on a plane over a
    `size` m area."""
    best: tuple[float, str] | None = None
    for path in sorted((source_dir / "robots").glob("*.toml")):
        cfg = load_robot_config(path)
        if cfg.plane.constrain_to_plane != constrained:
            continue
        rows, cols = cfg.grid.shape
        ratio = abs(math.log(max(rows, cols) * cfg.grid.cell_size / size))
        if best is None or ratio < best[0]:
            best = (ratio, cfg.id)
    if best is None:
        raise _refuse(
            "--source-config-dir",
            f"{source_dir / 'robots'} has no robot with constrain_to_plane = "
            f"{str(constrained).lower()} to copy parameter tables from",
        )
    return best[1]


def _copy_tables(source_dir: Path, out_dir: Path, template: str, robot_id: str) -> None:
    (out_dir / "params").mkdir(parents=True, exist_ok=True)
    for name in PARAM_FILES:
        src = source_dir / "params" / name
        with src.open("rb") as fh:
            table = tomllib.load(fh)[template]
        # they name the template's own query points, which the new robot does not have
        table.pop("hidden_query_points", None)
        dst = out_dir / "params" / name
        if dst.exists():
            with dst.open("rb") as fh:
                if robot_id in tomllib.load(fh):
                    raise _refuse("--id", f"{dst} has a [{robot_id}] table already")
            text = dst.read_text()
        else:
            lines = src.read_text().splitlines()
            cut = next((i for i, line in enumerate(lines) if not line.startswith("#")), 0)
            text = "\n".join(lines[:cut]) + "\n"
        text += f"\n# {robot_id}: copied from [{template}] by analysis.new_robot\n"
        text += dump_toml({robot_id: table})
        dst.write_text(text)


_ONE_ROBOT_TEXTS = (
    ("You will watch three robots, each perform", "You will watch a robot perform"),
    ("mark where you think each robot can reach", "mark where you think it can reach"),
    (
        "You will meet three different robots, one after another. For each robot:",
        "You will meet a robot:",
    ),
    (
        "watch three robots move, mark where you think each can reach, clear a virtual table "
        "together with each robot",
        "watch a robot move, mark where you think it can reach, clear "
        "a virtual table together with it",
    ),
)


def _write_study(src: Path, dst: Path, robot_id: str, objects: list[dict[str, float]]) -> list[str]:
    with src.open("rb") as fh:
        data = tomllib.load(fh)
    data["id"] = f"{data.get('id', 'study')}-{robot_id}".replace("_", "-")
    data["robots"] = [
        {"id": robot_id, "estimation": "query_points", "collaboration": {"objects": objects}}
    ]
    checks = data.get("attention_checks", [])
    if checks:
        data["attention_checks"] = [{**checks[0], "robot_position": 1}]
    checks_out = []
    for key, text in data.get("texts", {}).items():
        for old, new in _ONE_ROBOT_TEXTS:
            text = text.replace(old, new)
        data["texts"][key] = text
        if re.search(_COUNT_WORDS + r" (different )?robots", text):
            checks_out.append(f"{dst}: texts.{key} still counts robots; say 'a robot'")
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(
        f"# Written by analysis.new_robot from {src}: one robot, '{robot_id}'.\n" + dump_toml(data)
    )
    return checks_out


def _robot_file_text(
    req: ScaffoldRequest,
    urdf_uri: str,
    moving: list[Any],
    held: list[str],
    neutral: list[float],
    plane: PlaneConfig,
    grid: GridConfig,
    qx: list[float],
    qy: list[float],
    truth: TruthConfig,
    root: str,
) -> str:
    lines = [f"# {req.robot_id}: written by analysis.new_robot from {req.urdf}."]
    if req.table_height is not None:
        lines.append(
            f"# The hand '{req.hand}' moves on a plane {req.hover_height:g} m above a table top "
            f"at z = {req.table_height:g} m in the URDF root frame '{root}'."
        )
    else:
        lines.append(f"# The hand '{req.hand}' moves on the given plane (URDF root '{root}').")
    body: dict[str, Any] = {
        "id": req.robot_id,
        "name": req.name or req.robot_id,
        "urdf": urdf_uri,
        "ee_link": req.hand,
        "moving_joints": [j.name for j in moving],
        "neutral": neutral,
    }
    if held:
        body["fixed_joints"] = dict.fromkeys(held, 0.0)
    body["plane"] = plane.model_dump()
    body["grid"] = grid.model_dump()
    body["query_points"] = {"x": qx, "y": qy}
    body["truth"] = truth.model_dump()
    return "\n".join(lines) + "\n" + dump_toml(body)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        if "\n" in value:
            return '"""\n' + value.replace("\\", "\\\\").replace('"""', '\\"""') + '"""'
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML for {value!r}")


def _key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml_value(key)


def dump_toml(data: dict[str, Any], prefix: str = "") -> str:
    """A TOML document for `data`: scalars and lists first, then tables, arrays of tables."""
    lines = []
    for k, v in data.items():
        if not isinstance(v, dict) and not _is_table_list(v):
            lines.append(f"{_key(k)} = {_toml_value(v)}")
    for k, v in data.items():
        name = f"{prefix}{_key(k)}"
        if isinstance(v, dict):
            lines.append(f"\n[{name}]")
            lines.append(dump_toml(v, f"{name}.").rstrip("\n"))
        elif _is_table_list(v):
            for item in v:
                lines.append(f"\n[[{name}]]")
                lines.append(dump_toml(item, f"{name}.").rstrip("\n"))
    return "\n".join(line for line in lines if line != "") + "\n"


def _is_table_list(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)
