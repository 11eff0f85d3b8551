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

The models live here, but for the sensor kinds' own (each in its file under
``sensing/``, subclassing :class:`SensorSpec`); :mod:`.checks.sensing`
checks the names they refer to.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, ClassVar, Literal, Union

from pydantic import Field, field_validator

from .base import Name, Scalars, Vec3, _Model, coordinates
from .errors import Issue
from .geometry import Pose, Shape
from .registry import ESTIMATORS, LAWS, PROCESS_MODELS

if TYPE_CHECKING:
    from .task import TaskSpec

POSE_COORDS = ("x", "y", "z", "roll", "pitch", "yaw")
"""The uncertainty coordinates of an object's pose, in the order of chi."""
SHAPE_COORDS = ("radius",)
"""Uncertainty coordinates of a shape (cylinders and spheres)."""
UNCERTAINTY_COORDS = POSE_COORDS + SHAPE_COORDS
ANGULAR_COORDS = frozenset({"roll", "pitch", "yaw"})

def _as_list(v) -> list[float]:
    return list(v) if isinstance(v, list) else [v]


MAX_SIGMA = 1e6
"""[unit] the largest standard deviation (of a prior, a sensor, a process) a file may give: its
square (the filter's variance) and everything made of it stay finite"""


def positive(v, what: str = f"must be > 0 and <= {MAX_SIGMA:g}"):
    if any(not (0 < x <= MAX_SIGMA) for x in _as_list(v)):
        raise ValueError(what if not isinstance(v, list) else f"{what} (got {v})")
    return v


def _within(v, what: str):
    """A truth motion's numbers: finite and within +-MAX_SIGMA (1e300 m/s would overflow every pose)."""
    if any(not (abs(x) <= MAX_SIGMA) for x in v):
        raise ValueError(f"{what} must be within +-{MAX_SIGMA:g} (got {list(v)})")
    return v


def nonnegative(v):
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
        nonnegative(list(v))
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
MOTION_TAGS = frozenset({"constant_velocity", "sine"})
"""tags of the motion union (dropped from JSON paths)"""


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


class SensorSpec(_Model):
    """What every sensor of ``sensors[]`` has; a sensor kind's model subclasses
    it with ``kind: Literal["<kind>"]`` and its own fields, and says what it
    reads and what it refers to (the methods below). The kinds are registered
    (:func:`taskspec.solver.sensing.register_sensor`); ``sensors[]`` accepts
    every registered kind."""

    name: Name
    sigma: Scalars = Field(description="standard deviation of the Gaussian noise per reading "
                                       "[N, m or rad]; also the estimator's measurement noise")
    rate: float | None = Field(None, gt=0, description="samples per second [Hz], a divisor of the control rate "
                                                       "1/dt; default every tick")
    delay: int = Field(0, ge=0, description="[ticks] a sample taken at tick n is delivered at tick n + delay")
    seed: int = Field(0, description="the noise of tick n is a pure function of (seed, name, n)")

    measures_force: ClassVar[bool] = False
    """its readings are forces [N] (the force constraints' F_m), not coordinates"""

    @field_validator("sigma")
    @classmethod
    def _sigma(cls, v):
        return positive(v)

    def readings(self, task: TaskSpec) -> list[str]:
        """The name of each reading, in order (the log's columns of ``S/<name>/y``)."""
        raise NotImplementedError

    def check(self, task: TaskSpec, path: str) -> list[Issue]:
        """What this sensor refers to that pydantic cannot see (features, objects, sizes), with JSON paths."""
        return []

    def check_measured(self, task: TaskSpec, constraint, path: str) -> list[Issue]:
        """Whether this sensor can give the coordinates of ``constraint`` (its ``measured_by``)."""
        return [Issue(path, f"a {self.kind} sensor does not measure the coordinates of a constraint")]

    def reading_of(self, coordinate: str) -> int:
        """Which reading gives a measured_by constraint's ``coordinate``."""
        raise NotImplementedError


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
    model: str = Field("constant", description="the process model: 'constant', 'random_walk', "
                                               "'constant_velocity', or any registered one")
    process_noise: Scalars = Field(0.0, description="[unit/sqrt(s)] random walk, [unit/s/sqrt(s)] constant velocity")
    rate_sigma: Scalars = Field(0.1, description="constant_velocity: prior standard deviation of the rate [unit/s]")
    rate_mean: Scalars = Field(0.0, description="constant_velocity: prior mean of the rate [unit/s]")

    @field_validator("coords")
    @classmethod
    def _coords(cls, v):
        return coordinates(v, UNCERTAINTY_COORDS)

    @field_validator("sigma", "rate_sigma")
    @classmethod
    def _sigma(cls, v):
        return positive(v)

    @field_validator("process_noise")
    @classmethod
    def _noise(cls, v):
        return nonnegative(v)

    @field_validator("model")
    @classmethod
    def _model(cls, v):
        return PROCESS_MODELS.known(v)

    @property
    def has_rate(self) -> bool:
        """Its process model estimates the rate chi' too (and the feedforward -J_u chi_hat' uses it)."""
        return PROCESS_MODELS.lookup(self.model).has_rate


class EstimatorSpec(_Model):
    """An estimator over ``uncertainties`` fusing ``sensors`` (``algorithm``:
    the extended Kalman filter by default, or any registered one): one
    prediction per tick, one update with every delivered sample stacked.
    Measurement equations and their Jacobians w.r.t. chi_u come from the same
    kinematics as J_Z (twist closure). ``feedforward`` adds -J_u chi_u_hat'
    to the constraints that depend on a constant-velocity uncertainty."""

    name: Name
    algorithm: str = Field("ekf", description="'ekf' (the extended Kalman filter, iterated with `iterations`), or "
                                              "any registered estimator algorithm")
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

    @field_validator("algorithm")
    @classmethod
    def _algorithm(cls, v):
        return ESTIMATORS.known(v)


# --------------------------------------------------------------------------- reference checks


def force_rows(spec: TaskSpec) -> list[tuple[object, str]]:
    """(constraint, coordinate) of every force row of the task, in row order: the enabled
    constraints whose law is a force law (F = k sign z), each of its coordinates."""
    return [(c, x) for c in spec.constraints if c.enabled and getattr(LAWS.get(c.kind), "force", False)
            for x in c.coords]


def object_root(spec: TaskSpec, index: int) -> str:
    """The frame an object's chain of parents ends at: 'world' or '<robot>/<frame>'."""
    names = {o.name: o for o in spec.objects}
    o, seen = spec.objects[index], set()
    while o.parent in names and o.parent not in seen:
        seen.add(o.parent)
        o = names[o.parent]
    return o.parent




__all__ = ["ANGULAR_COORDS", "ConstantVelocityMotion", "EstimatorSpec", "MOTION_TAGS", "POSE_COORDS",
           "SHAPE_COORDS", "SensorSpec", "SineMotion", "TruthSpec", "UNCERTAINTY_COORDS", "UncertaintySpec",
           "force_rows", "nonnegative", "object_root", "positive"]
