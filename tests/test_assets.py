"""A robot from a project-local URDF (assets/), end to end: it loads, its
J_Z matches finite differences, and a planar reach converges analytically."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.run.runner import simulate
from taskspec.solver.spec.taskfile import parse_task

URDF = "assets/robots/planar_3r.urdf"


def planar_task(target_xy, phi, **control):
    return parse_task({
        "format": 1, "name": "planar",
        "robots": [{"name": "arm", "source": URDF, "initial_q": {"joint1": 0.3, "joint2": 0.6, "joint3": 0.4}}],
        "objects": [{"name": "origin"}, {"name": "hand", "parent": "arm/tool"}],
        "features": [{"name": "w", "object": "origin"}, {"name": "tip", "object": "hand"}],
        "constraints": [
            {"name": "reach", "f1": "w", "f2": "tip", "coords": ["x", "y"],
             "target": {"type": "constant", "value": list(target_xy)}, "gain": 10.0},
            {"name": "heading", "f1": "w", "f2": "tip", "coords": ["alpha"],
             "target": {"type": "constant", "value": phi}, "gain": 10.0},
        ],
        "control": {"dt": 0.002, "duration": 3.0, **control},
    })


def test_urdf_from_assets_loads_with_prefixed_names():
    task = compile_task(planar_task([0.4, 0.3], 0.5))
    assert task.model.nq == 3
    assert task.model.existFrame("arm/tool")
    assert [task.model.names[i] for i in range(1, 4)] == ["arm/joint1", "arm/joint2", "arm/joint3"]
    np.testing.assert_allclose(task.q0, [0.3, 0.6, 0.4])


def test_planar_jacobian_matches_finite_differences():
    task = compile_task(planar_task([0.4, 0.3], 0.5))
    kin = Kinematics(task)
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, 3)
        kin.update(q)
        J = kin.J.copy()
        fd = np.zeros_like(J)
        for i in range(3):
            e = np.zeros(3)
            e[i] = h
            kin.update(pin.integrate(task.model, q, e))
            zp = kin.z.copy()
            kin.update(pin.integrate(task.model, q, -e))
            fd[:, i] = (zp - kin.z) / (2 * h)
        assert np.abs(J - fd).max() < 1e-7


def test_planar_reach_matches_inverse_kinematics():
    """Position and heading fix all three joints: the result must be the
    closed-form inverse kinematics of the 3R arm (elbow branch of the start)."""
    x, y, phi = 0.4, 0.3, 0.5
    log = simulate(planar_task([x, y], phi), progress=False)
    q = log["q"][-1]
    # wrist point, then the 2R inverse kinematics
    wx, wy = x - 0.15 * math.cos(phi), y - 0.15 * math.sin(phi)
    c2 = (wx**2 + wy**2 - 0.3**2 - 0.25**2) / (2 * 0.3 * 0.25)
    q2 = math.acos(c2)  # the start (q2 = 0.6) is on the positive branch
    q1 = math.atan2(wy, wx) - math.atan2(0.25 * math.sin(q2), 0.3 + 0.25 * math.cos(q2))
    q3 = phi - q1 - q2
    np.testing.assert_allclose(q, [q1, q2, q3], atol=1e-6)
