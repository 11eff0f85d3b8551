"""Every task in saved_tasks/ runs, and does what its description says."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.status import Flag
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.run.runner import simulate
from taskspec.solver.spec.taskfile import dumps, load_task, parse_task, shipped_tasks, to_dict

pytestmark = pytest.mark.slow  # every shipped task for its claimed duration


TASKS = Path(__file__).resolve().parent.parent / "saved_tasks"
ALL = sorted(p.name for p in shipped_tasks(TASKS))  # the MANIFEST, not whatever lies in the folder


def test_library_is_complete():
    for name in ("seam_following.json", "seam_following_geometric.json", "seam_following_mismatch.json",
                 "laser_cutting.json", "bimanual_carry.json", "conflict_priorities.json"):
        assert name in ALL


@pytest.mark.parametrize("name", ALL)
def test_every_task_is_canonical_and_compiles(name):
    path = TASKS / name
    spec = load_task(path)
    assert dumps(spec) == path.read_text()
    task = compile_task(spec)
    assert task.n_rows > 0


@pytest.fixture(scope="module")
def logs():
    return {}


def _log(logs, name, **kw):
    key = (name, tuple(sorted(kw.items())))
    if key not in logs:
        logs[key] = simulate(load_task(TASKS / name), progress=False, **kw)
    return logs[key]


def _after(log, t0):
    return log["t"] >= t0


def test_geometric_seam(logs):
    log = _log(logs, "seam_following_geometric.json")
    m = _after(log, 3.0)
    for c in ("contact_a", "contact_b"):
        assert np.abs(log[f"{c}/error"][m]).max() < 1e-5
    assert np.abs(log["perpendicular/error"][m]).max() < 1e-5
    assert np.abs(log["along_seam/error"][m]).max() < 1e-4
    # contact point a really travels along the seam: +-5 cm
    x = log["along_seam/z"][m, 0]
    assert x.max() - x.min() > 0.09


def test_laser_spot_traces_the_circle_with_the_beam_perpendicular(logs):
    log = _log(logs, "laser_cutting.json")
    m = _after(log, 3.0) & (log["t"] <= 14.0)
    xy = log["spot/z"][m]
    r = np.hypot(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(r, 0.05, atol=1e-3)
    # the circle is closed: the spot went all the way round (angle spans 2 pi)
    ang = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    assert abs(ang[-1] - ang[0]) > 2 * np.pi
    assert np.abs(log["standoff/error"][m]).max() < 1e-4
    assert np.abs(log["beam_perpendicular/error"][m]).max() < 1e-3


def test_laser_redundancy_is_resolved_by_joint_weights(logs):
    """W_q ten times heavier on joint 1 makes joint 1 move much less than with
    uniform weights, and another joint (3) takes over its share."""
    heavy = _log(logs, "laser_cutting.json")
    d = to_dict(load_task(TASKS / "laser_cutting.json"))
    d["posture"]["joint_weights"] = {}
    uniform = simulate(parse_task(d), progress=False)
    m = _after(heavy, 3.0)
    travel_h = np.ptp(heavy["q"][m], axis=0)
    travel_u = np.ptp(uniform["q"][m], axis=0)
    assert travel_h[0] < 0.3 * travel_u[0]
    assert travel_h[2] > 1.3 * travel_u[2]
    # both still do the task
    assert np.abs(uniform["standoff/error"][m]).max() < 1e-4


def test_bimanual_hands_keep_their_relative_pose(logs):
    log = _log(logs, "bimanual_carry.json")
    assert np.abs(log["hold_box/error"]).max() < 1e-6
    m = _after(log, 2.0)
    assert np.abs(log["carry_path/error"][m]).max() < 1e-3
    z = log["carry_path/z"][:, 2]
    assert np.ptp(z) > 0.15  # the pair really moved (a 20 cm vertical swing)
    # one model, one q: both arms moved
    q = log["q"]
    assert np.ptp(q[:, :7], axis=0).max() > 0.1 and np.ptp(q[:, 7:], axis=0).max() > 0.1


def test_conflict_priorities(logs):
    log = _log(logs, "conflict_priorities.json")
    tip = log["tip_at_target/error"]
    tail = log["tail_to_goal/error"]
    end = _after(log, 6.0)
    # priority 0 is met exactly
    assert np.abs(tip[end]).max() < 1e-8
    # priority 1 is met as well as it can be: with the tip held, the tail lies on a
    # 10 cm sphere around the target, so the best residual is |goal - target| - 0.1.
    spec = load_task(TASKS / "conflict_priorities.json")
    obj = {o.name: np.array(o.pose.xyz) for o in spec.objects}
    best = np.linalg.norm(obj["tail_goal"] - obj["target_point"]) - 0.1
    assert np.linalg.norm(tail[-1]) == pytest.approx(best, abs=1e-4)
    assert np.linalg.norm(tail[0]) > best + 0.05
    # first-order optimality: the residual's gradient has no component left in the
    # null space of the priority-0 rows
    task = compile_task(spec)
    kin = Kinematics(task)
    kin.update(log["q"][-1])
    c0, c1 = task.constraint("tip_at_target"), task.constraint("tail_to_goal")
    J0, J1 = kin.J[c0.rows], kin.J[c1.rows]
    N0 = np.eye(task.nv) - np.linalg.pinv(J0) @ J0
    assert not log["solver/flags"][-1] & Flag.LIMIT  # an interior optimum: no joint limit in the way
    grad = N0 @ J1.T @ tail[-1]
    assert np.linalg.norm(grad) < 1e-3 * np.linalg.norm(J1.T @ tail[-1])


def test_conflict_with_equal_priorities_gives_up_the_tip(logs):
    """The same two constraints at one priority: a weighted compromise moves the tip."""
    d = to_dict(load_task(TASKS / "conflict_priorities.json"))
    for c in d["constraints"]:
        c.pop("priority", None)
    log = simulate(parse_task(d), progress=False)
    assert np.linalg.norm(log["tip_at_target/error"][-1]) > 1e-3
