"""Task phases, transitions and monitors in the task file.

A task with ``phases`` runs as a state machine: one phase is active at a
time; it names which constraints are active and may override their targets,
gains, weights and priorities. ``transitions`` move from one phase to
another when a monitor fires. A phase may be ``final`` (the run ends there:
success) or ``error`` (the run ends: failure, with its ``message``).

    "phases": [
      {"name": "approach", "initial": true, "constraints": ["contact", "upright"],
       "overrides": {"contact": {"target": {"type": "constant", "value": 0.0}, "max_rate": 0.01}}},
      {"name": "press", "constraints": ["contact", "upright"]},
      {"name": "done", "final": true}
    ],
    "transitions": [
      {"from": "approach", "to": "press", "when": {"type": "threshold", "signal": "contact/F", "above": 0.5}},
      {"from": "press", "to": "done", "when": {"type": "error_below", "constraint": "contact",
                                               "tolerance": 0.1, "dwell": 1.0}},
      {"from": "*", "to": "fail", "when": {"type": "time", "after": 30.0}}
    ]

Monitors: ``time`` (seconds in the phase), ``error_below`` (every row of a
constraint's error below a tolerance for ``dwell`` seconds), ``threshold``
(a logged quantity, e.g. ``contact/F``, ``reach/z``, ``reach/error``, a
sensor's latest reading ``S/laser/y`` or an estimate's standard deviations
``U/seam_pose/sigma``, with an optional ``index``, above or below a value for
``dwell`` seconds),
``all`` / ``any`` (combinations). Profiles in a phase start at the phase's
entry time. A target is continuous across a transition: a changed target
starts from the previous desired value (or, for a constraint that becomes
active, from where the robot is) and blends into the new profile over the
phase's ``blend`` seconds, unless the override says ``"jump": true``.
"""

from __future__ import annotations


from pydantic import ConfigDict, Field, field_validator, model_validator

from .base import MAX_GAIN, MAX_PRIORITY, MAX_TIME, Name, Scalars, _Model, check_weights
from .profiles import Profile


class ConstraintOverride(_Model):
    """What a phase changes of one constraint; omitted fields keep the constraint's own."""

    target: Profile | None = None
    lower: Profile | None = None
    upper: Profile | None = None
    gain: float | None = Field(None, ge=0, le=MAX_GAIN)
    gain_d: float | None = Field(None, ge=0, le=MAX_GAIN)
    weight: Scalars | None = None
    priority: int | None = Field(None, ge=0, le=MAX_PRIORITY)
    max_rate: float | None = Field(None, gt=0, le=MAX_GAIN)
    jump: bool = Field(False, description="start the new target at once instead of blending from the previous one")

    @field_validator("weight")
    @classmethod
    def _weights(cls, v):
        return v if v is None else check_weights(v)


class Phase(_Model):
    """One phase of a task: the constraints active in it and what it changes of them; final (success)
    or error (failure, with its message) phases end the run."""

    name: Name
    description: str = ""
    initial: bool = False
    constraints: list[str] | None = Field(
        None, description="the constraints active in this phase (default: every enabled constraint)")
    overrides: dict[str, ConstraintOverride] = Field(default_factory=dict)
    blend: float = Field(0.5, ge=0, le=MAX_TIME,
                         description="[s] changed targets blend from their previous value over this time")
    final: bool = Field(False, description="the run ends successfully on entering this phase")
    error: bool = Field(False, description="the run ends in failure on entering this phase")
    message: str = Field("", description="why the run ended, for a final or error phase")

    @model_validator(mode="after")
    def _one_end(self):
        if self.final and self.error:
            raise ValueError("a phase is final or error, not both")
        return self


class MonitorSpec(_Model):
    """What every monitor of a transition's ``when`` has: its ``type``. A
    monitor kind's model subclasses it with ``type: Literal["<type>"]`` and
    its own fields (:mod:`taskspec.solver.tick.phases.monitors`); ``when``
    accepts every registered kind."""

    type: str


class Transition(_Model):
    """From one phase (or ``*``: any phase that does not end the run) to another when ``when`` fires."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False,
                              serialize_by_alias=True, validate_by_name=True, validate_by_alias=True)

    from_: str = Field(alias="from", description="a phase name, or '*' for any non-final phase")
    to: str
    when: MonitorSpec = Field(description="the monitor that fires the transition (any registered type)")
    name: str = ""


__all__ = ["ConstraintOverride", "MonitorSpec", "Phase", "Transition"]
