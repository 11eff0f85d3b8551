"""Target profiles z_d(t) of the task document: constant, ramp, sine,
waypoints, per constrained coordinate [m, rad, N]."""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field, model_validator

from .base import MAX_TIME, MIN_INTERVAL, ProfileScalars, Time, _Model

class Constant(_Model):
    """z_d(t) = value."""

    type: Literal["constant"]
    value: ProfileScalars


class Ramp(_Model):
    """Linear from ``start`` to ``end`` during [t0, t0 + duration], constant outside."""

    type: Literal["ramp"]
    start: ProfileScalars
    end: ProfileScalars
    t0: float = Field(0.0, ge=0, le=MAX_TIME)
    duration: float = Field(ge=MIN_INTERVAL, le=MAX_TIME)


class Sine(_Model):
    """z_d(t) = offset + amplitude * sin(2 pi (t - t0) / period + phase) for
    t0 <= t <= t1 (t1 defaults to forever), and the value at the nearest end
    of that interval outside it."""

    type: Literal["sine"]
    offset: ProfileScalars = 0.0
    amplitude: ProfileScalars
    period: float = Field(gt=0, le=MAX_TIME, description="[s], at least 2 control.dt")
    phase: ProfileScalars = 0.0
    t0: float = Field(0.0, ge=0, le=MAX_TIME)
    t1: float | None = Field(None, le=MAX_TIME)

    @model_validator(mode="after")
    def _interval(self):
        if self.t1 is not None and self.t1 <= self.t0:
            raise ValueError(f"t1 ({self.t1}) must be > t0 ({self.t0})")
        return self


class Waypoints(_Model):
    """Piecewise-linear through (times[i], values[i]); constant before the
    first and after the last. Equal consecutive times make a step."""

    type: Literal["waypoints"]
    times: list[Time] = Field(min_length=1)
    values: list[ProfileScalars] = Field(min_length=1)

    @model_validator(mode="after")
    def _shape(self):
        if len(self.times) != len(self.values):
            raise ValueError(
                f"times has {len(self.times)} entries but values has {len(self.values)}"
            )
        for i in range(1, len(self.times)):
            if self.times[i] < self.times[i - 1]:
                raise ValueError(f"times must not decrease (times[{i}] = {self.times[i]})")
        return self


Profile = Annotated[Union[Constant, Ramp, Sine, Waypoints], Field(discriminator="type")]

PROFILE_TAGS = frozenset({"constant", "ramp", "sine", "waypoints"})
