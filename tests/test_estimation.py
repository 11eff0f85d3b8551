"""On-line estimation (issue 8): the EKF's steps and its consistency, a
filter that fails (ill-conditioned, diverging, raising) never stops the loop
and holds its estimate, reset() restores the prior, the feedforward
J_u chi_hat' against finite differences, measured_by, objects carried by
objects, what the log and summary hold, and every bad specification refused
with its JSON path. Format-1 tasks without sensing keep their old pipeline."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from conftest import ROOT, task_dict
from taskspec.solver.compile.task import compile_task
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.estimation.ekf import EKF
from taskspec.solver.estimation.filter import Filter, register_estimator
from taskspec.solver.spec.registry import ESTIMATORS, PROCESS_MODELS
from taskspec.solver.estimation.status import EstimatorStatus
from taskspec.solver.run.runner import run_task, simulate
from taskspec.solver.sensing.layout import has_sensing
from taskspec.solver.run.report import integrated_autocorrelation, nees_statistics
from taskspec.solver.run.simulation import Simulation
from taskspec.solver.spec.taskfile import load_task, parse_task

TASKS = ROOT / "saved_tasks"
LEGACY = ["seam_following.json", "seam_following_geometric.json", "seam_following_mismatch.json",
          "laser_cutting.json", "bimanual_carry.json", "conflict_priorities.json"]


# --------------------------------------------------------------------------- the filter alone


def test_ekf_constant_velocity_is_consistent_in_monte_carlo():
    """A linear constant-velocity problem with the prior drawn from itself:
    the Monte-Carlo average NEES is n (= 2) within its 95% interval."""
    dt, M = 0.01, 40
    F, Q = PROCESS_MODELS["constant_velocity"].blocks(np.array([0.05]), dt)
    L = np.linalg.cholesky(Q + 1e-18 * np.eye(2))
    P0 = np.diag([0.01 ** 2, 0.05 ** 2])
    total = []
    for seed in range(M):
        rng = np.random.default_rng(seed)
        x = rng.multivariate_normal(np.zeros(2), P0)
        ekf = EKF(np.zeros(2), P0, F, Q, np.array([1e6, 1e6]))
        nees = []
        for n in range(300):
            x = F @ x + L @ rng.standard_normal(2)
            ekf.predict()
            if n % 3 == 0:
                y = x[0] + 0.002 * rng.standard_normal()
                status, _ = ekf.update(np.array([y - ekf.x[0]]), np.array([[1.0, 0.0]]), np.array([0.002 ** 2]))
                assert status == EstimatorStatus.OK
                e = ekf.x - x
                nees.append(e @ np.linalg.solve(ekf.P, e))
        total.append(nees)
    avg = np.mean(total, axis=0)  # the Monte-Carlo NEES per update
    from scipy import stats

    lo, hi = stats.chi2.ppf(0.025, 2 * M) / M, stats.chi2.ppf(0.975, 2 * M) / M
    inside = np.mean((avg >= lo) & (avg <= hi))
    assert inside >= 0.9, inside  # ~95% of the instants inside the interval (Bar-Shalom's test)
    assert abs(avg.mean() - 2.0) < 0.2


def test_ekf_refuses_a_bad_update_and_freezes_when_diverged():
    ekf = EKF(np.zeros(2), np.eye(2), np.eye(2), np.zeros((2, 2)), np.array([10.0, 10.0]))
    x0, P0 = ekf.x.copy(), ekf.P.copy()
    assert ekf.update(np.array([np.nan]), np.array([[1.0, 0.0]]), np.array([1.0]))[0] == EstimatorStatus.REJECTED
    assert ekf.update(np.array([1.0]), np.array([[1.0, 0.0]]), np.array([-2.0]))[0] == EstimatorStatus.REJECTED
    assert ekf.update(np.ones(2), np.array([[1.0, 0.0], [1.0, 0.0]]), np.array([0.0, 0.0]))[0] \
        == EstimatorStatus.REJECTED  # S singular
    assert np.array_equal(ekf.x, x0) and np.array_equal(ekf.P, P0)  # held
    walk = EKF(np.zeros(1), np.eye(1), np.eye(1), np.eye(1), np.array([5.0]))
    for _ in range(3):
        walk.predict()
    assert walk.check() == EstimatorStatus.OK
    for _ in range(3):
        walk.predict()
    assert walk.check() == EstimatorStatus.DIVERGED and walk.frozen
    P = walk.P.copy()
    walk.predict()
    assert np.array_equal(walk.P, P)  # frozen: held
    assert walk.update(np.ones(1), np.eye(1), np.ones(1))[0] == EstimatorStatus.DIVERGED


def test_nees_statistics_use_the_effective_sample_size():
    rng = np.random.default_rng(0)
    iid = rng.chisquare(3, 2000)
    s = nees_statistics(iid, 3)
    assert s["effective_samples"] == pytest.approx(2000, rel=0.2) and s["inside"]
    slow = np.repeat(rng.chisquare(3, 50), 40)  # each value 40 times: 50 independent samples
    assert integrated_autocorrelation(slow) == pytest.approx(40, rel=0.35)
    s = nees_statistics(slow, 3)
    assert s["interval_95"][1] - s["interval_95"][0] > 3 * (s["interval_95_iid"][1] - s["interval_95_iid"][0])


# --------------------------------------------------------------------------- a small task with a camera


def _camera_task(**estimator) -> dict:
    return task_dict(
        objects=[{"name": "box", "pose": {"xyz": [0.45, 0.0, 0.1]}, "shape": {"type": "box", "size": [0.1, 0.1, 0.1]},
                  "truth": {"offset": {"xyz": [0.01, -0.01, 0.0]},
                            "motion": {"type": "constant_velocity", "xyz": [0.0, 0.03, 0.0]}}},
                 {"name": "hand", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "top", "object": "box", "pose": {"xyz": [0, 0, 0.05], "rpy": [math.pi, 0, 0]}},
                  {"name": "tcp", "object": "hand"}],
        constraints=[{"name": "hover", "f1": "top", "f2": "tcp", "coords": ["x", "y", "z"],
                      "target": {"type": "constant", "value": [0.0, 0.0, -0.15]}, "gain": 5.0}],
        sensors=[{"name": "cam", "kind": "pose", "f1": "tcp", "f2": "top", "coords": ["x", "y", "z"],
                  "sigma": 0.002, "rate": 50.0, "delay": 5}],
        uncertainties=[{"name": "box_xy", "object": "box", "coords": ["x", "y"], "sigma": 0.02,
                        "model": "constant_velocity", "rate_sigma": 0.05}],
        estimators=[{"name": "ekf", "uncertainties": ["box_xy"], "sensors": ["cam"], **estimator}],
        control={"duration": 2.0})


def test_reset_restores_the_prior_and_the_tick_is_pure():
    task = compile_task(parse_task(_camera_task()))
    sim = Simulation(task)
    e = sim.sensing.estimators[0]
    x0 = e.x.copy()
    first = [sim.step() for _ in range(400)]
    chi_a = np.array([r.sensing.chi.copy() for r in first])
    q_a = np.array([r.q.copy() for r in first])
    assert not np.allclose(e.x, x0)
    sim.reset()
    assert np.array_equal(e.x, x0) and np.array_equal(e.P, e.filter.P0)
    again = [sim.step() for _ in range(400)]
    assert np.array_equal(np.array([r.sensing.chi.copy() for r in again]), chi_a)
    assert np.array_equal(np.array([r.q.copy() for r in again]), q_a)
    other = Simulation(task)  # a second simulation of the same task: the same log
    assert np.array_equal(np.array([other.step().q.copy() for _ in range(400)]), q_a)


def test_a_raising_estimator_reports_error_and_holds(monkeypatch):
    sim = Simulation(compile_task(parse_task(_camera_task())))
    e = sim.sensing.estimators[0]
    for _ in range(100):
        sim.step()
    held = e.x.copy()

    def boom(view):
        raise FloatingPointError("bad measurement")

    monkeypatch.setattr(e.sensors[0], "predict", boom)
    recs, chi, status = [], [], []
    for _ in range(200):  # the loop never raises
        recs.append(sim.step())
        chi.append(recs[-1].sensing.chi.copy())  # the record's arrays are views: copy what you keep
        status.append(int(recs[-1].sensing.status[0]))
    status = np.array(status)
    first = int(np.argmax(status == EstimatorStatus.ERROR))
    assert first < 20 and (status[first:] == EstimatorStatus.ERROR).all()
    assert "estimator ekf: FloatingPointError" in recs[first].message
    assert np.all(np.array(chi[first:]) == chi[first])  # held from then on (frozen)
    assert not np.array_equal(held, e.x) or first == 0
    assert all(np.isfinite(r.q).all() for r in recs)


def test_a_diverging_estimator_reports_and_holds():
    """A random walk with a large process noise and no usable readings
    (the camera sees nothing: rate 1 Hz) exceeds its sigma bound: diverged, frozen."""
    d = _camera_task(max_sigma_factor=3.0)
    d["uncertainties"][0].update(model="random_walk", process_noise=0.2)
    d["uncertainties"][0].pop("rate_sigma")
    d["sensors"][0]["rate"] = 1.0
    log = simulate(parse_task(d), progress=False)
    st = log["E/ekf/status"]
    assert st[-1] == EstimatorStatus.DIVERGED and (st == EstimatorStatus.DIVERGED).sum() > 100
    est = log["U/box_xy/estimate"][st == EstimatorStatus.DIVERGED]
    assert np.all(est == est[0])  # held
    assert np.isfinite(log["q"]).all() and (log["solver/status"] == 0).all()


def test_disabled_estimator_keeps_the_prior():
    log = simulate(parse_task(_camera_task(enabled=False)), progress=False)
    assert (log["E/ekf/status"] == EstimatorStatus.DISABLED).all()
    assert np.all(log["U/box_xy/estimate"] == 0.0) and np.all(log["U/box_xy/sigma"] == 0.02)


def test_feedforward_is_J_u_times_the_estimated_rate():
    """zdot_u (what the controller subtracts) against a finite difference of the
    constraint's z when the estimate moves along its rate."""
    sim = Simulation(compile_task(parse_task(_camera_task())))
    for _ in range(300):
        sim.step()
    e, kin = sim.sensing.estimators[0], sim.kin
    zu = np.zeros(sim.task.n_rows)
    e.feedforward_rates(kin, zu)
    x = e.x.copy()
    h = 1e-6

    def z_at(xx):
        kin.place_features(e.geometry(xx).disp.features)
        return kin.z.copy()

    step = np.zeros_like(x)
    step[e.uncertainties[0].state_pos] = x[e.uncertainties[0].state_rate] * h
    fd = (z_at(x + step) - z_at(x - step)) / (2 * h)
    z_at(x)
    assert np.abs(fd - zu).max() < 1e-8
    assert np.abs(zu).max() > 1e-3  # the box moves: there is something to compensate


def test_the_log_and_summary_hold_the_sensing_keys(tmp_path):
    summary = run_task(parse_task(_camera_task()), tmp_path, progress=False)
    log = np.load(tmp_path / "log.npz")
    for key in ("U/box_xy/estimate", "U/box_xy/sigma", "U/box_xy/truth", "U/box_xy/rate", "U/box_xy/rate_truth",
                "S/cam/y", "S/cam/y_true", "E/ekf/status", "E/ekf/nees", "E/ekf/rows", "hover/z_true"):
        assert key in log.files, key
    assert log["U/box_xy/estimate"].shape == (2000, 2) and log["S/cam/y"].shape == (2000, 3)
    assert np.isnan(log["S/cam/y"][:5]).all() and np.isfinite(log["S/cam/y"][5]).all()  # 50 Hz, 5 ticks late
    truth = log["U/box_xy/truth"]
    assert truth[-1] == pytest.approx([0.01, -0.01 + 0.03 * 1.999])
    est = summary["estimation"]["estimators"]["ekf"]
    assert est["uncertainties"]["box_xy"]["final_abs_error"][1] < 0.005
    assert est["nees"]["dof"] == 4 and len(est["nees"]["interval_95"]) == 2
    assert "estimator_ekf.png" in summary["files"]
    header = (tmp_path / "log.csv").read_text().splitlines()[0]
    assert "U/box_xy/estimate[1]" in header and "E/ekf/nees" in header


# --------------------------------------------------------------------------- measured_by, carried objects


def test_measured_by_takes_z_from_the_sensor():
    """A distance sensor on the tool, pointing down at a slab whose real top is
    2 cm higher than modelled: with measured_by the stand-off is met in the
    real world; without, in the model."""
    base = task_dict(
        objects=[{"name": "slab", "pose": {"xyz": [0.4, 0.0, 0.1]}, "shape": {"type": "box", "size": [0.4, 0.4, 0.02]},
                  "truth": {"offset": {"xyz": [0.0, 0.0, 0.02]}}},
                 {"name": "tool", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "top", "object": "slab", "pose": {"xyz": [0, 0, 0.01], "rpy": [math.pi, 0, 0]}},
                  {"name": "beam", "object": "tool"}],
        constraints=[{"name": "over", "f1": "top", "f2": "beam", "coords": ["x", "y"],
                      "target": {"type": "constant", "value": 0.0}},
                     {"name": "standoff", "f1": "top", "f2": "beam", "chart": "distance", "coords": ["plane"],
                      "target": {"type": "constant", "value": -0.2}, "measured_by": "laser"}],
        sensors=[{"name": "laser", "kind": "distance", "feature": "beam", "sigma": 1e-4, "rate": 200.0}],
        control={"duration": 2.0})
    log = simulate(parse_task(base), progress=False)
    # 'plane' of the beam in the flipped top frame is minus the range: the sensor reads +range, so target -0.2 ...
    # ... would not be met: measured_by reads the range itself (0.2 m). Use the sign of the coordinate:
    d = copy.deepcopy(base)
    d["features"][0]["pose"]["rpy"] = [0.0, 0.0, 0.0]  # top frame z up: 'plane' = +height = range
    d["constraints"][1]["target"]["value"] = 0.2
    log = simulate(parse_task(d), progress=False)
    y_true = log["S/laser/y_true"][:, 0]
    assert abs(y_true[-1] - 0.2) < 5e-4  # 20 cm above the real top
    z = log["standoff/z"][:, 0]
    held = log["S/laser/y"][:, 0]
    k = np.nonzero(~np.isnan(held))[0]
    assert np.allclose(z[k], held[k])  # the row's z is the reading (held between samples)
    d.pop("sensors")
    d["constraints"][1].pop("measured_by")
    model_only = simulate(parse_task(d), progress=False)
    assert abs(model_only["standoff/z"][-1, 0] - 0.2) < 1e-4
    assert abs(model_only["standoff/z_true"][-1, 0] - 0.18) < 1e-3  # the model is 2 cm off


def test_an_object_carried_by_an_object_compiles_to_the_same_features():
    nested = task_dict(
        objects=[{"name": "base", "pose": {"xyz": [0.3, 0.1, 0.2], "rpy": [0.1, 0.2, 0.3]}},
                 {"name": "part", "parent": "base", "pose": {"xyz": [0.05, 0.0, 0.1], "rpy": [0.0, 0.5, 0.0]}},
                 {"name": "hand", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "f", "object": "part", "pose": {"xyz": [0.01, 0.02, 0.03]}},
                  {"name": "t", "object": "hand"}],
        constraints=[{"name": "c", "f1": "f", "f2": "t", "coords": ["x"], "target": {"type": "constant", "value": 0}}])
    import pinocchio as pin

    from taskspec.solver.compile.poses import pose_to_se3
    from taskspec.solver.spec.geometry import Pose

    M = pose_to_se3(Pose(xyz=(0.3, 0.1, 0.2), rpy=(0.1, 0.2, 0.3))) * pose_to_se3(
        Pose(xyz=(0.05, 0.0, 0.1), rpy=(0.0, 0.5, 0.0))) * pin.SE3(np.eye(3), np.array([0.01, 0.02, 0.03]))
    task = compile_task(parse_task(nested))
    f = task.features[task.feature_index["f"]]
    assert np.allclose(f.R_off, M.rotation) and np.allclose(f.p_off, M.translation)
    assert not has_sensing(task.spec)


def test_the_real_world_moves_children_with_their_parent():
    d = task_dict(
        objects=[{"name": "base", "pose": {"xyz": [0.4, 0.0, 0.2]},
                  "truth": {"offset": {"xyz": [0.0, 0.0, 0.0], "rpy": [0.0, 0.0, 0.5]}}},
                 {"name": "part", "parent": "base", "pose": {"xyz": [0.1, 0.0, 0.0]}},
                 {"name": "hand", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "f", "object": "part"}, {"name": "t", "object": "hand"}],
        constraints=[{"name": "c", "f1": "f", "f2": "t", "coords": ["x", "y", "z"],
                      "target": {"type": "constant", "value": 0}}],
        control={"duration": 0.01})
    log = simulate(parse_task(d), progress=False)
    sim = Simulation(parse_task(d))
    view = sim.plant.world.real_view(sim.kin, 0.0)
    f = sim.task.feature_index["f"]
    assert np.allclose(view.p[f], [0.4 + 0.1 * math.cos(0.5), 0.1 * math.sin(0.5), 0.2])
    assert "c/z_true" in log.arrays


# --------------------------------------------------------------------------- formats, old tasks


@pytest.mark.parametrize("name", LEGACY)
def test_tasks_without_sensing_keep_their_pipeline(name):
    """A format-1 task senses through the one sensing system (its force rows through the implicit
    force sensor), with nothing of sensing in its record or log."""
    spec = load_task(TASKS / name)
    assert not has_sensing(spec)
    sim = Simulation(spec)
    assert "estimators" not in sim.stages
    if sim.task.n_force:
        assert sim.sensing.layout is None and [s.logged for s in sim.sensing.sensors] == [False]
    else:
        assert sim.sensing is None and "sensors" not in sim.stages
    assert sim.step().sensing is None


# --------------------------------------------------------------------------- bad specifications


def _paths(d) -> list[str]:
    with pytest.raises(TaskError) as err:
        parse_task(d)
    return [i.path for i in err.value.issues]


def test_bad_specifications_name_their_json_path():
    good = _camera_task()
    parse_task(good)
    cases = [
        (("sensors", 0, "f2"), "nowhere", "sensors[0].f2"),
        (("estimators", 0, "sensors", 0), "ghost", "estimators[0].sensors[0]"),
        (("estimators", 0, "uncertainties", 0), "ghost", "estimators[0].uncertainties[0]"),
        (("sensors", 0, "sigma"), 0.0, "sensors[0].sigma"),
        (("sensors", 0, "sigma"), -1.0, "sensors[0].sigma"),
        (("uncertainties", 0, "sigma"), 0.0, "uncertainties[0].sigma"),
        (("sensors", 0, "rate"), 33.0, "sensors[0].rate"),
        (("sensors", 0, "rate"), 2000.0, "sensors[0].rate"),
        (("uncertainties", 0, "object"), "nothing", "uncertainties[0].object"),
        (("uncertainties", 0, "object"), "hand", "uncertainties[0].object"),  # carried by the robot
        (("uncertainties", 0, "coords"), ["x", "radius"], "uncertainties[0].coords"),  # a box has no radius
        (("uncertainties", 0, "coords"), ["x", "warp"], "uncertainties[0].coords"),
        (("uncertainties", 0, "sigma"), [0.1, 0.1, 0.1], "uncertainties[0].sigma"),
        (("sensors", 0, "coords"), ["x", "zeta"], "sensors[0].coords"),
        (("sensors", 0, "delay"), -1, "sensors[0].delay"),
        (("objects", 0, "truth", "motion", "type"), "teleport", "objects[0].truth.motion"),
        (("constraints", 0, "measured_by"), "ghost", "constraints[0].measured_by"),
        (("constraints", 0, "measured_by"), "cam", "constraints[0].measured_by"),  # cam is on other features
    ]
    for keys, value, path in cases:
        d = copy.deepcopy(good)
        node = d
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
        assert path in _paths(d), (keys, value, _paths(d))


def test_more_bad_specifications():
    d = _camera_task()
    d["sensors"].append({"name": "laser", "kind": "distance", "feature": "nowhere", "sigma": 0.001})
    assert "sensors[1].feature" in _paths(d)
    d = _camera_task()
    d["sensors"].append(copy.deepcopy(d["sensors"][0]))
    assert "sensors[1].name" in _paths(d)
    d = _camera_task()
    d["objects"][1]["parent"] = "later"
    d["objects"].append({"name": "later"})
    assert "objects[1].parent" in _paths(d)
    d = _camera_task()
    d["estimators"].append(copy.deepcopy(d["estimators"][0]) | {"name": "second"})
    assert "estimators[1].uncertainties[0]" in _paths(d) and "estimators[1].sensors[0]" in _paths(d)
    d = _camera_task()
    d["sensors"].append({"name": "ft", "kind": "force", "sigma": 0.1})
    assert "sensors[1].kind" in _paths(d)  # no force constraint to measure
    seam = json.loads((TASKS / "seam_following_mismatch.json").read_text())
    seam["objects"][0]["truth"] = {"offset": {"xyz": [0.0, 0.0, 0.003]}}
    assert any(p.startswith("simulation.contacts.") and p.endswith(".offset") for p in _paths(seam))
    seam = json.loads((TASKS / "seam_following_mismatch.json").read_text())
    seam["sensors"] = [{"name": "ft", "kind": "force", "sigma": 0.1}]
    assert "simulation.force_sensor" in _paths(seam)  # two force sensors


def test_an_edit_keeps_the_estimates():
    """A GUI edit (set_task) of a gain keeps time and the estimator's state."""
    spec = parse_task(_camera_task())
    sim = Simulation(spec)
    for _ in range(600):
        sim.step()
    x = sim.sensing.estimators[0].x.copy()
    d = _camera_task()
    d["constraints"][0]["gain"] = 6.0
    sim.set_task(parse_task(d))
    assert sim.t == pytest.approx(0.6) and np.array_equal(sim.sensing.estimators[0].x, x)
    f = sim.task.feature_index["top"]
    g = sim.sensing.estimators[0].geometry(x)
    assert np.array_equal(sim.kin.p[f], g.disp.features[f][1])  # placed at the kept estimate
    d["uncertainties"][0]["sigma"] = 0.05  # a changed prior: start again from it
    sim.set_task(parse_task(d))
    assert np.all(sim.sensing.estimators[0].x == 0.0)


# --------------------------------------------------------------------------- an estimator algorithm of one's own


class InformationFilter(Filter):
    """The Kalman filter in information form: P+ = (P^-1 + H^T R^-1 H)^-1, x+ = x + P+ H^T R^-1 nu.
    Algebraically the EKF's update (the matrix inversion lemma), computed another way."""

    name = "information"

    def predict(self):
        if not self.frozen:
            self.x = self.F @ self.x
            self.P = self.F @ self.P @ self.F.T + self.Q
            self.version += 1

    def check(self):
        return int(EstimatorStatus.DIVERGED) if self.frozen else int(EstimatorStatus.OK)

    def update(self, nu, H, r):
        Rinv = np.diag(1.0 / r)
        P = np.linalg.inv(np.linalg.inv(self.P) + H.T @ Rinv @ H)
        self.x = self.x + P @ H.T @ Rinv @ nu
        self.P = 0.5 * (P + P.T)
        self.version += 1
        S = H @ self.P @ H.T + np.diag(r)
        return int(EstimatorStatus.OK), float(nu @ np.linalg.solve(S, nu))

    def step_to(self, nu, H, r):
        S = H @ self.P @ H.T + np.diag(r)
        return self.x + self.P @ H.T @ np.linalg.solve(S, nu)

    def nees(self, error):
        return float(error @ np.linalg.solve(self.P, error))


def test_an_estimator_algorithm_of_ones_own_runs_from_the_task_file():
    """estimators[].algorithm names a registered Filter; an information filter registered here gives
    the EKF's estimates (the same update computed another way) on the moving-box task, and an
    unknown algorithm is refused with its path and the known ones."""
    register_estimator(InformationFilter)
    try:
        ekf = simulate(parse_task(_camera_task()), progress=False)
        info = simulate(parse_task(_camera_task(algorithm="information")), progress=False)
    finally:
        ESTIMATORS.remove("information")
    a, b = ekf["U/box_xy/estimate"], info["U/box_xy/estimate"]
    assert np.abs(a[-1] - a[0]).max() > 1e-3  # it moved: the comparison says something
    np.testing.assert_allclose(b, a, atol=1e-9)
    np.testing.assert_allclose(info["U/box_xy/sigma"], ekf["U/box_xy/sigma"], rtol=1e-6)
    with pytest.raises(TaskError) as err:
        parse_task(_camera_task(algorithm="information"))
    assert "estimators[0].algorithm: unknown estimator algorithm 'information'; known: ekf" in str(err.value)
