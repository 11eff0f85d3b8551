"""The compiled tick (taskspec.solver.native) against the Python path, its reference.

* The extension is built: the project's own install must compile it (a user's install without a
  compiler falls back to Python, and says so).
* The kinematics stage on random configurations: z, J_Z, every feature's pose and Jacobian, the
  singular flag and Pinocchio's Data the rest of the tick reads, equal on both paths to 1e-12, on a
  Panda, a UR5, two arms and a free-flyer Talos, for the compiled charts (pose, distance,
  cylindrical, spherical), a chart without a compiled twin (rotation: rows computed in Python from
  the native feature arrays), centre-of-mass features, world features moved by an estimator and deferred plans.
* Whole runs of shipped tasks and templates: q within 1e-9 rad and the same status, flag and phase
  sequences on both paths; the summary says which path ran.
* The path is chosen by TASKSPEC_TICK; a bad value and ``native`` without the extension are clear errors.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_configuration
from test_charts import SCENES, compiled
from test_com_and_bases import COM_TASKS
import taskspec.solver as api
from taskspec.solver.run.summary import summarize
from taskspec.solver import native
from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.spec.assets import SAVED_TASKS

PYTHON_ONLY = {"rotation", "pose6"}
"""built-in charts without a compiled twin yet: their rows run in Python on the native feature arrays"""
TOL = 1e-12
TOL_Q = 1e-9


def test_the_extension_is_built():
    assert native.AVAILABLE, native.WHY_NOT


def _both(d: dict, monkeypatch):
    """(task, python Kinematics, native Kinematics) of one task dict."""
    monkeypatch.setenv("TASKSPEC_TICK", "python")
    task, kp = compiled(d)
    monkeypatch.setenv("TASKSPEC_TICK", "native")
    kn = Kinematics(task)
    assert kp.path == "python" and kn.path == "native", kn.why_python
    return task, kp, kn


def _assert_same(kp: Kinematics, kn: Kinematics):
    np.testing.assert_allclose(kn.z, kp.z, rtol=0, atol=TOL)
    np.testing.assert_allclose(kn.J, kp.J, rtol=0, atol=TOL)
    assert kn.singular == kp.singular
    for i in range(len(kp.R)):
        np.testing.assert_allclose(kn.R[i], kp.R[i], rtol=0, atol=TOL)
        np.testing.assert_allclose(kn.p[i], kp.p[i], rtol=0, atol=TOL)
        np.testing.assert_allclose(kn.Jv[i], kp.Jv[i], rtol=0, atol=TOL)
        np.testing.assert_allclose(kn.Jw[i], kp.Jw[i], rtol=0, atol=TOL)


def _at_random_configurations(task, kp: Kinematics, kn: Kinematics, seed: int, n: int):
    """Update both paths at n seeded random configurations, check they agree, yield each q."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = random_configuration(task.model, rng)
        kp.update(q)
        kn.update(q)
        _assert_same(kp, kn)
        yield q


@pytest.mark.parametrize("chart", ["pose", "distance", "cylindrical", "spherical", "rotation"])
@pytest.mark.parametrize("scene_name", list(SCENES))
def test_kinematics_stage_equals_the_python_stage(chart, scene_name, monkeypatch):
    task, kp, kn = _both(SCENES[scene_name](chart), monkeypatch)
    assert kn.describe()["python_charts"] == ([chart] if chart in PYTHON_ONLY else [])
    for _ in _at_random_configurations(task, kp, kn, 7, 5):
        # the Data the sensing and the world read (brought up to date on demand on the native path)
        dp, dn = kp.data, kn.data
        for j in range(1, task.model.njoints):
            np.testing.assert_allclose(dn.oMi[j].homogeneous, dp.oMi[j].homogeneous, rtol=0, atol=TOL)
        np.testing.assert_allclose(dn.J, dp.J, rtol=0, atol=TOL)


def test_a_feature_on_a_singular_pose_is_flagged_alike(monkeypatch):
    """beta = pi/2: both paths flag the tick, clamp 1/cos(beta) and stay finite. alpha and gamma are
    not defined there (only their difference is, and it is computed from entries of R1^T R2 ~ 1e-8:
    rounding decides it), so only the position rows and beta are compared."""
    d = SCENES["panda"]("pose")
    task, kp, kn = _both(d, monkeypatch)
    q = task.q0.copy()
    kp.update(q)
    kn.update(q)
    # turn the world feature w so that ee's orientation in w has beta = +90 deg
    i_w = [f.name for f in task.features].index("w")
    i_ee = [f.name for f in task.features].index("ee")
    R_ee = kp.R[i_ee]
    R_w = R_ee @ pin.utils.rotate("y", np.pi / 2).T
    kp.move_feature(i_w, R_w, kp.p[i_w])
    kn.move_feature(i_w, R_w, kn.p[i_w])
    kp.update(q)
    kn.update(q)
    assert kp.singular and kn.singular
    rows = task.constraints[0].rows  # (w, ee): x y z alpha beta gamma
    assert np.isfinite(kn.z).all() and np.isfinite(kn.J).all()
    np.testing.assert_allclose(kn.z[rows][:3], kp.z[rows][:3], rtol=0, atol=TOL)
    np.testing.assert_allclose(kn.J[rows][:3], kp.J[rows][:3], rtol=0, atol=TOL)
    np.testing.assert_allclose(kn.z[rows][4], np.pi / 2, atol=1e-7)
    np.testing.assert_allclose(kp.z[rows][4], np.pi / 2, atol=1e-7)


@pytest.mark.parametrize("scene", list(COM_TASKS))
def test_centre_of_mass_features(scene, monkeypatch):
    r = COM_TASKS[scene][-1]["name"]
    d = {"format": 1, "name": "com", "robots": COM_TASKS[scene],
         "objects": [{"name": "ground"}, {"name": "c", "parent": f"{r}/@com", "pose": {"xyz": [0.0, 0.0, -0.1]}}],
         "features": [{"name": "g", "object": "ground"}, {"name": "com", "object": "c"}],
         "constraints": [{"name": "balance", "f1": "g", "f2": "com", "coords": ["x", "y", "z"],
                          "target": {"type": "constant", "value": 0.0}}]}
    task, kp, kn = _both(d, monkeypatch)
    for _ in _at_random_configurations(task, kp, kn, 3, 3):
        assert np.abs(kn.J).max() > 0.1  # a real Jacobian, not zeros on both sides
        root = task.features[1].com_root  # the subtree's centre of mass the sensing reads from Data
        np.testing.assert_allclose(kn.data.com[root], kp.data.com[root], rtol=0, atol=TOL)


def test_moved_world_features_and_deferred_plans(monkeypatch):
    """An estimator moves a world feature (place_features) and defers the plans on it
    (update_partial leaves their rows alone): both paths agree on every row at every step."""
    task, kp, kn = _both(SCENES["panda"]("pose"), monkeypatch)
    i_w = [f.name for f in task.features].index("w")
    for k in (kp, kn):
        k.defer([i_w])
    rng = np.random.default_rng(11)
    for step in range(4):
        q = random_configuration(task.model, rng)
        kp.update_partial(q)
        kn.update_partial(q)
        _assert_same(kp, kn)
        R = pin.utils.rotate("z", 0.3 * step) @ kp.R[i_w]
        p = kp.p[i_w] + np.array([0.01, -0.02, 0.005]) * step
        assert kp.place_features({i_w: (R, p)}) == kn.place_features({i_w: (R.copy(), p.copy())})
        _assert_same(kp, kn)
        kp.update(q)
        kn.update(q)
        _assert_same(kp, kn)


def test_a_wrong_configuration_is_refused_with_its_size(monkeypatch):
    _, _, kn = _both(SCENES["panda"]("pose"), monkeypatch)
    with pytest.raises(ValueError, match="q must have 7 entries"):
        kn.update(np.zeros(5))


RUNS = [
    ("seam_following.json", 4.0),           # phases, force constraints, the approach and contact
    ("seam_following_uncertain.json", 2.0),  # an EKF moving world features, deferred plans
    ("contour_following_laser.json", 2.0),   # a laser through ray casting, the cylindrical chart
    ("template:humanoid_reach", 1.0),        # Talos, free-flyer, centre of mass, priorities
    ("template:peg_in_hole", 2.0),
]


def _spec(name: str):
    if name.startswith("template:"):
        return api.instantiate(SAVED_TASKS / "templates" / f"{name.split(':')[1]}.json")
    return api.load_task(SAVED_TASKS / name)


@pytest.mark.slow
@pytest.mark.parametrize("name,duration", RUNS, ids=[r[0] for r in RUNS])
def test_a_run_is_the_same_on_both_paths(name, duration, monkeypatch):
    spec = _spec(name)
    logs = {}
    for path in ("python", "native"):
        monkeypatch.setenv("TASKSPEC_TICK", path)
        logs[path] = api.simulate(spec, duration=duration, progress=False)
    a, b = logs["python"], logs["native"]
    assert a.tick_path["kinematics"]["path"] == "python" and b.tick_path["kinematics"]["path"] == "native"
    assert np.max(np.abs(a.arrays["q"] - b.arrays["q"])) <= TOL_Q
    for k in a.arrays:
        if k.endswith(("status", "flags")) or k == "phase":
            np.testing.assert_array_equal(a.arrays[k], b.arrays[k], err_msg=k)
    assert a.outcome == b.outcome and [e["to"] for e in a.events] == [e["to"] for e in b.events]


def test_the_summary_names_the_path(monkeypatch):
    spec = _spec("planar_unfold.json")
    monkeypatch.setenv("TASKSPEC_TICK", "native")
    s = summarize(api.simulate(spec, duration=0.05, progress=False))
    assert s["solver"]["path"]["kinematics"] == {"path": "native", "why_python": "", "python_charts": []}
    assert s["solver"]["path"]["rest"] == "python"
    assert s["solver"]["path"]["hierarchy"] == {"task": {
        "path": "native", "laws": "native", "qp": "python",
        "why_qp_python": "TASKSPEC_QP is not 'native' (QP ticks on the Python path: the reference's results to round-off)"}}
    monkeypatch.setenv("TASKSPEC_TICK", "python")
    s = summarize(api.simulate(spec, duration=0.05, progress=False))
    assert s["solver"]["path"]["kinematics"]["path"] == "python"
    assert s["solver"]["path"]["kinematics"]["why_python"] == "TASKSPEC_TICK=python"


def test_the_choice_of_path(monkeypatch):
    task = compile_task(_spec("planar_unfold.json"))
    monkeypatch.setenv("TASKSPEC_TICK", "fast")
    with pytest.raises(ValueError, match="TASKSPEC_TICK='fast': use one of auto, python, native"):
        Kinematics(task)
    monkeypatch.setenv("TASKSPEC_TICK", "auto")
    assert Kinematics(task).path == "native"
    # without the extension: auto falls back and says why, native refuses
    monkeypatch.setattr(native, "AVAILABLE", False)
    monkeypatch.setattr(native, "WHY_NOT", "the compiled extension was not built")
    k = Kinematics(task)
    assert k.path == "python" and k.why_python == "the compiled extension was not built"
    monkeypatch.setenv("TASKSPEC_TICK", "native")
    with pytest.raises(RuntimeError, match="TASKSPEC_TICK=native, but the compiled extension was not built"):
        Kinematics(task)


# --------------------------------------------------------------------------- the compiled closed-form hierarchy


def _qp_controller(name: str, monkeypatch, path: str, qp: str = "python"):
    from taskspec.solver.control.controller import QPController

    monkeypatch.setenv("TASKSPEC_TICK", path)
    monkeypatch.setenv("TASKSPEC_QP", qp)
    task = compile_task(_spec(name))
    return task, QPController(task)


def test_the_hierarchy_path_and_why(monkeypatch):
    _, qc = _qp_controller("planar_unfold.json", monkeypatch, "auto")
    assert qc.path == "native" and qc.why_python == ""
    _, qc = _qp_controller("conflict_priorities.json", monkeypatch, "auto")  # three levels, equalities
    assert qc.path == "native"
    _, qc = _qp_controller("template:peg_in_hole", monkeypatch, "auto")  # 9 rows on 7 joints: split by an SVD
    assert qc.path == "native" and qc.why_python == ""
    _, qc = _qp_controller("obstacle_reach.json", monkeypatch, "auto")  # collision rows: they need the QP
    assert qc.path == "python" and qc.why_python == "inequality rows (they need the QP)"
    _, qc = _qp_controller("obstacle_reach.json", monkeypatch, "auto", qp="native")  # the QP in C++ too
    assert qc.path == "native" and qc.qp_path == {"qp": "native"}
    assert qc.laws_path == {"laws": "python", "why_laws_python": "hard rows (the compiled laws' call takes none)"}
    spec = _spec("planar_unfold.json").model_copy(deep=True)
    spec.control.shortcut = False
    monkeypatch.setenv("TASKSPEC_TICK", "auto")
    from taskspec.solver.control.controller import QPController

    qc = QPController(compile_task(spec))
    assert qc.path == "python" and qc.why_python == "control.shortcut = false"


class _LevelCtx:  # what QPController.levels reads of a tick
    def __init__(self, task, rng):
        self.q = random_configuration(task.model, rng)
        self.qdot = np.zeros(task.nv)
        self.kin = type("K", (), {"J": rng.normal(size=(task.n_rows, task.nv))})()


def _same_x(x, x_py, tol):
    np.testing.assert_allclose(x, x_py, rtol=0, atol=tol * max(1.0, np.abs(x_py).max()))


def _near_optimum(x, x_opt):
    np.testing.assert_allclose(x, x_opt, rtol=0, atol=QP_TOL)


QP_TOL = 3e-5
"""[rad/s] x of a QP'd tick against the lexicographic optimum (the Python hierarchy solved to eps 1e-12;
measured: <= 1.4e-5 on these random levels). Not against the Python path at its own tolerance: the
compiled QP is DAQP's active-set solution, the Python path's piqp's interior-point iterate stopped at
eps_abs 1e-8, eps_rel 1e-9, where x is free by the residual over H's smallest eigenvalue; and where a
level holds a weak direction by HOLD_PENALTY (1e10) the problem is so ill-conditioned that both, and
the reference, are only that close (the Python path's x was 3e-5 from the reference). A wrong problem
(a hold, a bound or a row missing) is off by the bounds' size, 1e-2."""


def _optimum(qc, ctx, lb, ub, monkeypatch, hard=None):
    """The Python hierarchy's x with piqp at eps 1e-12 (the lexicographic optimum to ~1e-10)."""
    from taskspec.solver.control import qp as qp_module
    from taskspec.solver.control.hierarchy import solve_raw

    with monkeypatch.context() as m:
        m.setattr(qp_module, "PIQP_PRIMARY", {"eps_abs": 1e-12, "eps_rel": 1e-13, "max_iter": 500})
        return solve_raw(qc.levels(ctx), lb, ub, qc.backend, hard, True)[0]


@pytest.mark.parametrize("name", ["seam_following_geometric.json", "conflict_priorities.json", "redundant_height.json",
                                  "template:peg_in_hole"])
def test_the_compiled_hierarchy_solves_what_the_python_hierarchy_solves(name, monkeypatch):
    """The same flags as solve_raw (levels held lexicographically, the posture below) on random rows and
    rates, also where the holds are dependent (the peg: 9 rows held on 7 joints, split by an SVD on both
    paths): the closed form where it is inside wide bounds (x to 1e-10 of the Python path's), piqp's QP
    in C++ where narrow bounds bind (Flag.QP and Flag.LIMIT as in Python, x the optimum to QP_TOL); a
    tick whose data is not finite is left to Python (settled False)."""
    from taskspec.solver.control.hierarchy import solve_raw

    task, qc = _qp_controller(name, monkeypatch, "auto", qp="native")
    assert qc.path == "native" and len(qc._levels) >= 2 and qc.qp_path == {"qp": "native"}
    nv, n = task.nv, task.n_rows
    rng = np.random.default_rng(5)
    for trial in range(20):
        ctx = _LevelCtx(task, rng)
        qc.out.rate[:] = rng.normal(size=n) * 0.1
        qc.out.err_z[:] = rng.normal(size=n) * 0.01
        wide = trial % 2 == 0
        lb, ub = (np.full(nv, -1e3), np.full(nv, 1e3)) if wide else (np.full(nv, -1e-2), np.full(nv, 1e-2))
        x_py, status, flags_py = solve_raw(qc.levels(ctx), lb, ub, qc.backend, None, True)
        x = np.empty(nv)
        pr = qc.posture_rate(ctx.q, ctx.qdot) if qc._native_posture else None
        settled, flags = qc._native.solve(ctx.kin.J, qc.out.rate, qc.out.err_z, None, None, pr, lb, ub, x)
        assert settled and status == 0 and flags == flags_py
        if wide:
            assert not flags & 8  # no QP: the closed form
            _same_x(x, x_py, 1e-10)
        else:  # the closed form breaks a bound: the QP, in C++
            assert flags & 8 and flags & 1  # Flag.QP, Flag.LIMIT
            _near_optimum(x, _optimum(qc, ctx, lb, ub, monkeypatch))
            assert (x >= lb).all() and (x <= ub).all()
    qc.out.rate[0] = np.nan
    assert qc._native.solve(ctx.kin.J, qc.out.rate, qc.out.err_z, None, None, pr, lb, ub, np.empty(nv))[0] is False


@pytest.mark.parametrize("name", ["template:mobile_manipulation", "template:humanoid_reach"])
def test_the_compiled_hierarchy_with_inequality_rows_is_the_python_one(name, monkeypatch):
    """Levels with inequality rows (the mobile manipulator's ranges; Talos's balance range): random rows
    whose inequalities bind, or are inside, or are widened below (a higher level's rows reached what
    they could), give the Python hierarchy's flags, and its x (the closed form) or the optimum (QP_TOL)."""
    from taskspec.solver.control.hierarchy import solve_raw

    task, qc = _qp_controller(name, monkeypatch, "auto", qp="native")
    assert qc.path == "native" and qc._native_ineq and qc.qp_path == {"qp": "native"}
    nv, n = task.nv, task.n_rows
    rng = np.random.default_rng(7)
    qps = 0
    for trial in range(30):
        ctx = _LevelCtx(task, rng)
        out = qc.out
        out.rate[:] = rng.normal(size=n) * 0.1
        out.err_z[:] = rng.normal(size=n) * 0.01
        mid = rng.normal(size=n) * 0.05
        half = rng.uniform(0.0, 0.2, size=n) if trial % 3 else np.full(n, 1e3)
        out.rate_lo[:], out.rate_hi[:] = mid - half, mid + half
        if trial % 5 == 0:
            out.rate_hi[:] = np.inf  # one-sided rows (the velocity damper)
        lb, ub = np.full(nv, -0.5), np.full(nv, 0.5)
        x_py, status, flags_py = solve_raw(qc.levels(ctx), lb, ub, qc.backend, None, True)
        x = np.empty(nv)
        pr = qc.posture_rate(ctx.q, ctx.qdot) if qc._native_posture else None
        settled, flags = qc._native.solve(ctx.kin.J, out.rate, out.err_z, out.rate_lo, out.rate_hi, pr, lb, ub, x)
        if status != 0:  # relaxed or fallback: the Python path's, handed back
            assert not settled
            continue
        assert settled and flags == flags_py, (trial, flags, flags_py)
        if flags & 8:
            _near_optimum(x, _optimum(qc, ctx, lb, ub, monkeypatch))
        else:
            _same_x(x, x_py, 1e-10)
        qps += bool(flags & 8)
    assert qps >= 10  # the inequalities bound: the QP ran in C++


def test_the_compiled_qp_finds_the_optimum(monkeypatch):
    """One level's QP in C++ (src/qp_level.cpp: DAQP, then piqp's dense solver with the Python path's
    settings and retry) against QPBackend's piqp on random problems with equality rows, two-sided and
    one-sided inequality rows and bounds: solved where the Python path solves, x the optimum (piqp at
    eps 1e-12) to 1e-6 of its size, mostly by DAQP alone; an infeasible one fails on both."""
    from taskspec.solver.control import qp as qp_module
    from taskspec.solver.control.qp import QPBackend

    ext = native.extension()
    assert ext.PIQP_VERSION and ext.DAQP_VERSION, "built without its QP solvers"
    backend = QPBackend("piqp")
    rng = np.random.default_rng(3)
    solved = first = 0
    for trial in range(40):
        n = int(rng.integers(3, 14))
        M = rng.normal(size=(n, n))
        H = M @ M.T + 0.1 * np.eye(n)
        g = rng.normal(size=n)
        mA, mC = int(rng.integers(0, 3)), int(rng.integers(0, 8))
        A, b = rng.normal(size=(mA, n)), rng.normal(size=mA) * 0.1
        C = rng.normal(size=(mC, n))
        l = rng.normal(size=mC) * 0.1 - 0.2
        u = np.where(rng.random(mC) < 0.3, np.inf, l + 0.3)
        lb, ub = np.full(n, -0.5), np.where(rng.random(n) < 0.2, np.inf, 0.5)
        args = (H, g, A if mA else None, b if mA else None, C if mC else None, l if mC else None,
                u if mC else None, lb, ub)
        x_py = backend.solve(*args)
        got, x = ext.solve_qp(H, g, A, b, C, l, u, lb, ub)
        if x_py is None:
            assert got == 2
            continue
        assert got in (0, 1)
        first += got == 0
        with monkeypatch.context() as m:
            m.setattr(qp_module, "PIQP_PRIMARY", {"eps_abs": 1e-12, "eps_rel": 1e-13, "max_iter": 500})
            x_opt = backend.solve(*args)
        _same_x(x, x_opt, 1e-6)
        solved += 1
    assert solved >= 30 and first >= solved - 2  # DAQP, an active-set method, rarely needs piqp
    C = np.array([[1.0, 0.0], [1.0, 0.0]])  # x0 >= 1 and x0 <= -1
    infeasible = (np.eye(2), np.zeros(2), np.zeros((0, 2)), np.zeros(0), C, np.array([1.0, -np.inf]),
                  np.array([np.inf, -1.0]), np.full(2, -5.0), np.full(2, 5.0))
    assert ext.solve_qp(*infeasible)[0] == 2
    assert backend.solve(*infeasible[:2], None, None, *infeasible[4:]) is None


def test_what_keeps_the_qp_levels_in_python_is_named(monkeypatch):
    """By default a tick that needs a QP runs it in Python (the closed form stays compiled); with
    TASKSPEC_QP=native a solver the extension lacks does the same; the summary's path and the run's line
    say so; a bad TASKSPEC_QP names the choices."""
    from taskspec.cli.main import _path_line
    from taskspec.solver.control.controller import QPController

    spec = _spec("conflict_priorities.json").model_copy(deep=True)
    monkeypatch.setenv("TASKSPEC_TICK", "auto")
    monkeypatch.delenv("TASKSPEC_QP", raising=False)
    qc = QPController(compile_task(spec))
    assert qc.path == "native" and qc.qp_path == {"qp": "python", "why_qp_python": (
        "TASKSPEC_QP is not 'native' (QP ticks on the Python path: the reference's results to round-off)")}
    monkeypatch.setenv("TASKSPEC_QP", "native")
    assert QPController(compile_task(spec)).qp_path == {"qp": "native"}
    line = _path_line(api.Controller(spec).tick_path)
    assert line.startswith("compiled kinematics, hierarchy, laws and QP levels, the rest in Python"), line
    spec.control.solver = "daqp"  # the compiled QP's first solver: compiled too
    assert QPController(compile_task(spec)).qp_path == {"qp": "native"}
    from taskspec.solver.control.native_stage import native_qp

    # a solver the extension does not have (any other qpsolvers backend, where installed) stays in Python
    assert native_qp("osqp") == "control.solver = 'osqp' (the compiled QP levels are DAQP's and piqp's)"
    monkeypatch.setenv("TASKSPEC_QP", "fast")
    with pytest.raises(ValueError, match="TASKSPEC_QP='fast': use one of python, native"):
        QPController(compile_task(spec))


# --------------------------------------------------------------------------- the compiled laws, bounds and posture


def _equalities_only(name: str):
    """A shipped task without its inequality rows (Talos's humanoid reach without its balance range:
    a floating base on the compiled laws)."""
    spec = _spec(name).model_copy(deep=True)
    spec.constraints = [c for c in spec.constraints if c.relation == "="]
    return spec


def _plan_controllers(name, monkeypatch, path: str):
    """The QP controller of every plan (the task, or each phase) on ``path``."""
    monkeypatch.setenv("TASKSPEC_TICK", path)
    c = api.Controller(_spec(name) if isinstance(name, str) else name)
    return c, ([c._qp] if c.phases is None else [pl.controller for pl in c.phases.plans])


class _Ctx:
    """What the laws and the bounds read of a tick."""

    def __init__(self, t, q, z, J, F_m):
        self.t, self.q, self.qdot, self.F_m, self.z_m, self.zdot_u = t, q, np.zeros(len(q)), F_m, None, None
        self.kin = type("K", (), {"z": z, "J": J})()
        self.flags = 0


@pytest.mark.parametrize("name", ["seam_following.json", "seam_following_geometric.json", "planar_unfold.json",
                                  "template:bimanual_carry", "seam_following_uncertain.json", "talos"])
def test_the_compiled_laws_bounds_and_posture_are_the_python_ones_bit_for_bit(name, monkeypatch):
    """Every plan's row targets (z_d, err, err_z, rate, F_d), joint-velocity bounds and posture rate on
    random states: equal to the Python laws' to the last bit. The states include angle errors beyond
    pi (wrapped), rates beyond max_rate (clamped), contact forces, joints past their limits (the
    bounds' crossed case), rows that are not contiguous (two arms), the estimator's feedforward, and a
    floating base (Talos: the bounds of its limited joints only, the posture through Pinocchio's
    difference)."""
    name = _equalities_only("template:humanoid_reach") if name == "talos" else name
    _, py = _plan_controllers(name, monkeypatch, "python")
    c, nat = _plan_controllers(name, monkeypatch, "native")
    task = c.task
    assert all(q.laws_path == {"laws": "native"} for q in nat), [q.laws_path for q in nat]
    rng = np.random.default_rng(11)
    n, nv, nf = task.n_rows, task.nv, task.n_force
    lo, hi = task.q_lower, task.q_upper
    for trial in range(40):
        t = float(rng.uniform(0, 40))
        q = random_configuration(task.model, rng)
        lim_v = np.nonzero(task.q_index >= 0)[0]  # the limited velocity coordinates, and their q entries
        if trial % 4 == 0:  # past the limits
            q[task.q_index[lim_v]] = np.where(rng.random(len(lim_v)) < 0.5, lo[lim_v] - 0.3, hi[lim_v] + 0.3)
        z = rng.normal(size=n) * (5.0 if trial % 3 == 0 else 0.05)  # angle errors beyond pi, large rates
        J = rng.normal(size=(n, nv))
        F_m = rng.normal(10.0, 8.0, size=nf)
        for a, b in zip(py, nat):
            ca, cb = _Ctx(t, q.copy(), z.copy(), J, F_m.copy()), _Ctx(t, q.copy(), z.copy(), J, F_m.copy())
            for law in a.laws:
                law.evaluate(ca, 1)
            zu = None
            if a._feedforward:  # as QPController.step does after the laws
                zu = rng.normal(size=n) * 0.01
                a.out.rate[a._ff_eq] -= zu[a._ff_eq]
            lb, ub = a.mode.bounds(ca.q, ca.qdot)
            pr = a.posture_rate(ca.q, ca.qdot)
            for step in b._targets:
                step(t)
            nl = b._native_laws
            nl.run(t, cb.kin.z, cb.F_m, cb.q, zu)
            lb_n, ub_n, pr_n = nl.state()
            for key in ("z_d", "err", "err_z", "rate", "F_d"):
                np.testing.assert_array_equal(getattr(b.out, key), getattr(a.out, key), err_msg=key)
            assert nl.bounds and nl.posture == b._native_posture
            np.testing.assert_array_equal(lb_n, lb)
            np.testing.assert_array_equal(ub_n, ub)
            if nl.posture:
                np.testing.assert_array_equal(pr_n, pr)


def test_what_keeps_the_laws_in_python_is_named(monkeypatch):
    """A plan whose laws have no compiled twin runs them in Python and says why; the hierarchy may
    still be compiled."""
    _, qs = _plan_controllers("obstacle_reach.json", monkeypatch, "native")  # collision rows
    assert qs[0].path == "python" and qs[0].laws_path == {"laws": "python",
                                                          "why_laws_python": "inequality rows (they need the QP)"}
    spec = _spec("planar_unfold.json").model_copy(deep=True)
    spec.control.mode = "acceleration"
    monkeypatch.setenv("TASKSPEC_TICK", "native")
    qc = api.Controller(spec)._qp
    assert qc.path == "native" and qc.laws_path == {
        "laws": "python", "why_laws_python": "second-order laws (acceleration and torque modes) are not compiled yet"}


def test_a_bad_array_for_the_compiled_laws_is_refused_not_written_through_a_copy():
    ext = native.extension()
    z = np.zeros(4)
    with pytest.raises(ValueError, match="writable contiguous float64"):
        ext.NativeLaws(z, np.zeros(8)[::2], z.copy(), z.copy(), np.zeros(1), 2)
    laws = ext.NativeLaws(z, z.copy(), z.copy(), z.copy(), np.zeros(1), 2)
    with pytest.raises(ValueError, match="geometric rows out of range"):
        laws.add_geometric([2, 3, 4], [], [1.0, 1.0, 1.0], [], [], np.zeros(4))
    laws.add_force(0, 0, 1, [1e4], [5.0], [], [], np.zeros(1), np.zeros(1))
    with pytest.raises(ValueError, match="force rows need F_m"):
        laws.run(0.0, np.zeros(4), None, np.zeros(2))


def test_taskspec_run_says_which_path_ran(tmp_path, monkeypatch, capsys):
    from taskspec.cli.main import main

    task = SAVED_TASKS / "obstacle_reach.json"  # collision rows: inequalities, so the hierarchy is Python's
    monkeypatch.setenv("TASKSPEC_TICK", "auto")
    assert main(["run", str(task), "--out", str(tmp_path / "a"), "--no-plots", "--duration", "0.1"]) == 0
    assert ("tick: compiled kinematics, the rest in Python (Python where: inequality rows (they need the QP))"
            in capsys.readouterr().out)
    monkeypatch.setenv("TASKSPEC_TICK", "python")
    assert main(["run", str(task), "--out", str(tmp_path / "b"), "--no-plots", "--duration", "0.1"]) == 0
    assert "tick: Python (TASKSPEC_TICK=python)" in capsys.readouterr().out
