"""A study ready to serve: its robots with their truth, layouts and the demonstration
sequences a participant can be assigned, and how far the background preparation has got.

`app.preparation.prepare` builds it before the server accepts anyone (and grows the random
pool behind it); the study's pages and kernel only read it.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from app.core.game.state import Layout
from app.core.planning.baselines import DEFAULT_BASELINES, Baselines
from app.core.planning.designed import DesignedTrajectory
from app.core.planning.provenance import ResolvedPlannerParams, RobotPlannerParams
from app.core.robots.model import Robot
from app.core.robots.truth import QueryPoint
from app.study.study_file import StudyConfig, StudyRobotConfig

BoolArray = npt.NDArray[np.bool_]

Key = tuple[str, int]
"""(condition, seed): a sequence of a robot; seed 0 for belief, static and designed."""


@dataclass(frozen=True)
class Skipped:
    """A random-pool seed that could not be planned, left out of the pool (a participant is
    assigned another seed).

    Attributes:
        robot_id: its robot.
        seed: the seed.
        reason: the planner's error, its type first (e.g. "InfeasibleProblemError: ...").
    """

    robot_id: str
    seed: int
    reason: str


@dataclass(frozen=True)
class RobotStatus:
    """How many of a robot's sequences are ready, of how many it will have.

    Attributes:
        sequences: ready to be assigned.
        expected: it will have once prepared: the study's, less its skipped seeds.
        random_ready: of them, random-pool sequences.
        skipped: random-pool seeds that could not be planned and are left out.
    """

    sequences: int
    expected: int
    random_ready: int
    skipped: int = 0


@dataclass(frozen=True)
class PrepareStatus:
    """What is ready and what is still being prepared.

    Attributes:
        done: nothing is left to prepare (or preparing stopped on an error).
        error: why the background preparation stopped, if it did.
        seconds: how long the background preparation took, once done.
        robots: per robot, its ready and expected sequences.
        skipped: the random-pool seeds left out so far, by robot and seed.
    """

    done: bool
    error: str | None
    seconds: float | None
    robots: Mapping[str, RobotStatus]
    skipped: tuple[Skipped, ...] = ()


class SequenceStore(Mapping[Key, "tuple[PreparedDemonstration, ...]"]):
    """A robot's ready sequences. Adding one swaps in a new dict, so a request iterating the
    store while the background adds to it reads a consistent snapshot without a lock."""

    def __init__(self) -> None:
        self._data: dict[Key, tuple[PreparedDemonstration, ...]] = {}
        self._lock = threading.Lock()

    def add(self, key: Key, value: tuple[PreparedDemonstration, ...]) -> None:
        with self._lock:
            self._data = {**self._data, key: value}

    def __getitem__(self, key: Key) -> tuple[PreparedDemonstration, ...]:
        return self._data[key]

    def __iter__(self) -> Iterator[Key]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)


@dataclass
class Background:
    """The random pool's preparation behind a running server."""

    done: bool = False
    error: str | None = None
    seconds: float | None = None
    skipped: list[Skipped] = field(default_factory=list)
    """The pool's seeds left out so far (appended to by the preparing thread)."""
    thread: threading.Thread | None = field(default=None, repr=False)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the pool is prepared (or `timeout` s passed); whether it is done."""
        if self.thread is not None:
            self.thread.join(timeout)
        return self.done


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
        candidate: which of Algorithm 4's candidate pairs it is (`candidate_pairs`, seed 0):
            set on belief's demonstrations in a study with the adaptive condition, whose
            plans leave out the candidates a participant has already seen.
    """

    index: int
    recording: str
    duration_s: float
    target: tuple[float, float]
    hand_path: tuple[tuple[float, float], ...] = ()
    design_id: str | None = None
    candidate: int | None = None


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
class PlaneView:
    """The study plane as the demonstrations' camera sees it (the estimation and game pages).

    Attributes:
        still: file name, under the recordings folder, of the robot's still (the player draws
            it from the demonstrations' camera: `app.core.recordings.Recorder.still`).
        homography: plane coordinates (x, y, 1) to that camera's homogeneous normalised screen
            coordinates, read from the still itself, so page and picture share one camera.
        aspect: width / height of the view the homography is for.
    """

    still: str
    homography: tuple[tuple[float, float, float], ...]
    aspect: float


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
    """The sequences ready to show; a random pool still being prepared grows while the server
    runs (see `PreparedStudy.status`)."""
    view: PlaneView
    """The plane as the demonstrations' camera sees it."""
    model: str = ""
    """File name of the robot's model (glTF binary) under the recordings folder."""
    planner_params: RobotPlannerParams | None = None
    """The planner parameters its demonstrations were planned with, and their file."""

    @property
    def name(self) -> str:
        """The name participants read, e.g. "Robot A"."""
        return self.robot.config.name

    def ready_seeds(self) -> list[int]:
        """The random-pool seeds whose sequences are ready, ascending."""
        return sorted(seed for cond, seed in list(self.sequences) if cond == "random")

    def sequence(self, condition: str, seed: int) -> tuple[PreparedDemonstration, ...]:
        """The demonstrations of an assignment (for `designed`: every designed trajectory, in
        config order; the participant's order is drawn from `seed` when they are shown; for
        `adaptive`: belief's, its first demonstration and its fallbacks)."""
        if condition == "adaptive":
            condition = "belief"
        return self.sequences[(condition, seed if condition == "random" else 0)]


@dataclass(frozen=True)
class PreparedStudy:
    """The study's robots, keyed by id, where their recordings are, and how far the random
    pool still being prepared in the background has got."""

    config: StudyConfig
    robots: Mapping[str, PreparedRobot]
    recordings_dir: Path
    background: Background | None = None
    inputs: Inputs | None = None
    """What the planner's worker processes need (the adaptive condition's pool uses it too)."""
    skipped: tuple[Skipped, ...] = ()
    """The random-pool seeds left out before the server opened (the background's own are
    `Background.skipped`)."""

    def ready_seeds(self, robot_id: str) -> list[int]:
        """The random-pool seeds of `robot_id` a participant can be assigned now."""
        return self.robots[robot_id].ready_seeds()

    def status(self) -> PrepareStatus:
        """What is ready and what is still being prepared; a skipped seed is no longer
        expected, so a robot is complete once every seed that can be planned is ready."""
        b = self.background
        skipped = tuple(
            sorted(
                [*self.skipped, *(() if b is None else list(b.skipped))],
                key=lambda k: (k.robot_id, k.seed),
            )
        )
        per_robot = {rid: sum(k.robot_id == rid for k in skipped) for rid in self.robots}
        return PrepareStatus(
            done=b is None or b.done,
            error=None if b is None else b.error,
            seconds=None if b is None else b.seconds,
            robots={
                rid: RobotStatus(
                    sequences=len(r.sequences),
                    expected=_expected(self.config, r.config) - per_robot[rid],
                    random_ready=len(r.ready_seeds()),
                    skipped=per_robot[rid],
                )
                for rid, r in self.robots.items()
            },
            skipped=skipped,
        )

    @property
    def n_recordings(self) -> int:
        """How many distinct recordings the study serves."""
        return len(
            {d.recording for r in self.robots.values() for s in r.sequences.values() for d in s}
        )


def _expected(config: StudyConfig, rcfg: StudyRobotConfig) -> int:
    """How many sequences the robot will have: belief's job also plans static (and serves
    adaptive), so they count as the sequences they are."""
    if config.kind != "main":
        return 1 if rcfg.designed else 0
    conds = set(config.design.conditions)
    planned = 2 if conds & {"belief", "adaptive"} else int("static" in conds)
    return planned + (config.design.random_pool_size if "random" in conds else 0)


@dataclass(frozen=True)
class Inputs:
    """What a worker process needs to prepare a job (all picklable)."""

    config_dir: Path
    cache_dir: Path
    recordings_dir: Path
    renderer_version: str
    T: int
    designed: Mapping[str, tuple[DesignedTrajectory, ...]]
    fields: Mapping[str, str]
    params: ResolvedPlannerParams
    """The planner parameters of the study's robots, resolved once by `prepare_study`."""
    adaptive: bool = False
    """The study lists the adaptive condition: belief's demonstrations name their candidate."""
    baselines: Baselines = DEFAULT_BASELINES
    """How static and random are planned (the study file's `[planning]`)."""
