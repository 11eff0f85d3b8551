"""The ``mujoco`` plant: the task on rigid-body physics (MuJoCo), built from
the task. What it must get right: free space reaches what the kinematic plant
reaches, a force constraint's compliance is the task's stiffness (F = k z,
statically), the wrench a force/torque sensor reads is the contacts', joint
stops and torque limits hold in torque mode, and a task it cannot build gets
an error naming the part."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import taskspec.solver as ts
from taskspec.solver import native
from taskspec.solver.inspect import Recorder, compile_task, make_plant, shipped_tasks
from taskspec.solver.spec.assets import SAVED_TASKS
from taskspec.solver.run.simulation import Simulation

PANDA = {"name": "panda", "source": "example-robot-data:panda",
         "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]}
TOOL = {"name": "tool", "parent": "panda/panda_hand_tcp", "pose": {"xyz": [0.0, 0.0, -0.05]},
        "shape": {"type": "cylinder", "radius": 0.008, "length": 0.1}}


def _task(**kw) -> dict:
    d = {"format": 1, "name": "t", "robots": [copy.deepcopy(PANDA)], "objects": [copy.deepcopy(TOOL)],
         "features": [{"name": "tip", "object": "tool", "pose": {"xyz": [0.0, 0.0, 0.05]}}],
         "constraints": [], "control": {"dt": 0.002, "duration": 3.0}}
    for k, v in kw.items():
        d[k] = d[k] + v if isinstance(v, list) and k in ("objects", "features", "constraints") else v
    return d


def _tip0(spec):
    """The tip's world pose (R, p) at the task's q0."""
    task = compile_task(spec)
    i = task.feature_index["tip"]
    sim = Simulation(task)
    return sim.kin.R[i].copy(), sim.kin.p[i].copy()


def _run(spec, plant: str, seconds: float):
    sim = Simulation(spec, plant=plant)
    recs = []
    for _ in range(int(round(seconds / sim.task.dt))):
        r = sim.step()
        recs.append(r)
    return sim, recs


# ---------------------------------------------------------------- free space


def test_free_space_reaches_the_kinematic_plants_pose():
    """A 6-DOF pose target 8 cm and 0.2 rad away: both plants end within 1 mm and 1 mrad of each other."""
    base = ts.parse_task(_task())
    R0, p0 = _tip0(base)
    target = p0 + np.array([0.05, -0.04, -0.05])
    spec = ts.parse_task(_task(
        objects=[{"name": "goal", "pose": {"xyz": target.tolist(), "rpy": [0.0, 0.0, 0.0]}}],
        features=[{"name": "goal_f", "object": "goal"}],
        constraints=[{"name": "reach", "f1": "goal_f", "f2": "tip", "coords": ["x", "y", "z"],
                      "target": {"type": "constant", "value": 0.0}, "gain": 3.0},
                     {"name": "tilt", "f1": "goal_f", "f2": "tip", "coords": ["alpha", "beta", "gamma"],
                      "target": {"type": "constant", "value": 0.0}, "gain": 3.0}]))
    # the orientation target: the tip's own at q0 turned 0.2 rad about z (gamma of the ZYX Euler chart)
    from taskspec.solver.inspect import euler_zyx
    a, b, g = euler_zyx(R0)
    spec.constraints[1].target.value = [float(a) + 0.2, float(b), float(g)]
    kin, kr = _run(spec, "kinematic", 4.0)
    mj, mr = _run(spec, "mujoco", 4.0)
    assert np.max(np.abs(kr[-1].error)) < 1e-4, kr[-1].error  # the kinematic plant got there
    assert np.linalg.norm(kr[-1].error[:3] - mr[-1].error[:3]) <= 1e-3, (kr[-1].error, mr[-1].error)
    assert np.max(np.abs(kr[-1].error[3:] - mr[-1].error[3:])) <= 1e-3, (kr[-1].error, mr[-1].error)


# ---------------------------------------------------------------- force through stiffness


def _press(sensor_frame: str | None = None, k: float = 1e4):
    base = ts.parse_task(_task())
    _, p0 = _tip0(base)
    table = {"name": "table", "pose": {"xyz": [float(p0[0]), float(p0[1]), float(p0[2]) - 0.01],
                                        "rpy": [0.0, 0.0, 0.0]},
             "shape": {"type": "plane", "size": [0.3, 0.3]}}
    d = _task(objects=[table], features=[{"name": "top", "object": "table"},
                                         {"name": "tip_down", "object": "tool",
                                          "pose": {"xyz": [0.0, 0.0, 0.05], "rpy": [3.141592653589793, 0.0, 0.0]}}],
              constraints=[{"name": "press", "f1": "top", "f2": "tip_down", "coords": ["z"], "kind": "force",
                            "target": {"type": "constant", "value": 10.0}, "force": {"stiffness": k},
                            "max_rate": 0.02},
                           {"name": "keep", "f1": "top", "f2": "tip_down", "coords": ["x", "y", "alpha", "beta"],
                            "target": {"type": "constant", "value": 0.0}, "gain": 2.0}])
    d["constraints"][1]["target"] = {"type": "constant", "value": 0.0}
    if sensor_frame is not None:
        d["sensors"] = [{"name": "ft", "kind": "force", "frame": sensor_frame, "sigma": 1e-9, "seed": 1}]
    return ts.parse_task(d)


def test_the_surface_spring_is_the_tasks_stiffness_and_the_force_converges():
    """F = k z statically: the contact force equals k times the surface's spring deflection to 0.1 %, and the
    force constraint settles at 10 N on it."""
    spec = _press(k=1e4)
    sim, recs = _run(spec, "mujoco", 4.0)
    p = sim.plant
    F = recs[-1].F_true[0]
    deflection = -float(p.data.qpos[p.system.spring_qpos[0]])
    assert F == pytest.approx(1e4 * deflection, rel=1e-3), (F, deflection)
    assert F == pytest.approx(10.0, abs=0.1)
    assert recs[-1].F[0] == pytest.approx(10.0, abs=0.1)


def test_a_force_torque_sensor_reads_the_contact_force():
    """A sensor at the hand: the wrench it delivers is MuJoCo's contact force on the tool (here the one probe
    contact, along the table's normal), and the controller's force row resolved from it is the same 10 N."""
    spec = _press(sensor_frame="panda/panda_hand_tcp")
    sim, recs = _run(spec, "mujoco", 4.0)
    p = sim.plant
    m, d = p.model, p.data
    total = np.zeros(3)
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, f6)
        f = np.asarray(c.frame).reshape(3, 3).T @ f6[:3]  # geom1 on geom2, world axes
        robot1 = int(c.geom1) in set(p.system.probe_geoms.tolist())
        total += -f if robot1 else f
    reading = p.readings()["ft"]
    task = sim.task
    fid = task.model.getFrameId(spec.sensors[0].frame)  # the task's model names frames '<robot>/<frame>'
    data = task.model.createData()
    pin.framesForwardKinematics(task.model, data, p.state()[0])
    force_world = data.oMf[fid].rotation @ reading.force
    assert np.allclose(force_world, total, atol=1e-6), (force_world, total)
    assert force_world[2] == pytest.approx(10.0, abs=0.2)  # the table pushes the tool up with the 10 N
    assert recs[-1].F[0] == pytest.approx(10.0, abs=0.2)


# ---------------------------------------------------------------- torque mode


def test_torque_mode_keeps_the_joint_stops_and_the_torque_limits():
    """Torque mode at half the effort limits with a target 2 m away: no joint passes its stop (beyond MuJoCo's
    soft stop, 0.02 rad), no actuator ever exceeds the controller's limit."""
    spec = ts.parse_task(_task(
        objects=[{"name": "far", "pose": {"xyz": [2.0, 1.5, 0.4]}}],
        features=[{"name": "far_f", "object": "far"}],
        constraints=[{"name": "reach", "f1": "far_f", "f2": "tip", "coords": ["x", "y", "z"],
                      "target": {"type": "constant", "value": 0.0}, "gain": 40.0}],
        control={"dt": 0.002, "duration": 3.0, "mode": "torque", "torque_scale": 0.5}))
    sim = Simulation(spec, plant="mujoco")
    p, task = sim.plant, sim.task
    lo, hi = task.model.lowerPositionLimit, task.model.upperPositionLimit
    tau_max = 0.5 * task.model.effortLimit
    worst_q, worst_tau = 0.0, 0.0
    moved = 0.0
    for _ in range(1500):
        sim.step()
        q, _ = p.state()
        worst_q = max(worst_q, float(np.max(np.maximum(lo - q, q - hi))))
        tau = np.zeros(task.nv)
        tau[p.system.act_v] = p.data.actuator_force
        worst_tau = max(worst_tau, float(np.max(np.abs(tau) - tau_max)))
        moved = max(moved, float(np.max(np.abs(q - task.q0))))
    assert moved > 0.3  # it did push hard
    assert worst_q <= 0.02, worst_q
    assert worst_tau <= 1e-9, worst_tau


# ---------------------------------------------------------------- what it cannot build


def test_a_robot_without_collision_geometry_is_named():
    spec = ts.load_task(next(p for p in shipped_tasks() if p.name == "planar_unfold.json"))
    with pytest.raises(ts.TaskError, match=r"robots\[0\]\.source: robot 'arm'") as e:
        make_plant(compile_task(spec), "mujoco")
    assert "collision" in str(e.value)


def test_a_force_row_without_a_surface_is_named():
    spec = _press()
    spec.constraints[0].coords = ["alpha"]
    spec.constraints[0].force.stiffness = 10.0
    with pytest.raises(ts.TaskError, match=r"constraints\[0\].*alpha"):
        make_plant(compile_task(spec), "mujoco")


def test_the_task_file_names_the_plant():
    """"plant": {"type": "mujoco", ...} selects the plant and its settings; a bad setting names its path."""
    d = _task()
    d["plant"] = {"type": "mujoco", "servo_kp": 5000.0}
    spec = ts.parse_task(d)
    sim = Simulation(spec)
    assert sim.plant.name == "mujoco" and sim.plant.settings.servo_kp == 5000.0
    d["plant"] = {"type": "mujoco", "timestep": -1}
    with pytest.raises(ts.TaskError, match=r"plant\.timestep"):
        ts.parse_task(d)
    d["plant"] = {"type": "bullet"}
    with pytest.raises(ts.TaskError, match="kinematic, mujoco"):
        ts.parse_task(d)


# ---------------------------------------------------------------- the fast paths are the reference paths


def _log(sim: Simulation, seconds: float) -> dict:
    rec = Recorder(sim.task, int(round(seconds / sim.task.dt)))
    sim.recorders.append(rec)
    for _ in range(rec.capacity):
        sim.step()
    return {k: v for k, v in rec.arrays().items() if k != "solver/time_us"}


@pytest.mark.parametrize("mode", ["velocity", "acceleration"])
def test_the_compiled_servo_substep_is_the_python_one_bit_for_bit(mode):
    """The servo law of each physics substep (the reference integrating the command, the tracking band, the
    computed-torque accelerations) in one compiled call gives the same MuJoCo state, bit for bit, as its
    Python loop, in both command orders (in velocity mode into the 10 N press's contact)."""
    spec = _press().model_copy(deep=True)
    spec.control.mode = mode
    logs = []
    for compiled in (True, False):
        sim = Simulation(spec, plant="mujoco")
        servo = sim.plant.servo
        servo._bind(sim.plant.data)  # bound now, so the Python loop can be chosen before the first tick
        assert (servo._law is not None) == native.AVAILABLE
        if not compiled:
            servo._law = None
        logs.append(_log(sim, 1.5))
    assert logs[0].keys() == logs[1].keys()
    for k in logs[0]:
        np.testing.assert_array_equal(logs[0][k], logs[1][k], err_msg=k)
    if mode == "velocity":
        assert logs[0]["press/F_true"][-1, 0] > 1.0  # in contact by then
    else:  # the second-order approach is slower: still on its way down
        assert np.ptp(logs[0]["press/z"][:, 0]) > 1e-3


def test_the_in_process_samples_are_the_checked_readings():
    """A simulation takes a MuJoCo plant's samples in process (Plant.samples, no checks); the same run through
    the loop's path (readings() and their checks) gives the same log, bit for bit: a force sensor, the
    distance sensor of the laser task (mj_ray, NaN for no return)."""
    for spec, seconds in ((_press(), 1.0), (ts.load_task(SAVED_TASKS / "contour_following_laser.json"), 0.4)):
        logs = []
        for in_process in (True, False):
            sim = Simulation(spec, plant="mujoco")
            assert sim._in_process
            sim._in_process = in_process
            logs.append(_log(sim, seconds))
        for k in logs[0]:
            np.testing.assert_array_equal(logs[0][k], logs[1][k], err_msg=k)


def test_a_wrench_sensor_takes_the_checked_path():
    """A force/torque sensor's wrench is resolved into force rows by the controller: no in-process samples."""
    sim = Simulation(_press(sensor_frame="panda/panda_hand_tcp"), plant="mujoco")
    assert sim.plant.samples() is None and "ft" in sim.plant.readings()
