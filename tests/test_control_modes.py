"""Acceleration-resolved (paper IV.B, eqs. 16-20) and torque-resolved (IV.C)
control: the drift term, second-order tracking, acceleration and torque
limits, inverse/forward dynamics consistency."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.control.modes import get_mode
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.control.status import Status
from taskspec.solver.run.runner import simulate
from taskspec.solver.spec.taskfile import load_task, parse_task, to_dict

from conftest import panda, random_configuration


def tcp_task(target, *, mode="acceleration", gain=100.0, coords=("x", "y", "z"), duration=1.5, control=None,
             robots=None, extra=()):
    d = {
        "format": 1,
        "name": "tcp",
        "robots": robots or [panda()],
        "objects": [{"name": "origin"}, {"name": "hand", "parent": "panda/panda_hand_tcp"}],
        "features": [{"name": "w", "object": "origin"}, {"name": "tcp", "object": "hand"}],
        "constraints": [{"name": "reach", "f1": "w", "f2": "tcp", "coords": list(coords),
                         "target": {"type": "constant", "value": list(target)}, "gain": gain}, *extra],
        "control": {"mode": mode, "dt": 0.002, "duration": duration, **(control or {})},
    }
    return parse_task(d)


def test_drift_is_the_second_derivative_of_z_along_a_geodesic():
    """Jdot_Z qdot = d^2/ds^2 z(q (+) s qdot) at s = 0 (eq. 16 with qddot = 0),
    checked against a second difference of z itself (not of J)."""
    d = to_dict(load_task("saved_tasks/seam_following_geometric.json"))
    d["control"]["mode"] = "acceleration"
    d["control"]["dt"] = 0.002
    for c in d["constraints"]:
        c["gain"] = 50.0
    task = compile_task(parse_task(d))
    mode = get_mode("acceleration")(task)
    kin = Kinematics(task)
    rng = np.random.default_rng(5)
    model = task.model
    worst = 0.0
    for _ in range(5):
        q = random_configuration(model, rng)
        v = rng.uniform(-1.0, 1.0, model.nv)
        kin.update(q)
        mode.sense(kin, q, v)
        drift = mode.drift.copy()
        np.testing.assert_allclose(mode.zdot, kin.J @ v)
        h = 1e-4
        zs = []
        for s in (-h, 0.0, h):
            kin.update(pin.integrate(model, q, v * s))
            zs.append(kin.z.copy())
        d2 = zs[0] - 2 * zs[1] + zs[2]
        ang = np.concatenate([c.angular for c in task.constraints])
        d2[ang] = (np.angle(np.exp(1j * (zs[2][ang] - zs[1][ang]))) - np.angle(np.exp(1j * (zs[1][ang] - zs[0][ang]))))
        fd = d2 / h**2
        worst = max(worst, np.abs(fd - drift).max() / (1.0 + np.abs(drift).max()))
    assert worst < 1e-4


def test_second_order_step_response_is_critically_damped():
    """K_D = 2 sqrt(K_P) by default: a 5 cm step in z settles without overshoot."""
    start = tcp_task([0.0], coords=("z",))
    z0 = compile_task(start)
    kin = Kinematics(z0)
    kin.update(z0.q0)
    target = kin.z[0] + 0.05
    log = simulate(tcp_task([target], coords=("z",)), progress=False)
    z = log["reach/z"][:, 0]
    assert z.max() <= target + 0.05 * 0.01  # < 1 % overshoot
    t = log["t"]
    assert abs(z[np.searchsorted(t, 1.0)] - target) < 1e-3
    # omega_n = 10 rad/s: after 0.2 s a critically damped step is 1 - 3 e^-2 = 59 % done
    frac = (z[np.searchsorted(t, 0.2)] - z[0]) / 0.05
    assert frac == pytest.approx(1 - 3 * np.exp(-2.0), abs=0.05)


def test_acceleration_and_velocity_continuity():
    log = simulate(tcp_task([0.6, 0.3, 0.2], gain=400.0, control={"acceleration_limit": 10.0}), progress=False)
    qddot, qdot = log["qddot"], log["qdot"]
    assert np.abs(qddot).max() <= 10.0 + 1e-9
    assert np.abs(np.diff(qdot, axis=0)).max() <= 10.0 * 0.002 + 1e-9
    assert np.abs(qddot).max() > 9.9  # the limit was what bounded the motion


def test_position_limits_hold_with_braking_distance():
    """A target behind the robot drives joints onto their limits; with finite
    acceleration the bound is the braking distance, and q never crosses."""
    log = simulate(tcp_task([-1.2, 0.0, 0.3], gain=100.0, duration=3.0, control={"acceleration_limit": 15.0}),
                   progress=False)
    task = log.task
    q = log["q"]
    lo, hi = task.q_lower, task.q_upper
    assert np.all(q <= hi + 1e-12) and np.all(q >= lo - 1e-12)
    assert np.any(np.isclose(q, hi, atol=1e-3) | np.isclose(q, lo, atol=1e-3))
    assert np.abs(log["qddot"]).max() <= 15.0 + 1e-9


def test_torque_mode_is_inverse_then_forward_dynamics():
    log = simulate(tcp_task([0.4, 0.2, 0.4], mode="torque", duration=0.6), progress=False)
    model = log.task.model
    data = model.createData()
    for n in (0, 50, 200):
        q, v, a, tau = log["q"][n], log["qdot"][n], log["qddot"][n], log["tau"][n]
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a), tau, atol=1e-8)
    # gravity is compensated: holding still costs torque
    assert np.abs(log["tau"][0]).max() > 1.0


def test_torque_limits_hold_and_shape_the_motion():
    fast = tcp_task([0.4, 0.3, 0.3], mode="torque", gain=400.0, duration=1.0, control={"acceleration_limit": 200.0})
    d = to_dict(fast)
    d["control"]["torque_scale"] = 0.4
    limited = parse_task(d)
    log = simulate(limited, progress=False)
    task = log.task
    tau_max = np.asarray(task.model.effortLimit) * 0.4
    assert np.all(np.abs(log["tau"]) <= tau_max + 1e-6)
    assert np.any(np.abs(log["tau"]) >= tau_max - 1e-3)  # some joint was torque-saturated
    assert not np.any(log["solver/status"] == Status.ERROR)
    free = simulate(fast, progress=False)
    assert np.abs(free["tau"]).max() > tau_max.max()  # without the limit it would have used more


def test_force_constraint_in_acceleration_mode():
    """Eq. (20): a second-order force loop still settles at F_d."""
    d = {
        "format": 1, "name": "press",
        "robots": [panda()],
        "objects": [{"name": "table", "pose": {"xyz": [0.307, 0.0, 0.477]}},
                    {"name": "tool", "parent": "panda/panda_hand_tcp"}],
        "features": [{"name": "surface", "object": "table"},
                     {"name": "tip", "object": "tool", "pose": {"rpy": [np.pi, 0.0, 0.0]}}],
        "constraints": [
            {"name": "level", "f1": "surface", "f2": "tip", "coords": ["x", "y", "alpha", "beta", "gamma"],
             "target": {"type": "constant", "value": 0.0}, "gain": 100.0},
            {"name": "press", "f1": "surface", "f2": "tip", "coords": ["z"], "kind": "force",
             "target": {"type": "constant", "value": 10.0}, "gain": 25.0, "force": {"stiffness": 5000.0}},
        ],
        "control": {"mode": "acceleration", "dt": 0.002, "duration": 4.0},
    }
    log = simulate(parse_task(d), progress=False)
    F = log["press/F_true"][:, 0]
    assert abs(F[-1] - 10.0) < 0.01
    assert F.max() < 12.0


def test_torque_mode_refuses_a_free_flyer():
    with pytest.raises(TaskError) as e:
        compile_task(tcp_task([0.0], coords=("z",), mode="torque",
                              robots=[{"name": "panda", "source": "example-robot-data:panda", "base": "free-flyer"}]))
    assert e.value.issues[0].path == "control.mode"


def test_stiff_gains_for_dt_are_refused():
    with pytest.raises(TaskError) as e:
        compile_task(tcp_task([0.0], coords=("z",), gain=1e5))
    assert e.value.issues[0].path == "constraints[0].gain"
