"""Collision constraints: the distance Jacobian against finite differences, the shipped obstacle reach
(the distance measured over the run, the target reached round the box), priorities and hard rows,
self-collision from the SRDF, and the refusals of bad input with their JSON paths."""

from __future__ import annotations

import copy
import math
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from taskspec.solver import validate
from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.run.runner import simulate
from taskspec.solver.spec.taskfile import load_task, parse_task

TASKS = Path(__file__).resolve().parent.parent / "saved_tasks"
OBSTACLE = TASKS / "obstacle_reach.json"


def _doc() -> dict:
    return json.loads(OBSTACLE.read_text())


def _exact_min(task, q_traj) -> np.ndarray:
    """The exact distance of the closest pair of every collision constraint, per configuration (coal on
    every pair, no broad phase: an independent measurement of what the controller kept)."""
    cc = task.collision
    gd = pin.GeometryData(cc.geometry)
    data = task.model.createData()
    out = []
    for q in q_traj:
        pin.forwardKinematics(task.model, data, q)
        pin.updateGeometryPlacements(task.model, data, cc.geometry, gd)
        pin.computeDistances(cc.geometry, gd)
        out.append(min(r.min_distance for r in gd.distanceResults))
    return np.array(out)


# --------------------------------------------------------------------------- the Jacobian


def _fd_task() -> dict:
    """A Panda against every object shape, and its own links: every pair gets a row (wide influence)."""
    d = _doc()
    d["objects"] += [
        {"name": "ball", "pose": {"xyz": [0.3, 0.3, 0.4]}, "shape": {"type": "sphere", "radius": 0.05}},
        {"name": "drum", "pose": {"xyz": [-0.3, 0.2, 0.3], "rpy": [0.3, 0.2, 0.0]},
         "shape": {"type": "cylinder", "radius": 0.06, "length": 0.3}},
        {"name": "floor", "pose": {"xyz": [0.0, 0.0, -0.05], "rpy": [0.05, -0.03, 0.0]}, "shape": {"type": "plane"}},
    ]
    wide = {"d_safe": 0.0, "d_influence": 10.0, "rows": 64}
    d["constraints"][0]["collision"] = wide
    for name in ("ball", "drum", "floor"):
        d["constraints"].append({"name": f"arm_to_{name}", "kind": "collision", "f1": "panda", "f2": name,
                                 "coords": ["d"], "relation": ">=", "collision": wide})
    d["robots"][0]["self_collision"] = wide
    return d


def test_distance_jacobian_matches_finite_differences():
    task = compile_task(parse_task(_fd_task()))
    kin = Kinematics(task)
    cc = task.collision
    gd = pin.GeometryData(cc.geometry)
    data = task.model.createData()

    def dist(q, k):
        pin.forwardKinematics(task.model, data, q)
        pin.updateGeometryPlacements(task.model, data, cc.geometry, gd)
        return pin.computeDistance(cc.geometry, gd, k).min_distance

    rng = np.random.default_rng(7)
    lo, hi = task.q_lower, task.q_upper
    checked, worst = 0, 0.0
    for _ in range(12):
        q = lo + (hi - lo) * rng.uniform(0.15, 0.85, size=task.nv)
        kin.update(q)
        rows = np.flatnonzero((kin.collision.pair_of_row >= 0) & ~kin.collision.recalled)
        assert len(rows) > 20
        for r in rows:
            k = int(kin.collision.pair_of_row[r])
            if kin.z[r] < 0.01:  # in or near contact: the witness features change quickly
                continue
            v = rng.normal(size=task.nv)
            v /= np.linalg.norm(v)
            fds = [(dist(q + h * v, k) - dist(q - h * v, k)) / (2 * h) for h in (1e-5, 5e-6)]
            if abs(fds[0] - fds[1]) > 1e-6:  # the closest features switch within h: not differentiable here
                continue
            err = abs(kin.J[r] @ v - fds[1])
            worst = max(worst, err)
            checked += 1
            assert err < 1e-5, (cc.names[cc.pair_a[k]], cc.names[cc.pair_b[k]], err)
    assert checked > 200
    print(f"collision Jacobian: {checked} pairs, max |J_d qdot - FD| = {worst:.2e} m/s per unit qdot")


# --------------------------------------------------------------------------- the shipped task


@pytest.fixture(scope="module")
def obstacle_run():
    spec = load_task(OBSTACLE)
    task = compile_task(spec)
    return task, simulate(task, progress=False)


def test_obstacle_reach_keeps_d_safe_and_reaches_round_the_box(obstacle_run):
    task, log = obstacle_run
    d_safe = load_task(OBSTACLE).constraints[0].collision.d_safe
    d = _exact_min(task, log["q"])
    assert d.min() >= d_safe, d.min()
    assert d.min() < d_safe + 0.01  # the box was in the way: the arm went along it
    e = np.linalg.norm(log["tip_at_target/error"], axis=1)
    err = e[-1]
    assert err < 1e-3
    assert log["t"][np.argmax(e < 1e-3)] < 3.0  # "in about 2.6 s"
    assert log.outcome == "ok"
    print(f"obstacle_reach: min distance {d.min() * 1000:.2f} mm (d_safe {d_safe * 1000:.0f} mm), "
          f"final tip error {err * 1000:.3f} mm")


def test_without_the_collision_constraint_the_arm_goes_through_the_box():
    d = _doc()
    d["constraints"][0]["enabled"] = False
    d["robots"][0]["self_collision"] = False
    free = parse_task(d)
    with_c = compile_task(load_task(OBSTACLE))
    log = simulate(compile_task(free), progress=False)
    assert _exact_min(with_c, log["q"]).min() < -0.02  # the straight way runs 3 cm into the box


# --------------------------------------------------------------------------- priorities and hard rows


def _conflict(priority_collision: int, priority_reach: int, hard: bool = False) -> dict:
    """The tip asked to a point inside the box: the collision row and the reach cannot both hold."""
    d = _doc()
    d["objects"][1]["pose"] = {"xyz": [0.35, -0.2, 0.3]}  # the target inside the box
    d["constraints"][0]["priority"] = priority_collision
    d["constraints"][0]["collision"]["hard"] = hard
    d["constraints"][1]["priority"] = priority_reach
    d["control"]["duration"] = 2.5
    return d


@pytest.mark.parametrize("hard", [False, True])
def test_collision_row_above_holds_against_a_conflicting_reach(hard):
    spec = parse_task(_conflict(0, 1, hard))
    task = compile_task(spec)
    log = simulate(task, progress=False)
    d = _exact_min(task, log["q"])
    assert d.min() >= spec.constraints[0].collision.d_safe
    assert np.linalg.norm(log["tip_at_target/error"][-1]) > 0.03  # the reach gave way


def test_hard_collision_row_holds_even_below_the_reach():
    spec = parse_task(_conflict(1, 0, hard=True))
    task = compile_task(spec)
    log = simulate(task, progress=False)
    assert _exact_min(task, log["q"]).min() >= spec.constraints[0].collision.d_safe


def test_soft_collision_row_below_the_reach_gives_way():
    spec = parse_task(_conflict(1, 0, hard=False))
    task = compile_task(spec)
    log = simulate(task, progress=False)
    assert _exact_min(task, log["q"]).min() < 0  # priority 0 wins: the tip goes into the box


# --------------------------------------------------------------------------- self-collision, cost, refusals


def test_self_collision_takes_the_srdf_pairs_out():
    d = _doc()
    d["constraints"] = d["constraints"][1:]
    d["robots"][0]["self_collision"] = True
    task = compile_task(parse_task(d))
    c = task.constraint("panda_self_collision")
    assert c.rows.stop - c.rows.start == 8
    cc = task.collision
    links = {(task.model.frames[cc.geometry.geometryObjects[a].parentFrame].name,
              task.model.frames[cc.geometry.geometryObjects[b].parentFrame].name)
             for a, b in zip(cc.pair_a.tolist(), cc.pair_b.tolist())}
    assert ("panda/panda_link0", "panda/panda_link1") not in links  # adjacent
    assert ("panda/panda_link5", "panda/panda_link7") not in links  # disabled in panda.srdf ("Default")
    assert any(a.endswith("link1") and b.endswith("link7") for a, b in links)
    kin = Kinematics(task)
    kin.update(task.q0)
    assert np.all(kin.z[c.rows] > 0)


def test_a_task_without_collision_constraints_builds_nothing_for_them():
    d = _doc()
    d["constraints"] = d["constraints"][1:]
    task = compile_task(parse_task(d))
    assert task.collision is None
    assert Kinematics(task).collision is None


@pytest.mark.parametrize("edit, path", [
    (lambda d: d["constraints"][0].update(f2="crate"), "constraints[0].f2"),
    (lambda d: d["constraints"][0].update(f1="panda/panda_link99"), "constraints[0].f1"),
    (lambda d: d["constraints"][0].update(f1="target_point2"), "constraints[0].f1"),
    (lambda d: d["constraints"][0]["collision"].update(d_safe=0.2), "constraints[0].collision.d_influence"),
    (lambda d: d["constraints"][0]["collision"].update(d_safe=-0.01), "constraints[0].collision.d_safe"),
    (lambda d: d["constraints"][0]["collision"].update(xi=-1), "constraints[0].collision.xi"),
    (lambda d: d["constraints"][0].update(relation="<="), "constraints[0].relation"),
    (lambda d: d["constraints"][0].update(coords=["x"]), "constraints[0].coords"),
    (lambda d: d["constraints"][0].update(target={"type": "constant", "value": 0.1}), "constraints[0].target"),
    (lambda d: d["robots"][0].update(self_collision={"d_safe": 0.1, "d_influence": 0.05}),
     "robots[0].self_collision.d_influence"),
    (lambda d: d["objects"][2].pop("shape") and d["constraints"][0].update(f2="tool"), "constraints[0].f2"),
])
def test_bad_collision_input_names_its_json_path(edit, path):
    d = copy.deepcopy(_doc())
    edit(d)
    issues = validate(d)
    assert issues, "accepted"
    assert any(i.path == path for i in issues), [str(i) for i in issues]


def test_obstacle_reach_in_acceleration_mode_keeps_d_safe():
    """Second order: d'' >= K_D (d'_min - d') - Jdot_d qdot, the drift from the kinematics of the rows."""
    d = _doc()
    d["control"]["mode"] = "acceleration"
    d["constraints"][0]["gain"] = 100.0  # K_D = 20 /s
    d["constraints"][1].update(gain=16.0)
    d["constraints"][1].pop("max_rate")
    spec = parse_task(d)
    task = compile_task(spec)
    log = simulate(task, progress=False)
    assert _exact_min(task, log["q"]).min() >= spec.constraints[0].collision.d_safe
    assert np.linalg.norm(log["tip_at_target/error"][-1]) < 1e-3


TALOS = TASKS / "talos_self_collision.json"


def test_talos_self_collision_keeps_every_pair_apart_and_stops_the_crossing_hands():
    spec = load_task(TALOS)
    task = compile_task(spec)
    assert task.collision.n_pairs > 800  # every pair the SRDF leaves
    log = simulate(task, progress=False)
    d_safe = spec.robots[0].self_collision.d_safe
    d = _exact_min(task, log["q"])
    assert d.min() >= d_safe, d.min()
    for name in ("left_reach", "right_reach"):  # blocked by the other arm: short of its target
        assert np.linalg.norm(log[f"{name}/error"][-1]) > 0.1
    free = json.loads(TALOS.read_text())
    free["robots"][0]["self_collision"] = False
    log_free = simulate(compile_task(parse_task(free)), progress=False)
    assert _exact_min(task, log_free["q"]).min() < -0.05  # the arms would cross
    print(f"talos_self_collision: min distance {d.min() * 1000:.2f} mm (d_safe {d_safe * 1000:.0f} mm)")


def _hull_distance(Va: np.ndarray, Vb: np.ndarray) -> float:
    """The distance of two convex hulls from their vertices alone, independently of coal's GJK: the QP
    min |Va^T l - Vb^T m|^2 over the convex weights l, m (piqp, tight tolerances)."""
    import piqp

    na, nb = len(Va), len(Vb)
    D = np.hstack([Va.T, -Vb.T])
    A = np.zeros((2, na + nb))
    A[0, :na] = A[1, na:] = 1.0
    s = piqp.DenseSolver()
    s.settings.eps_abs = s.settings.eps_rel = 1e-12
    s.settings.max_iter = 1000
    s.setup(D.T @ D + 1e-14 * np.eye(na + nb), np.zeros(na + nb), A, np.ones(2), None, None, None,
            np.zeros(na + nb), np.full(na + nb, np.inf))
    s.solve()
    return float(np.linalg.norm(D @ np.asarray(s.result.x)))


def test_coals_distance_on_the_compiled_hulls_is_the_hulls_true_distance():
    """coal's distance, as the controller asks it (one stateless query per pair), on Talos's compiled
    convex hulls equals the hulls' distance computed independently (a QP over their vertices) for every
    pair closer than 3 cm, on the configurations of the shipped self-collision run and on random arm
    poses about half_sitting: to 1e-5 m. The mesh's own buildConvexRepresentation kept points that
    are not extreme, and GJK then reported a gripper pair 7 mm further apart than it was."""
    import coal

    spec = load_task(TALOS)
    task = compile_task(spec)
    cc, model = task.collision, task.model
    gm, data = cc.geometry, model.createData()
    gd = pin.GeometryData(gm)
    rng = np.random.default_rng(2)
    log = simulate(task, progress=False)
    # every 160th tick of the run and its end (the grippers ~1 cm apart: the pair the old hulls got 7 mm
    # wrong), and random arm poses about half_sitting
    configs = list(log["q"][::160]) + [log["q"][-1]] + \
        [task.q0 + np.concatenate([np.zeros(7), rng.normal(0, 0.4, model.nq - 7)]) for _ in range(3)]
    checked = 0
    for q in configs:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gd)
        for cp in gm.collisionPairs:
            a, b = cp.first, cp.second
            ga, gb = gm.geometryObjects[a].geometry, gm.geometryObjects[b].geometry
            if not (isinstance(ga, coal.ConvexBase) and isinstance(gb, coal.ConvexBase)):
                continue
            Ma, Mb = gd.oMg[a], gd.oMg[b]
            if np.linalg.norm(Ma.translation - Mb.translation) > 0.6:  # far apart: not a candidate
                continue
            r = coal.DistanceResult()
            coal.distance(ga, coal.Transform3s(Ma.rotation, Ma.translation), gb,
                          coal.Transform3s(Mb.rotation, Mb.translation), coal.DistanceRequest(), r)
            if not 0.0 < r.min_distance < 0.03:
                continue
            Va = np.asarray(ga.points()) @ Ma.rotation.T + Ma.translation
            Vb = np.asarray(gb.points()) @ Mb.rotation.T + Mb.translation
            truth = _hull_distance(Va, Vb)
            assert abs(r.min_distance - truth) < 1e-5, (gm.geometryObjects[a].name, gm.geometryObjects[b].name,
                                                        r.min_distance, truth)
            checked += 1
    assert checked >= 30, checked


# --------------------------------------------------------------------------- the analysis names the bound


def _into_the_box(priority: int):
    """obstacle_reach with the tip's full pose asked inside the top of the box (2 cm deep, hand down): the
    hand stops on the box at d_safe, and the collision rows are combinations of the tip's six rows."""
    import json

    from taskspec.solver.run.analysis import analyze_simulation
    from taskspec.solver.run.simulation import Simulation

    d = json.loads(OBSTACLE.read_text())
    d["objects"][1]["pose"] = {"xyz": [0.35, -0.2, 0.40], "rpy": [math.pi, 0.0, 0.0]}
    tip = d["constraints"][1]
    tip["coords"] = ["x", "y", "z", "alpha", "beta", "gamma"]
    tip["priority"] = priority
    sim = Simulation(compile_task(parse_task(d)))
    d_min = math.inf
    for _ in range(600):
        rec = sim.step()
        d_min = min(d_min, float(rec.z[sim.task.constraints[0].rows].min()))
    return sim, analyze_simulation(sim), d_min


def test_the_analysis_names_an_active_collision_row_as_what_limits_a_reach():
    """Same level: the active collision rows depend on the tip's rows and the tip pushes them past their
    bound: 'arm_to_box limits tip_at_target'. The bound holds (d >= d_safe) and the tip stays short."""
    sim, a, d_min = _into_the_box(0)
    assert "arm_to_box limits tip_at_target" in a.levels[0].findings()
    rows = [r for r in a.levels[0].dependent if r.constraint == "arm_to_box"]
    assert rows and all(r.inequality and r.kind == "conflict" and r.on == ("tip_at_target",) for r in rows)
    assert d_min >= 0.03 - 1e-3
    tip = sim.task.constraints[1]
    assert np.linalg.norm(sim.qp.out.err_z[tip.rows][:3]) > 0.01  # 2 cm deep: it cannot get there


def test_a_reach_below_an_active_collision_row_is_limited_by_it():
    """The reach one priority below: its rows depend on the collision rows above, and conflict with them:
    'tip_at_target.<coords> are limited by arm_to_box', with limited_by naming the bound."""
    _, a, d_min = _into_the_box(1)
    limited = [r for r in a.levels[1].dependent if r.kind == "conflict"]
    assert limited and all(r.constraint == "tip_at_target" and r.limited_by == ("arm_to_box",) for r in limited)
    assert any("limited by arm_to_box" in f for f in a.levels[1].findings())
    assert d_min >= 0.03 - 1e-3


def test_a_robots_self_collision_holds_in_a_phase_that_lists_other_constraints():
    """self_collision: true belongs to the robot: its implied '<robot>_self_collision' is in every phase's
    plan, also a phase whose constraint list names only the reach (listed constraints stay as listed)."""
    from taskspec.solver.run.simulation import Simulation

    d = _doc()
    d["robots"][0]["self_collision"] = True
    d["phases"] = [{"name": "reach", "constraints": ["tip_at_target"]}, {"name": "all"}]
    d["transitions"] = []
    sim = Simulation(compile_task(parse_task(d)))
    names = {pl.name: [c.name for c in pl.constraints] for pl in sim.controller.phases.plans}
    assert names["reach"] == ["tip_at_target", "panda_self_collision"]
    assert set(names["all"]) == {"arm_to_box", "tip_at_target", "panda_self_collision"}
    c = sim.task.constraint("panda_self_collision")
    reach = sim.controller.phases.plans[0].controller
    in_qp = {int(r) for lv in reach.task.levels for r in lv.rows}
    assert set(range(c.rows.start, c.rows.stop)) <= in_qp  # its rows are in the reach phase's QP
