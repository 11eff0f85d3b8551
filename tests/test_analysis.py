"""Specification analysis (solver/analysis.py, `taskspec analyze`): ranks per
priority level, redundant and conflicting rows by name, free DOF; every
expected rank is computed here independently (from J_Z with numpy, or by
hand for the planar 3R arm)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from taskspec.cli.analyze import add_parser
from taskspec.cli.analyze import main as analyze_main
from taskspec.solver.run.analysis import (CONFLICT, DEPENDENT, REDUNDANT, SpecAnalysis, analyze, analyze_at,
                                      analyze_simulation)
from taskspec.solver.compile.task import compile_task
from taskspec.solver.control.kinematics import Kinematics
from taskspec.solver.run.runner import simulate
from taskspec.solver.run.simulation import Simulation
from taskspec.solver.spec.taskfile import dumps, load_task, parse_task, to_dict

TASKS = Path(__file__).resolve().parent.parent / "saved_tasks"
CONFLICT_TASK = TASKS / "conflict_priorities.json"
REDUNDANT_TASK = TASKS / "redundant_height.json"
UNDER_TASK = TASKS / "underconstrained_reach.json"
UNFOLD_TASK = TASKS / "planar_unfold.json"
URDF = "assets/robots/planar_3r.urdf"
L1, L2, L3 = 0.3, 0.25, 0.15  # the planar arm's links (assets/robots/planar_3r.urdf)


def rank(M: np.ndarray, rtol: float = 1e-6, ref: float | None = None) -> int:
    """Numerical rank with a tolerance relative to ``ref`` (default: M's largest singular value)."""
    if M.size == 0:
        return 0
    s = np.linalg.svd(M, compute_uv=False)
    return int((s > rtol * (s[0] if ref is None else ref)).sum())


def at(spec, t: float):
    """(task, kin, out) of a fresh simulation at the tick of time t (what analyze_at analyses)."""
    sim = Simulation(spec)
    for _ in range(int(round(t / sim.task.dt)) + 1):
        sim.step()
    return sim.task, sim.kin, sim.qp.out


def rows_of(task, *names) -> np.ndarray:
    return np.concatenate([np.arange(task.constraint(n).rows.start, task.constraint(n).rows.stop) for n in names])


# --------------------------------------------------------------------------- the shipped conflict task


@pytest.mark.parametrize("t", [0.0, 8.0])
def test_conflict_priorities_names_the_conflict(t):
    spec = load_task(CONFLICT_TASK)
    task, kin, out = at(spec, t)
    a = analyze(task, kin, out=out, t=t)
    J = kin.J.copy()
    tip, tail = J[rows_of(task, "tip_at_target")], J[rows_of(task, "tail_to_goal")]
    ref = np.linalg.norm(J, 2)
    r0 = rank(tip, ref=ref)
    r1 = rank(np.vstack((tip, tail)), ref=ref) - r0  # rank of level 1 in the null space of level 0
    assert (r0, r1) == (3, 2)
    assert task.nv == 7
    l0, l1 = a.level(0), a.level(1)
    assert (l0.n_rows, l0.rank, l0.dependent) == (3, r0, ())
    assert (l1.n_rows, l1.rank) == (3, r1)
    [d] = l1.dependent
    assert (d.label, d.kind, d.on) == ("tail_to_goal.z", CONFLICT, ("tip_at_target",))
    assert a.free_dof == task.nv - r0 - r1 == 2
    assert a.level(2).posture_only and a.posture_priority == 2
    assert l1.summary() == "level 1: 3 rows, rank 2: tail_to_goal.z conflicts with tip_at_target"
    assert a.summary().splitlines()[:2] == ["level 0: 3 rows, rank 3",
                                            "level 1: 3 rows, rank 2: tail_to_goal.z conflicts with tip_at_target"]
    assert [x.label for x in a.conflicts] == ["tail_to_goal.z"] and a.redundant == ()
    assert a.notices() == [l1.summary()]

    # the physics of the conflict: with the tip held, the tail moves as w x (tail - tip), never along the
    # tool axis; so the axis component of the tail's rows is a combination of the tip's rows
    i_tip, i_tail = task.feature_index["tip"], task.feature_index["tail"]
    axis = kin.p[i_tail] - kin.p[i_tip]
    axis /= np.linalg.norm(axis)
    assert rank(np.vstack((tip, axis @ tail)), ref=ref) == 3  # the goal frame is world-aligned
    if t == 8.0:  # converged: the tip is met, the tail stays short of its goal by the residual, along the axis
        e_tail = -out.err_z[rows_of(task, "tail_to_goal")]
        assert np.abs(out.err_z[rows_of(task, "tip_at_target")]).max() < 1e-5
        assert abs(abs(d.residual) - np.linalg.norm(e_tail)) < 1e-3
        assert abs(np.linalg.norm(e_tail) - 0.13) < 0.01  # the description's "13 cm short"
        assert abs(abs(float(axis @ e_tail)) - np.linalg.norm(e_tail)) < 1e-3  # the tool points at the goal


def test_analyze_at_matches_a_simulation_to_t():
    spec = load_task(CONFLICT_TASK)
    a = analyze_at(spec, 1.0)
    task, kin, out = at(spec, 1.0)
    b = analyze(task, kin, out=out, t=1.0)
    assert a == b and a.t == 1.0
    assert analyze_at(CONFLICT_TASK) == analyze_at(compile_task(spec), 0.0)  # a path, a compiled task, t = 0
    with pytest.raises(ValueError):
        analyze_at(spec, -1.0)


def test_both_at_priority_0_is_a_weighted_compromise():
    d = to_dict(load_task(CONFLICT_TASK))
    d["constraints"][1]["priority"] = 0
    a = analyze_at(parse_task(d))
    [lv, post] = a.levels
    assert (lv.n_rows, lv.rank) == (6, 5) and post.posture_only
    [dep] = lv.dependent
    assert (dep.label, dep.kind, dep.on) == ("tail_to_goal.z", CONFLICT, ("tip_at_target",))
    assert "weighted compromise" in lv.meaning()


# --------------------------------------------------------------------------- redundant and under-constrained


def test_redundant_height_is_named_and_compatible():
    spec = load_task(REDUNDANT_TASK)
    task, kin, out = at(spec, 0.0)
    J = kin.J
    hi, lo = J[rows_of(task, "tip_at_target")], J[rows_of(task, "tip_height")]
    ref = np.linalg.norm(J, 2)
    expected = rank(np.vstack((hi, lo)), ref=ref) - rank(hi, ref=ref)
    a = analyze(task, kin, out=out)
    assert expected == 0 and a.level(1).rank == expected
    [d] = a.level(1).dependent
    assert (d.label, d.kind, d.on) == ("tip_height.z", REDUNDANT, ("tip_at_target",))
    assert d.coefficients == pytest.approx({"tip_at_target.z": 1.0}, abs=1e-9)  # the same world height
    assert abs(d.residual) < 1e-9
    assert a.free_dof == 7 - 3
    assert a.summary().splitlines()[1] == "level 1: 1 row, rank 0: tip_height.z is redundant with tip_at_target"


def test_redundant_height_does_what_its_description_says():
    log = simulate(load_task(REDUNDANT_TASK), progress=False)
    end = log["t"] >= 2.0
    assert np.abs(log["tip_at_target/error"][end]).max() < 1e-5
    assert np.abs(log["tip_height/error"][end]).max() < 1e-5
    a = analyze_at(REDUNDANT_TASK, 3.0)
    assert [d.label for d in a.redundant] == ["tip_height.z"] and a.conflicts == () and a.free_dof == 4


def test_redundancy_in_the_same_level_names_the_later_constraint():
    d = to_dict(load_task(REDUNDANT_TASK))
    d["constraints"][1]["priority"] = 0
    a = analyze_at(parse_task(d))
    lv = a.level(0)
    assert (lv.n_rows, lv.rank) == (4, 3)
    [dep] = lv.dependent
    assert (dep.label, dep.kind, dep.on) == ("tip_height.z", REDUNDANT, ("tip_at_target",))
    # the same height asked inconsistently (5 cm higher): a conflict, and how large
    d["constraints"][1]["target"]["value"] = 0.2
    [dep] = analyze_at(parse_task(d)).level(0).dependent
    assert dep.kind == CONFLICT
    # the residual is the error along the unit combination (tip_height.z - tip_at_target.z) / sqrt 2
    task, kin, out = at(parse_task(d), 0.0)
    e_h = -out.err_z[task.constraint("tip_height").rows][0]
    e_t = -out.err_z[task.constraint("tip_at_target").rows][2]
    assert dep.residual == pytest.approx((e_h - e_t) / math.sqrt(2), abs=1e-9)
    assert abs(e_h - e_t - 0.05) < 1e-9


def test_underconstrained_reach_leaves_four_dof():
    spec = load_task(UNDER_TASK)
    task, kin, out = at(spec, 0.0)
    a = analyze(task, kin, out=out)
    assert task.nv == 7
    r = rank(kin.J)
    assert r == 3 and a.rank == r and a.free_dof == task.nv - r == 4
    assert a.level(0).dependent == () and a.level(1).posture_only
    assert a.lines() == ["level 0: 3 rows, rank 3", "posture (level 1): 4 free DOF", "free: 4 of 7 DOF (rank 3)"]
    log = simulate(spec, progress=False)
    assert np.abs(log["tip_at_target/error"][log["t"] >= 2.0]).max() < 1e-5


# --------------------------------------------------------------------------- the planar 3R arm, by hand


def planar_jacobian(q) -> np.ndarray:
    """[x; y; alpha] of the tool in the base frame: x = l1 c1 + l2 c12 + l3 c123, y likewise, alpha = q1+q2+q3."""
    q1, q12, q123 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    s = np.array([L1 * math.sin(q1), L2 * math.sin(q12), L3 * math.sin(q123)])
    c = np.array([L1 * math.cos(q1), L2 * math.cos(q12), L3 * math.cos(q123)])
    # d/dq_j of a sum over links k >= j
    Jx = -np.array([s[0] + s[1] + s[2], s[1] + s[2], s[2]])
    Jy = np.array([c[0] + c[1] + c[2], c[1] + c[2], c[2]])
    return np.vstack((Jx, Jy, np.ones(3)))


def planar(*, heading_priority=1, extra=(), q0=(0.3, 0.6, 0.4)):
    return parse_task({
        "format": 1, "name": "planar",
        "robots": [{"name": "arm", "source": URDF,
                    "initial_q": {"joint1": q0[0], "joint2": q0[1], "joint3": q0[2]}}],
        "objects": [{"name": "origin"}, {"name": "hand", "parent": "arm/tool"}],
        "features": [{"name": "w", "object": "origin"}, {"name": "tip", "object": "hand"}],
        "constraints": [
            {"name": "reach", "f1": "w", "f2": "tip", "coords": ["x", "y"],
             "target": {"type": "constant", "value": [0.4, 0.3]}},
            {"name": "heading", "f1": "w", "f2": "tip", "coords": ["alpha"],
             "target": {"type": "constant", "value": 0.5}, "priority": heading_priority},
            *extra,
        ],
        "control": {"dt": 0.01, "duration": 1.0},
    })


def test_planar_ranks_by_hand():
    """Bent (q2 = 0.6): det [J_xy; 1 1 1] = l1 l2 sin q2 != 0, so reach has rank 2, heading 1, nothing free.
    Stretched along q1 = 0.3 (q2 = q3 = 0): every link points along (c1, s1), so the x and y rows are both
    multiples of (l1+l2+l3, l2+l3, l3): reach has rank 1 (reach.y depends on reach.x), and heading's row
    (1, 1, 1) is not such a multiple: rank 1 in the null space of reach; 3 - 2 = 1 DOF free.
    Stretched along q1 = 0: the x row is zero: reach.x is moved by no joint."""
    task = compile_task(planar())
    kin = Kinematics(task)

    kin.update(np.array([0.3, 0.6, 0.4]))
    np.testing.assert_allclose(kin.J, planar_jacobian([0.3, 0.6, 0.4]), atol=1e-12)
    assert abs(np.linalg.det(planar_jacobian([0.3, 0.6, 0.4])) - L1 * L2 * math.sin(0.6)) < 1e-12
    a = analyze(task, kin)
    assert [(lv.priority, lv.n_rows, lv.rank) for lv in a.levels] == [(0, 2, 2), (1, 1, 1), (2, 0, 0)]
    assert a.free_dof == 0 and a.conflicts == () and a.redundant == ()

    kin.update(np.array([0.3, 0.0, 0.0]))
    np.testing.assert_allclose(kin.J, planar_jacobian([0.3, 0.0, 0.0]), atol=1e-12)
    a = analyze(task, kin)
    assert [(lv.n_rows, lv.rank) for lv in a.levels[:2]] == [(2, 1), (1, 1)]
    [d] = a.level(0).dependent
    assert (d.label, d.kind, d.on) == ("reach.y", DEPENDENT, ("reach.x",))  # no targets: compatibility unknown
    assert d.coefficients == pytest.approx({"reach.x": -1.0 / math.tan(0.3)})  # y row = -cot(q1) x row
    assert a.free_dof == 1 and not a.targets
    assert a.level(0).summary() == "level 0: 2 rows, rank 1: reach.y depends on reach.x"

    kin.update(np.zeros(3))
    a = analyze(task, kin)
    [d] = a.level(0).dependent
    assert (d.label, d.on) == ("reach.x", ())
    assert "reach.x is moved by no joint here" in a.level(0).summary()

    # heading in the same level as the reach: 3 rows, the 3x3 determinant decides
    task = compile_task(planar(heading_priority=0))
    kin = Kinematics(task)
    kin.update(np.array([0.3, 0.0, 0.7]))  # q2 = 0: singular whatever q3 (the wrist point cannot move radially)
    lv = analyze(task, kin).level(0)
    assert (lv.n_rows, lv.rank) == (3, 2) == (3, rank(planar_jacobian([0.3, 0.0, 0.7])))
    assert [d.label for d in lv.dependent] == ["heading.alpha"]


def test_active_inequalities_are_analysed_with_targets_only():
    """A bound x <= 0.3 on the tip (at 0.48 at the start: violated, so active) at priority 0, then the
    reach (which wants x = 0.4: it conflicts with the bound, it cannot pull x above 0.3) and the heading."""
    limit = {"name": "limit", "f1": "w", "f2": "tip", "coords": ["x"], "relation": "<=",
             "target": {"type": "constant", "value": 0.3}, "priority": 0}
    spec = planar(heading_priority=2, extra=[limit])
    d = to_dict(spec)
    d["constraints"][0]["priority"] = 1
    spec = parse_task(d)
    task, kin, out = at(spec, 0.0)
    assert kin.z[task.constraint("limit").rows][0] > 0.3
    a = analyze(task, kin, out=out)
    l0, l1, l2 = a.level(0), a.level(1), a.level(2)
    assert (l0.n_eq, l0.n_ineq, l0.n_active, l0.rank) == (0, 1, 1, 1)
    assert l0.summary() == "level 0: 0 rows + 1 inequality row (1 active), rank 1"
    assert (l1.n_rows, l1.rank) == (2, 1)
    [dep] = l1.dependent
    assert (dep.label, dep.kind, dep.on) == ("reach.x", CONFLICT, ("limit",))
    assert (l2.rank, a.free_dof) == (1, 0)
    # without targets nothing tells whether the bound is active: counted, not analysed
    b = analyze(task, kin)
    assert (b.level(0).n_active, b.level(0).rank, b.level(1).rank, b.free_dof) == (None, 0, 2, 0)
    assert "(not analysed)" in b.level(0).summary()
    # a bound far from the tip is inactive, and the levels below get everything
    d["constraints"][2]["target"]["value"] = 0.9
    task, kin, out = at(parse_task(d), 0.0)
    c = analyze(task, kin, out=out)
    assert (c.level(0).n_active, c.level(0).rank, c.level(1).rank, c.level(2).rank) == (0, 0, 2, 1)


# --------------------------------------------------------------------------- over time, and the command


def test_planar_unfold_changes_rank_over_time():
    """The shipped planar_unfold task: stretched (rank 1) at t = 0, folded (rank 2) at t = 1."""
    spec = load_task(UNFOLD_TASK)
    a0, a1 = analyze_at(spec), analyze_at(spec, 1.0)
    task, kin, _ = at(spec, 0.0)
    assert rank(kin.J) == 1 and task.nv == 3
    assert (a0.level(0).rank, a0.free_dof) == (1, 2)
    [d] = a0.level(0).dependent
    assert (d.label, d.kind, d.on) == ("reach.y", CONFLICT, ("reach.x",))
    # the error along the stretched arm (radial) is what the singular arm cannot reduce: 0.5 m goal, 0.7 m arm
    radial = np.array([math.cos(0.3), math.sin(0.3)])  # q1 = 0.3
    goal, tip = np.array([0.4, 0.3]), (L1 + L2 + L3) * radial
    assert abs(abs(d.residual) - abs(float((goal - tip) @ radial))) < 1e-9  # the tick at t = 0 is at q0
    task, kin, _ = at(spec, 1.0)
    assert rank(kin.J) == 2
    assert (a1.level(0).rank, a1.level(0).dependent, a1.free_dof) == (2, (), 1)
    assert a0.signature() != a1.signature() and a1.signature() == analyze_at(spec, 2.0).signature()
    log = simulate(spec, progress=False)
    assert np.abs(log["reach/error"][log["t"] >= 3.5]).max() < 1e-3  # it gets there (gain 2/s)


def test_analyze_simulation_does_not_move_the_simulation():
    sim = Simulation(load_task(UNFOLD_TASK))
    a = analyze_simulation(sim)
    assert sim.n == 0 and a == analyze_at(UNFOLD_TASK)
    for _ in range(int(round(1.0 / sim.task.dt)) + 1):  # the last tick at t = 1
        sim.step()
    assert analyze_simulation(sim) == analyze_at(UNFOLD_TASK, 1.0)


def test_to_dict_is_json():
    a = analyze_at(CONFLICT_TASK)
    d = json.loads(json.dumps(a.to_dict()))
    assert d["free_dof"] == 2 and d["nv"] == 7 and d["conflicts"] == ["tail_to_goal.z"]
    assert [lv["rank"] for lv in d["levels"]] == [3, 2, 0]
    assert d["levels"][1]["dependent"][0]["on"] == ["tip_at_target"]
    assert d["summary"] == a.lines()
    assert isinstance(a, SpecAnalysis) and a.elapsed_us > 0


def test_cli_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "sub" / "a.json"
    assert analyze_main([str(CONFLICT_TASK), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "level 1: 3 rows, rank 2: tail_to_goal.z conflicts with tip_at_target" in text
    assert "free: 2 of 7 DOF" in text
    d = json.loads(out.read_text())
    assert d["t"] == 0.0 and d["levels"][1]["rank"] == 2 and d["levels"][1]["dependent"][0]["kind"] == "conflict"
    assert d == json.loads(json.dumps(analyze_at(CONFLICT_TASK).to_dict() | {"elapsed_us": d["elapsed_us"]}))


def test_cli_at_a_later_time(tmp_path, capsys):
    j0, j1 = tmp_path / "0.json", tmp_path / "1.json"
    assert analyze_main([str(UNFOLD_TASK), "--json", str(j0)]) == 0
    assert "level 0: 2 rows, rank 1: reach.y conflicts with reach.x" in capsys.readouterr().out
    assert analyze_main([str(UNFOLD_TASK), "--at", "1", "--json", str(j1)]) == 0
    text = capsys.readouterr().out
    assert "planar_unfold at t = 1.000 s" in text and "level 0: 2 rows, rank 2\n" in text
    d0, d1 = json.loads(j0.read_text()), json.loads(j1.read_text())
    assert (d0["levels"][0]["rank"], d0["free_dof"], d1["levels"][0]["rank"], d1["free_dof"], d1["t"]) == \
        (1, 2, 2, 1, 1.0)


def test_cli_bad_file_exits_2_with_the_json_path(tmp_path, capsys):
    d = json.loads(CONFLICT_TASK.read_text())
    d["constraints"][1]["gain"] = -1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    assert analyze_main([str(bad), "--json", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "constraints[1].gain" in err
    assert not (tmp_path / "x.json").exists()
    d = json.loads(CONFLICT_TASK.read_text())
    d["objects"][2]["parent"] = "panda/no_such_link"
    bad.write_text(json.dumps(d))
    assert analyze_main([str(bad)]) == 2
    assert "objects[2].parent" in capsys.readouterr().err
    assert analyze_main([str(tmp_path / "nope.json")]) == 2
    assert "nope.json" in capsys.readouterr().err
    assert analyze_main([str(CONFLICT_TASK), "--at", "-1"]) == 2
    assert "--at" in capsys.readouterr().err


def test_add_parser_registers_the_subcommand(capsys):
    p = argparse.ArgumentParser(prog="taskspec")
    sub = p.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = p.parse_args(["analyze", str(UNFOLD_TASK), "--at", "0.5"])
    assert args.at == 0.5 and args.json is None
    assert args.func(args) == 0
    assert "planar_unfold at t = 0.500 s" in capsys.readouterr().out


def test_taskspec_analyze_when_wired(tmp_path, capsys):
    import importlib

    cli = importlib.import_module("taskspec.cli.main")

    choices = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    if "analyze" not in choices:
        pytest.skip("`analyze` is not registered in cli/main.py yet")
    assert cli.main(["analyze", str(CONFLICT_TASK)]) == 0
    assert "tail_to_goal.z conflicts with tip_at_target" in capsys.readouterr().out


@pytest.mark.parametrize("path", [REDUNDANT_TASK, UNDER_TASK, UNFOLD_TASK], ids=lambda p: p.stem)
def test_new_library_tasks_are_canonical_and_described(path):
    spec = load_task(path)
    assert dumps(spec) == path.read_text()
    assert "taskspec analyze" in spec.description
    compile_task(spec)


def test_a_phased_task_is_analysed_with_the_constraints_of_its_phase():
    """The analysis of a task with phases names only the running phase's constraints: compliant_wrist's
    'align' (all six coordinates) before the contact, its 'press' and 'hold' after; surface_polishing's approach
    has no 'press' to conflict with (it did when every constraint was analysed, active or not)."""
    from taskspec.solver import analyze

    tasks = Path(__file__).resolve().parent.parent / "saved_tasks"
    a0 = analyze(tasks / "compliant_wrist.json", 0.0)
    assert [lv.constraints for lv in a0.levels if not lv.posture] == [("align",)] and a0.levels[0].rank == 6
    a5 = analyze(tasks / "compliant_wrist.json", 5.0)
    assert [set(lv.constraints) for lv in a5.levels if not lv.posture] == [{"press", "hold"}]
    assert a5.levels[0].dependent == ()  # the contact's rows and the free ones: independent
    p = analyze(tasks / "templates" / "surface_polishing.json", 0.0)
    assert all("press" not in lv.constraints for lv in p.levels) and all(not lv.dependent for lv in p.levels)
