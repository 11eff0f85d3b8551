"""What the drives can do bounds the motion (issue "Reliability 3", limits
hard in torque mode): the kinematic plant's joint stops hold q inside the
URDF limits whatever the command; braking before a limit uses the
deceleration each drive can give at the state; a pose that gravity alone
holds beyond the torque limits is a tick with status error naming the joint.
The stress set of the issue is measured in bench/torque_stress.py (its
velocity criterion is not met yet, see the README)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import panda, task_dict
from taskspec.solver import api
from taskspec.solver.control.limits import JointLimits
from taskspec.solver.control.status import Status
from taskspec.solver.inspect import compile_task, joint_limits
from taskspec.solver.plants.stops import JointStops

OBJECTS = [{"name": "base", "parent": "panda/panda_link0"}, {"name": "tool", "parent": "panda/panda_hand_tcp"}]
FEATURES = [{"name": "w", "object": "base"}, {"name": "ee", "object": "tool"}]


def reach(value, *, coords="xyz", priority=0, name="far"):
    return {"name": name, "f1": "w", "f2": "ee", "coords": list(coords), "priority": priority, "gain": 50.0,
            "target": {"type": "constant", "value": value}}


def spec_of(constraints, **control):
    ctl = {"mode": "torque", "dt": 0.001, "duration": 2.5, **control}
    return api.parse_task(task_dict(robots=[panda()], objects=OBJECTS, features=FEATURES,
                                    constraints=constraints, control=ctl))


@pytest.fixture(scope="module")
def task():
    return compile_task(spec_of([reach([0.4, 0.0, 0.4])]))


def test_a_stop_holds_a_coordinate_at_its_limit_and_takes_its_velocity(task):
    stops = JointStops(task)
    lo, hi, iq, _ = joint_limits(task.model)
    q0 = task.q0.copy()
    q = q0.copy()
    q[3] = hi[3] + 0.2  # joint 4 driven 0.2 rad past its upper limit in one tick
    q[5] = q0[5] + 0.01  # joint 6 moves inside its range
    v = np.full(task.nv, 0.5)
    qs, vs = stops.apply(q0, q, v)
    assert qs[3] == hi[3] and vs[3] == 0.0
    assert qs[5] == q[5] and vs[5] == 0.5 and np.all(vs[np.arange(task.nv) != 3] == 0.5)
    inside = q0 + 0.001
    same_q, same_v = stops.apply(q0, inside, v)
    assert same_q is inside and same_v is v  # a tick inside the limits is not touched at all


def test_a_start_beyond_a_limit_may_move_back_but_not_further(task):
    stops = JointStops(task)
    lo, hi, _, _ = joint_limits(task.model)
    q0 = task.q0.copy()
    q0[3] = hi[3] + 0.1
    back, further = q0.copy(), q0.copy()
    back[3] -= 0.01
    further[3] += 0.01
    v = np.ones(task.nv)
    assert stops.apply(q0, back, v)[0][3] == back[3]
    qs, vs = stops.apply(q0, further, v)
    assert qs[3] == q0[3] and vs[3] == 0.0


def test_weak_drives_brake_earlier_before_a_position_limit(task):
    limits = JointLimits(task)
    lo, hi, _, _ = joint_limits(task.model)
    q = task.q0.copy()
    q[0] = hi[0] - 0.05  # 5 cm-rad of room left on joint 1
    strong_lo, strong_hi = limits.velocity_bounds(q, braking=True)
    a = np.full(task.nv, 1.0)  # a drive that can decelerate joint 1 by 1 rad/s^2 only
    weak_lo, weak_hi = limits.velocity_bounds(q, braking=True, a_brake=a)
    dt = task.dt
    assert weak_hi[0] == pytest.approx(-0.5 * dt + np.sqrt(0.25 * dt * dt + 2 * 0.05))  # v^2/2a + v dt/2 = d
    assert weak_hi[0] < strong_hi[0]
    unbounded = np.full(task.nv, np.inf)
    assert np.array_equal(limits.velocity_bounds(q, braking=True, a_brake=unbounded)[1], strong_hi)


def test_gravity_beyond_the_drives_is_an_error_naming_the_joint_and_the_stops_hold():
    """The hand pulled 1.5 m out at half the URDF's torque: the shoulder cannot hold the stretched arm.
    Those ticks say so (status error, panda_joint2, the torque needed); the joint stops keep every q
    inside its limits; the torque is never above its limit."""
    spec = spec_of([reach([1.5, 0.3, 0.6])], torque_scale=0.5, acceleration_limit=30.0)
    task = compile_task(spec)
    log = api.simulate(spec, progress=False)
    lo, hi, _, _ = joint_limits(task.model)
    q = log["q"]
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    tau_max = np.asarray(task.model.effortLimit) * 0.5
    assert np.all(np.abs(log["tau"]) <= tau_max + 1e-9)
    errors = log["solver/status"] == Status.ERROR
    assert errors.any(), "the drives were strong enough: the test would not see the error"
    said = [m for _, m in log.messages if m.startswith("gravity alone needs")]
    assert said and "panda/panda_joint2" in said[0] and "of its limit 43.50 N m" in said[0], log.messages[:5]
