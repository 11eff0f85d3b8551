"""Task templates (solver/templates.py, cli/templates.py, saved_tasks/templates/):
the expression language and $choose, parameter checks with JSON-path errors,
the `instantiate` command, and every shipped template at its defaults (the
shipped task, exactly) and at another parameter set (run, and checked
against what its description claims)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from taskspec.cli.templates import main as instantiate_main
from taskspec.cli.templates import parse_param_args
from taskspec.solver.compile.task import compile_task
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.run.runner import simulate, summarize
from taskspec.solver.spec.taskfile import dumps, load_task, parse_task
from taskspec.solver.spec.templates import (
    ExpressionError, check_values, evaluate, instantiate, instantiate_file, is_template, load_template,
    template_description, template_parameters,
)

from conftest import ROOT, task_dict

TASKS = ROOT / "saved_tasks"
TEMPLATES = TASKS / "templates"
ALL = sorted(p.name for p in TEMPLATES.glob("*.json"))


def _paths(err: TaskError) -> dict[str, str]:
    return {i.path: i.message for i in err.issues}


def _errors(data, values=None) -> dict[str, str]:
    with pytest.raises(TaskError) as e:
        instantiate(data, values)
    return _paths(e.value)


def small_template(**over) -> dict:
    """A one-constraint template: a force and a stand-off, a choice of profile."""
    d = task_dict(
        objects=[{"name": "plate", "pose": {"xyz": [0.4, 0.0, 0.3]}},
                 {"name": "tool", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "p", "object": "plate"}, {"name": "t", "object": "tool"}],
        constraints=[{"name": "push", "f1": "p", "f2": "t", "coords": ["z"], "kind": "force",
                      "target": {"type": "constant", "value": "=force"}, "force": {"stiffness": 1e4}},
                     {"name": "hover", "f1": "p", "f2": "t", "coords": ["x"],
                      "target": {"$choose": "shape",
                                 "still": {"type": "constant", "value": "=-standoff"},
                                 "wave": {"type": "sine", "amplitude": "=standoff", "period": 2.0}}}],
    )
    d["parameters"] = [
        {"name": "force", "type": "number", "unit": "N", "default": 10, "min": 1, "max": 30},
        {"name": "standoff", "type": "number", "unit": "m", "default": 0.05, "min": 0},
        {"name": "shape", "type": "choice", "options": ["still", "wave"], "default": "still"},
    ]
    d.update(over)
    return d


# --------------------------------------------------------------------------- expressions


def test_expressions_evaluate():
    env = {"size": 0.05, "n": 3, "angle": 30.0, "shape": "circle", "on": True}
    assert evaluate("2*size", env) == pytest.approx(0.1)
    assert evaluate("-size", env) == -0.05
    assert evaluate("n + 1", env) == 4 and isinstance(evaluate("n + 1", env), int)
    assert evaluate("2**n", env) == 8
    assert evaluate("radians(angle)", env) == pytest.approx(math.pi / 6)
    assert evaluate("sin(radians(angle))", env) == pytest.approx(0.5)
    assert evaluate("max(1, size, -2) + min(3, n) + abs(-2) + sqrt(4) + degrees(pi)", env) == pytest.approx(188)
    assert evaluate("(1 + 2) * 3 - 4 / 2", env) == 7.0
    assert evaluate("tan(0) + cos(0)", env) == 1.0
    assert evaluate("shape", env) == "circle" and evaluate("on", env) is True
    v = evaluate("-0.0 * size", env)
    assert v == 0 and math.copysign(1, v) == 1  # never -0.0


@pytest.mark.parametrize("text, reason", [
    ("__import__('os')", "cannot be called"),
    ("().__class__", "not allowed"),
    ("size.real", "attribute access"),
    ("open('f')", "cannot be called"),
    ("[1][0]", "not allowed"),
    ("lambda: 1", "lambda"),
    ("'a'", "strings"),
    ("1 if size else 2", "'if' / 'else'"),
    ("size > 1", "comparisons"),
    ("size % 2", "not allowed"),
    ("sin", "is a function"),
    ("sin(1, 2)", "takes 1 argument"),
    ("max()", "two or more"),
    ("max(size)", "two or more"),
    ("min(1)", "two or more"),
    ("sqrt(x=1)", "plain arguments"),
    ("2*", "invalid syntax"),
    ("", "empty"),
    ("1/0", "division by zero"),
    ("sqrt(-1)", "outside the domain"),
    ("9**9**9", "too large"),
    ("(-8)**0.5", "not a real number"),
    ("shape + 1", "not a number"),
    ("on * 2", "not a number"),
    ("forse", "unknown parameter 'forse'"),
    ("1+" * 300 + "1", "longer than"),
])
def test_expressions_refuse_anything_else(text, reason):
    with pytest.raises(ExpressionError) as e:
        evaluate(text, {"size": 0.05, "shape": "circle", "on": True})
    assert reason in str(e.value)


def test_expressions_in_any_field_and_text():
    d = small_template(description="pushes with {=force:g} N, {=100*standoff:.1f} cm away, {=shape}")
    spec = instantiate(d, {"force": "15", "standoff": 0.02})
    assert spec.constraints[0].target.value == 15.0
    assert spec.constraints[1].target.value == -0.02
    assert spec.description == "pushes with 15 N, 2.0 cm away, still"
    assert spec.constraints[0].relation == "="  # the relation '=' is not an expression
    d2 = small_template(name="==x")  # '==' escapes a literal '='
    assert instantiate(d2).name == "=x"


def test_choose_picks_a_branch_and_checks_the_others():
    d = small_template()
    assert instantiate(d).constraints[1].target.type == "constant"
    wave = instantiate(d, {"shape": "wave"}).constraints[1].target
    assert (wave.type, wave.amplitude, wave.period) == ("sine", 0.05, 2.0)
    # a boolean picks "true" / "false"
    b = small_template()
    b["parameters"].append({"name": "active", "type": "boolean", "default": True})
    b["constraints"][0]["enabled"] = {"$choose": "active", "true": True, "false": False}
    assert instantiate(b, {"active": "no"}).constraints[0].enabled is False
    # a branch not chosen is still checked; every option needs a branch; only options are branches
    bad = small_template()
    bad["constraints"][1]["target"]["wave"]["amplitude"] = "=standof"
    bad["constraints"][1]["target"]["circle"] = {"type": "constant", "value": 0.0}
    del bad["constraints"][1]["target"]["still"]
    errs = _errors(bad)
    assert "unknown parameter 'standof'" in errs["constraints[1].target.wave.amplitude"]
    assert "no branch for 'still'" in errs["constraints[1].target"]
    assert "not an option of 'shape'" in errs["constraints[1].target.circle"]
    bad2 = small_template()
    bad2["constraints"][1]["target"]["$choose"] = "force"
    assert "takes a choice or a boolean" in _errors(bad2)["constraints[1].target.$choose"]
    bad3 = small_template()
    bad3["constraints"][1]["target"] = {"$chose": "shape"}
    assert "unknown directive" in _errors(bad3)["constraints[1].target.$chose"]


def test_errors_name_the_json_path():
    d = small_template()
    d["constraints"][0]["target"]["value"] = "=forse"
    d["parameters"].pop(2)
    d["constraints"][1]["target"] = {"type": "constant", "value": "=-standoff"}
    errs = _errors(d)
    assert errs == {"constraints[0].target.value": "unknown parameter 'forse' (parameters: force, standoff)",
                    "parameters[0].name": "'force' is not used anywhere in the template"}
    # a value that makes the task invalid: its path in the task, the template's path and the parameters
    d = small_template()
    d["constraints"][1]["target"]["wave"]["period"] = "=standoff - 0.05"
    errs = _errors(d, {"shape": "wave"})
    msg = errs["constraints[1].target.period"]
    assert "greater than 0" in msg and "(template: constraints[1].target.wave.period)" in msg
    assert "(from standoff = 0.05 m)" in msg


def test_parameter_values_are_checked():
    d = small_template()
    errs = _errors(d, {"force": 50, "standoff": "-1", "shape": "circle", "forse": 3})
    assert errs == {
        "parameters.force": "must be <= 30 N (got 50 N)",
        "parameters.standoff": "must be >= 0 m (got -1 m)",
        "parameters.shape": "must be one of still, wave (got 'circle')",
        "parameters.forse": "unknown parameter (parameters: force, standoff, shape)",
    }
    assert "must be a number" in _errors(d, {"force": "ten"})["parameters.force"]
    assert "finite" in _errors(d, {"force": "nan"})["parameters.force"]
    assert "must be a number" in _errors(d, {"force": True})["parameters.force"]
    i = small_template()
    i["parameters"] += [{"name": "laps", "type": "integer", "default": 2, "min": 1},
                        {"name": "on", "type": "boolean", "default": False}]
    i["control"] = {"duration": "=laps * 5", "solver": "piqp"}
    i["posture"] = {"priority": {"$choose": "on", "true": 3, "false": 4}}
    vals = check_values(template_parameters(i), {"laps": "3", "on": "true", "force": "12.5"})
    assert vals == {"force": 12.5, "standoff": 0.05, "shape": "still", "laps": 3, "on": True}
    assert instantiate(i, {"laps": 3.0}).control.duration == 15.0
    assert "an integer" in _errors(i, {"laps": "2.5"})["parameters.laps"]
    assert "true or false" in _errors(i, {"on": "maybe"})["parameters.on"]


@pytest.mark.parametrize("change, path, reason", [
    (lambda ps: ps[0].update(type="float"), "parameters[0].type", "must be one of number, integer, choice, boolean"),
    (lambda ps: ps[0].pop("default"), "parameters[0].default", "needs a default"),
    (lambda ps: ps[0].update(default=40), "parameters[0].default", "must be <= 30 N (got 40 N)"),
    (lambda ps: ps[0].update(default="10"), "parameters[0].default", "not a string"),
    (lambda ps: ps[1].update(name="force"), "parameters[1].name", "duplicate name 'force'"),
    (lambda ps: ps[1].update(name="sin"), "parameters[1].name", "reserved"),
    (lambda ps: ps[1].update(name="stand-off"), "parameters[1].name", "identifier"),
    (lambda ps: ps[2].update(options=[]), "parameters[2].options", "distinct non-empty strings"),
    (lambda ps: ps[2].update(min=0), "parameters[2].min", "only number and integer"),
    (lambda ps: ps[0].update(min=5, max=2, default=3), "parameters[0].max", "must be >= min"),
    (lambda ps: ps[0].update(units="N"), "parameters[0].units", "unknown field"),
])
def test_bad_parameter_definitions(change, path, reason):
    d = small_template()
    change(d["parameters"])
    errs = _errors(d)
    assert reason in errs[path], errs


def test_plain_tasks_pass_through():
    d = task_dict()
    assert not is_template(d) and template_parameters(d) == []
    assert instantiate(d) == parse_task(d)
    assert instantiate(json.dumps(d)) == parse_task(d)
    assert "has no parameters" in _errors(d, {"force": 1})["parameters.force"]
    for name in ("seam_following.json", "laser_cutting.json"):
        assert instantiate_file(TASKS / name) == load_task(TASKS / name)
    with pytest.raises(TaskError) as e:
        instantiate_file(TASKS / "no_such_file.json")
    assert "cannot read" in str(e.value)


# --------------------------------------------------------------------------- command line


def test_parse_param_args():
    assert parse_param_args(["force=15", " shape = circle", "expr=a=b"]) == {
        "force": "15", "shape": "circle", "expr": "a=b"}
    assert parse_param_args(None) == {}
    with pytest.raises(TaskError) as e:
        parse_param_args(["force", "=3", "a=1", "a=2"])
    paths = _paths(e.value)
    assert set(paths) == {"-p force", "-p =3", "-p a=2"} and "given twice" in paths["-p a=2"]


def test_instantiate_command(tmp_path, capsys):
    tpl = TEMPLATES / "laser_cutting.json"
    out = tmp_path / "sub" / "rect.json"
    assert instantiate_main([str(tpl), "-p", "shape=rectangle", "-p", "standoff=0.08", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    rows = [ln.split() for ln in text.splitlines()]
    assert ["standoff", "=", "0.08", "m", "(-p)"] in rows and ["size", "=", "0.05", "m", "(default)"] in rows
    spec = load_task(out)  # a plain task file, canonical
    assert out.read_text() == dumps(spec) == dumps(instantiate_file(tpl, {"shape": "rectangle", "standoff": "0.08"}))
    assert not list(out.parent.glob(".*.tmp"))
    # stdout without -o
    assert instantiate_main([str(tpl)]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads((TASKS / "laser_cutting.json").read_text())
    # bad values: exit 2, every problem with its path, nothing written
    bad = tmp_path / "bad.json"
    assert instantiate_main([str(tpl), "-p", "shape=triangle", "-p", "size=1", "-p", "period", "-o", str(bad)]) == 2
    assert "-p period: expected -p NAME=VALUE" in capsys.readouterr().err
    assert instantiate_main([str(tpl), "-p", "shape=triangle", "-p", "size=1", "-o", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "laser_cutting.json: invalid task (2 problems)" in err
    assert "parameters.shape: must be one of circle, rectangle, polyline (got 'triangle')" in err
    assert "parameters.size: must be <= 0.12 m (got 1 m)" in err
    assert not bad.exists()
    assert instantiate_main([str(TEMPLATES / "seam_following.json"), "-p", "follow_time=0.5"]) == 2
    assert "parameters.follow_time: must be >= 1 s (got 0.5 s)" in capsys.readouterr().err


def test_instantiate_list(capsys):
    assert instantiate_main([str(TEMPLATES / "seam_following.json"), "--list"]) == 0
    out = capsys.readouterr().out
    assert "F_d = 10 N; two ZYX" in " ".join(out.split())  # the description, with the defaults
    lines = [ln.split() for ln in out.splitlines()]
    assert ["force", "number", "10", "N", "1", "..", "30", "N"] in lines
    assert ["seam_angle", "number", "45", "deg", "30", "..", "60", "deg"] in lines
    assert "half-angle of the V" in out
    assert instantiate_main([str(TEMPLATES / "laser_cutting.json"), "--list"]) == 0
    assert ["shape", "choice", "circle", "circle", "|", "rectangle", "|", "polyline"] in [
        ln.split() for ln in capsys.readouterr().out.splitlines()]


# --------------------------------------------------------------------------- the shipped templates


@pytest.mark.parametrize("name", ALL)
def test_every_template_is_documented_and_compiles(name):
    data = load_template(TEMPLATES / name)
    assert is_template(data)
    assert len(template_description(data)) > 100
    for p in template_parameters(data):
        assert p.description, p.name
        assert p.type in ("choice", "boolean") or (p.min is not None and p.max is not None), p.name
    spec = instantiate(data, source=name)
    assert compile_task(spec).n_rows > 0


@pytest.mark.parametrize("name", ["seam_following.json", "laser_cutting.json", "bimanual_carry.json"])
def test_defaults_reproduce_the_shipped_task(name):
    spec = instantiate_file(TEMPLATES / name)
    assert spec == load_task(TASKS / name)
    assert dumps(spec) == (TASKS / name).read_text()


def _after(log, t0):
    return log["t"] >= t0


def test_seam_template_reaches_another_force_at_another_angle():
    """15 N in a V of half-angle 40 deg (planes at +-50 deg), k = 2e4 N/m, a
    2 cm/s approach and a 6 s follow: the phases run in order to success, the
    force settles within 0.3 N of 15 N and stays there while b moves."""
    vals = {"force": 15, "seam_angle": 40, "stiffness": 2e4, "approach_speed": 0.02, "follow_time": 6,
            "path_period": 3}
    spec = instantiate_file(TEMPLATES / "seam_following.json", vals)
    assert "+-50 deg" in spec.description and "F_d = 15 N" in spec.description
    assert "k = 2e4 N/m" in spec.description and "at 2 cm/s" in spec.description
    assert spec.objects[0].pose.rpy[0] == pytest.approx(math.radians(50))
    log = simulate(spec, progress=False)
    summary = summarize(log)["phases"]
    assert [v["phase"] for v in summary["visited"]] == ["approach", "establish", "follow"]
    assert summary["outcome"] == "success"
    follow = log["phase"] == 2
    assert follow.sum() * spec.control.dt == pytest.approx(6.0, abs=0.002)
    for c in ("contact_a", "contact_b"):
        F = log[f"{c}/F_true"][:, 0]
        assert log[f"{c}/z"][0, 0] == pytest.approx(0.0155, abs=1e-3)  # starts 1.6 cm away, in free space
        assert np.abs(F[follow] - 15.0).max() < 0.3  # settled, also while b moves
        assert F.max() < 15.0 * 1.2
    assert np.abs(log["perpendicular/error"][follow]).max() < 1e-4
    x = log["along_seam_b/z"][follow, 0]
    assert np.ptp(x) > 0.039  # b really travels +-2 cm along the seam


def test_laser_template_cuts_a_rectangle_at_another_standoff():
    """A 12 x 6 cm rectangle at 8 cm stand-off, one lap in 4 s: the spot stays on
    the outline at constant speed, the stand-off and the beam are held."""
    vals = {"shape": "rectangle", "size": 0.06, "aspect": 0.5, "standoff": 0.08, "period": 4}
    spec = instantiate_file(TEMPLATES / "laser_cutting.json", vals)
    assert "a 6 cm rectangle" in spec.description and "8 cm stand-off" in spec.description
    assert spec.control.duration == 12.0
    log = simulate(spec, progress=False)
    t = log["t"]
    cut = _after(log, 2.0) & (t <= 10.0)
    assert np.abs(log["spot/error"][cut]).max() < 5e-4  # one tick of lag at the corners: 0.18 mm
    xy = log["spot/z"][cut]
    a, b = 0.06, 0.03
    dx, dy = np.abs(np.abs(xy[:, 0]) - a), np.abs(np.abs(xy[:, 1]) - b)
    off = np.minimum(dx + np.maximum(0, np.abs(xy[:, 1]) - b), dy + np.maximum(0, np.abs(xy[:, 0]) - a))
    assert off.max() < 5e-4  # on the outline
    assert np.ptp(xy[:, 0]) == pytest.approx(2 * a, abs=1e-3) and np.ptp(xy[:, 1]) == pytest.approx(2 * b, abs=1e-3)
    speed = np.linalg.norm(np.diff(log["spot/z"], axis=0), axis=1) / spec.control.dt
    moving = (t[1:] > 2.2) & (t[1:] < 9.8)
    np.testing.assert_allclose(speed[moving], 4 * (a + b) / 4, rtol=0.03)  # perimeter / period
    held = _after(log, 1.0)
    assert np.abs(log["standoff/error"][held]).max() < 1e-4
    assert log["standoff/z"][-1, 0] == pytest.approx(-0.08, abs=1e-5)
    assert np.abs(log["beam_perpendicular/error"][held]).max() < 1e-3


def test_laser_template_polyline_is_a_zigzag_at_constant_speed():
    spec = instantiate_file(TEMPLATES / "laser_cutting.json", {"shape": "polyline"})
    tgt = spec.constraints[0].target
    pts, times = np.array(tgt.values), np.array(tgt.times)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1) / np.diff(times)
    np.testing.assert_allclose(seg, seg[0])  # equal segments in equal times
    assert np.abs(pts[:, 0]).max() == pytest.approx(0.05) and times[-1] == 14.0


def test_bimanual_template_holds_another_relative_pose():
    """Grips 0.5 m apart and twisted 20 deg about the box axis, a smaller and
    faster path: priority 0 reaches and holds that pose while the pair moves."""
    vals = {"hand_distance": 0.5, "grip_twist": 20, "path_x": 0.05, "path_z": 0.06, "path_period": 3}
    spec = instantiate_file(TEMPLATES / "bimanual_carry.json", vals)
    assert spec.objects[3].shape.size[1] == pytest.approx(0.42) and spec.control.duration == 7.0
    log = simulate(spec, progress=False)
    held = _after(log, 1.0)  # the hands start 0.6 m apart and parallel; gain 20 closes the gap in ~0.5 s
    np.testing.assert_allclose(log["hold_box/z"][held], np.tile([0, 0.5, 0, 0, math.radians(20), 0], (held.sum(), 1)),
                               atol=1e-5)
    assert np.abs(log["hold_box/error"][held]).max() < 1e-5
    path = log["carry_path/z"][held]
    assert np.ptp(path[:, 0]) == pytest.approx(0.1, abs=2e-3) and np.ptp(path[:, 2]) == pytest.approx(0.12, abs=2e-3)
    assert np.abs(log["carry_path/error"][_after(log, 1.5)]).max() < 1e-3
    q = log["q"]
    assert np.ptp(q[:, :7], axis=0).max() > 0.05 and np.ptp(q[:, 7:], axis=0).max() > 0.05
