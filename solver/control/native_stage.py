"""The kinematics stage on the compiled path (:mod:`taskspec.solver.native`): what of a task's
kinematics has a compiled twin, and the native object that computes it.

One native call per tick does ``computeJointJacobians``, the world pose and LOCAL_WORLD_ALIGNED
Jacobian of every robot-attached feature, and the rows of every pair plan whose chart is the
built-in pose, distance, cylindrical or spherical chart (centre-of-mass features included). The
plans of other charts (rotation, pose6, a user's own) run in Python after it, on the same arrays. A joint kind the extension does not know keeps the whole stage in Python.
"""

from __future__ import annotations

import numpy as np

from ..native import QP_ENV, extension, qp_choice, wanted
from ..compile.charts.cylindrical import CylindricalChart
from ..compile.charts.distance import DistanceChart, PositionPlan
from ..compile.charts.pose import PoseChart, PosePlan
from ..compile.charts.spherical import SphericalChart


class NativeStage:
    """The compiled kinematics of one task: ``update(q, partial) -> singular``.

    The feature arrays it writes are persistent: ``R[k]`` (3, 3), ``p[k]`` (3,), ``Jv[k]``, ``Jw[k]``
    (3, nv) for the k-th robot-attached feature (``robot``: their feature indices), overwritten by
    every update (as the TickRecord's contract allows: views valid until the next step)."""

    def __init__(self, ext, robot: list[int], plan_ids: list[int | None], nv: int):
        self.ext = ext
        self.robot = robot
        n = len(robot)
        self.R = np.zeros((n, 3, 3))
        self.p = np.zeros((n, 3))
        self.Jv = np.zeros((n, 3, nv))
        self.Jw = np.zeros((n, 3, nv))
        self.plan_ids = plan_ids
        """per pair plan of the Kinematics: its native id, or None (evaluated in Python)"""


def _joints(model) -> list[tuple]:
    out = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = jm.shortname()
        axis = np.zeros(3)
        if "Unaligned" in kind:
            axis = np.array(jm.extract().axis, dtype=float)
        I = model.inertias[j]
        out.append((kind, int(model.parents[j]), model.jointPlacements[j].homogeneous, axis, float(I.mass),
                    np.array(I.lever, dtype=float), np.array(I.inertia, dtype=float)))
    return out


def _chart_id(plan, ext) -> int | None:
    """The native chart of a pair plan, or None (it stays in Python)."""
    if type(plan) is PosePlan and type(plan.chart) is PoseChart:
        return ext.POSE
    if type(plan) is PositionPlan:
        return {DistanceChart: ext.DISTANCE, CylindricalChart: ext.CYLINDRICAL,
                SphericalChart: ext.SPHERICAL}.get(type(plan.chart))
    return None


def build(task, plans, z: np.ndarray, J: np.ndarray) -> tuple[NativeStage | None, str]:
    """(the native stage of ``task``'s kinematics, '') or (None, why it runs in Python)."""
    use, why = wanted()
    if not use:
        return None, why
    model = task.model
    ext = extension()
    # the compiled model assigns q and v indices in joint order: refuse a model that does not
    sizes_q = [model.joints[j].nq for j in range(1, model.njoints)]
    sizes_v = [model.joints[j].nv for j in range(1, model.njoints)]
    if list(model.idx_qs[1:]) != list(np.cumsum([0] + sizes_q[:-1])) or \
            list(model.idx_vs[1:]) != list(np.cumsum([0] + sizes_v[:-1])):
        return None, "the model's joints are not stored in q order"
    feats = []
    for f in task.features:
        M = np.eye(4)
        M[:3, :3], M[:3, 3] = f.R_off, f.p_off
        if f.com_root is not None:
            feats.append((2, int(f.com_root), M))
        elif f.frame_id is not None:
            fr = model.frames[f.frame_id]
            feats.append((1, int(fr.parentJoint), fr.placement.homogeneous))
        else:
            feats.append((0, -1, M))
    try:
        obj = ext.NativeKinematics(_joints(model), feats, model.nq, model.nv)
    except ValueError as e:  # a joint kind without a compiled twin
        return None, str(e)
    stage = NativeStage(obj, list(obj.robot_features()), [], model.nv)
    obj.bind(z, J, stage.R, stage.p, stage.Jv, stage.Jw)
    for pl in plans:
        cid = _chart_id(pl, ext)
        stage.plan_ids.append(None if cid is None else
                              obj.add_plan(cid, pl.f1, pl.f2, [int(c) for c in pl.coords], [int(r) for r in pl.rows]))
    return stage, ""


def native_hierarchy(levels: list[tuple], posture_diag: np.ndarray, w_q: np.ndarray, lm_damping: float):
    """(the compiled levels of a plan, '').
    ``levels``: per level (its equality rows, their weights, the diagonal of its constant Hessian part,
    the posture is in it, the joints held below it, its inequality rows); see ``NativeHierarchy`` in
    src/tick.cpp and :meth:`QPController._native_hierarchy`, which asks
    :func:`taskspec.solver.native.wanted` first."""
    lv = [([int(i) for i in eq], np.asarray(w, dtype=float), np.asarray(h0, dtype=float), bool(post),
           [int(j) for j in held], [int(i) for i in ineq]) for eq, w, h0, post, held, ineq in levels]
    return extension().NativeHierarchy(lv, np.asarray(posture_diag, dtype=float), np.asarray(w_q, dtype=float),
                                       float(lm_damping)), ""


def native_qp(solver: str) -> str:
    """Why a plan's QPs are not solved in the compiled call ('' if they are): ``TASKSPEC_QP=native`` asks
    for it (:func:`taskspec.solver.native.qp_choice`), the plan's solver (control.solver) is one the
    extension has (DAQP first, piqp where it fails: src/qp_level.cpp), and the extension was built
    with them (setup.py fetches their sources)."""
    if qp_choice() != "native":
        return f"{QP_ENV} is not 'native' (QP ticks on the Python path: the reference's results to round-off)"
    if solver not in ("piqp", "daqp"):
        return f"control.solver = {solver!r} (the compiled QP levels are DAQP's and piqp's)"
    if not extension().PIQP_VERSION:
        return "the extension was built without its QP solvers (setup.py could not fetch their sources)"
    return ""


_ONE_DOF = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned", "JointModelPX",
            "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
"""joints whose pin.difference(q0, q1) is q1 - q0 (the compiled posture rate)"""


def _floats(a) -> list[float]:
    return np.asarray(a, dtype=float).tolist()


def _ints(a) -> list[int]:
    return [int(i) for i in a]


def native_laws(controller) -> tuple[object | None, list, str]:
    """(the compiled laws of a plan's controller, the Python target steps ``[targets(t)]`` to run
    before them (the profiles the extension does not evaluate: plain sines it does), '') or (None,
    [], why the laws run in Python). First-order control only (velocity mode), every law with a
    compiled twin (:meth:`Law.compiled`), the estimators' feedforward included. The joint-velocity
    bounds are compiled where the mode says how (:meth:`VelocityMode.compiled_bounds`; else Python
    gives them to each call), the posture rate as ``q_rest - q`` for 1-DOF joints, else through
    Pinocchio's ``difference`` in C++ (a joint kind the extension lacks: in Python)."""
    if controller.order != 1:
        return None, [], "second-order laws (acceleration and torque modes) are not compiled yet"
    if controller._hard_rows is not None or controller._law_hard:
        return None, [], "hard rows (the compiled laws' call takes none)"
    ext, out, task = extension(), controller.out, controller.task
    laws = ext.NativeLaws(out.z_d, out.err, out.err_z, out.rate, out.F_d, task.nv, task.model.nq)
    steps = []
    for law in controller.laws:
        got = law.compiled()
        if isinstance(got, str):
            return None, [], got
        targets, (kind, *rows) = got
        if targets is not None:
            steps.append(targets)
        if kind == "geometric":
            rows_, ang, gain, ci, cm, ff, sines = rows
            laws.add_geometric(_ints(rows_), _ints(ang), _floats(gain), _ints(ci), _floats(cm), ff)
            if sines is not None:
                s_rows, *per_row = sines
                laws.add_sines(_ints(s_rows), *(_floats(a) for a in per_row), ff)
        elif kind == "force":
            r_lo, f_lo, n, ks, kp, ci, cm, Fd, Fdot = rows
            laws.add_force(int(r_lo), int(f_lo), int(n), _floats(ks), _floats(kp), _ints(ci), _floats(cm), Fd, Fdot)
        else:
            return None, [], f"compiled rows of kind '{kind}' are unknown to the extension"
    if controller._feedforward:  # -J_u chi_hat' on the equality rows, after the laws
        laws.set_feedforward(_ints(controller._ff_eq))
    bounds = controller.mode.compiled_bounds()
    if bounds is not None and bounds[0] == "all":
        _, factor, v_max, f_lo, f_hi = bounds
        laws.set_bounds(float(factor), _floats(v_max), _floats(f_lo), _floats(f_hi))
    elif bounds is not None:
        _, factor, v_max, lim_v, lim_q, q_lo, q_hi = bounds
        laws.set_bounds_some(float(factor), _floats(v_max), _ints(lim_v), _ints(lim_q), _floats(q_lo), _floats(q_hi))
    model = task.model
    if controller._native_posture:
        gain, q_rest = float(controller.posture_gain), _floats(task.q_rest)
        if model.nq == model.nv and all(model.joints[j].shortname() in _ONE_DOF for j in range(1, model.njoints)):
            laws.set_posture(gain, q_rest)
        else:
            try:
                laws.set_posture_model(ext.NativeKinematics(_joints(model), [], model.nq, model.nv), gain, q_rest)
            except ValueError:
                pass
    return laws, steps, ""


__all__ = ["NativeStage", "build", "native_hierarchy", "native_laws", "native_qp"]
