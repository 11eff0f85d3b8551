"""What every model of the task document shares: the pydantic base (extra
fields refused, assignments validated, NaN and infinity refused), the
magnitude limits that keep finite but absurd numbers out of the tick, and
the name and number types.

Units everywhere: metres, radians, seconds, newtons.
"""

from __future__ import annotations

from typing import Annotated, Union

from pydantic import BaseModel, ConfigDict, Field

FORMAT_VERSION = 1

COORDINATES = ("x", "y", "z", "alpha", "beta", "gamma")
"""Coordinates of the default chart ('pose'): the pose of f2 relative to f1, in this order."""

Vec3 = tuple[float, float, float]
Scalars = Union[float, list[float]]
"""A number for every constrained coordinate, or one number for all of them."""

# Magnitude limits. Every number of a task file is finite (NaN and infinity
# are not JSON); these bounds also keep finite but absurd values (1e300 m)
# from overflowing inside the tick. They are far beyond any real task.
MAX_VALUE = 1e6
"""|number| of a pose (m, rad), a size, a contact offset, an initial or rest joint position, a target
profile's values [m, rad, N]"""
MAX_GAIN = 1e6
"""gains, weights, damping, rate and acceleration bounds, sensor noise [1/s, 1/s^2, -]"""
MAX_TIME = 1e9
"""[s] times of profiles (about 30 years)"""
MIN_DT = 1e-5
"""[s] the shortest control period"""
MIN_INTERVAL = 1e-6
"""[s] the shortest ramp"""
MAX_TICKS = 10_000_000
"""default of control.max_ticks: the longest run (duration / dt) a file may ask for"""
MIN_STIFFNESS, MAX_STIFFNESS = 1e-6, 1e9
"""[N/m, N m/rad] contact stiffness (model and real)"""
MAX_SEED = 2**63 - 1
MAX_PRIORITY = 1_000_000
"""the largest priority number (0 is the highest); how many distinct levels a task may use is control.max_priority_levels"""
MAX_PRIORITY_LEVELS = 64
"""default of control.max_priority_levels: each level is a QP of its own every tick (600 levels: 116 s for 1 s)"""
MAX_TRANSITIONS = 1000
"""default of control.max_transitions: the most entries ``transitions`` may list (every one is a monitor evaluated
every tick)"""


def _bounded(limit: float, low: float | None = None):
    """A float in [-limit, limit] (or [low, limit])."""
    return Annotated[float, Field(ge=-limit if low is None else low, le=limit)]


Value = _bounded(MAX_VALUE)
Time = _bounded(MAX_TIME)
Size = Annotated[float, Field(gt=0, le=MAX_VALUE)]
Colour = Annotated[float, Field(ge=0, le=1)]
ProfileScalars = Union[Value, list[Value]]
"""Scalars of a target profile: |value| <= MAX_VALUE."""


def short(text: str, n: int = 60) -> str:
    """A user's string in a message, cut to n characters."""
    return text if len(text) <= n else text[: n - 3] + "..."


def check_weights(v):
    """A field validator's check of task-space weights (a number or a list): each finite, >= 0 and <= MAX_GAIN."""
    vals = v if isinstance(v, list) else [v]
    if any(not (0 <= w <= MAX_GAIN) for w in vals):
        got = f", got {short(str(v))}" if isinstance(v, list) else ""
        raise ValueError(f"weights must be finite, >= 0 and <= {MAX_GAIN:g}{got}")
    return v


def coordinates(v: list[str], known: tuple[str, ...], what: str = "known") -> list[str]:
    """A field validator's check of a list of coordinate names: each one of ``known``, none twice."""
    bad = [c for c in v if c not in known]
    if bad:
        raise ValueError(f"unknown coordinates {bad}; {what}: {', '.join(known)}")
    if len(set(v)) != len(v):
        raise ValueError(f"coordinates must be distinct, got {v}")
    return v


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


Model = _Model
"""The base of every task-document model (a kind's own spec subclasses it)."""

Name = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.\-]+$")]
"""Names of robots, objects, features and constraints: no '/' (it separates
a robot from its frame, as in ``panda/panda_hand``)."""

