"""Force constraints through stiffness (paper III, eqs. 11-12, 15) on a small
task: the Panda's tool tip pressing on a horizontal table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import task_dict

from taskspec.solver.compile.task import compile_task
from taskspec.solver.tick.pipeline import TickContext
from taskspec.solver.sensing.force import ForceSensorModel
from taskspec.solver.run.runner import simulate
from taskspec.solver.spec.taskfile import parse_task

K = 5000.0  # N/m


def table_task(constraints, *, contacts=None, sensor=None, duration=3.0):
    """Tool tip 1 cm above a table (normal +z); plus whatever constraints."""
    d = {
        "format": 1,
        "name": "press",
        "robots": [{"name": "panda", "source": "example-robot-data:panda",
                    "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]}],
        "objects": [
            {"name": "table", "pose": {"xyz": [0.307, 0.0, 0.477]}, "shape": {"type": "plane"}},
            {"name": "tool", "parent": "panda/panda_hand_tcp"},
        ],
        "features": [{"name": "surface", "object": "table"},
                     {"name": "tip", "object": "tool", "pose": {"rpy": [np.pi, 0.0, 0.0]}}],
        "constraints": [
            {"name": "level", "f1": "surface", "f2": "tip", "coords": ["x", "y", "alpha", "beta", "gamma"],
             "target": {"type": "constant", "value": [0.0, 0.0, 0.0, 0.0, 0.0]}, "gain": 5.0},
            *constraints,
        ],
        "control": {"dt": 0.001, "duration": duration},
        "simulation": {"contacts": contacts or {}, "force_sensor": sensor or {}},
    }
    return parse_task(d)


def press(F=10.0, gain=10.0, **kw):
    c = {"name": "press", "f1": "surface", "f2": "tip", "coords": ["z"], "kind": "force",
         "target": {"type": "constant", "value": F}, "gain": gain, "max_rate": 0.05, "force": {"stiffness": K}}
    c.update(kw)
    return c


def test_force_converges_first_order_without_overshoot():
    """In contact, Fdot = k zdot = K_PF (F_d - F): F approaches F_d
    exponentially with time constant 1/K_PF."""
    log = simulate(table_task([press()]), progress=False)
    t, F = log["t"], log["press/F_true"][:, 0]
    assert F.max() <= 10.0 + 1e-6
    assert abs(F[-1] - 10.0) < 1e-3
    t_contact = t[np.argmax(F > 0)]
    # free-space approach at K_PF F_d / k = 2 cm/s from 1 cm: contact after ~0.5 s
    assert t_contact == pytest.approx(0.5, abs=0.02)
    # one time constant (0.1 s) after contact: 1 - 1/e of the way
    i = np.searchsorted(t, t_contact + 0.1)
    assert F[i] == pytest.approx(10.0 * (1 - np.exp(-1.0)), abs=0.3)


def test_stiffer_real_world_speeds_up_the_loop_but_converges():
    """k_real = 2 k: the loop gain doubles (time constant 1/(2 K_PF)); the
    force still settles at F_d because the feedback is on the measured force."""
    log = simulate(table_task([press()], contacts={"press": {"stiffness": 2 * K}}), progress=False)
    t, F = log["t"], log["press/F_true"][:, 0]
    t_contact = t[np.argmax(F > 0)]
    i = np.searchsorted(t, t_contact + 0.05)
    assert F[i] == pytest.approx(10.0 * (1 - np.exp(-1.0)), abs=0.4)
    assert abs(F[-1] - 10.0) < 1e-3
    # penetration is F / k_real, half of what the model expects
    assert log["press/z"][-1, 0] == pytest.approx(-10.0 / (2 * K), rel=1e-3)


def test_max_rate_clamps_the_approach():
    log = simulate(table_task([press(max_rate=0.005)]), progress=False)
    z = log["press/z"][:, 0]
    speed = -np.diff(z) / 0.001
    assert speed.max() <= 0.005 + 1e-9
    assert speed.max() > 0.0049  # the clamp, not the gain, set the speed


def test_force_inequality_limits_a_geometric_push():
    """A geometric constraint at priority 1 pushes 5 mm into the table; a force
    constraint F <= 8 N at priority 0 stops it at 8 N."""
    push = {"name": "push", "f1": "surface", "f2": "tip", "coords": ["z"], "target": {"type": "constant",
            "value": -0.005}, "gain": 5.0, "priority": 1}
    limit = press(F=8.0, relation="<=")
    log = simulate(table_task([limit, push]), progress=False)
    F = log["press/F_true"][:, 0]
    assert F.max() <= 8.0 + 1e-6
    assert F[-1] == pytest.approx(8.0, abs=1e-3)
    assert log["push/error"][-1, 0] > 0.003  # the push did not get its 5 mm
    assert np.all(log["press/error"] <= 1e-6)  # the inequality never was violated


@pytest.mark.parametrize("force_first", [True, False])
def test_force_and_geometry_obey_priorities(force_first):
    """A force of 10 N (2 mm deep) against a geometric 'stay 1 mm deep': the
    higher priority wins exactly, the lower one keeps the difference."""
    geo = {"name": "depth", "f1": "surface", "f2": "tip", "coords": ["z"],
           "target": {"type": "constant", "value": -0.001}, "gain": 5.0, "priority": 1 if force_first else 0}
    frc = press(priority=0 if force_first else 1)
    log = simulate(table_task([frc, geo], duration=4.0), progress=False)
    F = log["press/F_true"][-1, 0]
    z = log["depth/z"][-1, 0]
    if force_first:
        assert F == pytest.approx(10.0, abs=1e-3)
        assert z == pytest.approx(-0.002, abs=1e-6)
    else:
        assert z == pytest.approx(-0.001, abs=1e-6)
        assert F == pytest.approx(5.0, abs=1e-2)


def _reading(sensor, F, n):
    """The implicit force sensor's reading at tick n of the true force F [N]."""
    return sensor.raw(n, None, TickContext(n, n * 1e-3, None, None, F_true=F))


def test_sensor_noise_is_seeded_and_filtered():
    """simulation.force_sensor (a task without sensors[]): the implicit force sensor's noise."""
    spec = table_task([press()], sensor={"noise_std": 0.5, "filter_time_constant": 0.0, "seed": 3})
    task = compile_task(spec)
    a, b = ForceSensorModel.implicit(task, 0), ForceSensorModel.implicit(task, 0)
    F = np.array([5.0])
    ra = np.array([_reading(a, F, n)[0] for n in range(5000)])
    rb = np.array([_reading(b, F, n)[0] for n in range(5000)])
    assert np.array_equal(ra, rb)
    assert np.std(ra) == pytest.approx(0.5, rel=0.05)
    assert np.mean(ra) == pytest.approx(5.0, abs=0.03)
    # the noise at tick n does not depend on which ticks were measured before
    c = ForceSensorModel.implicit(task, 0)
    assert _reading(c, F, 4321)[0] == ra[4321]
    other = compile_task(table_task([press()], sensor={"noise_std": 0.5, "seed": 4}))
    assert _reading(ForceSensorModel.implicit(other, 0), F, 10)[0] != ra[10]


def test_first_order_filter_time_constant():
    tau, dt = 0.05, 0.001
    task = compile_task(table_task([press()], sensor={"filter_time_constant": tau}))
    m = ForceSensorModel.implicit(task, 0)
    _reading(m, np.array([0.0]), 0)
    out = []
    for n in range(1, 400):
        out.append(_reading(m, np.array([1.0]), n)[0])
    # step response of y' = (u - y)/tau: 63 % after tau
    assert out[int(tau / dt) - 1] == pytest.approx(1 - np.exp(-1.0), abs=0.01)


@pytest.mark.parametrize("with_truth", [False, True], ids=["model world", "real world"])
def test_an_opening_in_the_contact_surface_removes_the_force_exactly_over_it(with_truth):
    """F_true = k max(0, -z) on the plate, 0 where the tip is within the opening's
    radius of its centre (in f1's x-y plane): the plant's world gives the same
    on the model's world (a format-1 task) and on a real world it builds (a truth)."""
    from taskspec.solver.api import Simulation
    d = task_dict(
        objects=[{"name": "plate", "pose": {"xyz": [0.45, 0.0, 0.3]}},
                 {"name": "tool", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "top", "object": "plate"}, {"name": "tip", "object": "tool"}],
        constraints=[{"name": "press", "f1": "top", "f2": "tip", "coords": ["z"], "kind": "force",
                      "target": {"type": "constant", "value": 5.0}, "force": {"stiffness": 1e4}}],
        simulation={"contacts": {"press": {"opening": {"center": [0.004, -0.003], "radius": 0.002}}}},
    )
    if with_truth:  # a truth on the plate that is zero: the sensing path, the same world
        d["objects"][0]["truth"] = {"offset": {"xyz": [0.0, 0.0, 0.0]}}
    task = compile_task(parse_task(d))
    sim = Simulation(task)
    world = sim.plant.world
    assert world.needed == with_truth
    kin = sim.kin
    i1, i2 = task.constraints[0].f1, task.constraints[0].f2
    R1, p1 = kin.R[i1].copy(), kin.p[i1].copy()
    rng = np.random.default_rng(3)
    for _ in range(200):
        d_local = np.array([0.004 + rng.uniform(-0.004, 0.004), -0.003 + rng.uniform(-0.004, 0.004),
                            rng.uniform(-0.002, 0.001)])
        kin.p[i2] = p1 + R1 @ d_local  # the tip placed by hand: the stage reads only the poses and z
        kin.z[task.constraints[0].rows] = d_local[2]
        ctx = TickContext(0, 0.0, sim.q, sim.qdot)
        ctx.kin = kin
        world.observe(kin, ctx)
        F = ctx.F_true
        inside = math.hypot(d_local[0] - 0.004, d_local[1] + 0.003) < 0.002
        assert F[0] == (0.0 if inside else pytest.approx(1e4 * max(0.0, -d_local[2])))
