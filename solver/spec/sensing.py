"""The task model of sensing and estimation (paper Fig. 1; De Schutter et al.,
IJRR 2007): the simulated truth of objects, sensors, uncertainty
coordinates and estimators. :mod:`taskspec.solver.spec.task` holds these models in
``ObjectSpec.truth``, ``ConstraintSpec.measured_by`` and
``TaskSpec.sensors / uncertainties / estimators``; every one is empty by
default, so a format-1 file without them reads and runs exactly as before.

Pose offsets of an object (truth and uncertainty) share one chart, the
*uncertainty coordinates* chi = (x, y, z, roll, pitch, yaw) [m, rad]:

    T_real = T_model * Delta(chi),   Delta(chi) = Trans(x, y, z) * Rz(yaw) Ry(pitch) Rx(roll)

i.e. a displacement expressed in the object's own modelled frame (the URDF
roll-pitch-yaw convention, as in ``Pose.rpy``). Every feature of the object,
and of every object whose ``parent`` is this object, moves with it. A
cylinder or sphere also has the coordinate ``radius`` [m] (real radius minus
modelled radius); it changes the surface, not the frames.

Units everywhere: m, rad, s, N, Hz; ``delay`` in control ticks.

The models live here; :func:`check_sensing` checks the names they refer to
(called by :func:`taskspec.solver.spec.taskfile.check_references`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Literal, Union

from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from .base import Name, Scalars, Vec3, _Model
from .errors import Issue, unique_names
from .geometry import Pose, Shape

if TYPE_CHECKING:
    from .task import TaskSpec

POSE_COORDS = ("x", "y", "z", "roll", "pitch", "yaw")
"""The uncertainty coordinates of an object's pose, in the order of chi."""
SHAPE_COORDS = ("radius",)
"""Uncertainty coordinates of a shape (cylinders and spheres)."""
UNCERTAINTY_COORDS = POSE_COORDS + SHAPE_COORDS
ANGULAR_COORDS = frozenset({"roll", "pitch", "yaw"})
POSE_SENSOR_COORDS = ("x", "y", "z", "alpha", "beta", "gamma")
"""What a pose sensor can measure: the pose chart's coordinates of f2 in f1."""

def _as_list(v) -> list[float]:
    return list(v) if isinstance(v, list) else [v]


MAX_SIGMA = 1e6
"""[unit] the largest standard deviation (of a prior, a sensor, a process) a file may give: its
square (the filter's variance) and everything made of it stay finite"""


def _positive(v, what: str = f"must be > 0 and <= {MAX_SIGMA:g}"):
    if any(not (0 < x <= MAX_SIGMA) for x in _as_list(v)):
        raise ValueError(what if not isinstance(v, list) else f"{what} (got {v})")
    return v


def _within(v, what: str):
    """A truth motion's numbers: finite and within +-MAX_SIGMA (1e300 m/s would overflow every pose)."""
    if any(not (abs(x) <= MAX_SIGMA) for x in v):
        raise ValueError(f"{what} must be within +-{MAX_SIGMA:g} (got {list(v)})")
    return v


def _nonnegative(v):
    if any(not (0 <= x <= MAX_SIGMA) for x in _as_list(v)):
        what = f"must be >= 0 and <= {MAX_SIGMA:g}"
        raise ValueError(what if not isinstance(v, list) else f"{what} (got {v})")
    return v


# --------------------------------------------------------------------------- the simulated truth


class ConstantVelocityMotion(_Model):
    """chi(t) = offset + rate * t (+ w(t)): ``xyz`` [m/s] along the object's
    modelled axes, ``rpy`` [rad/s] rates of roll, pitch, yaw (e.g. a
    conveyor). ``jitter_xyz`` / ``jitter_rpy`` add w(t), a seeded white
    acceleration noise of that spectral density [m/s^1.5, rad/s^1.5]
    integrated twice: the process of a ``constant_velocity`` uncertainty
    with that ``process_noise``, exactly (a speed that fluctuates)."""

    type: Literal["constant_velocity"]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    jitter_xyz: Vec3 = (0.0, 0.0, 0.0)
    jitter_rpy: Vec3 = (0.0, 0.0, 0.0)
    seed: int = 0

    @field_validator("jitter_xyz", "jitter_rpy")
    @classmethod
    def _jitter(cls, v):
        _nonnegative(list(v))
        return v

    @field_validator("xyz", "rpy")
    @classmethod
    def _rates(cls, v):
        return _within(v, "a rate")


class SineMotion(_Model):
    """chi(t) = offset + amplitude * sin(2 pi t / period + phase), per coordinate."""

    type: Literal["sine"]
    xyz: Vec3 = Field((0.0, 0.0, 0.0), description="amplitudes [m]")
    rpy: Vec3 = Field((0.0, 0.0, 0.0), description="amplitudes [rad]")

    @field_validator("xyz", "rpy")
    @classmethod
    def _amplitudes(cls, v):
        return _within(v, "an amplitude")
    period: float = Field(gt=0, description="[s]")
    phase: float = Field(0.0, description="[rad]")


Motion = Annotated[Union[ConstantVelocityMotion, SineMotion], Field(discriminator="type")]


class TruthSpec(_Model):
    """Where the object really is (the simulation's truth, unknown to the
    controller): its real pose is ``model pose * Delta(chi(t))`` with chi(t)
    = ``offset`` (as x y z roll pitch yaw) plus ``motion``; its real shape
    is ``shape`` (same type as the modelled one; default the modelled one).
    Contacts, sensors and the logged ``C/z_true`` all see this world."""

    offset: Pose | None = Field(None, description="the constant part of chi (xyz, rpy); none = no offset")
    motion: Motion | None = None
    shape: Shape | None = None


# --------------------------------------------------------------------------- sensors


class _SensorBase(_Model):
    name: Name
    sigma: Scalars = Field(description="standard deviation of the Gaussian noise per reading "
                                       "[N, m or rad]; also the estimator's measurement noise")
    rate: float | None = Field(None, gt=0, description="samples per second [Hz], a divisor of the control rate "
                                                       "1/dt; default every tick")
    delay: int = Field(0, ge=0, description="[ticks] a sample taken at tick n is delivered at tick n + delay")
    seed: int = Field(0, description="the noise of tick n is a pure function of (seed, name, n)")

    @field_validator("sigma")
    @classmethod
    def _sigma(cls, v):
        return _positive(v)


class ForceSensorSpec(_SensorBase):
    """The force sensor of the force constraints (one reading per force row,
    F_m for the force law and for estimators): noise ``sigma`` and the
    first-order filter of ``simulation.force_sensor``, at ``rate`` with
    ``delay`` (zero-order hold between samples). It replaces
    ``simulation.force_sensor``."""

    kind: Literal["force"]
    filter_time_constant: float = Field(0.0, ge=0, description="first-order filter [s]; 0 = none")


class DistanceSensorSpec(_SensorBase):
    """A range sensor (laser) at ``feature``, along the feature's +z axis:
    the distance [m] to the first real surface hit among ``targets`` (every
    world-anchored object with a shape when empty), or no return (NaN) when
    nothing is hit within [min_range, max_range]."""

    kind: Literal["distance"]
    feature: str
    min_range: float = Field(0.0, ge=0, description="[m]")
    max_range: float = Field(2.0, gt=0, description="[m]")
    targets: list[str] = Field(default_factory=list, description="objects the beam can hit; empty = all")

    @model_validator(mode="after")
    def _range(self):
        if self.max_range <= self.min_range:
            raise ValueError(f"max_range ({self.max_range}) must be > min_range ({self.min_range})")
        return self


class PoseSensorSpec(_SensorBase):
    """A camera or tracker: ``coords`` of the pose of ``f2`` (e.g. a marker
    on a workpiece) relative to ``f1`` (e.g. the camera on the wrist), in
    the pose chart (x y z [m], ZYX angles alpha beta gamma [rad])."""

    kind: Literal["pose"]
    f1: str = Field(description="the sensor's frame (camera)")
    f2: str = Field(description="the observed feature (marker)")
    coords: list[str] = Field(min_length=1)

    @field_validator("coords")
    @classmethod
    def _coords(cls, v):
        bad = [c for c in v if c not in POSE_SENSOR_COORDS]
        if bad:
            raise ValueError(f"unknown coordinates {bad}; a pose sensor measures {', '.join(POSE_SENSOR_COORDS)}")
        if len(set(v)) != len(v):
            raise ValueError(f"coordinates must be distinct, got {v}")
        return v


SENSOR_KINDS = ("force", "distance", "pose")


def _sensor_kind(v) -> str | None:
    kind = v.get("kind") if isinstance(v, dict) else getattr(v, "kind", None)
    return f"{kind}_sensor" if kind in SENSOR_KINDS else None


SensorSpec = Annotated[Union[Annotated[ForceSensorSpec, Tag("force_sensor")],
                             Annotated[DistanceSensorSpec, Tag("distance_sensor")],
                             Annotated[PoseSensorSpec, Tag("pose_sensor")]],
                       Discriminator(_sensor_kind, custom_error_type="sensor_kind",
                                     custom_error_message=f"'kind' must be one of {', '.join(SENSOR_KINDS)}")]
"""One sensor, by ``kind``. (The union's tags are '<kind>_sensor', so that a JSON path
never confuses a sensor kind with a field called 'force' or 'pose'.)"""

SENSING_TAGS = frozenset({"force_sensor", "distance_sensor", "pose_sensor", "constant_velocity"})
"""Tags of the discriminated unions of this module (dropped from JSON paths)."""


# --------------------------------------------------------------------------- uncertainties, estimators


class UncertaintySpec(_Model):
    """Uncertainty coordinates chi_u of ``object``'s pose (any subset of x y z
    roll pitch yaw, plus radius for a cylinder or sphere), with a Gaussian
    prior N(mean, sigma^2) and a process model:

    - ``constant``: chi' = 0 (plus ``process_noise`` as a random walk if > 0);
    - ``random_walk``: chi' = w, E[w w^T] = diag(process_noise^2) [unit^2/s];
    - ``constant_velocity``: chi'' = w, E[w w^T] = diag(process_noise^2) [unit^2/s^3],
      the rate chi' is estimated too (prior N(rate_mean, rate_sigma^2)) and the
      controller adds the feedforward -J_u chi_u_hat'.
    """

    name: Name
    object: str
    coords: list[str] = Field(min_length=1)
    sigma: Scalars = Field(description="prior standard deviation per coordinate [m, rad]")
    mean: Scalars = Field(0.0, description="prior mean [m, rad]: where the controller starts")
    model: Literal["constant", "random_walk", "constant_velocity"] = "constant"
    process_noise: Scalars = Field(0.0, description="[unit/sqrt(s)] random walk, [unit/s/sqrt(s)] constant velocity")
    rate_sigma: Scalars = Field(0.1, description="constant_velocity: prior standard deviation of the rate [unit/s]")
    rate_mean: Scalars = Field(0.0, description="constant_velocity: prior mean of the rate [unit/s]")

    @field_validator("coords")
    @classmethod
    def _coords(cls, v):
        bad = [c for c in v if c not in UNCERTAINTY_COORDS]
        if bad:
            raise ValueError(f"unknown coordinates {bad}; known: {', '.join(UNCERTAINTY_COORDS)}")
        if len(set(v)) != len(v):
            raise ValueError(f"coordinates must be distinct, got {v}")
        return v

    @field_validator("sigma", "rate_sigma")
    @classmethod
    def _sigma(cls, v):
        return _positive(v)

    @field_validator("process_noise")
    @classmethod
    def _noise(cls, v):
        return _nonnegative(v)


class EstimatorSpec(_Model):
    """An extended Kalman filter over ``uncertainties`` fusing ``sensors``:
    one prediction per tick, one update with every delivered sample stacked.
    Measurement equations and their Jacobians w.r.t. chi_u come from the same
    kinematics as J_Z (twist closure). ``feedforward`` adds -J_u chi_u_hat'
    to the constraints that depend on a constant-velocity uncertainty."""

    name: Name
    uncertainties: list[str] = Field(min_length=1)
    sensors: list[str] = Field(min_length=1)
    feedforward: bool = True
    enabled: bool = Field(True, description="false: the uncertain objects stay at the prior mean (no estimation)")
    rate: float | None = Field(None, gt=0, description="updates per second [Hz], a divisor of the control rate: "
                                                       "the samples delivered at its ticks are fused; default "
                                                       "every tick (the prediction always runs every tick)")
    force_gate: float | None = Field(None, gt=0, description="[N] force readings below this are not in contact and "
                                                             "not used; default 5 sigma of the force sensor")
    innovation_gate: float | None = Field(None, gt=0, description="reject a sensor's sample whose normalised "
                                                                  "innovation squared exceeds this (chi-square); "
                                                                  "None = keep all")
    max_sigma_factor: float = Field(1e3, gt=1, description="diverged when a standard deviation exceeds this "
                                                           "many prior sigmas")
    iterations: int = Field(1, ge=1, le=10, description="measurement updates relinearised at the new estimate "
                                                        "(iterated EKF: Gauss-Newton on the readings); 1 = the "
                                                        "plain EKF. More help while the prior is far off and the "
                                                        "readings are nonlinear in chi_u (a first contact)")


# --------------------------------------------------------------------------- reference checks


def object_root(spec: TaskSpec, index: int) -> str:
    """The frame an object's chain of parents ends at: 'world' or '<robot>/<frame>'."""
    names = {o.name: o for o in spec.objects}
    o, seen = spec.objects[index], set()
    while o.parent in names and o.parent not in seen:
        seen.add(o.parent)
        o = names[o.parent]
    return o.parent



def sensor_labels(spec: TaskSpec, s) -> list[str]:
    if s.kind == "force":
        return [f"{c.name}.{x}" if len(c.coords) > 1 else c.name
                for c in spec.constraints if c.kind == "force" and c.enabled for x in c.coords]
    if s.kind == "distance":
        return ["range"]
    return list(s.coords)


__all__ = ["ANGULAR_COORDS", "ConstantVelocityMotion", "DistanceSensorSpec", "EstimatorSpec", "ForceSensorSpec",
           "POSE_COORDS", "POSE_SENSOR_COORDS", "PoseSensorSpec", "SENSING_TAGS", "SENSOR_KINDS", "SHAPE_COORDS", "SensorSpec",
           "SineMotion", "TruthSpec", "UNCERTAINTY_COORDS", "UncertaintySpec", "object_root", "sensor_labels"]
