"""The compliant end effector, issue 19 (paper III.B, second case): a rigid contact with the
compliance in the tool's mount, a full symmetric positive-definite stiffness K.

* K_c = (W^T K^-1 W)^-1 is the contact's stiffness: the gradient of the mount's least energy over
  the real tool poses that touch the face (minimised by scipy on the chart's own nonlinear
  coordinates and Pinocchio's exp), and the deformation is that minimiser.
* The force rows' Jacobian S J_Z against finite differences of the simulated truth F_true(q).
* The shipped compliant_wrist task: the real wrench converges to F_d in every constrained direction
  within 2 % (the real mount 20 % stiffer than the model), in velocity and acceleration mode, and the
  logged deformation is coupled (a tilt under a pure push) and balanced (no wrench along the free
  directions).
* A diagonal block is the force law's rows, row for row.
* On the MuJoCo plant (the mount a body on six joints with the full K, the face rigid): the wrench converges
  within 2 % and the mount's deflection is the model's deformation.
* Bad matrices and settings are refused with their JSON path.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from taskspec.solver.api import validate
from taskspec.solver.compile.charts import get_chart
from taskspec.solver.compile.compliance import Mount
from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.control.laws import RowTargets, get_law
from taskspec.solver.inspect import make_plant
from taskspec.solver.run.runner import simulate
from taskspec.solver.sensing.contact import Contacts
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.spec.taskfile import parse_task

TASK = Path(__file__).resolve().parent.parent / "saved_tasks" / "compliant_wrist.json"


def wrist() -> dict:
    return json.loads(TASK.read_text())


def shipped_K() -> np.ndarray:
    (c,) = [c for c in wrist()["constraints"] if c["name"] == "press"]
    return np.array(c["force"]["stiffness"])


def rpy_zyx(alpha: float, beta: float, gamma: float) -> np.ndarray:
    """R = Rz(alpha) Ry(beta) Rx(gamma): the pose chart's ZYX angles."""
    return pin.rpy.rpyToMatrix(gamma, beta, alpha)


def least_energy(K: np.ndarray, d: np.ndarray, R: np.ndarray, sel, chart) -> tuple[float, np.ndarray]:
    """min 1/2 delta^T K delta over the mount's deformations delta (a twist in the tool's axes: the real
    tool at (d, R) exp(delta)) whose chart coordinates ``sel`` are 0: the real tool on the contact."""
    M = pin.SE3(R, d)

    def coords(x):
        X = M * pin.exp6(pin.Motion(x[:3], x[3:]))
        return chart.values(X.translation, X.rotation)[sel]

    x = np.zeros(6)  # sequential quadratic programming: K x + A^T lambda = 0 on the linearised contact
    for _ in range(60):
        h = coords(x)
        if np.abs(h).max() < 1e-15:
            break
        A = np.array([(coords(x + 1e-7 * e) - coords(x - 1e-7 * e)) / 2e-7 for e in np.eye(6)]).T
        KKT = np.block([[K, A.T], [A, np.zeros((len(sel), len(sel)))]])
        x = np.linalg.solve(KKT, np.concatenate([np.zeros(6), A @ x - h]))[:6]
    assert np.abs(coords(x)).max() < 1e-14
    return float(0.5 * x @ K @ x), x


def test_the_contact_stiffness_is_the_gradient_of_the_mounts_least_energy():
    chart = get_chart("pose")
    sel = np.array([chart.coords.index(x) for x in ("z", "beta", "gamma")])
    K = shipped_K()
    mount = Mount(K, "f2", chart, sel, -1.0)
    I3, o3 = np.eye(3), np.zeros(3)
    # the undeformed tool 0.2 mm into the face, tilted 0.3 mrad, yawed and shifted (free directions)
    z0 = np.array([0.004, -0.002, -2e-4, 0.3, -3e-4, 2e-4])  # x y z alpha beta gamma
    pose = lambda z: (z[:3].copy(), rpy_zyx(*z[3:]))  # noqa: E731
    d, R = pose(z0)
    Kc = mount.stiffness(I3, o3, R, d)
    pen = -z0[[2, 4, 5]]
    F = Kc @ pen
    # F = dE/dpen = -dE/dz_c: central differences of the least energy
    grad = np.zeros(3)
    h = 2e-6
    for i, j in enumerate((2, 4, 5)):
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h
        zm[j] -= h
        grad[i] = -(least_energy(K, *pose(zp), sel, chart)[0] - least_energy(K, *pose(zm), sel, chart)[0]) / (2 * h)
    np.testing.assert_allclose(F, grad, rtol=2e-4, atol=1e-5 * np.abs(F).max())  # measured 2e-5
    # the minimiser is the deformation (in the tool's axes), to first order in pen
    _, delta = least_energy(K, d, R, sel, chart)
    np.testing.assert_allclose(mount.deformation(F, I3, o3, R, d), delta, rtol=0, atol=2e-4 * np.abs(delta).max())
    # coupled: a push with no moment tilts the tool (the force is not along the deformation)
    Fz = np.array([10.0, 0.0, 0.0])
    dz = mount.deformation(Fz, I3, o3, I3, o3)
    assert abs(dz[4]) > 1e-3 and abs(dz[2]) > 1e-3  # ry [rad] and dz [m] under 10 N along z


def contact_task(z_above: float = -4e-4, beta: float = 0.0) -> tuple:
    """The shipped task compiled, its robot where the peg's end is ``z_above`` [m] along the face's normal
    (negative: into it), tilted ``beta`` [rad] about its y axis, found by solving the 'align' constraint."""
    spec = parse_task(wrist())
    task = compile_task(spec)
    kin = Kinematics(task)
    (align,) = [c for c in task.constraints if c.name == "align"]
    goal = np.array([0.0, 0.0, z_above, 0.1, beta, 0.0])
    q = task.q0.copy()
    for _ in range(100):
        kin.update(q)
        e = goal - kin.z[align.rows]
        if np.abs(e).max() < 1e-12:
            break
        q = pin.integrate(task.model, q, np.linalg.lstsq(kin.J[align.rows], e, rcond=None)[0])
    kin.update(q)
    return task, kin, q


def test_the_force_rows_jacobian_is_the_truths_finite_difference():
    task, kin, q = contact_task()
    (c,) = [c for c in task.constraints if c.name == "press"]
    contacts = Contacts(task)

    def F_true(qq):
        kin.update(qq)
        return contacts.force(kin.z, kin.R, kin.p)[c.force_slice].copy()

    F0 = F_true(q)
    assert F0[0] > 1.0  # in contact, pushing
    S = c.mount_real.sign * c.mount_real.stiffness(kin.R[c.f1], kin.p[c.f1], kin.R[c.f2], kin.p[c.f2])
    J_F = S @ kin.J[c.rows]
    h = 1e-7
    fd = np.zeros_like(J_F)
    for i in range(task.model.nv):
        e = np.zeros(task.model.nv)
        e[i] = h
        fd[:, i] = (F_true(pin.integrate(task.model, q, e)) - F_true(pin.integrate(task.model, q, -e))) / (2 * h)
    # K_c's own change with the pose is not in the rows (quasi-static): measured 4e-5 of J_F at 0.4 mm
    np.testing.assert_allclose(fd, J_F, rtol=0, atol=1e-3 * np.abs(J_F).max())
    assert np.abs(fd - J_F).max() < np.abs(J_F).max()  # and not a coincidence of zeros
    assert np.linalg.matrix_rank(J_F, tol=1e-6 * np.abs(J_F).max()) == 3


def press_run(mode: str = "velocity"):
    d = wrist()
    d.setdefault("control", {})["mode"] = mode
    return simulate(parse_task(d), progress=False)


@pytest.mark.parametrize("mode", ["velocity", "acceleration"])
def test_the_wrench_converges_to_its_target_in_every_constrained_direction(mode):
    log = press_run(mode)
    assert log.outcome == "ok"
    a = log.arrays
    F, Fd = a["press/F_true"], a["press/F_d"]
    assert log.finished is not None and log.finished[0] == "success", (log.finished, log.events)
    end = F[-1]
    # within 2 %: of 10 N along the normal; the moments within 2 % of what 10 N gives at the peg's radius
    assert abs(end[0] - Fd[-1, 0]) <= 0.02 * 10.0
    assert np.abs(end[1:] - Fd[-1, 1:]).max() <= 0.02 * 10.0 * 0.012
    assert F[:, 0].max() < 12.0  # no large impact overshoot at 2 cm/s max approach
    # the deformation is logged, coupled and in equilibrium with the contact
    D = a["press/deformation"][-1]  # dx dy dz rx ry rz in the end's axes
    assert abs(D[4]) > 1e-3  # a tilt about y [rad] under a pure push and no moment
    K_real = np.array(wrist()["simulation"]["contacts"]["press"]["matrix"])
    w2 = K_real @ D  # the mount's wrench on the tool [N, N m], in the end's axes
    kin = Kinematics(log.task)
    kin.update(a["q"][-1])
    (c,) = [c for c in log.task.constraints if c.name == "press"]
    R1, p1, R2, p2 = kin.R[c.f1], kin.p[c.f1], kin.R[c.f2], kin.p[c.f2]
    R = R1.T @ R2
    w1 = np.concatenate([R @ w2[:3], R @ w2[3:]])  # in the face's axes
    _, Dp, Dw, _ = c.chart.local(R1.T @ (p2 - p1), R)
    T = np.linalg.inv(np.hstack([Dp, Dw]))  # columns: the twists that move one chart coordinate alone
    free = [c.chart.coords.index(x) for x in ("x", "y", "alpha")]
    # in equilibrium: no wrench along the directions the contact leaves free; along the others, F
    assert np.abs(T[:, free].T @ w1).max() < 1e-6 * np.abs(w1).max()
    np.testing.assert_allclose(T[:, list(c.sel)].T @ w1, end, rtol=0, atol=1e-6)


def test_a_diagonal_block_is_the_force_law_row_for_row():
    """The same rows from both laws, on the same state: F_m, J_Z qdot and the drift at random."""
    d = wrist()
    (press,) = [c for c in d["constraints"] if c["name"] == "press"]
    ks = [5000.0, 40.0, 60.0]
    press["force"] = {"stiffness": [[ks[i] if i == j else 0.0 for j in range(3)] for i in range(3)], "frame": "coords"}
    d["simulation"] = {}
    d["phases"], d["transitions"] = [], []
    block = compile_task(parse_task(d))
    press["kind"], press["force"] = "force", {"stiffness": ks}
    rows = compile_task(parse_task(d))
    rng = np.random.default_rng(7)
    for order in (1, 2):
        for _ in range(5):
            F_m = rng.normal(5.0, 3.0, block.n_force)
            zdot, drift = rng.normal(0, 0.01, block.n_rows), rng.normal(0, 0.1, block.n_rows)
            outs = []
            for task in (block, rows):
                (c,) = [c for c in task.constraints if c.name == "press"]
                out = RowTargets(task.n_rows, task.n_force)
                law = get_law(c.kind)(task, [c], out)
                law.evaluate(SimpleNamespace(t=rng.uniform(0, 5), F_m=F_m, zdot=zdot, drift=drift, kin=None), order)
                outs.append(out)
            for key in ("rate", "z_d", "err", "err_z", "F_d"):
                np.testing.assert_allclose(getattr(outs[0], key), getattr(outs[1], key), rtol=1e-13, atol=1e-15)
            assert np.abs(outs[0].rate).max() > 1e-4


def refused(d: dict) -> list[tuple[str, str]]:
    with pytest.raises(TaskError) as e:
        validate(parse_task(d))
    return [(i.path, i.message) for i in e.value.issues]


def press_of(d: dict) -> dict:
    return next(c for c in d["constraints"] if c["name"] == "press")


@pytest.mark.parametrize("edit, path, words", [
    (lambda d: press_of(d)["force"]["stiffness"][0].__setitem__(4, 999.0), "constraints[1].force.stiffness[0][4]",
     "symmetric"),
    (lambda d: press_of(d)["force"].__setitem__("stiffness", [[1.0, 2.0], [2.0, 1.0]]), "constraints[1].force.stiffness",
     "6 x 6"),
    (lambda d: press_of(d)["force"].update(stiffness=[[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]], frame="coords"),
     "constraints[1].force.stiffness", "positive definite"),
    (lambda d: press_of(d)["force"].update(stiffness=[[1.0, 0], [0, 1.0]], frame="coords"),
     "constraints[1].force.stiffness", "3 x 3"),
    (lambda d: press_of(d).update(chart="spherical", coords=["r"]), "constraints[1].force.stiffness", "six coordinates"),
    (lambda d: press_of(d).update(relation="<="), "constraints[1].relation", "equality"),
    (lambda d: press_of(d)["force"].__setitem__("damping", 5.0), "constraints[1].force.damping", "rigid"),
    (lambda d: press_of(d).__setitem__("kind", "force"), "constraints[1].force.stiffness", "kind 'compliant'"),
    (lambda d: d["simulation"]["contacts"]["press"].__setitem__("stiffness", 1000.0),
     "simulation.contacts.press.stiffness", "matrix"),
    (lambda d: d["simulation"]["contacts"]["press"]["matrix"].pop(), "simulation.contacts.press.matrix", "6 x 6"),
])
def test_bad_compliance_is_refused_with_its_path(edit, path, words):
    d = wrist()
    edit(d)
    issues = refused(d)
    assert any(p == path and words in m for p, m in issues), issues


@pytest.mark.parametrize("friction", [0.3, 0.0])
def test_on_mujoco_the_wrench_converges_and_the_mount_deflects_as_modelled(friction):
    """The MuJoCo plant builds the mount (a body on six joints, the full K as applied forces) and a rigid face:
    the real wrench converges within 2 % (the shipped friction 0.3, and none). On a frictionless face, where the
    tool slides freely along the contact's free directions as the model assumes, the mount's joint deflection
    at the end is the model's deformation under that wrench, C W F (with friction the face holds the tool
    sideways: the deflection then differs by ~5 %)."""
    pytest.importorskip("mujoco")
    d = wrist()
    for o in d["objects"]:
        o["friction"] = friction
    task = compile_task(parse_task(d))
    plant = make_plant(task, "mujoco")
    log = simulate(task, progress=False, plant=plant)
    assert log.finished is not None and log.finished[0] == "success", (log.finished, log.events)
    F, Fd = log["press/F_true"], log["press/F_d"]
    assert abs(F[-1, 0] - Fd[-1, 0]) <= 0.02 * 10.0
    assert np.abs(F[-1, 1:] - Fd[-1, 1:]).max() <= 0.02 * 10.0 * 0.012
    assert F[:, 0].max() < 12.0
    assert np.abs(log["hold/z"][-1]).max() < 1e-5  # the real tool where 'hold' asks (modal rows, in physics)
    (mount,) = plant.system.mounts.rows
    q_m = plant.data.qpos[mount.qpos]  # dp, dtheta in f2's axes: the deformation to first order
    D = log["press/deformation"][-1]
    assert abs(q_m[4]) > 1e-3  # the coupled tilt, in the physics too
    if friction == 0.0:
        assert np.abs(q_m - D).max() < 1e-3 * np.abs(D).max(), (q_m, D)


def test_the_mujoco_plant_refuses_a_mount_it_cannot_build():
    pytest.importorskip("mujoco")
    d = wrist()
    press = press_of(d)
    press["force"] = {"stiffness": [[5000.0, 0, 0], [0, 40.0, 0], [0, 0, 40.0]], "frame": "coords"}
    d["simulation"] = {}
    with pytest.raises(TaskError) as e:
        simulate(parse_task(d), duration=0.01, progress=False, plant="mujoco")
    assert any(i.path == "constraints[1].force.frame" and "6 x 6" in i.message for i in e.value.issues)


def test_the_force_sensors_measurement_model_of_a_compliant_contact_is_sign_K_c_z():
    """What an estimator predicts a force sensor reads (h, and its Jacobian H): sign K_c z over the contact's
    rows, the block a matrix (the kinematic plant's truth at an in-contact pose, with the model's mount)."""
    from taskspec.solver.sensing.force import ForceSensorModel, ForceSensorSpec

    d = wrist()
    d["simulation"] = {}  # the real mount is the model's
    spec = parse_task(d)
    task, kin, q = contact_task()
    task = compile_task(spec)
    kin = Kinematics(task)
    kin.update(q)
    (c,) = [c for c in task.constraints if c.name == "press"]
    sensor = ForceSensorModel(ForceSensorSpec(name="ft", kind="force", sigma=0.1), 0, task)
    view = SimpleNamespace(R=kin.R, p=kin.p, Jv=kin.Jv, Jw=kin.Jw, n_cols=task.nv)
    h, H = sensor.predict(view)
    F = Contacts(task).force(kin.z, kin.R, kin.p)[c.force_slice]
    assert F[0] > 1.0
    np.testing.assert_allclose(h[c.force_slice], F, rtol=1e-12, atol=1e-12)  # offset 0: pen = sign z
    S = c.mount.sign * c.mount.stiffness(kin.R[c.f1], kin.p[c.f1], kin.R[c.f2], kin.p[c.f2])
    np.testing.assert_allclose(H[c.force_slice], S @ kin.J[c.rows], rtol=1e-12, atol=1e-9)


def torque_run(plant: str, duration: float | None = None):
    d = wrist()
    d.setdefault("control", {})["mode"] = "torque"
    task = compile_task(parse_task(d))
    return task, simulate(task, progress=False, plant=plant, duration=duration)


def test_in_torque_mode_the_drives_hold_the_contact_forces():
    """Paper IV.C, eqs. 22-23: the joint torque carries J_Z^T (sign F) for the force rows on top of M qddot + h.
    At rest against the face (the end of the kinematic run) the logged torque is gravity plus the torque that
    holds the measured wrench: tau = g(q) + J_Z,F^T (s F)."""
    task, log = torque_run("kinematic")
    assert log.finished is not None and log.finished[0] == "success", log.finished
    q, qdot, tau, F = log["q"][-1], log["qdot"][-1], log["tau"][-1], log["press/F"][-1]
    assert np.abs(qdot).max() < 1e-3
    kin = Kinematics(task)
    kin.update(q)
    (c,) = [c for c in task.constraints if c.name == "press"]
    tau_c = kin.J[c.rows].T @ (c.sign * F)
    g = pin.computeGeneralizedGravity(task.model, task.model.createData(), q)
    assert np.abs(tau_c).max() > 0.5  # 10 N at the arm's reach: a torque the test can see
    np.testing.assert_allclose(tau, g + tau_c, rtol=0, atol=2e-3 * np.abs(tau_c).max())


def test_in_torque_mode_on_mujoco_the_arm_presses_the_face():
    """MuJoCo's face pushes back on the arm: without the contact torque the approach stalled at 0.05 N; with
    it the wrench comes to 10 N (within 2 %, the moments within 0.03 N m: a steady offset, the second-order
    force law having no integral and MuJoCo's arm not being exactly the model's)."""
    pytest.importorskip("mujoco")
    _, log = torque_run("mujoco", duration=12.0)  # pressing from 4.4 s; steady from ~11 s
    F = log["press/F_true"]
    assert abs(F[-1, 0] - 10.0) <= 0.2 and np.abs(F[-1, 1:]).max() <= 0.03  # measured 10.09 N, 0.02 N m
    assert F[:, 0].max() < 12.0


def test_the_free_rows_control_where_the_tool_really_is():
    """The modal decoupling (De Schutter et al. 1997; the paper's footnote 5): 'hold' (x, y, alpha, the
    coordinates the contact leaves free) names the real tool. In contact its rows are the real tool's
    coordinates, the undeformed tool moved by the mount's deformation (against the independent least-energy
    equilibrium, to first order), and their Jacobian is their derivative."""
    task, kin, q = contact_task(z_above=-4e-4, beta=-1e-3)  # pressed in, and tilted: the contact turns it back
    (c,) = [c for c in task.constraints if c.name == "press"]
    (g,) = [g for g in task.constraints if g.name == "hold"]
    chart = c.chart
    R1, p1, R2, p2 = kin.R[c.f1], kin.p[c.f1], kin.R[c.f2], kin.p[c.f2]
    d, R = R1.T @ (p2 - p1), R1.T @ R2
    nominal = chart.values(d, R)[g.sel]
    _, delta = least_energy(c.mount.K, d, R, c.sel, chart)  # the model's mount: the controller's belief
    X = pin.SE3(R, d) * pin.exp6(pin.Motion(delta[:3], delta[3:]))
    real = chart.values(X.translation, X.rotation)[g.sel]
    shift, modal = real - nominal, kin.z[g.rows] - nominal
    assert np.abs(shift).max() > 5e-6  # 0.4 mm into the face moves the tool's free coordinates
    np.testing.assert_allclose(modal, shift, rtol=0, atol=1e-2 * np.abs(shift).max())  # measured 3e-3
    J = kin.J[g.rows].copy()
    h = 1e-7
    fd = np.zeros_like(J)
    for i in range(task.model.nv):
        e = np.zeros(task.model.nv)
        e[i] = h
        kin.update(pin.integrate(task.model, q, e))
        zp = kin.z[g.rows].copy()
        kin.update(pin.integrate(task.model, q, -e))
        fd[:, i] = (zp - kin.z[g.rows]) / (2 * h)
    kin.update(q)
    np.testing.assert_allclose(fd, J, rtol=0, atol=1e-3 * np.abs(J).max())
    # out of contact the rows are the undeformed tool's
    task, kin, q = contact_task(z_above=1e-3)
    R1, p1, R2, p2 = kin.R[c.f1], kin.p[c.f1], kin.R[c.f2], kin.p[c.f2]
    np.testing.assert_allclose(kin.z[g.rows], chart.values(R1.T @ (p2 - p1), R1.T @ R2)[g.sel], rtol=0, atol=1e-15)
