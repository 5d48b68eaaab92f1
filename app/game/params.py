"""Parameters of the table-clearing game and of the simulated human's policy (SPEC §7)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, field_validator


class GameParams(BaseModel):
    """Attributes:
    lambda_r: reward per object removed.
    c: time penalty per step.
    Q_0: value the human expects from taking an object the robot cannot reach.
    Q_1: value the human expects from taking an object the robot can reach.
    k: rationality of the human's Boltzmann policy (0 = uniformly random).
    n_objects: objects on the table at the start (even: half of them reachable).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    lambda_r: float = Field(default=1.5, ge=0.0, allow_inf_nan=False)
    c: float = Field(default=2.0, ge=0.0, allow_inf_nan=False)
    Q_0: float = Field(default=1.0, allow_inf_nan=False)
    Q_1: float = Field(default=-1.0, allow_inf_nan=False)
    k: float = Field(default=1.0, ge=0.0, allow_inf_nan=False)
    n_objects: int = Field(default=4, ge=2)

    @field_validator("n_objects")
    @classmethod
    def _even(cls, n: int) -> int:
        if n % 2:
            raise ValueError(f"must be even (half of the objects are reachable), got {n}")
        return n
