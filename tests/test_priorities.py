"""Lexicographic priorities, weights, hard inequalities and limits (paper V,
DESIGN.md "One control tick", step 5), observed through closed-loop runs.

Every scene is a Panda with locked fingers (7 DOF) whose hand-TCP feature
``ee`` is constrained relative to a world feature ``w`` at the origin, so
x, y, z are the TCP position in the world. At q0 the TCP is at about
(0.307, 0, 0.487). dt = 10 ms, K_P = 10/s unless said otherwise: an error
decays as 0.9^n, so 300 ticks leave ~1e-14 of it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import task_dict
from taskspec.solver.compile.poses import EULER_SINGULAR_COS
from taskspec.solver.control.status import Flag, Status
from taskspec.solver.run.simulation import Simulation
from taskspec.solver.spec.taskfile import parse_task

DT = 0.01
OBJECTS = [{"name": "table"}, {"name": "tool", "parent": "panda/panda_hand_tcp"},
           {"name": "link1", "parent": "panda/panda_link1"}]
FEATURES = [{"name": "w", "object": "table"}, {"name": "ee", "object": "tool"},
            {"name": "l1", "object": "link1"}]


def con(name, coords, value=None, *, f1="w", f2="ee", **kw) -> dict:
    d = {"name": name, "f1": f1, "f2": f2, "coords": coords, "gain": 10.0, **kw}
    if value is not None:
        d["target"] = {"type": "constant", "value": value}
    return d


def simulate(constraints, *, n=300, robots=None, objects=OBJECTS, features=FEATURES, **control):
    """Run n ticks; return the simulation and per-tick arrays (z, q, qdot, status, flags)."""
    d = task_dict(robots=robots, objects=objects, features=features, constraints=constraints,
                  control={"dt": DT, **control})
    sim = Simulation(parse_task(d))
    log = {"z": [], "q": [], "qdot": [], "status": [], "flags": [], "message": []}
    for _ in range(n):
        r = sim.step()
        log["z"].append(r.z.copy())
        log["q"].append(r.q.copy())
        log["qdot"].append(r.qdot.copy())
        log["status"].append(r.status)
        log["flags"].append(r.flags)
        log["message"].append(r.message)
    log["q"].append(sim.q.copy())  # the state after the last tick, too
    out = {k: np.array(v) for k, v in log.items() if k != "message"}
    out["message"] = log["message"]
    return sim, out


def rows(sim, name):
    return sim.task.constraint(name).rows


# --------------------------------------------------------------------------- priorities under conflict


@pytest.mark.parametrize("p_hi, p_lo", [(0, 1), (3, 7)])
def test_higher_priority_wins_a_conflict(p_hi, p_lo):
    """Two targets for the TCP height: the higher priority is met exactly,
    the lower one keeps the whole rest of the error."""
    sim, log = simulate([con("high", ["z"], 0.5, priority=p_hi), con("low", ["z"], 0.3, priority=p_lo)])
    z_high = log["z"][-1, rows(sim, "high")][0]
    z_low = log["z"][-1, rows(sim, "low")][0]
    assert abs(z_high - 0.5) < 1e-6
    assert abs(abs(z_low - 0.3) - 0.2) < 1e-6  # left with the rest
    assert set(log["status"]) == {Status.OPTIMAL}


def test_swapping_priorities_swaps_the_outcome():
    a = lambda p: con("a", ["z"], 0.5, priority=p)  # noqa: E731
    b = lambda p: con("b", ["z"], 0.3, priority=p)  # noqa: E731
    _, log1 = simulate([a(0), b(1)])
    _, log2 = simulate([a(1), b(0)])
    assert abs(log1["z"][-1, 0] - 0.5) < 1e-6
    assert abs(log2["z"][-1, 0] - 0.3) < 1e-6


@pytest.mark.parametrize("w1, w2", [(1.0, 1.0), (1.0, 3.0), (5.0, [0.5])])
def test_equal_priority_gives_the_weighted_compromise(w1, w2):
    sim, log = simulate([con("a", ["z"], 0.5, weight=w1), con("b", ["z"], 0.3, weight=w2)])
    w2s = w2[0] if isinstance(w2, list) else w2
    expected = (w1 * 0.5 + w2s * 0.3) / (w1 + w2s)
    assert abs(log["z"][-1, 0] - expected) < 1e-6
    assert abs(log["z"][-1, 1] - expected) < 1e-6


def test_non_conflicting_lower_level_is_met_too():
    """Level 1 asks (x, z); z conflicts with level 0, x does not: x is met,
    z keeps level 0's value."""
    sim, log = simulate([con("height", ["z"], 0.5, priority=0),
                         con("place", ["x", "z"], [0.45, 0.3], priority=1),
                         con("side", ["y"], 0.1, priority=2)])
    x, z = log["z"][-1, rows(sim, "place")]
    assert abs(log["z"][-1, rows(sim, "height")][0] - 0.5) < 1e-6
    assert abs(x - 0.45) < 1e-6
    assert abs(z - 0.5) < 1e-6
    assert abs(log["z"][-1, rows(sim, "side")][0] - 0.1) < 1e-6  # a third level, also free


def test_posture_level_never_biases_a_constraint():
    """The posture (redundancy resolution) sits below every constraint by
    default: even a heavy posture leaves the constraint met exactly."""
    d_post = {"weight": 100.0, "gain": 5.0, "rest": {"panda/panda_joint1": 1.0, "panda/panda_joint4": -1.0}}
    d = task_dict(objects=OBJECTS, features=FEATURES, constraints=[con("p", ["x", "y", "z"], [0.4, 0.2, 0.4])],
                  control={"dt": DT}, posture=d_post)
    sim = Simulation(parse_task(d))
    for _ in range(300):
        r = sim.step()
    np.testing.assert_allclose(r.z, [0.4, 0.2, 0.4], atol=1e-6)
    # and the posture did act in the null space: joint 1 moved toward its rest value
    assert r.q[0] > 0.2


# --------------------------------------------------------------------------- hard inequalities


@pytest.mark.parametrize("relation, bound, push, same_level", [
    (">=", 0.4, 0.2, False), ("<=", 0.55, 0.8, False), (">=", 0.4, 0.2, True), ("<=", 0.55, 0.8, True)])
def test_inequality_is_a_hard_limit_for_an_equality_pushing_against_it(relation, bound, push, same_level):
    sim, log = simulate([con("limit", ["z"], bound, relation=relation),
                         con("push", ["z"], push, priority=0 if same_level else 1)])
    z = log["z"][:, rows(sim, "limit")][:, 0]
    sign = 1.0 if relation == ">=" else -1.0
    # never crossed (1e-9: second-order drift of a discrete step, far below any physical meaning)
    assert np.all(sign * (z - bound) >= -1e-9), sign * (z - bound).min()
    assert abs(z[-1] - bound) < 1e-6  # pushed onto the bound and held there
    assert Status.RELAXED not in set(log["status"])


def test_range_holds_from_both_sides():
    """x in [0.25, 0.40] while a lower-priority target pulls to 0.6, then to 0.0."""
    push = {"name": "push", "f1": "w", "f2": "ee", "coords": ["x"], "priority": 1, "gain": 10.0,
            "target": {"type": "waypoints", "times": [0.0, 1.5, 1.5], "values": [0.6, 0.6, 0.0]}}
    box = {"name": "box", "f1": "w", "f2": "ee", "coords": ["x"], "relation": "range", "gain": 10.0,
           "lower": {"type": "constant", "value": 0.25}, "upper": {"type": "constant", "value": 0.40}}
    sim, log = simulate([box, push])
    x = log["z"][:, rows(sim, "box")][:, 0]
    assert np.all(x >= 0.25 - 1e-9) and np.all(x <= 0.40 + 1e-9), (x.min(), x.max())
    assert abs(x[149] - 0.40) < 1e-6  # the upper side was reached ...
    assert abs(x[-1] - 0.25) < 1e-6  # ... and then the lower one


def test_infeasible_inequalities_degrade_to_relaxed_and_the_run_goes_on():
    """z >= 0.6 and z <= 0.4 cannot both hold: every tick reports RELAXED
    (flag infeasible), nothing raises, the least-violation compromise is
    the middle, and a lower, feasible level is still served."""
    sim, log = simulate([con("above", ["z"], 0.6, relation=">="), con("below", ["z"], 0.4, relation="<="),
                         con("x", ["x"], 0.4, priority=1)], n=200)
    assert set(log["status"]) == {Status.RELAXED}
    assert np.all(log["flags"] & Flag.INFEASIBLE)
    assert all(m == "" for m in log["message"])
    assert sim.n == 200 and abs(sim.t - 2.0) < 1e-12
    assert np.all(np.isfinite(log["q"])) and np.all(np.isfinite(log["qdot"]))
    assert abs(log["z"][-1, rows(sim, "above")][0] - 0.5) < 1e-3
    assert abs(log["z"][-1, rows(sim, "x")][0] - 0.4) < 1e-6


def test_unreachable_inequality_degrades_but_joint_limits_stay_hard():
    sim, log = simulate([con("up", ["z"], 2.0, relation=">=")])
    model = sim.task.model
    assert Status.RELAXED in set(log["status"]) and Status.ERROR not in set(log["status"])
    assert np.all(log["q"] >= model.lowerPositionLimit) and np.all(log["q"] <= model.upperPositionLimit)
    assert log["z"][-1, 0] > 1.2  # stretched upward as far as it goes


# --------------------------------------------------------------------------- joint limits


def _within_limits(log, model, vmax):
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    q_out = max(float((lo - log["q"]).max()), float((log["q"] - hi).max()))
    v_out = float((np.abs(log["qdot"]) - vmax).max())
    return q_out, v_out


def test_target_beyond_a_joint_limit_stops_at_the_limit():
    """A feature on panda_link1 turns only with joint 1; asking alpha = 3.0
    rad (limit 2.8973) drives joint 1 onto its limit, and never past it."""
    sim, log = simulate([con("turn", ["alpha"], 3.0, f2="l1", gain=5.0)])
    model = sim.task.model
    q1 = log["q"][:, 0]
    assert np.all(q1 <= model.upperPositionLimit[0])
    assert model.upperPositionLimit[0] - q1[-1] < 1e-6
    assert np.all(log["flags"][-10:] & Flag.LIMIT)


@pytest.mark.parametrize("solver", ["piqp", "daqp"])
@pytest.mark.parametrize("gain, velocity_scale", [(5.0, 1.0), (50.0, 0.1)])
def test_reach_beyond_workspace_respects_position_and_velocity_limits(solver, gain, velocity_scale):
    """Asking the TCP 1.2 m behind the base drives joints onto their limits
    (2, 4 and 6 here). Hard limits are hard: q never leaves [lower, upper] and
    |qdot| never exceeds velocity_scale * v_max, at any tick, not even by a
    solver tolerance (a real robot's limit check would trip on 1e-11 too)."""
    sim, log = simulate([con("behind", ["x", "y", "z"], [-1.2, 0.0, 0.3], gain=gain)],
                        n=int(300 / velocity_scale**0.5), solver=solver, velocity_scale=velocity_scale)
    model = sim.task.model
    vmax = model.velocityLimit * velocity_scale
    q_out, v_out = _within_limits(log, model, vmax)
    assert q_out <= 0.0, f"a joint left its position limits by {q_out:.3g} rad"
    assert v_out <= 0.0, f"a joint exceeded its velocity limit by {v_out:.3g} rad/s"
    # the limits were really reached: some joint at a position limit (and, when
    # they are low, some joint at a velocity limit)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    assert np.min(np.minimum(log["q"] - lo, hi - log["q"])) < 1e-6
    if velocity_scale < 1:
        assert np.max(np.abs(log["qdot"]) / vmax) > 1 - 1e-6
    assert Status.ERROR not in set(log["status"])


# --------------------------------------------------------------------------- singularities

UR5_STRETCHED = [{"name": "ur5", "source": "example-robot-data:ur5",
                  "initial_q": {"shoulder_lift_joint": -math.pi / 2, "elbow_joint": 0.0}}]
"""The UR5 pointing straight up, elbow 0 and wrist 2 at 0: its 6x6 Jacobian is singular."""
UR5_OBJECTS = [{"name": "tool", "parent": "ur5/tool0"},
               # f1 turned like the tool at q0, so the Euler angles start at 0 (far from their own singularity)
               {"name": "table", "pose": {"rpy": [-math.pi / 2, math.pi / 2, 0.0]}}]
UR5_FEATURES = FEATURES[:2]
_R0 = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
UR5_REACH = {
    # the TCP 1.1 m above where it is at q0 (about 1 m beyond reach), in f1 coordinates
    "position": con("far", ["x", "y", "z"], [float(v) for v in _R0.T @ [0.09465, 0.19145, 2.0]], gain=20.0),
    # the same with the orientation held: all six coordinates, a square singular J_Z
    "pose": con("far", ["x", "y", "z", "alpha", "beta", "gamma"],
                [float(v) for v in _R0.T @ [0.09465, 0.19145, 2.0]] + [0.0, 0.0, 0.0], gain=20.0),
}


@pytest.mark.parametrize("shortcut", [True, False])
def test_stretched_arm_reaching_further_stays_bounded(shortcut):
    """The UR5 at a singular q0 asked to reach 1 m beyond its workspace with
    a fixed orientation. qdot stays finite and within the velocity limits,
    the loop never raises (no ERROR status, no message), every tick
    reports a known status and flags, and active limits are flagged."""
    sim, log = simulate([UR5_REACH["pose"]], robots=UR5_STRETCHED, objects=UR5_OBJECTS, features=UR5_FEATURES,
                        shortcut=shortcut, velocity_scale=0.05)
    sim.kin.update(sim.task.q0)
    assert np.linalg.svd(sim.kin.J, compute_uv=False)[-1] < 1e-9  # q0 is singular indeed
    assert not sim.kin.singular  # (a kinematic singularity, not an Euler one)
    vmax = sim.task.model.velocityLimit * 0.05
    assert np.all(np.isfinite(log["qdot"]))
    assert np.all(np.abs(log["qdot"]) <= vmax + 1e-6)
    assert Status.ERROR not in set(log["status"]) and all(m == "" for m in log["message"])
    assert set(log["status"]) <= set(Status)
    at_bound = np.any(np.abs(np.abs(log["qdot"]) - vmax) < 1e-9, axis=1)
    assert at_bound.any() and np.all(log["flags"][at_bound] & Flag.LIMIT)
    # it did try: the TCP came closer to the target
    target = np.array(UR5_REACH["pose"]["target"]["value"][:3])
    assert np.linalg.norm(log["z"][-1, :3] - target) < np.linalg.norm(log["z"][0, :3] - target) - 0.02


@pytest.mark.parametrize("scene", list(UR5_REACH))
def test_lower_levels_never_degrade_the_top_level_near_a_singularity(scene):
    """Lexicographic optimality, tick by tick: the commanded qdot realises
    the priority-0 rows exactly as a controller with that level alone
    would (same q, same t). A task with equalities only is always feasible,
    so no tick may report a degraded status either."""
    d = task_dict(robots=UR5_STRETCHED, objects=UR5_OBJECTS, features=UR5_FEATURES, constraints=[UR5_REACH[scene]],
                  control={"dt": DT, "velocity_scale": 0.5})
    sim = Simulation(parse_task(d))
    task = sim.task
    assert len(task.levels) == 2 and task.levels[1].posture  # the constraint, then the posture
    top = Simulation(dataclasses.replace(task, levels=task.levels[:1]))
    statuses = []
    for n in range(300):
        top.reset(sim.q)
        top.n = sim.n
        alone = top.step().qdot.copy()
        J_top = top.kin.J.copy()
        r = sim.step()
        J = sim.kin.J
        np.testing.assert_array_equal(J_top, J)
        gap = np.abs(J @ r.qdot - J @ alone).max()
        assert gap < 1e-6, (f"tick {n} ({r.status.label}): the posture level changed "
                            f"the top level's rates by {gap:.3g}")
        statuses.append(r.status)
    assert set(statuses) == {Status.OPTIMAL}, {s.label: statuses.count(s) for s in set(statuses)}


def test_euler_singularity_is_reported_and_the_run_stays_bounded():
    """Asking beta = pi/2 (the ZYX singularity): ticks near it carry the
    singular flag, qdot stays finite and bounded, nothing raises."""
    # beta = pi/2 itself is refused (unreachable); 0.5 mrad short of it is inside |cos beta| < 1e-3
    sim, log = simulate([con("sing", ["alpha", "beta", "gamma"], [0.0, math.pi / 2 - 5e-4, 0.0], gain=5.0)])
    model = sim.task.model
    beta = log["z"][:, 1]
    near = np.abs(np.cos(beta)) < EULER_SINGULAR_COS
    assert near.any()
    assert np.all(log["flags"][near] & Flag.SINGULAR)
    assert not np.any(log["flags"][~near] & Flag.SINGULAR)
    assert np.all(np.isfinite(log["qdot"])) and np.all(np.abs(log["qdot"]) <= model.velocityLimit + 1e-6)
    assert Status.ERROR not in set(log["status"])
    assert abs(beta[-1] - math.pi / 2) < 1e-3
