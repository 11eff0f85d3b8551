"""Compile a :class:`TaskSpec` into flat arrays the control tick can use.

Everything that does not change from tick to tick is resolved here: frame
names to joint indices, feature offsets, row indices, profiles, weights,
level structure. The hot loop then touches only numpy arrays.

Features are attached to a joint of the model with a constant offset

    oMf = oMi[joint] * (frame placement * object pose * feature pose)

and each robot-attached feature becomes an OP frame ``feature:<name>`` of a
copy of the (cached) robot model, so Pinocchio computes its placement and
Jacobian. Recompiling after a GUI drag costs milliseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .charts import Chart, get_chart
from .compliance import Mount
from .collision import COLLISION_CHART, CompiledCollision, compile_collision, row_coords, self_collision_constraints
from ..spec.errors import Issue, TaskError, did_you_mean
from ..spec.registry import LAWS, MODES
from ..spec.relations import RELATIONS
from .gains import default_kd
from .poses import pose_to_se3
from .profiles import CompiledProfile, compile_profile
from .robots import RobotSystem, build_system, joint_limits
from .robots.catalog import located_robots
from ..spec.task import TaskSpec
from ..spec.checks import check_references





@dataclass
class CompiledFeature:
    name: str
    joint: int
    """parent joint index in the model; 0 (universe) for world-fixed features"""
    R_off: np.ndarray
    p_off: np.ndarray
    frame_id: int | None = None
    """an OP frame 'feature:<name>' in the compiled model (robot-attached features):
    Pinocchio then gives its placement and Jacobian in one C++ call each"""
    com_root: int | None = None
    """on an object whose parent is '<robot>/@com': the feature follows the centre
    of mass of the subtree of this joint (the robot's root joint), with world
    axes: p = c(q) + p_off, R = R_off, J_v = J_com, J_w = 0"""


@dataclass
class CompiledConstraint:
    name: str
    f1: int
    f2: int
    chart: Chart
    coords: list[str]
    sel: np.ndarray
    """indices into the chart's coordinates"""
    rows: slice
    """this constraint's rows in the task's flat row arrays"""
    angular: np.ndarray
    any_angular: bool
    relation: int
    kind: str
    target: CompiledProfile | None
    lower: CompiledProfile | None
    upper: CompiledProfile | None
    gain: float
    gain_d: float
    weight: np.ndarray
    priority: int
    max_rate: float
    k: np.ndarray | None = None
    """[N/m, N m/rad] the model stiffness per row of a force constraint (> 0)"""
    sign: np.ndarray | None = None
    """+-1 per row: F = k sign z (sign -1, the default: pushing along -z of f1 increases the force)"""
    k_real: np.ndarray | None = None
    damping: np.ndarray | None = None
    """[N s/m, N m s/rad] the model damping c per row of a force constraint (>= 0): F = sign (k z + c zdot)"""
    damping_real: np.ndarray | None = None
    """[N s/m, N m s/rad] the real contact's damping per row (simulation.contacts.<name>.damping; default c)"""
    offset: float = 0.0
    force_slice: slice | None = None
    """rows in the flat force arrays"""
    opening: tuple[float, float, float] | None = None
    """(x, y, radius) [m] of a hole in the real surface, in f1 (simulation.contacts.<name>.opening)"""
    mount: Mount | None = None
    """a compliant contact's stiffness matrix (kind 'compliant', :mod:`.compliance`): the model's"""
    mount_real: Mount | None = None
    """the real mount (simulation.contacts.<name>.matrix; default the model's)"""

    @property
    def ksign(self) -> np.ndarray:
        """k sign per row of a force constraint: F = (k sign) z, the one place the sign meets the stiffness."""
        return self.k * self.sign


@dataclass
class Level:
    priority: int
    rows: np.ndarray
    """flat row indices of this level's constraints"""
    posture: bool


@dataclass
class CompiledTask:
    spec: TaskSpec
    system: RobotSystem
    model: pin.Model
    features: list[CompiledFeature]
    feature_index: dict[str, int]
    constraints: list[CompiledConstraint]
    levels: list[Level]
    n_rows: int
    n_force: int
    q0: np.ndarray
    q_rest: np.ndarray
    w_q: np.ndarray
    """joint-space weights W_q (diagonal, per velocity coordinate)"""
    q_lower: np.ndarray
    q_upper: np.ndarray
    q_index: np.ndarray
    v_max: np.ndarray
    dt: float
    mode: type
    """the control mode's class (``control.mode`` resolved once, here): build one per run with ``task.mode(task)``"""
    row_constraint: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    collision: CompiledCollision | None = None
    """the geometry pairs of the collision constraints (None: the task has none)"""

    @property
    def nv(self) -> int:
        return self.model.nv

    def constraint(self, name: str) -> CompiledConstraint:
        """The compiled constraint ``name`` (KeyError if it is not enabled or not there)."""
        for c in self.constraints:
            if c.name == name:
                return c
        raise KeyError(name)


def build_levels(constraints: list[CompiledConstraint], posture_priority: int | None) -> list[Level]:
    """One level per distinct priority, in order; the posture joins the level
    of its priority (None: a level of its own below every constraint)."""
    prios = sorted({c.priority for c in constraints})
    posture_prio = posture_priority
    if posture_prio is None:
        posture_prio = (prios[-1] + 1) if prios else 0
    levels = []
    for pr in sorted(set(prios) | {posture_prio}):
        members = [c for c in constraints if c.priority == pr]
        rows = np.concatenate([np.arange(c.rows.start, c.rows.stop) for c in members]) \
            if members else np.zeros(0, dtype=int)
        levels.append(Level(pr, rows, pr == posture_prio))
    return levels


def resolve_frame(model: pin.Model, ref: str) -> tuple[int, pin.SE3]:
    """'world' or '<robot>/<frame>' -> (parent joint, frame placement in that joint)."""
    if ref == "world":
        return 0, pin.SE3.Identity()
    if not model.existFrame(ref):
        raise KeyError(ref)
    f = model.frames[model.getFrameId(ref)]
    return f.parentJoint, f.placement


def com_root(model: pin.Model, ref: str) -> int | None:
    """For '<robot>/@com': the robot's root joint, whose subtree's centre of
    mass the frame follows (None: not a CoM reference; KeyError: no joint)."""
    robot, _, frame = ref.partition("/")
    if frame != "@com":
        return None
    roots = [j for j in range(1, model.njoints) if model.names[j].startswith(robot + "/")]
    if not roots:
        raise KeyError(ref)
    return roots[0]


def _is_matrix(v) -> bool:
    return isinstance(v, list) and bool(v) and isinstance(v[0], list)


def _vec(v, k: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return np.full(k, float(a)) if a.ndim == 0 else a.copy()


def compile_features(spec: TaskSpec, model: pin.Model) -> tuple[list[CompiledFeature], dict[str, int]]:
    objects = {o.name: (i, o) for i, o in enumerate(spec.objects)}
    parents: dict[str, tuple[int, pin.SE3]] = {}
    issues = []
    com: dict[str, int] = {}
    """object -> root joint of the robot whose centre of mass it follows"""
    for i, o in enumerate(spec.objects):
        if o.parent in parents:  # on an object listed before: they move together
            joint, M_parent = parents[o.parent]
            parents[o.name] = (joint, M_parent * pose_to_se3(o.pose))
            if o.parent in com:
                com[o.name] = com[o.parent]
            continue
        try:
            root = com_root(model, o.parent)
        except KeyError:
            issues.append(Issue(f"objects[{i}].parent", f"robot '{o.parent.partition('/')[0]}' has no joint: no "
                                                        f"centre of mass to follow"))
            continue
        if root is not None:
            com[o.name] = root
            parents[o.name] = (0, pose_to_se3(o.pose))
            continue
        try:
            joint, placement = resolve_frame(model, o.parent)
        except KeyError:
            robot = o.parent.partition("/")[0]
            frames = [f.name for f in model.frames if f.name.startswith(robot + "/")]
            hint = did_you_mean(o.parent, frames) or f" (e.g. {', '.join(frames[-4:])})"
            issues.append(Issue(f"objects[{i}].parent", f"no frame '{o.parent}'{hint}"))
            continue
        parents[o.name] = (joint, placement * pose_to_se3(o.pose))
    if issues:
        raise TaskError(issues)
    out, index = [], {}
    for f in spec.features:
        _, obj = objects[f.object]
        joint, M_obj = parents[obj.name]
        M = M_obj * pose_to_se3(f.pose)
        index[f.name] = len(out)
        out.append(CompiledFeature(f.name, joint, M.rotation.copy(), M.translation.copy(), com_root=com.get(obj.name)))
    return out, index


def _check_solver(name: str) -> None:
    if name != "piqp":
        import qpsolvers  # optional backends: only when a task names one

        if name not in qpsolvers.available_solvers:
            raise TaskError([Issue("control.solver", f"QP solver '{name}' is not installed; "
                                                     f"available: {', '.join(['piqp', *qpsolvers.available_solvers])}")])


def _force_settings(cc: CompiledConstraint, c, spec: TaskSpec, frow: int) -> None:
    """The stiffness k, its sign and the real contact (simulation.contacts) of a force constraint's rows."""
    k = len(c.coords)
    sim = spec.simulation.contacts.get(c.name)
    if _is_matrix(c.force.stiffness):  # a compliant mount (kind 'compliant'): F = K_c pen, K_c a matrix
        cc.mount = Mount(np.array(c.force.stiffness, dtype=float), c.force.frame, cc.chart, cc.sel, c.force.sign)
        cc.mount_real = Mount(np.array(sim.matrix, dtype=float), c.force.frame, cc.chart, cc.sel, c.force.sign) \
            if sim and sim.matrix else cc.mount
        I3, o3 = np.eye(3), np.zeros(3)
        ks = np.diag(cc.mount.stiffness(I3, o3, I3, o3)).copy()  # per row, for display (undeformed, aligned)
        cc.k_real = np.diag(cc.mount_real.stiffness(I3, o3, I3, o3)).copy()
    else:
        ks = _vec(c.force.stiffness, k)
        cc.k_real = np.full(k, sim.stiffness) if sim and sim.stiffness else ks.copy()
    cc.k, cc.sign = ks, np.full(k, float(c.force.sign))
    cc.damping = _vec(c.force.damping, k)
    cc.damping_real = np.full(k, float(sim.damping)) if sim and sim.damping is not None else cc.damping.copy()
    cc.offset = sim.offset if sim else 0.0
    if sim and sim.opening:
        cc.opening = (float(sim.opening.center[0]), float(sim.opening.center[1]), float(sim.opening.radius))
    cc.force_slice = slice(frow, frow + k)


def _collision_constraint(c, row: int) -> CompiledConstraint:
    """A collision constraint (its law names bodies, not features): ``collision.rows`` rows d, d_2, ...
    of d >= d_safe, filled by the collision distances (:mod:`.collision`)."""
    s = c.collision
    k = s.rows if s is not None else 1
    return CompiledConstraint(
        name=c.name, f1=-1, f2=-1, chart=COLLISION_CHART, coords=row_coords(k), sel=np.zeros(k, dtype=int),
        rows=slice(row, row + k), angular=np.zeros(k, dtype=bool), any_angular=False, relation=RELATIONS[">="],
        kind=c.kind, target=None, lower=None, upper=None, gain=c.gain, gain_d=default_kd(c.gain, c.gain_d),
        weight=_vec(c.weight, k), priority=c.priority, max_rate=c.max_rate if c.max_rate is not None else math.inf)


def _compile_constraints(spec: TaskSpec, feature_index: dict[str, int], extra: list | None = None
                         ) -> tuple[list[CompiledConstraint], int, int]:
    """(the enabled constraints, their rows, their force rows), each constraint's rows and force rows consecutive;
    ``extra``: constraints the task implies (self-collision), after its own."""
    constraints: list[CompiledConstraint] = []
    row = frow = 0
    for c in list(spec.constraints) + list(extra or ()):
        if not c.enabled:
            continue
        if getattr(LAWS[c.kind], "bodies", False):
            constraints.append(_collision_constraint(c, row))
            row += constraints[-1].rows.stop - constraints[-1].rows.start
            continue
        k = len(c.coords)
        chart = get_chart(c.chart)
        angular = np.array([x in chart.angular for x in c.coords])
        cc = CompiledConstraint(
            name=c.name, f1=feature_index[c.f1], f2=feature_index[c.f2], chart=chart, coords=list(c.coords),
            sel=np.array([chart.coords.index(x) for x in c.coords]), rows=slice(row, row + k), angular=angular,
            any_angular=bool(angular.any()), relation=RELATIONS[c.relation], kind=c.kind,
            target=compile_profile(c.target, k) if c.target else None,
            lower=compile_profile(c.lower, k) if c.lower else None,
            upper=compile_profile(c.upper, k) if c.upper else None,
            gain=c.gain, gain_d=default_kd(c.gain, c.gain_d), weight=_vec(c.weight, k), priority=c.priority,
            max_rate=c.max_rate if c.max_rate is not None else math.inf,
        )
        if LAWS[c.kind].force:
            _force_settings(cc, c, spec, frow)
            frow += k
        constraints.append(cc)
        row += k
    return constraints, row, frow


def _posture(spec: TaskSpec, model: pin.Model, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q_rest, W_q diagonal per velocity coordinate) from posture.rest and posture.joint_weights."""
    issues = []
    q_rest, w_q = q0.copy(), np.ones(model.nv)
    for key, table in (("rest", spec.posture.rest), ("joint_weights", spec.posture.joint_weights)):
        for jname, value in table.items():
            if not model.existJointName(jname):
                issues.append(Issue(f"posture.{key}.{jname}", f"no joint '{jname}' in the model"
                                                              f"{did_you_mean(jname, list(model.names)[1:])}"))
                continue
            j = model.joints[model.getJointId(jname)]
            if key == "rest":
                if j.nq != 1:
                    issues.append(Issue(f"posture.rest.{jname}", "only 1-DOF joints take a number"))
                else:
                    q_rest[j.idx_q] = value
            else:
                w_q[j.idx_v : j.idx_v + j.nv] = value
    if issues:
        raise TaskError(issues)
    return q_rest, w_q


def compile_task(spec: TaskSpec) -> CompiledTask:
    """Resolve every name and precompute every constant of the tick.

    Raises :class:`TaskError` (with JSON paths) for anything that cannot run."""
    issues = check_references(spec)
    if issues:
        raise TaskError(issues)
    _check_solver(spec.control.solver)
    located = spec.model_copy(update={"robots": located_robots(spec)})  # URDF paths made absolute: the cache key
    system = build_system(located.robots)
    model = system.model
    mode = MODES[spec.control.mode]  # check_references refused an unknown mode
    issues = mode.check_system(located)
    if issues:
        raise TaskError(issues)
    features, feature_index = compile_features(spec, model)
    if any(f.joint != 0 for f in features):
        model = pin.Model(model)  # the cached robot model stays untouched
        for f in features:
            if f.joint != 0:
                f.frame_id = model.addFrame(pin.Frame(f"feature:{f.name}", f.joint, 0, pin.SE3(f.R_off, f.p_off),
                                                      pin.FrameType.OP_FRAME))
    issues = mode.check_gains(spec)
    if issues:
        raise TaskError(issues)
    implied = self_collision_constraints(spec)
    constraints, n_rows, n_force = _compile_constraints(spec, feature_index, implied)
    collision = _collisions(spec, system, model, constraints, implied)
    q_lower, q_upper, q_index, v_max = joint_limits(model)
    q_rest, w_q = _posture(spec, model, system.q0)
    row_constraint = np.zeros(n_rows, dtype=int)
    for j, c in enumerate(constraints):
        row_constraint[c.rows] = j
    return CompiledTask(
        spec=spec, system=system, model=model, features=features, feature_index=feature_index,
        constraints=constraints, levels=build_levels(constraints, spec.posture.priority), n_rows=n_rows,
        n_force=n_force, q0=system.q0.copy(), q_rest=q_rest, w_q=w_q, q_lower=q_lower, q_upper=q_upper,
        q_index=q_index, v_max=v_max * spec.control.velocity_scale, dt=spec.control.dt, mode=mode,
        row_constraint=row_constraint, collision=collision,
    )


def _collisions(spec: TaskSpec, system: RobotSystem, model: pin.Model, constraints: list[CompiledConstraint],
                implied: list) -> CompiledCollision | None:
    """The geometry pairs of the task's collision constraints (None: it has none; nothing is built)."""
    specs = {c.name: (c, f"constraints[{i}]") for i, c in enumerate(spec.constraints)}
    for c in implied:
        r = next(i for i, rb in enumerate(spec.robots) if rb.name == c.f1)
        specs[c.name] = (c, f"robots[{r}].self_collision")
    items = [(j, specs[cc.name][0], cc.rows, specs[cc.name][1]) for j, cc in enumerate(constraints)
             if cc.chart is COLLISION_CHART]
    return compile_collision(spec, system, model, items) if items else None
