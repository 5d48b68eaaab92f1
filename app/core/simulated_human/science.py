"""Does the study's science carry over to a robot (issue #31)? The verdict on a simulation.

Given the simulated people of one robot's belief, static and random conditions (each person's
IoU as the server scores it and their game rewards), `judge` decides two things:

- whether the simulated human is (nearly) deterministic: its people hardly differ, so a power
  computed from it is the power against a model without person-to-person variation, not a
  prediction (`near_deterministic`, the rule `analysis.power` flags its pools with);
- whether belief beats each baseline on IoU and on reward by more than the simulation's noise
  (twice the standard error of the difference, over people) and by at least a floor
  (`MIN_MARGIN`): with a deterministic human the standard error is about 0, and a difference of
  a hundredth is no effect a study of real people would show.

Pure: numbers in, a typed verdict out (`ScienceVerdict`), which `app.preparation.science`
caches per robot and parameters and the server logs and shows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Measure = Literal["iou", "reward"]

NEAR_DETERMINISTIC_SD = 0.02
"""A pool whose IoU varies less than this across people, or ..."""
NEAR_DETERMINISTIC_SHARE = 0.8
"""... in which this share of the people give the same IoU, is (nearly) deterministic: the
power computed from it reflects the model's missing person-to-person variation, not a study."""

NOISE_SES = 2.0
"""Belief beats a baseline when their difference exceeds this many standard errors ..."""
MIN_MARGIN: Mapping[Measure, float] = {"iou": 0.03, "reward": 0.05}
"""... and at least this much (a judgment, not a fit): an IoU gain under 0.03, or a reward gain
under 0.05 (a fortieth of the game's range, 0 to 2 with four objects, method §7), is too small
to matter to a study even where a deterministic model makes it exact."""

MEASURE_NAMES: Mapping[Measure, str] = {"iou": "IoU", "reward": "reward"}


def iou_spread(iou: FloatArray) -> tuple[float, float]:
    """The people's IoU SD (ddof 1; 0 for one person) and the share giving the most common."""
    _, counts = np.unique(iou, return_counts=True)
    sd = float(np.std(iou, ddof=1)) if len(iou) > 1 else 0.0
    return sd, float(counts.max() / counts.sum())


def near_deterministic(iou: FloatArray) -> bool:
    """Whether people with these IoUs are (nearly) one person: their SD is under
    `NEAR_DETERMINISTIC_SD` or `NEAR_DETERMINISTIC_SHARE` of them give the same IoU."""
    sd, most = iou_spread(iou)
    return bool(sd < NEAR_DETERMINISTIC_SD or most >= NEAR_DETERMINISTIC_SHARE)


@dataclass(frozen=True)
class ConditionSample:
    """The simulated people of one condition: IoU (P,) and rewards (P, games)."""

    condition: str
    iou: FloatArray
    rewards: FloatArray


@dataclass(frozen=True)
class ConditionFigures:
    """One condition's simulated people, summarised.

    Attributes:
        condition: belief, static or random.
        people: how many.
        iou_mean, iou_se, iou_sd: their IoU's mean, its standard error and their SD.
        most_common_iou_share: the share of people giving the most common IoU.
        near_deterministic: `near_deterministic` of their IoUs.
        reward_mean, reward_se: their mean reward per game, and its standard error over
            people (a person's games share one estimate).
    """

    condition: str
    people: int
    iou_mean: float
    iou_se: float
    iou_sd: float
    most_common_iou_share: float
    near_deterministic: bool
    reward_mean: float
    reward_se: float

    def mean(self, measure: Measure) -> float:
        return self.iou_mean if measure == "iou" else self.reward_mean

    def se(self, measure: Measure) -> float:
        return self.iou_se if measure == "iou" else self.reward_se


@dataclass(frozen=True)
class Comparison:
    """Belief against one baseline on one measure.

    Attributes:
        measure: iou or reward.
        baseline: static or random.
        belief, other: the two means.
        difference: belief - other.
        margin: what the difference must exceed: max(`NOISE_SES` x its standard error,
            `MIN_MARGIN`).
        beats: difference > margin.
    """

    measure: Measure
    baseline: str
    belief: float
    other: float
    difference: float
    margin: float
    beats: bool


@dataclass(frozen=True)
class ScienceVerdict:
    """The science check of one robot.

    Attributes:
        robot_id: the robot.
        T: demonstrations per person (the study's).
        conditions: each simulated condition's figures, belief first.
        comparisons: belief against each baseline, IoU then reward.
        deterministic: some condition's simulated people are (nearly) one person.
        seconds: the check's wall time (planning included), 0 when not measured.
    """

    robot_id: str
    T: int
    conditions: tuple[ConditionFigures, ...]
    comparisons: tuple[Comparison, ...]
    deterministic: bool
    seconds: float = 0.0

    @property
    def belief_beats(self) -> bool:
        """Belief beats every baseline on every measure."""
        return all(c.beats for c in self.comparisons)

    @property
    def ok(self) -> bool:
        return not self.deterministic and self.belief_beats

    def condition(self, name: str) -> ConditionFigures:
        return next(c for c in self.conditions if c.condition == name)

    def warnings(self) -> tuple[str, ...]:
        """What is wrong, one plain sentence each (empty when the check passes)."""
        out: list[str] = []
        if self.deterministic:
            flat = [c for c in self.conditions if c.near_deterministic]
            out.append(
                f"robot {self.robot_id}: the simulated human is (nearly) deterministic: in "
                + ", ".join(
                    f"{c.condition} (IoU SD {c.iou_sd:.3f}; "
                    f"{round(100 * c.most_common_iou_share)} % of {c.people} people give the "
                    "same IoU)"
                    for c in flat
                )
                + "; a power analysis from it is no prediction: run a pre-study and "
                "python -m analysis.fit_belief"
            )
        lost = [c for c in self.comparisons if not c.beats]
        for measure in ("iou", "reward"):
            cs = [c for c in lost if c.measure == measure]
            if cs:
                out.append(
                    f"robot {self.robot_id}: belief does not beat "
                    + " or ".join(c.baseline for c in cs)
                    + f" on {MEASURE_NAMES[measure]} at T = {self.T} ("
                    + "; ".join(
                        f"{c.belief:.3f} vs {c.other:.3f}, needs a gain above {c.margin:.3f}"
                        for c in cs
                    )
                    + "): change the planner's candidate settings in params/remp.toml, or "
                    "fit the simulated human to a pre-study (python -m analysis.fit_belief)"
                )
        return tuple(out)

    def table(self) -> tuple[str, ...]:
        """The figures as lines of text."""
        lines = [f"{'condition':<10} {'people':>6} {'IoU':>13} {'IoU SD':>7} {'reward':>13}"]
        for c in self.conditions:
            lines.append(
                f"{c.condition:<10} {c.people:>6} {c.iou_mean:>6.3f} ± {c.iou_se:.3f} "
                f"{c.iou_sd:>7.3f} {c.reward_mean:>6.3f} ± {c.reward_se:.3f}"
            )
        return tuple(lines)

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "belief_beats": self.belief_beats, "ok": self.ok}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ScienceVerdict:
        return cls(
            robot_id=str(data["robot_id"]),
            T=int(data["T"]),
            conditions=tuple(ConditionFigures(**c) for c in data["conditions"]),
            comparisons=tuple(Comparison(**c) for c in data["comparisons"]),
            deterministic=bool(data["deterministic"]),
            seconds=float(data.get("seconds", 0.0)),
        )


def _se(x: FloatArray) -> float:
    return float(np.std(x, ddof=1) / math.sqrt(len(x))) if len(x) > 1 else 0.0


def figures(sample: ConditionSample) -> ConditionFigures:
    """One condition's summary."""
    sd, most = iou_spread(sample.iou)
    per_person = sample.rewards.mean(axis=1)
    return ConditionFigures(
        condition=sample.condition,
        people=len(sample.iou),
        iou_mean=float(sample.iou.mean()),
        iou_se=_se(sample.iou),
        iou_sd=sd,
        most_common_iou_share=most,
        near_deterministic=near_deterministic(sample.iou),
        reward_mean=float(sample.rewards.mean()),
        reward_se=_se(per_person),
    )


def judge(
    robot_id: str, T: int, samples: Sequence[ConditionSample], seconds: float = 0.0
) -> ScienceVerdict:
    """The verdict on one robot's simulated belief condition and its baselines.

    Raises:
        ValueError: no belief sample, or no baseline.
    """
    conds = {s.condition: figures(s) for s in samples}
    if "belief" not in conds or len(conds) < 2:
        raise ValueError(f"the check needs belief and a baseline, not {', '.join(conds)}")
    belief = conds["belief"]
    comparisons = []
    for measure in ("iou", "reward"):
        for name, other in conds.items():
            if name == "belief":
                continue
            diff = belief.mean(measure) - other.mean(measure)
            noise = NOISE_SES * math.hypot(belief.se(measure), other.se(measure))
            margin = max(noise, MIN_MARGIN[measure])
            comparisons.append(
                Comparison(
                    measure=measure,
                    baseline=name,
                    belief=belief.mean(measure),
                    other=other.mean(measure),
                    difference=diff,
                    margin=margin,
                    beats=diff > margin,
                )
            )
    ordered = (belief, *(c for n, c in conds.items() if n != "belief"))
    return ScienceVerdict(
        robot_id=robot_id,
        T=T,
        conditions=ordered,
        comparisons=tuple(comparisons),
        deterministic=any(c.near_deterministic for c in ordered),
        seconds=seconds,
    )
