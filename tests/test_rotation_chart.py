"""The rotation-vector charts, ``rotation`` (rx ry rz = log(R1^T R2)) and
``pose6`` (x y z rx ry rz), issue 19:

* J_Z against central finite differences with the chart's own maths here
  (the all-charts check in tests/test_charts.py covers the task scenes): the
  rotation rows are J_l^-1(z) R1^T (omega2 - omega1), exact at angles near 0
  (the series) and near pi;
* geodesic tracking: a pure-rotation target from a start that is not the
  identity is reached about ONE axis (the error's axis and the axis of the
  motion R(t) R(0)^T stay where they were at the start), which a straight line
  between the two rotation vectors would not do;
* an initial error of pi - 0.01 rad converges with no flip of the error's
  axis; the branch at pi is continuous from tick to tick;
* a target at ZYX beta = pi/2: refused on the pose chart (the message names
  rotation and pose6), accepted and reached on rotation and pose6;
* an equality naming some of rx ry rz but not all is refused with its path.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import pytest

from conftest import task_dict
from taskspec.solver.api import validate
from taskspec.solver.compile.charts import CHARTS
from taskspec.solver.compile.charts.rotation import left_jacobian, left_jacobian_inverse, so3_exp, so3_log
from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.control.laws.geodesic import BRANCH_BAND, continuous_branch
from taskspec.solver.run.runner import simulate
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.spec.taskfile import parse_task


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# --------------------------------------------------------------------------- the maths


@pytest.mark.parametrize("theta", [0.0, 1e-6, 1e-3, 0.3, 1.5, 2.5, 3.0, math.pi - 1e-3])
def test_rotation_rows_match_finite_differences(theta):
    """z' = J_l^-1(z) omega for R' = [omega]x R, against central differences of log (h = 1e-6)."""
    rng = np.random.default_rng(int(theta * 1000))
    worst = 0.0
    for _ in range(5):
        z = theta * unit(rng.normal(size=3))
        R = so3_exp(z)
        np.testing.assert_allclose(so3_log(R), z, atol=1e-12)
        w, h = unit(rng.normal(size=3)), 1e-6
        fd = (so3_log(so3_exp(h * w) @ R) - so3_log(so3_exp(-h * w) @ R)) / (2 * h)
        _, Dp, Dw, singular = CHARTS["rotation"].local(np.zeros(3), R)
        assert not singular and not Dp.any()
        worst = max(worst, float(np.abs(Dw @ w - fd).max()))
        np.testing.assert_allclose(left_jacobian(z) @ left_jacobian_inverse(z), np.eye(3), atol=1e-12)
    assert worst < 1e-6, worst
    print(f"\nrotation rows at theta = {theta:.4g}: worst |J_Z w - FD| = {worst:.3g}")


def test_pose6_is_position_and_rotation_vector():
    rng = np.random.default_rng(3)
    d = rng.normal(size=3)
    R = so3_exp(rng.normal(size=3))
    z, Dp, Dw, _ = CHARTS["pose6"].local(d, R)
    np.testing.assert_array_equal(z[:3], d)
    np.testing.assert_allclose(z[3:], so3_log(R), atol=1e-15)
    np.testing.assert_array_equal(Dp[:3], np.eye(3))
    assert not Dp[3:].any() and not Dw[:3].any()
    np.testing.assert_allclose(Dw[3:], left_jacobian_inverse(so3_log(R)), atol=1e-15)
    assert [CHARTS["pose6"].unit(x) for x in CHARTS["pose6"].coords] == ["m"] * 3 + ["rad"] * 3
    assert {CHARTS["rotation"].unit(x) for x in CHARTS["rotation"].coords} == {"rad"}


def test_the_branch_at_pi_stays_continuous():
    """Past pi along n, log says pi - s along -n; the error keeps n's direction (angle above pi)."""
    n = unit([0.3, -0.5, 0.8])
    prev = (math.pi - 0.002) * n
    e = so3_log(so3_exp((math.pi + 0.003) * n))  # principal: (pi - 0.003) about -n
    assert e @ n < 0
    kept = continuous_branch(e, prev)
    np.testing.assert_allclose(kept, (math.pi + 0.003) * n, atol=1e-9)
    np.testing.assert_allclose(so3_exp(kept), so3_exp(e), atol=1e-12)  # the same rotation
    # the short way again as soon as it is: away from pi, or the first tick
    assert continuous_branch(e, None) is e
    far = (math.pi - 2 * BRANCH_BAND) * -n
    assert continuous_branch(far, prev) is far


# --------------------------------------------------------------------------- closed loop on a Panda


def hand_start() -> tuple[np.ndarray, np.ndarray]:
    """The world pose (R, p) of panda_hand_tcp at the Panda's initial configuration."""
    task = compile_task(parse_task(task_dict(objects=[{"name": "hand", "parent": "panda/panda_hand_tcp"}],
                                             features=[{"name": "ee", "object": "hand"}])))
    kin = Kinematics(task)
    kin.update(task.q0)
    i = task.feature_index["ee"]
    return kin.R[i].copy(), kin.p[i].copy()


def hand_task(chart: str, target, ref_R: np.ndarray, ref_p: np.ndarray, *, gain=2.0, lm_damping=None) -> dict:
    """The hand (f2) relative to a world frame 'ref' (f1) at (ref_R, ref_p): all of the chart's
    coordinates at a constant target."""
    rpy = [float(v) for v in pin.rpy.matrixToRpy(ref_R)]
    d = task_dict(objects=[{"name": "ref", "pose": {"xyz": [float(v) for v in ref_p], "rpy": rpy}},
                           {"name": "hand", "parent": "panda/panda_hand_tcp"}],
                  features=[{"name": "r", "object": "ref"}, {"name": "ee", "object": "hand"}],
                  constraints=[{"name": "c", "f1": "r", "f2": "ee", "chart": chart, "coords": list(CHARTS[chart].coords),
                                "target": {"type": "constant", "value": [float(v) for v in target]}, "gain": gain}])
    if lm_damping is not None:
        d["control"] = {"lm_damping": lm_damping}
    return d


def axis_deviation(vectors: np.ndarray, axis: np.ndarray, floor: float) -> float:
    """[rad] the largest angle between ``axis`` and the vectors longer than ``floor`` (either sign)."""
    n = np.linalg.norm(vectors, axis=1)
    v = vectors[n > floor] / n[n > floor, None]
    return float(np.arccos(np.clip(np.abs(v @ unit(axis)), 0.0, 1.0)).max())


@pytest.mark.parametrize("chart", ["rotation", "pose6"])
def test_a_pure_rotation_target_is_tracked_along_the_geodesic(chart):
    """Start rotated by a = 1.2 rad about f1's z, target b = (1, 0.3, 0): the axis of the motion
    R(t) R(0)^T and of the error stay those of log(R_d R(0)^T) (within 2e-3 rad), where the
    straight line from a to b in rotation-vector space turns its axis by 0.108 rad. LM damping off:
    it weighs the rows by the Jacobian's singular values and bends any path (~0.015 rad here)."""
    R0, p0 = hand_start()
    a, b = np.array([0.0, 0.0, 1.2]), np.array([1.0, 0.3, 0.0])
    ref_R = R0 @ so3_exp(a).T  # R_ref^T R0 = exp(a)
    target = b if chart == "rotation" else np.r_[0.0, 0.0, 0.0, b]
    log = simulate(parse_task(hand_task(chart, target, ref_R, p0, lm_damping=0.0)), duration=4.0, progress=False)
    z, err = log.arrays["c/z"][:, -3:], log.arrays["c/error"][:, -3:]
    np.testing.assert_allclose(z[0], a, atol=1e-9)
    e0 = so3_log(so3_exp(b) @ so3_exp(a).T)
    np.testing.assert_allclose(err[0], -e0, atol=1e-9)  # err = log(R R_d^T)
    assert np.linalg.norm(err[-1]) < 1e-3
    motion = np.array([so3_log(so3_exp(v) @ so3_exp(z[0]).T) for v in z])
    dev_motion, dev_err = axis_deviation(motion, e0, 1e-3), axis_deviation(err, e0, 1e-3)
    straight = np.array([so3_log(so3_exp(a + s * (b - a)) @ so3_exp(a).T) for s in np.linspace(0.01, 1, 100)])
    assert axis_deviation(straight, e0, 1e-3) > 0.1  # what a difference of vectors would have done
    assert dev_motion < 2e-3 and dev_err < 2e-3, (dev_motion, dev_err)
    if chart == "pose6":
        assert np.abs(log.arrays["c/z"][-1, :3]).max() < 1e-4  # the tool centre held where it was
    print(f"\n{chart}: axis of the motion within {dev_motion:.2g} rad, of the error within {dev_err:.2g} rad")


@pytest.mark.parametrize(("chart", "axis"), [("rotation", (1.0, 0.0, 0.0)), ("rotation", (0.6, 0.8, 0.0)),
                                             ("pose6", (0.0, 0.0, 1.0))])
def test_an_error_of_nearly_pi_converges_without_a_flip(chart, axis):
    """Target pi - 0.01 rad from the start (default LM damping): the error's angle falls
    monotonically to < 1e-4 rad and its axis never turns round (e(t) . e(0) > 0 throughout)."""
    R0, p0 = hand_start()
    b = (math.pi - 0.01) * unit(axis)
    target = b if chart == "rotation" else np.r_[0.0, 0.0, 0.0, b]
    log = simulate(parse_task(hand_task(chart, target, R0, p0)), duration=6.0, progress=False)
    err = log.arrays["c/error"][:, -3:]
    angle = np.linalg.norm(err, axis=1)
    assert angle[0] == pytest.approx(math.pi - 0.01, abs=1e-9)
    assert np.all(np.diff(angle) <= 1e-12)
    assert np.all(err @ err[0] > 0.0)
    assert angle[-1] < 1e-4


def test_a_motion_through_the_branch_cut_takes_the_short_way():
    """Start at pi - 0.05 about n, target pi + 0.05 about n (written -(pi - 0.05) n): the error is
    0.1 rad and stays on n while z jumps from ~pi n to ~-pi n; a difference z_d - z (2 pi - 0.1)
    would turn the hand the long way round."""
    R0, p0 = hand_start()
    n = unit([0.0, 0.0, 1.0])
    a, b = (math.pi - 0.05) * n, -(math.pi - 0.05) * n
    log = simulate(parse_task(hand_task("rotation", b, R0 @ so3_exp(a).T, p0, gain=5.0)), duration=3.0,
                   progress=False)
    z, err = log.arrays["c/z"], log.arrays["c/error"]
    assert np.linalg.norm(err[0]) == pytest.approx(0.1, abs=1e-9)
    assert np.abs(np.linalg.norm(err, axis=1)).max() <= 0.1 + 1e-9
    assert z[0] @ n > 3.0 and z[-1] @ n < -3.0  # z crossed the cut
    assert np.linalg.norm(err[-1]) < 1e-4
    assert axis_deviation(err, n, 1e-4) < 1e-3


@pytest.mark.parametrize("chart", ["rotation", "pose6"])
def test_a_target_at_beta_half_pi_is_accepted_and_reached(chart):
    """R1^T R2 = Ry(pi/2) (ZYX beta = pi/2): refused on the pose chart, whose message names the
    rotation-vector charts; accepted on rotation and pose6 (rotation vector (0, pi/2, 0)) and
    reached."""
    I, o = np.eye(3), np.zeros(3)  # f1: the world frame
    issues = validate(hand_task("pose", [0.4, 0.1, 0.5, 0.0, math.pi / 2, 0.0], I, o))
    assert [i.path for i in issues] == ["constraints[0].target"]
    assert re.search(r"beta reaches 1.571 rad.*use chart 'rotation'.*'pose6'", issues[0].message), issues[0].message
    b = [0.0, math.pi / 2, 0.0]
    task = hand_task(chart, b if chart == "rotation" else [0.4, 0.1, 0.5, *b], I, o, gain=5.0)
    assert validate(task) == []
    log = simulate(parse_task(task), duration=4.0, progress=False)
    assert np.linalg.norm(log.arrays["c/error"][-1]) < 1e-4
    R = so3_exp(log.arrays["c/z"][-1, -3:])
    np.testing.assert_allclose(R, pin.rpy.rpyToMatrix(0.0, math.pi / 2, 0.0), atol=1e-4)
    assert not np.any(log.arrays["solver/flags"] & 2)  # nothing singular on the way


def test_an_equality_on_part_of_the_rotation_vector_is_refused():
    R0, p0 = hand_start()
    d = hand_task("pose6", [0.0] * 6, R0, p0)
    d["constraints"][0]["coords"] = ["x", "y", "z", "rx", "ry"]
    d["constraints"][0]["target"]["value"] = [0.0] * 5
    with pytest.raises(TaskError, match=r"constraints\[0\]\.coords.*rx ry rz are one rotation vector"):
        parse_task(d)
    d["constraints"][0]["coords"] = ["x", "y", "z"]  # position only: fine
    d["constraints"][0]["target"]["value"] = [0.0] * 3
    parse_task(d)
    d["constraints"][0].update(coords=["rz"], relation="<=", target={"type": "constant", "value": 0.5})
    parse_task(d)  # an inequality on one component is a plain bound
