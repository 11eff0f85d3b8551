"""Hard limits are hard (issue "Reliability"): joint position, velocity,
acceleration and torque limits hold in every mode and every solver status
(unreachable targets, starts beyond a limit, conflicting priorities,
infeasible inequalities); angle inequalities take the short way across the
+-pi cut; a posture placed above a constraint is held first; a failing QP
solver gets a second try before a level is dropped."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import panda, task_dict
from taskspec.solver import api
from taskspec.solver.control.hierarchy import Bounds, LevelProblem, solve_lexicographic
from taskspec.solver.inspect import compile_task, euler_zyx, feature_poses, joint_limits, summarize
from taskspec.solver.control.qp import QPBackend
from taskspec.solver.control.status import Flag, Status

OBJECTS = [{"name": "table"}, {"name": "tool", "parent": "panda/panda_hand_tcp"}]
FEATURES = [{"name": "w", "object": "table"}, {"name": "ee", "object": "tool"}]
TOL = 1e-9


def reach(value, *, coords=("x", "y", "z"), priority=0, relation="=", gain=5.0, name=None, **kw):
    rel = {"=": "eq", "<=": "le", ">=": "ge", "range": "range"}[relation]
    c = {"name": name or f"reach_{priority}_{rel}", "f1": "w", "f2": "ee", "coords": list(coords),
         "priority": priority, "relation": relation, "gain": gain, **kw}
    c["target"] = {"type": "constant", "value": value}
    return c


SCENES = {
    # 2 m beyond the workspace, at the top priority
    "unreachable": [reach([2.0, 1.5, 1.5])],
    # two priorities that want the hand in different places
    "conflict": [reach([0.5, 0.2], priority=0, coords=("x", "z")),
                 reach([0.1, -0.4, 0.9], priority=1)],
    # z >= 0.6 and z <= 0.4: infeasible inequalities (status relaxed)
    "infeasible": [reach(0.6, coords=("z",), relation=">=", name="above"),
                   reach(0.4, coords=("z",), relation="<=", name="below")],
}


def run(constraints, mode, *, robots=None, duration=1.5, control=None):
    ctl = {"mode": mode, "dt": 0.002, "duration": duration, **(control or {})}
    if mode != "velocity":
        for c in constraints:
            c["gain"] = 50.0
    spec = api.parse_task(task_dict(robots=robots or [panda()], objects=OBJECTS, features=FEATURES,
                                    constraints=constraints, control=ctl))
    return compile_task(spec), api.simulate(spec, progress=False)


def limits(task):
    lo, hi, iq, vmax = joint_limits(task.model)
    return lo, hi, vmax * task.spec.control.velocity_scale


@pytest.mark.parametrize("mode", ["velocity", "acceleration", "torque"])
@pytest.mark.parametrize("scene", list(SCENES))
def test_joint_limits_hold_in_every_mode_and_status(mode, scene):
    task, log = run([dict(c) for c in SCENES[scene]], mode)
    lo, hi, vmax = limits(task)
    q, v = log["q"], log["qdot"]
    assert np.all(q >= lo - TOL) and np.all(q <= hi + TOL)
    assert np.all(np.abs(v) <= vmax + TOL)
    if mode != "velocity":
        assert np.all(np.abs(log["qddot"]) <= task.spec.control.acceleration_limit + TOL)
    assert Status.ERROR not in set(log["solver/status"])
    if scene == "infeasible":
        assert Status.RELAXED in set(log["solver/status"])


@pytest.mark.parametrize("scene", list(SCENES))
def test_torque_never_exceeds_its_limit(scene):
    """Torque limits at 10 % of the URDF's (they bind: the arm is pushed to
    unreachable or conflicting targets against gravity); the applied torque
    never exceeds them, whatever the solver's status."""
    task, log = run([dict(c) for c in SCENES[scene]], "torque", control={"torque_scale": 0.1})
    tau_max = np.asarray(task.model.effortLimit) * 0.1
    ratio = np.abs(log["tau"]) / tau_max
    assert ratio.max() <= 1.0 + 1e-12, f"worst |tau| / tau_max = {ratio.max():.6f}"
    assert ratio.max() > 0.5  # the limits did bind: the test would see a violation


@pytest.mark.parametrize("mode", ["velocity", "acceleration"])
def test_a_start_beyond_a_limit_moves_back_and_never_further(mode):
    """A file cannot start a joint beyond its limit (validate refuses such an initial_q, issue 21),
    but a state can be there (a plant's robot pushed out): the compiled task is started there."""
    task, _ = run([reach([0.35, 0.0, 0.45])], mode, duration=0.002)
    j = task.model.joints[task.model.getJointId("panda/panda_joint4")]
    task.q0[j.idx_q] = 0.05  # upper limit -0.0698: 0.12 rad beyond
    log = api.simulate(task, duration=2.0, progress=False)
    q4 = log["q"][:, j.idx_q]
    hi = task.model.upperPositionLimit[j.idx_q]
    beyond = q4[:-1] > hi
    assert beyond[0] and np.all(np.diff(q4)[beyond] <= TOL)  # never further out while beyond it
    assert q4[-1] <= hi + 1e-6  # back inside
    inside = np.argmax(q4 <= hi + 1e-9)
    assert np.all(q4[inside:] <= hi + 1e-9)  # and it stays inside


@pytest.mark.parametrize("relation", [">=", "<="])
def test_angle_inequality_takes_the_short_way_across_the_cut(relation):
    """alpha >= -3.0 with alpha at +3.0: as for equalities, the error is taken
    the short way round, so the bound is 0.28 rad away across the +-pi cut
    (not 6 rad the long way): the hand turns those 0.28 rad through the cut
    and holds the bound. alpha <= -3.0 from +3.0 is met already (alpha is
    0.28 rad short of the bound, across the cut): nothing turns."""
    spec0 = api.parse_task(task_dict(robots=[panda()], objects=OBJECTS, features=FEATURES))
    task0 = compile_task(spec0)
    (R_w, _), (R_ee, _) = feature_poses(task0, task0.q0)
    alpha0 = math.atan2((R_w.T @ R_ee)[1, 0], (R_w.T @ R_ee)[0, 0])
    yaw = alpha0 - 3.0  # a world feature turned so that the hand's alpha in it is +3.0
    objects = [{"name": "table", "pose": {"rpy": [0.0, 0.0, yaw]}}, OBJECTS[1]]
    hold = reach(list(_angles(task0, yaw)[1:]), coords=("beta", "gamma"), name="level")
    spec = api.parse_task(task_dict(
        robots=[panda()], objects=objects, features=FEATURES,
        constraints=[reach(-3.0, coords=("alpha",), relation=relation, name="turn"), hold],
        control={"dt": 0.002, "duration": 3.0}))
    log = api.simulate(spec, progress=False)
    alpha = log["turn/z"][:, 0]
    assert alpha[0] == pytest.approx(3.0, abs=1e-6)
    travelled = np.unwrap(alpha)
    assert np.all(np.abs(np.diff(travelled)) < 0.01)  # continuous: no 2 pi jumps
    if relation == ">=":
        assert log["turn/error"][0, 0] == pytest.approx(2 * math.pi - 6.0, abs=1e-6)  # violated by 0.28
        assert travelled[-1] - travelled[0] == pytest.approx(2 * math.pi - 6.0, abs=2e-3)
        assert log["turn/error"][-1, 0] <= 1e-6  # and held at the bound
    else:
        assert np.all(log["turn/error"][:, 0] == 0.0)
        assert abs(travelled[-1] - travelled[0]) < 1e-3


def _angles(task, yaw):
    (R_w, _), (R_ee, _) = feature_poses(task, task.q0)
    Rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    return euler_zyx((R_w @ Rz).T @ R_ee)


def test_a_posture_above_a_constraint_is_held_first():
    """posture.priority 0 and a reach at priority 1: the posture's rows take
    every joint (all weights > 0), so the reach gets nothing: qdot is the
    posture's rate exactly and the reach error stays."""
    d = task_dict(robots=[panda(initial_q={"panda_joint2": 0.3})], objects=OBJECTS, features=FEATURES,
                  constraints=[reach([0.4, 0.2, 0.3], priority=1)],
                  posture={"priority": 0, "gain": 2.0, "rest": {"panda/panda_joint2": 0.0}},
                  control={"dt": 0.002, "duration": 0.5})
    spec = api.parse_task(d)
    sim = api.Simulation(spec)
    task = sim.task
    j2 = task.model.joints[task.model.getJointId("panda/panda_joint2")]
    for _ in range(100):
        q = sim.q.copy()
        rec = sim.step()
        # level 0 is the posture alone: qdot = K (q_rest - q), up to the 1e-6 Tikhonov term
        np.testing.assert_allclose(rec.qdot, 2.0 * (task.q_rest - q), rtol=2e-6, atol=1e-12)
    assert sim.q[j2.idx_q] < 0.3  # the posture moved joint 2 back to its rest
    # and the default (posture last) gives the reach its way
    d["posture"].pop("priority")
    log = api.simulate(api.parse_task(d), progress=False)
    assert np.abs(log["reach_1_eq/error"][-1]).max() < np.abs(log["reach_1_eq/error"][0]).max() / 5


class FlakyPiqp(QPBackend):
    """piqp that fails its first try on every solve (as it does, rarely, on a feasible QP)."""

    def _solve_piqp(self, H, g, A, b, C, l, u, lb, ub, settings):
        from taskspec.solver.control.qp import PIQP_PRIMARY

        if settings is PIQP_PRIMARY:
            return None
        return super()._solve_piqp(H, g, A, b, C, l, u, lb, ub, settings)


def test_a_failing_solver_is_retried_before_the_level_is_dropped():
    H = np.eye(2)
    g = np.array([-3.0, 0.5])
    bounds = Bounds(-np.ones(2), np.ones(2))
    sol = solve_lexicographic([LevelProblem(H, g)], bounds, backend=FlakyPiqp())
    assert sol.status is Status.OPTIMAL and sol.flags & Flag.RETRY
    np.testing.assert_allclose(sol.x, [1.0, -0.5], atol=1e-6)
    # without a second chance the level would have fallen back
    never = FlakyPiqp()
    never._solve_piqp = lambda *a, **k: None
    never.fallbacks = []
    assert solve_lexicographic([LevelProblem(H, g)], bounds, backend=never).status is Status.FALLBACK


def test_the_summary_counts_retried_ticks():
    task, log = run([dict(c) for c in SCENES["infeasible"]], "velocity", duration=0.2)
    summary = summarize(log)
    retried = int(np.count_nonzero(log["solver/flags"] & Flag.RETRY))
    assert summary["solver"]["retry_ticks"] == retried
