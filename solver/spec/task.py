"""The task model: one JSON document describing a constraint-based task.

The vocabulary follows De Schutter et al. (2007): *object frames* are attached
to the world or to a robot frame; *feature frames* are attached to objects;
a *constraint* relates two features f1 and f2 and constrains coordinates of
the pose of f2 relative to f1:

    x, y, z              position of f2's origin expressed in f1 [m]
    alpha, beta, gamma   ZYX Euler angles of R = R_f1^T R_f2, i.e.
                         R = Rz(alpha) Ry(beta) Rx(gamma)            [rad]

(the angles of the paper's eq. (6)). A geometric constraint asks
``z = z_d(t)`` (or an inequality); a force constraint asks ``F = F_d(t)`` with
``F = k * sign * z`` through the local contact stiffness k (eq. 11).

Units everywhere: metres, radians, seconds, newtons.

Validation happens in two steps, both reporting JSON paths such as
``constraints[2].target.period``: pydantic checks each value, then
:func:`check_references` checks names that refer to one another.
"""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import Field, field_validator

from .assets import check_project_path
from .base import (COORDINATES, FORMAT_VERSION, MAX_GAIN, MAX_PRIORITY, MAX_PRIORITY_LEVELS, MAX_SEED,
                   MAX_STIFFNESS, MAX_TICKS, MAX_TIME, MAX_TRANSITIONS, MIN_DT, MIN_STIFFNESS, Colour, Name, Scalars,
                   Size, Value, _Model, check_weights, short as _short)
from .geometry import IDENTITY, Pose, Shape
from .phases import Phase, Transition
from .profiles import Profile
from .kinds import retype, tagged_union
from .plant import PlantSpec
from .registry import MONITORS, PLANTS, SENSORS
from .sensing import EstimatorSpec, SensorSpec, TruthSpec, UncertaintySpec

_ROBOT_NAME = re.compile(r"[A-Za-z0-9_.\-]{1,128}")

# --------------------------------------------------------------------------- robots



class CollisionSpec(_Model):
    """The distance bounds of a collision constraint (kind 'collision'): d >= d_safe between two bodies,
    held by the velocity damper ``d' >= -xi (d - d_hold) / (d_influence - d_hold)`` on the ``rows``
    closest points within ``d_influence`` (none there: no row), d_hold = d_safe + min(2 mm, a quarter of
    the band) (see taskspec.solver.control.laws.collision)."""

    d_safe: float = Field(0.02, ge=0, le=10, description="[m] the distance kept between the bodies")
    d_influence: float = Field(0.1, gt=0, le=10, description="[m] a geometry pair gets a row only closer than this")
    xi: float = Field(0.5, gt=0, le=MAX_GAIN, description="[m/s] the approach speed allowed at d_influence "
                                                         "(0 at d_safe)")
    rows: int = Field(1, ge=1, le=64, description="how many of the closest geometry pairs are held each tick")
    hard: bool = Field(False, description="a hard row of every priority level (never relaxed, like the joint "
                                          "limits) instead of an inequality of its own level")


class RobotSpec(_Model):
    """One robot. Several robots are appended into one Pinocchio model; their
    joint and frame names are prefixed ``<name>/``."""

    name: Name
    source: str = Field(
        description="'example-robot-data:<robot>' or a URDF path relative to the project (under assets/)"
    )
    base: Literal["fixed", "free-flyer", "planar"] = Field(
        "fixed", description="'fixed'; 'free-flyer' (6 DOF root joint); 'planar' (a mobile base: x, y, yaw joints "
                             "in the x-y plane of base_pose)")
    mount: str = Field("world", description="'world' or '<robot>/<frame>' the base is fixed to")
    base_pose: Pose = IDENTITY
    reference: str | None = Field(
        None, description="SRDF reference configuration to start from (e.g. 'half_sitting')"
    )
    initial_q: dict[str, Value] = Field(
        default_factory=dict, description="joint name -> initial position [rad or m]"
    )
    locked_joints: list[str] = Field(
        default_factory=list, description="joints removed from the model, held at their initial value"
    )
    self_collision: bool | CollisionSpec = Field(
        False, description="true (or collision settings): a collision constraint '<name>_self_collision' on every "
                           "link pair its SRDF does not disable (default rows 8)")

    @field_validator("source")
    @classmethod
    def _source(cls, v: str):
        if v.startswith("example-robot-data:"):
            name = v.split(":", 1)[1]
            if not name:
                raise ValueError("name the robot, e.g. 'example-robot-data:panda'")
            if not _ROBOT_NAME.fullmatch(name):
                raise ValueError(f"'{_short(name)}' is not a robot name (letters, digits, '_', '-', '.')")
        elif not v.endswith(".urdf"):
            raise ValueError(f"'{_short(v)}' is neither 'example-robot-data:<robot>' nor a .urdf path")
        else:
            check_project_path(v)
        return v



class ObjectSpec(_Model):
    """An object frame {obj}, fixed to the world, to a robot frame, or to an
    object listed before it (then they move together: truth, estimates)."""

    name: Name
    parent: str = Field("world", description="'world', '<robot>/<frame>', or an object listed before")
    pose: Pose = IDENTITY
    shape: Shape | None = None
    color: tuple[Colour, Colour, Colour] = (0.6, 0.6, 0.65)
    truth: TruthSpec | None = Field(None, description="the simulated real pose and shape (spec_sensing)")
    solid: bool = Field(False, description="a rigid body on a physics plant (MuJoCo): the robots collide with its "
                                           "shape; false (the default): a marker, drawn and seen by sensors only")
    friction: float = Field(0.3, ge=0, le=10, description="Coulomb friction coefficient of its surface on a physics "
                                                          "plant (the contacted surface of a force constraint on f1's "
                                                          "object, a solid)")


# --------------------------------------------------------------------------- features


class FeatureSpec(_Model):
    """A feature frame {f}, fixed to an object: pose relative to {obj}."""

    name: Name
    object: str
    pose: Pose = IDENTITY


# --------------------------------------------------------------------------- constraints


class ForceSpec(_Model):
    """Force through a local stiffness (paper III): F = k * sign * z, with the
    contact at z = 0. ``sign = -1`` (default) means the surface normal is +z of
    f1 and pushing (decreasing z) increases the force. With a ``damping`` c
    (paper IV, remark (iii)): F = sign * (k z + c zdot)."""

    stiffness: Scalars | list[list[float]] = Field(
        description="model stiffness k [N/m, or N m/rad for an angle]; for kind 'compliant' a symmetric "
                    "positive-definite matrix: k x k in the coordinates, or 6 x 6 at f2 (frame 'f2')")
    sign: Literal[-1, 1] = -1
    frame: Literal["coords", "f2"] = Field(
        "coords", description="kind 'compliant': the basis of the stiffness matrix, 'coords' (the constraint's "
                              "coordinates: F = K pen) or 'f2' (the tool mount's 6 x 6 stiffness at f2's origin in "
                              "f2's axes, on (v, omega))")
    damping: Scalars = Field(0.0, description="model contact damping c [N s/m, or N m s/rad for an angle], >= 0, "
                                              "one per coordinate or one for all; 0 = a pure stiffness")


class ConstraintSpec(_Model):
    """Constrains ``coords`` of the pose of f2 relative to f1.

    Velocity-resolved control (eqs. 13-15) turns it into rows of
    ``J_Z qdot = zdot_ff + K_P (z_d - z)``; a force constraint into
    ``J_Z qdot = (Fdot_ff + K_PF (F_d - F_m)) / (k sign)``.
    """

    name: Name
    f1: str
    f2: str
    chart: str = Field(
        "pose", description="how the pose of f2 in f1 becomes coordinates: 'pose' (x y z alpha beta gamma), "
                            "'distance' (point line plane), 'cylindrical' (r theta z), 'spherical' "
                            "(r azimuth elevation), 'rotation' (rx ry rz, the rotation vector log(R1^T R2): no "
                            "singularity at beta = +-pi/2), 'pose6' (x y z rx ry rz), or any registered chart",
    )
    coords: list[str] = Field(min_length=1, description="coordinates of the chart that are constrained")
    kind: str = Field("geometric", description="the law that turns it into QP rows: 'geometric', 'force', "
                                               "'compliant' (a rigid contact through a compliant mount's stiffness "
                                               "matrix), 'collision', or any registered law")
    relation: Literal["=", "<=", ">=", "range"] = "="
    target: Profile | None = Field(
        None, description="z_d(t) [m, rad], or F_d(t) [N] for a force constraint; on the 'rotation' and 'pose6' "
                          "charts rx ry rz are a rotation vector [rad] (axis in f1 times angle), not rpy"
    )
    lower: Profile | None = Field(None, description="lower bound for relation 'range'")
    upper: Profile | None = Field(None, description="upper bound for relation 'range'")
    gain: float = Field(10.0, ge=0, le=MAX_GAIN,
                        description="K_P (or K_PF for force) [1/s; 1/s^2 in acceleration and torque modes]")
    gain_d: float | None = Field(None, ge=0, le=MAX_GAIN,
                                 description="K_D [1/s] (acceleration mode); default 2 sqrt(K_P)")
    weight: Scalars = Field(1.0, description="task-space weight of each row (conflict resolution)")
    priority: int = Field(0, ge=0, le=MAX_PRIORITY, description="0 is the highest")
    max_rate: float | None = Field(
        None, gt=0, le=MAX_GAIN, description="clamp on |commanded zdot| [m/s or rad/s], e.g. a contact approach speed"
    )
    force: ForceSpec | None = None
    collision: CollisionSpec | None = Field(None, description="kind 'collision': f1 and f2 name bodies ('<robot>', "
                                                              "'<robot>/<link>' or an object with a shape)")
    measured_by: str | None = Field(None, description="a sensor giving z_m (distance, pose) or F_m (force) "
                                                      "instead of the model")
    enabled: bool = True

    @field_validator("coords")
    @classmethod
    def _unique(cls, v):
        if len(set(v)) != len(v):
            raise ValueError(f"coordinates must be distinct, got {v}")
        return v

    @field_validator("weight")
    @classmethod
    def _weights(cls, v):
        return check_weights(v)


# --------------------------------------------------------------------------- posture, control


class PostureSpec(_Model):
    """Redundancy resolution in joint space (paper V): rows
    ``W_q^(1/2) qdot = W_q^(1/2) K (q_rest - q)`` with weight ``weight``.

    ``priority`` None puts them in a level of their own below every
    constraint, so they never bias a constraint."""

    weight: float = Field(1.0, ge=0, le=MAX_GAIN)
    gain: float = Field(1.0, ge=0, le=MAX_GAIN, description="[1/s] (K_P, [1/s^2], in acceleration and torque modes)")
    gain_d: float | None = Field(None, ge=0, le=MAX_GAIN,
                                 description="K_D [1/s] (acceleration and torque modes); default 2 sqrt(K_P)")
    rest: dict[str, Value] = Field(
        default_factory=dict, description="'<robot>/<joint>' -> rest position; default: initial q"
    )
    joint_weights: dict[str, Annotated[float, Field(le=MAX_GAIN)]] = Field(
        default_factory=dict, description="'<robot>/<joint>' -> W_q diagonal entry (default 1)"
    )
    priority: int | None = Field(None, ge=0, le=MAX_PRIORITY)


class ControlSpec(_Model):
    """How the constraints become joint commands (paper IV).

    ``velocity``: the QP's unknowns are joint velocities (eqs. 13-15), the
    robot tracks them exactly. ``acceleration``: joint accelerations (eqs.
    16-20), integrated twice. ``torque``: joint accelerations with torque
    limits, turned into torques by inverse dynamics (tau = M qddot + h,
    eq. 21) and simulated by forward dynamics (``pin.aba``)."""

    mode: str = Field("velocity", description="'velocity', 'acceleration', 'torque', or any registered mode")
    dt: float = Field(1e-3, ge=MIN_DT, le=0.1, description="control period [s]")
    duration: float = Field(10.0, gt=0, le=MAX_TIME, description="[s]")
    max_ticks: int = Field(
        MAX_TICKS, ge=1, le=1_000_000_000,
        description="the longest run, in ticks (duration / dt), this file may ask for; `taskspec run --max-ticks` "
                    "overrides it",
    )
    max_priority_levels: int = Field(
        MAX_PRIORITY_LEVELS, ge=1, le=10_000,
        description="the most distinct priority levels (constraints, phase overrides, posture) this file may use; "
                    "each is a QP every tick",
    )
    max_transitions: int = Field(
        MAX_TRANSITIONS, ge=1, le=1_000_000,
        description="the most entries `transitions` may list (each is a monitor evaluated every tick)",
    )
    solver: str = Field("piqp", description="any qpsolvers backend; 'piqp' is called directly")
    damping: float = Field(1e-6, ge=0, le=MAX_GAIN, description="Tikhonov term per level, W_q weighted")
    lm_damping: float = Field(
        0.1, ge=0, le=MAX_GAIN,
        description="Levenberg-Marquardt term [1/m^2, 1/rad^2]: each level adds lm_damping * |its weighted "
                    "error|^2 to its Tikhonov term, so unreachable targets do not drive large velocities",
    )
    limit_gain: float = Field(
        0.5, gt=0, le=1, description="fraction of the distance to a position limit allowed per tick"
    )
    velocity_scale: float = Field(1.0, gt=0, le=1, description="fraction of URDF velocity limits")
    acceleration_limit: float = Field(
        30.0, gt=0, le=MAX_GAIN, description="joint acceleration bound [rad/s^2, m/s^2] (acceleration and torque modes)"
    )
    torque_scale: float = Field(1.0, gt=0, le=1, description="fraction of URDF effort limits (torque mode)")
    shortcut: bool = Field(
        True,
        description="solve a level in closed form when no bound or inequality is active (same optimum)",
    )


# --------------------------------------------------------------------------- simulation


class Opening(_Model):
    """A circular opening in a real contact surface (a hole in a plate): where
    f2's origin, seen in f1's frame, lies within ``radius`` of ``center`` in
    f1's x-y plane, there is no surface and F_true = 0. For a force row on the
    pose chart's z (the surface is f1's x-y plane at ``offset``)."""

    center: tuple[Value, Value] = Field((0.0, 0.0), description="x, y of the opening's axis in f1 [m]")
    radius: Size = Field(description="[m] how far from the axis f2's origin may be and still fall in (hole less peg)")


class ContactSim(_Model):
    """The simulated environment of a force constraint (truth, not model):
    F_true = k_real * max(0, sign * (z - offset)), zero over an ``opening``;
    with a damping c_real, max(0, k_real pen + c_real pen') while in contact
    (pen = sign * (z - offset) > 0)."""

    stiffness: float | None = Field(None, ge=MIN_STIFFNESS, le=MAX_STIFFNESS, description="k_real [N/m]; default the model's")
    damping: float | None = Field(None, ge=0, le=MAX_STIFFNESS,
                                  description="c_real [N s/m, or N m s/rad]; default the model's force.damping")
    matrix: list[list[float]] | None = Field(None, description="kind 'compliant': the real mount's stiffness "
                                                                "matrix, in the model's force.frame; default the model's")
    offset: Value = Field(0.0, description="real surface position along the coordinate [m]")
    opening: Opening | None = Field(None, description="a hole in the real surface (no contact over it)")


class ForceSensorSim(_Model):
    """The implicit force sensor of a task without a force sensor in ``sensors``: Gaussian noise, a first-order
    filter and the seed of its noise (``simulation.force_sensor``)."""

    noise_std: float = Field(0.0, ge=0, le=MAX_GAIN, description="Gaussian noise [N]")
    filter_time_constant: float = Field(0.0, ge=0, le=MAX_TIME, description="first-order filter [s]; 0 = none")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="of the noise generator (numpy needs >= 0)")


class SimulationSpec(_Model):
    """The simulated world where it differs from the model: the real contacts of force constraints, the
    implicit force sensor."""

    contacts: dict[str, ContactSim] = Field(
        default_factory=dict, description="force constraint name -> real environment"
    )
    force_sensor: ForceSensorSim = ForceSensorSim()


# --------------------------------------------------------------------------- task



class TaskSpec(_Model):
    """One task: robots, object and feature frames, constraints, posture, control settings, the simulated
    world, phases and transitions, sensors, uncertainties and estimators (one JSON document, ``format`` 1).
    Build one from :mod:`taskspec.solver.model` objects or read one with :func:`taskspec.solver.load_task`;
    :func:`taskspec.solver.validate` checks the references between its parts."""

    format: int
    name: str = Field("task", max_length=200)
    description: str = ""
    robots: list[RobotSpec] = Field(default_factory=list)
    objects: list[ObjectSpec] = Field(default_factory=list)
    features: list[FeatureSpec] = Field(default_factory=list)
    constraints: list[ConstraintSpec] = Field(default_factory=list)
    posture: PostureSpec = PostureSpec()
    control: ControlSpec = ControlSpec()
    simulation: SimulationSpec = SimulationSpec()
    phases: list[Phase] = Field(default_factory=list, description="task phases (see spec_phases); none: one phase")
    transitions: list[Transition] = Field(default_factory=list)
    sensors: list[SensorSpec] = Field(default_factory=list, description="force, distance, pose, or any registered "
                                                                      "sensor kind")
    uncertainties: list[UncertaintySpec] = Field(default_factory=list, description="uncertainty coordinates chi_u")
    estimators: list[EstimatorSpec] = Field(default_factory=list, description="EKFs over uncertainties")
    plant: PlantSpec | None = Field(None, description="what runs the task: 'kinematic' (the default: the model as "
                                                      "the world), 'mujoco' (rigid-body physics), or any registered "
                                                      "plant")

    @field_validator("format")
    @classmethod
    def _format(cls, v):
        if v != FORMAT_VERSION:
            raise ValueError(f"unsupported format {v}; this version reads format {FORMAT_VERSION}")
        return v


# --------------------------------------------------------------------------- the kinds' unions


def _sensor_kinds() -> None:
    """sensors[]: one of the registered sensor kinds (tags '<kind>_sensor', so that a JSON path
    never takes a sensor kind for a field called 'force' or 'pose')."""
    kinds = {kind: model.spec for kind, model in SENSORS.items()}
    retype([(TaskSpec, "sensors", list[tagged_union(kinds, "kind", "{}_sensor", "sensor")])])


def _monitor_kinds() -> None:
    """A transition's when, and the monitors inside a combinator: one of the registered monitor kinds."""
    union = tagged_union({t: kind.spec for t, kind in MONITORS.items()}, "type", "{}", "monitor")
    nested = [(kind.spec, field, list[union]) for kind in MONITORS.values() for field in kind.nested]
    retype(nested + [(Transition, "when", union)], dependents=(TaskSpec,))


def _plant_kinds() -> None:
    """plant: one of the registered plants' models (or none: the kinematic plant)."""
    union = tagged_union({name: plant.spec for name, plant in PLANTS.items()}, "type", "{}_plant", "plant",
                         optional=True)
    retype([(TaskSpec, "plant", union)])


SENSORS.on_change(_sensor_kinds)
PLANTS.on_change(_plant_kinds)
MONITORS.on_change(_monitor_kinds)
