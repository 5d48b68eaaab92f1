"""The study as data: `study_config/study.toml`, validated by pydantic.

A study file lists the robots (in order, with each one's estimation mode and collaboration
layout), the demonstration conditions and how they are assigned, the page sequence, every text
a participant reads, what the consent page says about the researchers, and the recruitment
platform with a code or redirect for each way a participant's visit can end (`END_STATES`). An
invalid file raises `ConfigError` with one line per problem, each naming the field.

A study of kind `prestudy` (method §8's pre-study, `study_config/prestudy.toml`) gives each robot
hand-designed trajectories instead of conditions; its per-robot page `trials` expands into one
trial page per trajectory shown (`design.demonstrations` of them, in a random order per
participant): watch that trajectory, then draw where the robot can reach.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    model_validator,
)
from pydantic_core import PydanticCustomError

from app.core.errors import ConfigError
from app.core.planning.baselines import DEFAULT_BASELINES, Baselines
from app.core.planning.demonstration import CONDITIONS, Condition
from app.core.planning.designed import DesignedTrajectory
from app.core.toml_files import format_validation_error, read_toml
from app.results.rules import DEFAULT_RULES, ExclusionRules
from app.study.pages.kinds import BUILT_IN, Place, declared, placements

EstimationMode = Literal["query_points", "drawing"]
RobotOrder = Literal["random", "fixed", "balanced"]
Platform = Literal["prolific", "mturk", "none"]
StudyKind = Literal["main", "prestudy"]
Placements = dict[Place, tuple[str, ...]]
"""The page kinds a study file may list in each of `pages.before`, `.per_robot`, `.after`."""
SHIPPED_PLACEMENTS: Placements = placements(declared(*BUILT_IN))
"""The shipped page kinds' (`app.study.pages`); `parse_study_config` may be given others."""


def _placed(place: Place) -> Any:
    """A page kind that may stand in `place` (the validation context's `placements`, or the
    shipped kinds'), refused as a Literal would be, naming the allowed kinds."""

    def check(kind: str, info: ValidationInfo) -> str:
        allowed = (info.context or {}).get("placements", SHIPPED_PLACEMENTS)[place]
        if kind not in allowed:
            names = [repr(k) for k in allowed]
            expected = (
                " or ".join(names) if len(names) < 3 else f"{', '.join(names[:-1])} or {names[-1]}"
            )
            raise PydanticCustomError(
                "literal_error", "Input should be {expected}", {"expected": expected}
            )
        return kind

    return Annotated[str, AfterValidator(check)]


Text = Annotated[str, Field(min_length=1, max_length=20_000)]
ShortText = Annotated[str, Field(min_length=1, max_length=500)]

DEFAULT_LIKERT_STATEMENTS = (
    "It is easy to tell where the robot's hand can reach.",
    "The robot behaves in a predictable manner.",
    "I can rely on the robot to function properly despite its limited capability.",
    "I trust the robot.",
)
DEFAULT_LIKERT_LABELS = (
    "Strongly disagree",
    "Disagree",
    "Somewhat disagree",
    "Neither agree nor disagree",
    "Somewhat agree",
    "Agree",
    "Strongly agree",
)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ObjectConfig(_Strict):
    """An object of the collaboration task, at a point of the study plane (m)."""

    x: float
    y: float


class CollaborationConfig(_Strict):
    """The table-clearing layout for one robot: exactly half of the objects reachable."""

    objects: list[ObjectConfig] = Field(min_length=2, max_length=12)

    @model_validator(mode="after")
    def _even(self) -> CollaborationConfig:
        if len(self.objects) % 2:
            raise ValueError(f"needs an even number of objects, got {len(self.objects)}")
        return self


class StudyRobotConfig(_Strict):
    """One robot of the study.

    `collaboration` is needed when the study has a collaboration page; `designed` lists a
    pre-study's hand-designed trajectories (`app.core.planning.designed`).
    """

    id: str = Field(pattern=r"^[a-z][a-z0-9_]*$")
    estimation: EstimationMode = "query_points"
    collaboration: CollaborationConfig | None = None
    designed: list[DesignedTrajectory] = Field(default_factory=list, max_length=30)

    @model_validator(mode="after")
    def _distinct_designed(self) -> StudyRobotConfig:
        ids = [t.id for t in self.designed]
        if len(set(ids)) != len(ids):
            raise ValueError(f"designed trajectory ids must be distinct, got {ids}")
        return self


class DesignConfig(_Strict):
    """Between/within design: conditions, their assignment, the robots' order."""

    conditions: list[Condition] = Field(default=list(CONDITIONS), min_length=1)
    demonstrations: int = Field(
        default=4,
        ge=1,
        le=10,
        description="T per robot; in a pre-study, the designed trajectories each participant "
        "watches per robot (a random selection and order of the robot's list).",
    )
    random_pool_size: int = Field(
        default=100, ge=1, le=10_000, description="Pre-planned sequences of the random condition."
    )
    robot_order: RobotOrder = "random"
    planner_params: str | None = Field(
        default=None,
        description="The planner's parameter file for every robot of the study (relative to "
        "the study file), e.g. the remp.toml analysis.fit_belief wrote; default: each robot "
        "file's planner_params (app.core.planning.provenance).",
    )
    cutoff_minutes: float = Field(
        default=60.0,
        gt=0,
        description="Unfinished participants count towards balance for this long after "
        "they consented; after it their cell is free again.",
    )

    @model_validator(mode="after")
    def _known_conditions(self) -> DesignConfig:
        if len(set(self.conditions)) != len(self.conditions):
            raise ValueError("conditions lists a condition twice")
        if "designed" in self.conditions:
            raise ValueError("'designed' is a pre-study condition, not a main-study one")
        return self


class CalibrationConfig(_Strict):
    """How demonstrations are watched."""

    min_watch_fraction: float = Field(
        default=1.0,
        ge=0.0,
        le=1.0,
        description="Fraction of a recording's length that must pass between the logged start "
        "and end of a play for it to count as watched.",
    )
    clock_slack_seconds: float = Field(
        default=0.5, ge=0.0, le=10.0, description="Allowance for network and timer jitter."
    )


class AdaptiveConfig(_Strict):
    """The adaptive condition: each next demonstration is planned from the participant's own
    marked estimate while they wait (`app.preparation.adaptive_jobs`)."""

    deadline_seconds: float = Field(
        default=10.0,
        ge=0.0,
        le=300.0,
        description="How long after an intermediate estimate its plan may take; a plan not "
        "ready by then is replaced by the belief condition's precomputed demonstration (a "
        "fallback, recorded as such). 0: always the fallback.",
    )


class BrowserConfig(_Strict):
    """Which browsers may take part."""

    require_webgl: bool = True
    allow_phones: bool = False
    allow_software_rendering: bool = Field(
        default=True,
        description="Let in browsers that draw 3-D graphics in software (SwiftShader, llvmpipe: "
        "no graphics card or hardware acceleration), where the motions may stutter; the "
        "renderer is recorded either way.",
    )
    min_window_width: int = Field(
        default=1024, ge=320, le=4000, description="Smallest browser window (CSS px) to continue."
    )
    min_window_height: int = Field(
        default=640, ge=320, le=4000, description="Smallest browser window (CSS px) to continue."
    )


EndState = Literal["completed", "declined", "screened_out", "already_taken", "closed", "timed_out"]
END_STATES: tuple[EndState, ...] = (
    "completed",
    "declined",
    "screened_out",
    "already_taken",
    "closed",
    "timed_out",
)
"""How a participant's visit can end: completed the study, declined consent, screened out by the
browser check, already took part (the platform id is known), recruitment closed or full, or
ran past `recruitment.time_limit_minutes`."""

PROLIFIC_COMPLETE_URL = "https://app.prolific.com/submissions/complete?cc={code}"
PLACEHOLDER = "PLACEHOLDER"
"""Marks a study-file text that must be replaced before going live (production refuses it)."""
_CODE = r"^[A-Za-z0-9_-]{4,64}$"


class EndConfig(_Strict):
    """What a participant who ends in one state takes back to the platform.

    Prolific: with a `code`, the page shows it and links to Prolific's completion URL for it
    (or `redirect_url`); without one, it asks the participant to return the study on Prolific.
    MTurk: with a `code`, the page submits the HIT with it (a completed participant without a
    configured code gets a code of their own); without one, it asks the worker to return the
    HIT.
    """

    code: str | None = Field(default=None, pattern=_CODE)
    redirect_url: str | None = Field(
        default=None, pattern=r"^https://", description="Where to send them; `{code}` is replaced."
    )


class PlatformEndsConfig(_Strict):
    """Per end state, the code or redirect for one crowd platform."""

    completed: EndConfig = EndConfig()
    declined: EndConfig = EndConfig()
    screened_out: EndConfig = EndConfig()
    already_taken: EndConfig = EndConfig()
    closed: EndConfig = EndConfig()
    timed_out: EndConfig = EndConfig()


class RecruitmentConfig(_Strict):
    """The crowd platform, how a participant is sent back to it, and who may (re-)enter."""

    platform: Platform = "prolific"
    completion_code: str | None = Field(
        default=None,
        pattern=_CODE,
        description="Shorthand for `<platform>.completed.code`; on MTurk a per-participant code "
        "when unset.",
    )
    redirect_url: str | None = Field(
        default=None,
        pattern=r"^https://",
        description="Shorthand for `<platform>.completed.redirect_url`; `{code}` is replaced.",
    )
    prolific: PlatformEndsConfig = PlatformEndsConfig()
    mturk: PlatformEndsConfig = PlatformEndsConfig()
    allow_anonymous: bool = Field(
        default=True, description="Allow entry without platform parameters (pilots, bots)."
    )
    mturk_submit_hosts: list[str] = Field(
        default=["www.mturk.com", "workersandbox.mturk.com"],
        description="Hosts a turkSubmitTo URL may name (the rest are refused).",
    )
    allow_device_change: bool = Field(
        default=True,
        description="A participant who opens the link on another device (same platform id and "
        "the platform's own submission id: Prolific SESSION_ID, MTurk assignmentId) continues "
        "where they were; the first device's session ends.",
    )
    max_device_changes: int = Field(
        default=3, ge=1, le=20, description="How often one participant may change device."
    )
    time_limit_minutes: float | None = Field(
        default=None,
        gt=0,
        le=24 * 60,
        description="An unfinished participant this long after entry is timed out (their "
        "end page shows the timed_out code); unset: no limit.",
    )
    max_participants: int | None = Field(
        default=None,
        ge=1,
        description="Live participants who hold a place (completed, or within "
        "design.cutoff_minutes of consent, or of an entry with the platform's whole set of "
        "ids: Prolific's PROLIFIC_PID, STUDY_ID and SESSION_ID, MTurk's workerId, "
        "assignmentId and hitId) at which newcomers are turned away as 'closed'.",
    )

    @model_validator(mode="after")
    def _platform_needs(self) -> RecruitmentConfig:
        if self.platform in ("prolific", "mturk"):
            ends = self.ends(self.platform)
            short = self.completion_code is not None or self.redirect_url is not None
            if short and (ends.completed.code or ends.completed.redirect_url):
                raise ValueError(
                    f"give recruitment.completion_code/redirect_url or "
                    f"recruitment.{self.platform}.completed, not both"
                )
        if self.platform == "prolific" and self.end("prolific", "completed").code is None:
            raise ValueError(
                "Prolific studies need recruitment.completion_code "
                "(or recruitment.prolific.completed.code)"
            )
        if self.platform == "none" and not self.allow_anonymous:
            raise ValueError("a study on no platform must allow anonymous entry")
        return self

    def ends(self, platform: str) -> PlatformEndsConfig:
        """The end states' table of `platform` (prolific or mturk)."""
        return self.mturk if platform == "mturk" else self.prolific

    def end(self, platform: str, state: EndState) -> EndConfig:
        """What `platform`'s participant ending in `state` is given (the shorthand included)."""
        cfg: EndConfig = getattr(self.ends(platform), state)
        if state == "completed" and platform == self.platform:
            cfg = EndConfig(
                code=self.completion_code or cfg.code,
                redirect_url=self.redirect_url or cfg.redirect_url,
            )
        return cfg


class ConsentConfig(_Strict):
    """What the consent page states besides `texts.consent`; every field is required.

    A value containing `PLACEHOLDER` is an example to replace: the development server shows it,
    `CALIBRATE_ENVIRONMENT=production` refuses to start with it.
    """

    researcher: ShortText = Field(description="Who runs the study (name, role).")
    institution: ShortText
    ethics_approval: ShortText = Field(description="The approving board and reference number.")
    payment: ShortText = Field(description="What participants are paid, and for what.")
    withdrawal: Text = Field(description="How to stop, and how to have one's data removed.")
    contact: ShortText | None = Field(default=None, description="How to reach the researchers.")

    def placeholders(self) -> list[str]:
        """The fields still holding placeholder text, as `consent.<field>`."""
        return [f"consent.{k}" for k, v in self.model_dump().items() if v and PLACEHOLDER in str(v)]


class PagesConfig(_Strict):
    """The page sequence: pages before the robots, for each robot, and after them."""

    before: list[_placed("before")] = Field(  # type: ignore[valid-type]
        default=["consent", "demographics", "instructions"]
    )
    per_robot: list[_placed("per_robot")] = Field(  # type: ignore[valid-type]
        default=["calibration", "estimation", "collaboration", "ratings"], min_length=1
    )
    after: list[_placed("after")] = Field(default=["debrief"])  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _order(self) -> PagesConfig:
        if not self.before or self.before[0] != "consent":
            raise ValueError("pages.before must start with 'consent'")
        for name, pages in (("before", self.before), ("per_robot", self.per_robot)):
            if len(set(pages)) != len(pages):
                raise ValueError(f"pages.{name} lists a page twice")
        pr = self.per_robot
        if (
            "estimation" in pr
            and "calibration" in pr
            and pr.index("estimation") < pr.index("calibration")
        ):
            raise ValueError("estimation must come after calibration")
        return self


class ComprehensionConfig(_Strict):
    """One multiple-choice question on the instructions page; it must be answered correctly."""

    question: ShortText
    options: list[ShortText] = Field(min_length=2, max_length=6)
    answer: int = Field(ge=0, description="Index of the correct option.")
    hint: ShortText = "That is not right. Please read the instructions again."

    @model_validator(mode="after")
    def _answer_in_range(self) -> ComprehensionConfig:
        if self.answer >= len(self.options):
            raise ValueError(f"answer {self.answer} is not an index of options")
        return self


class AttentionCheckConfig(_Strict):
    """An instructed-response statement among one robot's Likert statements (one per robot).

    A study lists them as `[[attention_checks]]`; their answers are stored as check answers
    numbered in the order the participant meets them (`check_answers.attempt`).
    """

    robot_position: int = Field(default=2, ge=1, description="Which robot's ratings (from 1).")
    statement: ShortText = "To show that you read each statement, please select 'Disagree' here."
    expected: int = Field(default=2, ge=1, le=7)
    after_item: int = Field(default=2, ge=0, description="Shown after this many statements.")


class LikertConfig(_Strict):
    """The ratings after each robot (method §8)."""

    statements: list[ShortText] = Field(
        default=list(DEFAULT_LIKERT_STATEMENTS), min_length=1, max_length=12
    )
    labels: list[ShortText] = Field(default=list(DEFAULT_LIKERT_LABELS))

    @model_validator(mode="after")
    def _seven_points(self) -> LikertConfig:
        if len(self.labels) != 7:
            raise ValueError(f"labels needs 7 entries (a 7-point scale), got {len(self.labels)}")
        return self


class TextsConfig(_Strict):
    """What participants read. Paragraphs are separated by blank lines; `{minutes}` is replaced by
    the advertised duration (`app.study.duration`)."""

    welcome: Text
    consent: Text
    declined: Text
    instructions: Text
    calibration: Text
    estimation_query_points: Text
    estimation_drawing: Text
    collaboration: Text
    ratings: Text
    debrief: Text
    complete: Text
    refused_browser_webgl: Text
    refused_browser_phone: Text
    refused_browser_software: Text = Field(
        default="Sorry, your browser draws 3-D graphics in software (no graphics card or "
        "hardware acceleration is in use), too slowly to show the robot animations this study "
        "needs. Please turn on hardware acceleration in your browser's settings, or open the "
        "study link on another computer.",
        description="Shown when `browser.allow_software_rendering` is false and the browser "
        "renders in software.",
    )
    already_taken: Text
    preview: Text
    closed: Text = (
        "This study is not taking new participants at the moment. Thank you for your interest."
    )
    timed_out: Text = (
        "The time allowed for this study has passed, so it can no longer be continued. "
        "Thank you for the time you gave it."
    )
    refused_browser_retry: Text = (
        "If you can, open the study link again on a desktop or laptop computer with an "
        "up-to-date browser: you will start again from the beginning. If you cannot, please "
        "use what is below to go back to the recruitment platform."
    )
    trial: Text | None = Field(
        default=None, description="The pre-study's trial page: watch one motion, then draw."
    )
    adaptive_estimate_query_points: Text = Field(
        default="Before the next motion: click every point you now think the robot's hand can "
        "reach. A guess is fine; you will see more motions and can change your mind later.",
        description="The adaptive condition's short estimate between motions (query points).",
    )
    adaptive_estimate_drawing: Text = Field(
        default="Before the next motion: paint the area you now think the robot's hand can "
        "reach. A rough guess is fine; you will see more motions and can change your mind "
        "later.",
        description="The adaptive condition's short estimate between motions (drawing).",
    )
    adaptive_waiting: Text = Field(
        default="Thank you. The robot is choosing its next motion to show you from your "
        "answer; this takes a few seconds.",
        description="Shown while the adaptive condition's next motion is being planned.",
    )


class StudyConfig(_Strict):
    """A whole study."""

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$")
    kind: StudyKind = "main"
    title: ShortText
    robots: list[StudyRobotConfig] = Field(min_length=1)
    design: DesignConfig = DesignConfig()
    planning: Baselines = Field(
        default=DEFAULT_BASELINES,
        description="How the static and random conditions are planned "
        "(app.core.planning.baselines).",
    )
    calibration: CalibrationConfig = CalibrationConfig()
    adaptive: AdaptiveConfig = AdaptiveConfig()
    browser: BrowserConfig = BrowserConfig()
    recruitment: RecruitmentConfig
    consent: ConsentConfig
    pages: PagesConfig = PagesConfig()
    comprehension: ComprehensionConfig | None = None
    attention_checks: list[AttentionCheckConfig] = Field(
        default_factory=list,
        max_length=12,
        description="Instructed-response statements, at most one per robot's ratings page. "
        "Prolific allows rejecting a submission only after two failed checks.",
    )
    exclusion: ExclusionRules = Field(
        default=DEFAULT_RULES,
        description="Who the results leave out and whom the platform list rejects "
        "(app.results.rules).",
    )
    likert: LikertConfig = LikertConfig()
    texts: TextsConfig
    source_path: Path | None = Field(default=None, exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _no_fixed_duration(cls, data: Any) -> Any:
        if isinstance(data, dict) and "estimated_minutes" in data:
            raise ValueError(
                "estimated_minutes is no longer set by hand: the advertised duration is "
                "computed (app.study.duration); remove the field"
            )
        return data

    @model_validator(mode="after")
    def _consistent(self) -> StudyConfig:
        ids = [r.id for r in self.robots]
        if len(set(ids)) != len(ids):
            raise ValueError(f"robots lists a robot twice: {ids}")
        if self.design.robot_order == "balanced" and len(ids) > 6:
            raise ValueError("design.robot_order 'balanced' supports at most 6 robots")
        if "instructions" in self.pages.before and self.comprehension is None:
            raise ValueError("the instructions page needs a [comprehension] question")
        self._check_attention()
        if "collaboration" in self.pages.per_robot:
            lacking = [r.id for r in self.robots if r.collaboration is None]
            if lacking:
                raise ValueError(f"the collaboration page needs robots.collaboration for {lacking}")
        if self.kind == "main":
            self._check_adaptive()
            if "trials" in self.pages.per_robot:
                raise ValueError("pages.per_robot 'trials' belongs to a study of kind 'prestudy'")
            if any(r.designed for r in self.robots):
                raise ValueError("designed trajectories belong to a study of kind 'prestudy'")
        else:
            self._check_prestudy()
        return self

    @model_validator(mode="before")
    @classmethod
    def _one_attention_check(cls, data: Any) -> Any:
        """A study file of before `[[attention_checks]]` has one `[attention_check]` table."""
        if isinstance(data, dict) and "attention_check" in data:
            if "attention_checks" in data:
                raise ValueError("give either attention_check or attention_checks, not both")
            data = dict(data)
            data["attention_checks"] = [data.pop("attention_check")]
        return data

    def _check_attention(self) -> None:
        checks = self.attention_checks
        if checks and "ratings" not in self.pages.per_robot:
            raise ValueError("attention_checks sit on ratings pages, but there is none")
        positions = [ac.robot_position for ac in checks]
        if len(set(positions)) != len(positions):
            raise ValueError(f"attention_checks: one per robot's ratings page, got {positions}")
        for k, ac in enumerate(checks):
            if ac.robot_position > len(self.robots):
                raise ValueError(
                    f"attention_checks[{k}].robot_position {ac.robot_position} is past the last "
                    f"robot ({len(self.robots)})"
                )
            if ac.after_item > len(self.likert.statements):
                raise ValueError(f"attention_checks[{k}].after_item is past the last statement")

    def _check_adaptive(self) -> None:
        if "adaptive" not in self.design.conditions:
            return
        if "calibration" not in self.pages.per_robot:
            raise ValueError(
                "design.conditions 'adaptive' asks for estimates on the calibration page, "
                "but pages.per_robot has none"
            )
        if self.design.demonstrations < 2:
            raise ValueError(
                "design.conditions 'adaptive' plans demonstrations 2..T from the estimates "
                "after each one: design.demonstrations must be at least 2"
            )

    def attention_check_at(self, position: int) -> tuple[int, AttentionCheckConfig] | None:
        """The attention check on the ratings page of the robot at `position`, with its number
        (1 for the first the participant meets), or None."""
        ordered = sorted(self.attention_checks, key=lambda ac: ac.robot_position)
        for number, ac in enumerate(ordered, start=1):
            if ac.robot_position == position:
                return number, ac
        return None

    def _check_prestudy(self) -> None:
        pr = self.pages.per_robot
        if "trials" not in pr:
            raise ValueError("a prestudy needs 'trials' in pages.per_robot")
        for page in ("calibration", "estimation"):
            if page in pr:
                raise ValueError(
                    f"a prestudy's trials show and draw; pages.per_robot '{page}' "
                    "belongs to the main study"
                )
        if self.texts.trial is None:
            raise ValueError("a prestudy needs texts.trial")
        T = self.design.demonstrations
        for r in self.robots:
            if r.estimation != "drawing":
                raise ValueError(f"robot {r.id}: a prestudy's estimation is 'drawing'")
            if len(r.designed) < T:
                raise ValueError(
                    f"robot {r.id}: design.demonstrations = {T} trials need at least {T} "
                    f"designed trajectories, got {len(r.designed)}"
                )

    @property
    def sha256(self) -> str:
        """A fingerprint of the study as configured (recorded with each participant)."""
        blob = json.dumps(self.model_dump(mode="json"), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def robot(self, robot_id: str) -> StudyRobotConfig:
        """The study's entry for `robot_id`."""
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise KeyError(robot_id)


def production_problems(config: StudyConfig) -> list[str]:
    """What must change before the study goes live, one line per field: consent placeholders,
    anonymous entry allowed, and placeholder (CHANGE-ME) codes of the study's platform."""
    out = [f"field '{f}': replace the placeholder text" for f in config.consent.placeholders()]
    rec = config.recruitment
    if rec.allow_anonymous:
        # Anonymous entries are pilots and bots: in a live study anyone could enter without an
        # id, as often as they like.
        out.append("field 'recruitment.allow_anonymous': set it to false before going live")
    if rec.platform != "none":
        for state in END_STATES:
            code = rec.end(rec.platform, state).code or ""
            if "CHANGE-ME" in code.upper():
                name = (
                    "recruitment.completion_code"
                    if state == "completed" and rec.completion_code
                    else f"recruitment.{rec.platform}.{state}.code"
                )
                out.append(f"field '{name}': set your platform's real code before going live")
    return out


def parse_study_config(
    data: dict[str, Any], source: str = "study config", placements: Placements | None = None
) -> StudyConfig:
    """Validate a parsed study file (its `pages` against `placements`, the shipped kinds' by
    default: `app.study.pages.registry.PageRegistry.places`)."""
    try:
        return StudyConfig.model_validate(
            data, context={"placements": placements or SHIPPED_PLACEMENTS}
        )
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from exc


def load_study_config(path: Path, placements: Placements | None = None) -> StudyConfig:
    """Read and validate a study file (TOML)."""
    cfg = parse_study_config(read_toml(path), str(path), placements)
    return cfg.model_copy(update={"source_path": path})
