"""Everything a participant's request needs, computed once before the server accepts anyone.

For each robot of the study: the true workspace and query points, the collaboration layout
checked against the truth, and every demonstration sequence a participant can be assigned
(belief and static, and the seeded pool of random sequences), each demonstration rendered into
a `.viser` recording on disk. Planning goes through the planner's on-disk cache and recordings
are named by a hash of their content, so a restart with an unchanged study only reads files.
Nothing here runs inside a request.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from app.errors import ConfigError
from app.game.state import Layout
from app.planning.demonstration import Condition, Demonstration
from app.planning.designed import DesignedTrajectory, plan_designed
from app.planning.params import planner_params_for
from app.planning.sequence import DemonstrationSequence
from app.robots.model import Robot, load_robot
from app.robots.outline import arm_outline
from app.robots.truth import QueryPoint, query_points, reachability
from app.study.config import StudyConfig, StudyRobotConfig
from app.viewer import screen_up, viewer_style

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]

PlanFn = Callable[[Robot, Condition, int, int], DemonstrationSequence]
"""(robot, condition, T, seed) -> the planned sequence."""
DesignFn = Callable[[Robot, DesignedTrajectory, int, str], Demonstration]
"""(robot, designed trajectory, its index, its config field) -> the planned demonstration."""
RecordFn = Callable[[Robot, Demonstration], tuple[bytes, float]]
"""(robot, demonstration) -> (the .viser recording, its playback length in s)."""


@dataclass(frozen=True)
class PreparedDemonstration:
    """One demonstration as a participant sees it.

    Attributes:
        index: position in its sequence, from 0.
        recording: file name of the recording under the recordings folder (content hash).
        duration_s: playback length of the recording (s), holds included.
        target: the demonstration's target on the plane (m).
        hand_path: the hand's path on the plane (m), rounded to 10 µm for storage.
        design_id: a pre-study's designed trajectory, else None.
    """

    index: int
    recording: str
    duration_s: float
    target: tuple[float, float]
    hand_path: tuple[tuple[float, float], ...] = ()
    design_id: str | None = None


@dataclass(frozen=True)
class GameObject:
    """An object of the collaboration task.

    Attributes:
        id: `o1`, `o2`, ... in config order.
        x, y: where it stands on the plane (m), the centre of its cell.
        cell: its grid cell (row, col).
        reachable: whether the robot can reach it.
    """

    id: str
    x: float
    y: float
    cell: tuple[int, int]
    reachable: bool


@dataclass(frozen=True)
class PreparedRobot:
    """One robot of the study, ready to serve."""

    robot: Robot
    config: StudyRobotConfig
    truth: BoolArray
    query_points: tuple[QueryPoint, ...]
    objects: tuple[GameObject, ...]
    layout: Layout | None
    arm: tuple[tuple[float, float], ...]
    view_up: tuple[int, int]
    sequences: Mapping[tuple[str, int], tuple[PreparedDemonstration, ...]]

    @property
    def name(self) -> str:
        """The name participants read, e.g. "Robot A"."""
        return self.robot.config.name

    def sequence(self, condition: str, seed: int) -> tuple[PreparedDemonstration, ...]:
        """The demonstrations of an assignment (for `designed`: every designed trajectory, in
        config order; the participant's order is drawn from `seed` when they are shown)."""
        return self.sequences[(condition, seed if condition == "random" else 0)]


@dataclass(frozen=True)
class PreparedStudy:
    """The study's robots, keyed by id, and where their recordings are."""

    config: StudyConfig
    robots: Mapping[str, PreparedRobot]
    recordings_dir: Path

    @property
    def n_recordings(self) -> int:
        """How many distinct recordings the study serves."""
        return len(
            {d.recording for r in self.robots.values() for s in r.sequences.values() for d in s}
        )


def collaboration_objects(
    robot: Robot, truth: BoolArray, cfg: StudyRobotConfig, field: str
) -> tuple[GameObject, ...]:
    """The configured objects on their cells, checked: on the grid, distinct, half reachable.

    Empty for a robot without a collaboration layout (a pre-study's).
    """
    if cfg.collaboration is None:
        return ()
    xy = np.array([(o.x, o.y) for o in cfg.collaboration.objects], dtype=np.float64)
    cells, inside = robot.grid.cell_index(xy)
    out: list[GameObject] = []
    for k, (rc, ok) in enumerate(zip(cells, inside, strict=True)):
        if not ok:
            raise ConfigError(
                f"{field}.objects.{k}: ({xy[k, 0]}, {xy[k, 1]}) is off {robot.id}'s grid "
                f"(x {robot.grid.extent[0]:.3f}..{robot.grid.extent[1]:.3f}, "
                f"y {robot.grid.extent[2]:.3f}..{robot.grid.extent[3]:.3f})"
            )
        r, c = int(rc[0]), int(rc[1])
        centre = robot.grid.centres()[r, c]
        out.append(
            GameObject(
                id=f"o{k + 1}",
                x=float(centre[0]),
                y=float(centre[1]),
                cell=(r, c),
                reachable=bool(truth[r, c]),
            )
        )
    if len({o.cell for o in out}) != len(out):
        raise ConfigError(f"{field}.objects: two objects fall on the same grid cell")
    n_reach = sum(o.reachable for o in out)
    if 2 * n_reach != len(out):
        which = ", ".join(f"{o.id}={'reachable' if o.reachable else 'not'}" for o in out)
        raise ConfigError(
            f"{field}.objects: exactly half of the objects must be reachable by {robot.id}, "
            f"but {n_reach} of {len(out)} are ({which})"
        )
    return tuple(out)


def _recording_name(robot: Robot, demo: Demonstration, renderer_version: str) -> str:
    blob = json.dumps(
        {"robot": robot.id, "demo": demo.to_dict(), "renderer": renderer_version},
        sort_keys=True,
        default=float,
    ).encode()
    return hashlib.sha256(blob).hexdigest()[:32] + ".viser"


@contextmanager
def _progress(total: int, desc: str, show: bool) -> Iterator[tqdm[None]]:
    bar: tqdm[None] = tqdm(total=total, desc=desc, unit="seq", disable=not show, leave=True)
    try:
        yield bar
    finally:
        bar.close()


def _default_design(
    robot: Robot, spec: DesignedTrajectory, index: int, field: str
) -> Demonstration:
    return plan_designed(robot, planner_params_for(robot), spec, index=index, field=field)


def _prepared(
    robot: Robot,
    demo: Demonstration,
    k: int,
    *,
    recordings_dir: Path,
    record: RecordFn,
    renderer_version: str,
    design_id: str | None = None,
) -> PreparedDemonstration:
    """Record `demo` (unless already on disk) and describe it as shown."""
    name = _recording_name(robot, demo, renderer_version)
    path = recordings_dir / name
    meta = path.with_suffix(".json")
    if path.is_file() and meta.is_file():
        duration = float(json.loads(meta.read_text())["duration_s"])
    else:
        data, duration = record(robot, demo)
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(data)
        tmp.replace(path)
        meta.write_text(json.dumps({"duration_s": duration}))
    return PreparedDemonstration(
        index=k,
        recording=name,
        duration_s=duration,
        target=(float(demo.target[0]), float(demo.target[1])),
        hand_path=tuple((round(float(x), 5), round(float(y), 5)) for x, y in demo.ee_path),
        design_id=design_id,
    )


def prepare_study(
    config: StudyConfig,
    *,
    config_dir: Path,
    recordings_dir: Path,
    plan: PlanFn,
    record: RecordFn,
    renderer_version: str,
    show_progress: bool = True,
    design: DesignFn = _default_design,
) -> PreparedStudy:
    """Plan and record every demonstration of the study (from caches where possible).

    Args:
        config: the study.
        config_dir: the study_config/ folder the robots are read from.
        recordings_dir: where `.viser` recordings are written (created if missing).
        plan: the planner (through its cache).
        record: the viewer's renderer.
        renderer_version: part of each recording's name, so a new renderer re-records.
        show_progress: print a progress bar per robot.
        design: plans a pre-study's designed trajectory (through a cache).

    Raises:
        ConfigError: a robot the study names does not exist, its layout does not fit, or a
            designed trajectory cannot be planned.
    """
    recordings_dir.mkdir(parents=True, exist_ok=True)
    T = config.design.demonstrations
    robots: dict[str, PreparedRobot] = {}
    for i, rcfg in enumerate(config.robots):
        field = f"{config.source_path or 'study config'}: field 'robots.{i}"
        try:
            robot = load_robot(rcfg.id, config_dir)
        except ConfigError as exc:
            raise ConfigError(f"{field}.id': {exc}") from exc
        truth = reachability(robot).reachable
        objects = collaboration_objects(robot, truth, rcfg, f"{field}.collaboration'")
        layout = Layout.on_map([o.cell for o in objects], truth) if objects else None
        jobs: list[tuple[Condition, int]] = []
        if config.kind == "main":
            for cond in config.design.conditions:
                seeds = range(config.design.random_pool_size) if cond == "random" else range(1)
                jobs += [(cond, s) for s in seeds]
        sequences: dict[tuple[str, int], tuple[PreparedDemonstration, ...]] = {}
        n_jobs = len(jobs) if config.kind == "main" else len(rcfg.designed)
        with _progress(n_jobs, f"{robot.id}: planning and recording", show_progress) as bar:
            for cond, seed in jobs:
                seq = plan(robot, cond, T, seed)
                if len(seq.demos) != T:
                    raise ConfigError(
                        f"the planner gave {len(seq.demos)} demonstrations for {robot.id} "
                        f"{cond} seed {seed}, the study needs design.demonstrations = {T}"
                    )
                sequences[(cond, seed)] = tuple(
                    _prepared(
                        robot,
                        demo,
                        k,
                        recordings_dir=recordings_dir,
                        record=record,
                        renderer_version=renderer_version,
                    )
                    for k, demo in enumerate(seq.demos)
                )
                bar.update(1)
            designed = []
            for k, spec in enumerate(rcfg.designed):
                demo = design(robot, spec, k, f"{field}.designed.{k}")
                designed.append(
                    _prepared(
                        robot,
                        demo,
                        k,
                        recordings_dir=recordings_dir,
                        record=record,
                        renderer_version=renderer_version,
                        design_id=spec.id,
                    )
                )
                bar.update(1)
            if designed:
                sequences[("designed", 0)] = tuple(designed)
        robots[robot.id] = PreparedRobot(
            robot=robot,
            config=rcfg,
            truth=truth,
            query_points=query_points(robot),
            objects=objects,
            layout=layout,
            arm=arm_outline(robot),
            view_up=screen_up(viewer_style(robot)),
            sequences=sequences,
        )
    return PreparedStudy(config=config, robots=robots, recordings_dir=recordings_dir)
