"""Reliability of the front door (issue 9): every bad file or argument is a
clear exit 2 naming the JSON path or the argument, never a traceback; what
cannot run well is refused with the reason; a run stopped by a non-finite
value or by Ctrl-C keeps the log of what it did; robot and mesh files load
only from the project's assets/ (or example-robot-data)."""

from __future__ import annotations

import copy
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, task_dict
from taskspec.cli import main
from taskspec.solver.spec import assets as assets_mod
from taskspec.solver.compile.task import compile_task
from taskspec.solver.spec.errors import TaskError
from taskspec.solver.spec.taskfile import MAX_DEPTH, dumps, load_task, parse_task, shipped_tasks

GEOMETRIC = ROOT / "saved_tasks" / "seam_following_geometric.json"
BASE = json.loads(GEOMETRIC.read_text())
"""constraints: 0 contact_a (z), 1 contact_b (z), 2 perpendicular (alpha, beta), 3 along_seam (sine)"""


def base() -> dict:
    return copy.deepcopy(BASE)


def run_cli(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def validate(tmp_path, capsys, data: dict | bytes | str) -> tuple[int, str]:
    f = tmp_path / "task.json"
    if isinstance(data, dict):
        data = json.dumps(data)
    f.write_bytes(data if isinstance(data, bytes) else data.encode())
    return run_cli(capsys, "validate", f)


# --------------------------------------------------------------------------- bad files: exit 2 with the JSON path


def _set(path: str, value):
    """A mutation of base(): 'constraints[3].target.period' = value."""
    def mutate(d):
        keys = []
        for part in path.replace("]", "").replace("[", ".").split("."):
            keys.append(int(part) if part.isdigit() else part)
        node = d
        for k in keys[:-1]:
            node = node.setdefault(k, {}) if isinstance(k, str) else node[k]
        node[keys[-1]] = value
    return mutate


BAD_VALUES = [
    ("objects[0].pose.xyz", [1e300, 0.0, 0.0], "objects[0].pose.xyz[0]"),
    ("constraints[2].target.value", 1e300, "constraints[2].target.value"),
    ("constraints[3].target.amplitude", 1e300, "constraints[3].target.amplitude"),
    ("constraints[3].target.period", 1e-160, "constraints[3].target.period"),
    ("simulation.force_sensor.seed", -1, "simulation.force_sensor.seed"),
    ("control.dt", 1e-300, "control.dt"),
    ("control.dt", 5e-324, "control.dt"),
    ("control.duration", 1e9, "control.duration"),
    ("control.duration", 1e300, "control.duration"),
    ("robots[0].locked_joints", ["panda_finger_joint1", "panda_finger_joint1"], "robots[0].locked_joints[1]"),
    ("robots[0].initial_q", {"universe": 0.3}, "robots[0].initial_q.universe"),
    ("robots[0].locked_joints", ["universe"], "robots[0].locked_joints[0]"),
    ("constraints[2].target.value", [0.0, 1.6], "constraints[2].target"),
    ("constraints[2].target.value", [0.0, -math.pi / 2], "constraints[2].target"),
    ("posture.gain", 2000.0, "posture.gain"),
    ("constraints[0].gain", 1000.0, "constraints[0].gain"),
    ("objects[0].color", [2.0, 0.0, 0.0], "objects[0].color[0]"),
    ("robots[0].locked_joints", [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1",
                                                                             "panda_finger_joint2"], "robots"),
]


@pytest.mark.parametrize("where, value, path", BAD_VALUES, ids=[f"{w}={v!r:.20}" for w, v, _ in BAD_VALUES])
def test_bad_value_exits_2_naming_its_path(tmp_path, capsys, where, value, path):
    d = base()
    _set(where, value)(d)
    code, err = validate(tmp_path, capsys, d)
    assert code == 2, err
    assert f"  {path}: " in err, err
    assert str(tmp_path) not in err.replace(str(tmp_path / "task.json"), "")  # no resolved paths


def test_no_robot_with_constraints_is_refused(tmp_path, capsys):
    d = base()
    d["robots"] = []
    for o in d["objects"]:
        o["parent"] = "world"
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and "  robots: " in err and "no robot" in err, err


def test_deep_nesting_non_utf8_huge_integers_and_nan(tmp_path, capsys):
    text = GEOMETRIC.read_text()
    deep = text.replace('"name": "seam_following_geometric"', '"name": ' + "[" * 100_000 + "]" * 100_000)
    code, err = validate(tmp_path, capsys, deep)
    assert code == 2 and "levels deep at line 3 column" in err and f"at most {MAX_DEPTH}" in err, err

    data = text.encode()
    code, err = validate(tmp_path, capsys, data[:200] + b"\xff\xfe" + data[200:])
    assert code == 2 and "not UTF-8" in err and "offset 200" in err, err

    code, err = validate(tmp_path, capsys, text.replace('"gain": 5.0', '"gain": ' + "9" * 5000, 1))
    assert code == 2 and re.search(r"  constraints\[\d\]\.gain: an integer of 5000 digits is out of range", err), err

    code, err = validate(tmp_path, capsys, text.replace('"gain": 5.0', '"gain": NaN', 1))
    assert code == 2 and re.search(r"  constraints\[\d\]\.gain: NaN is not a JSON number", err), err

    code, err = validate(tmp_path, capsys, text.replace('"gain": 5.0', '"gain": 1e999', 1))
    assert code == 2 and re.search(r"  constraints\[\d\]\.gain: ", err), err  # 1e999 parses to inf: refused

    code, err = validate(tmp_path, capsys, text.replace('"seam_following_geometric"', '"\\ud800"', 1))
    assert code == 2 and "  name: " in err and "not valid Unicode" in err, err


def test_long_strings_are_cut_in_messages(tmp_path, capsys):
    d = base()
    d["constraints"][0]["f1"] = "x" * 100_000
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and "  constraints[0].f1: " in err and len(err) < 2000, err[:300]


def test_sine_period_needs_two_ticks(tmp_path, capsys):
    d = base()
    d["constraints"][3]["target"]["period"] = 0.0015  # dt = 1 ms
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and "  constraints[3].target.period: " in err and "2 control periods" in err, err
    d["constraints"][3]["target"]["period"] = 0.002
    assert validate(tmp_path, capsys, d)[0] == 0


def test_beta_inside_the_open_half_pi_is_fine_and_inequalities_are_checked_one_sided(tmp_path, capsys):
    d = base()
    d["constraints"][2]["target"]["value"] = [0.0, 1.5]
    assert validate(tmp_path, capsys, d)[0] == 0
    d = base()
    d["constraints"][2].update(coords=["beta"], relation="<=", target={"type": "constant", "value": 2.0})
    assert validate(tmp_path, capsys, d)[0] == 0  # always satisfied: harmless
    d["constraints"][2]["relation"] = ">="
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and "  constraints[2].target: beta reaches 2" in err, err


# --------------------------------------------------------------------------- gains against dt, per mode


@pytest.mark.parametrize("mode, section, values, ok", [
    ("velocity", "posture", {"gain": 1999.0}, True),       # K dt = 1.999 < 2: converges (oscillating)
    ("velocity", "posture", {"gain": 2000.0}, False),      # K dt = 2: diverges
    ("velocity", "constraint", {"gain": 999.0}, True),
    ("velocity", "constraint", {"gain": 1000.0}, False),   # K_P dt = 1: overshoots (kept from before)
    ("acceleration", "posture", {"gain": 100.0}, True),
    ("acceleration", "posture", {"gain": 100.0, "gain_d": 1000.0}, False),  # K_D dt = 1
    ("acceleration", "posture", {"gain": 250000.0, "gain_d": 10.0}, False),  # K_P dt^2 = 0.25
    ("torque", "posture", {"gain": 250000.0, "gain_d": 10.0}, False),
    ("torque", "constraint", {"gain": 250000.0, "gain_d": 10.0}, False),
    ("acceleration", "constraint", {"gain": 100.0}, True),
])
def test_gain_checks(tmp_path, capsys, mode, section, values, ok):
    d = base()
    d["control"]["mode"] = mode
    if mode != "velocity":
        for c in d["constraints"]:
            c["gain"] = 25.0
    if section == "posture":
        d["posture"] = values
        path = "posture.gain"
    else:
        d["constraints"][2].update(values)
        path = "constraints[2].gain"
    code, err = validate(tmp_path, capsys, d)
    if ok:
        assert code == 0, err
    else:
        assert code == 2 and f"  {path}: " in err and "dt" in err, err


def test_a_stiffer_real_contact_is_checked_against_the_force_gain(tmp_path, capsys):
    d = json.loads((ROOT / "saved_tasks" / "seam_following_mismatch.json").read_text())
    names = [c["name"] for c in d["constraints"]]
    i = names.index("contact_a")
    d["constraints"][i]["gain"] = 900.0  # K dt = 0.9 < 1, but the real contact is 1.5x stiffer: 1.35 ... fine
    assert validate(tmp_path, capsys, d)[0] == 0
    d["simulation"]["contacts"]["contact_a"]["stiffness"] = 3e4  # 3x: 2.7 >= 2 diverges
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and f"  constraints[{i}].gain: " in err and "stiffer" in err, err


# --------------------------------------------------------------------------- the command line


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "0", "abc", "-inf"])
def test_bad_duration_argument(capsys, value):
    code, err = run_cli(capsys, "run", GEOMETRIC, "--duration", value, "--no-plots")
    assert code == 2 and "argument --duration" in err, err


def test_max_ticks_in_the_file_and_on_the_command_line(tmp_path, capsys):
    d = base()
    d["control"].update(duration=0.02, max_ticks=10)
    f = tmp_path / "t.json"
    f.write_text(json.dumps(d))
    code, err = run_cli(capsys, "validate", f)
    assert code == 2 and "  control.duration: " in err and "control.max_ticks (10)" in err, err
    code, err = run_cli(capsys, "run", f, "--max-ticks", 30, "--out", tmp_path / "o", "--no-plots")
    assert code == 0, err
    assert len(np.load(tmp_path / "o" / "log.npz")["t"]) == 20
    code, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 1e6, "--out", tmp_path / "o2")
    assert code == 2 and "  --duration: " in err and "ticks" in err, err
    assert not (tmp_path / "o2").exists()
    code, err = run_cli(capsys, "run", GEOMETRIC, "--max-ticks", "0")
    assert code == 2 and "argument --max-ticks" in err


def test_out_must_be_a_writable_folder(tmp_path, capsys):
    existing = tmp_path / "file.txt"
    existing.write_text("keep me")
    code, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.01, "--out", existing)
    assert code == 2 and "--out" in err and "not a folder" in err, err
    assert existing.read_text() == "keep me"
    code, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.01, "--out", existing / "sub")
    assert code == 2 and "--out" in err and "cannot write" in err, err


def test_a_normal_run_says_ok(tmp_path, capsys):
    code, _ = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.02, "--out", tmp_path, "--no-plots")
    assert code == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["outcome"] == "ok" and s["ticks"] == 20 and "reason" not in s


# --------------------------------------------------------------------------- the runner: errors and Ctrl-C keep the log


def test_a_non_finite_state_stops_the_run_and_keeps_the_log(tmp_path, capsys, monkeypatch):
    from taskspec.solver.control.modes.velocity import VelocityMode

    original = VelocityMode.integrate
    calls = []

    def integrate(self, q, qdot, x, tau):
        calls.append(1)
        q_next, *rest = original(self, q, qdot, x, tau)
        if len(calls) == 38:  # the 38th tick (n = 37) integrates to NaN
            q_next = q_next.copy()
            q_next[2] = np.nan
        return (q_next, *rest)

    monkeypatch.setattr(VelocityMode, "integrate", integrate)
    code, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 0.1, "--out", tmp_path, "--no-plots")
    assert code == 2
    assert "tick 37 (t = 0.037 s)" in err and "non-finite q" in err and "panda/panda_joint3" in err, err
    log = np.load(tmp_path / "log.npz")
    assert len(log["t"]) == 38 and all(np.isfinite(log[k]).all() for k in log.files)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["outcome"] == "error" and "tick 37" in s["reason"] and s["ticks"] == 38
    assert (tmp_path / "log.csv").read_text().count("\n") == 39


def test_a_non_finite_target_stops_the_run_at_its_tick(tmp_path, monkeypatch):
    """A NaN the state check cannot see (the hierarchy answers it with a safe
    stop, status error): the row check finds it and names the constraint. The
    target is a ramp, a profile evaluated in Python on both paths of the tick (the
    compiled one evaluates plain sines itself), so its patched ``at`` is what runs."""
    import json

    from taskspec.solver.run.runner import simulate
    from taskspec.solver.spec.taskfile import parse_task

    d = json.loads(GEOMETRIC.read_text())
    along = next(c for c in d["constraints"] if c["name"] == "along_seam")
    along["target"] = {"type": "ramp", "start": 0.007, "end": 0.01, "t0": 0.0, "duration": 5.0}
    task = compile_task(parse_task(d))
    c = task.constraint("along_seam")
    profile = c.target
    original = profile.at

    def at(t):
        z, zd, zdd = original(t)
        return (z * np.nan, zd, zdd) if t >= 0.5 else (z, zd, zdd)

    monkeypatch.setattr(profile, "at", at)
    log = simulate(task, duration=2.0, progress=False)
    assert log.outcome == "error"
    assert "tick 500 (t = 0.5 s)" in log.reason and "along_seam" in log.reason, log.reason
    assert len(log["t"]) == 500 and all(np.isfinite(v).all() for v in log.arrays.values())


def test_ctrl_c_writes_a_valid_partial_log(tmp_path, capsys, monkeypatch):
    from taskspec.solver.run.simulation import Simulation

    original = Simulation.step

    def step(self):
        if self.n == 250:
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(Simulation, "step", step)
    code, err = run_cli(capsys, "run", GEOMETRIC, "--duration", 1.0, "--out", tmp_path)
    assert code == 130 and "interrupted" in err, err
    log = np.load(tmp_path / "log.npz")
    assert len(log["t"]) == 250 and log["t"][-1] == pytest.approx(0.249)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["outcome"] == "interrupted" and s["ticks"] == 250 and "tick 250" in s["reason"]
    assert set(s["files"]) == {"log.npz", "task.json", "log.csv"}  # no plots of an interrupted run
    assert not list(tmp_path.glob(".*.tmp"))


def test_ctrl_c_while_writing_leaves_no_half_written_file(tmp_path, monkeypatch):
    from taskspec.solver.run import outputs, runner

    log = runner.simulate(load_task(GEOMETRIC), duration=0.05, progress=False)

    def interrupted_csv(log, f):
        f.write(b"t,q\n0,")
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "write_csv", interrupted_csv)
    with pytest.raises(KeyboardInterrupt):
        runner.write_outputs(log, tmp_path, plots=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.npz", "summary.json", "task.json"]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["files"] == ["log.npz", "task.json"] and s["ticks"] == 50
    assert s["outcome"] == "interrupted" and s["complete"] is False and s["not_written"] == ["log.csv"]
    assert len(np.load(tmp_path / "log.npz")["t"]) == 50


# --------------------------------------------------------------------------- files only from the project


@pytest.mark.parametrize("source, why", [
    ("/etc/robot.urdf", "absolute path"),
    ("assets/../../robot.urdf", "'..'"),
    ("../assets/robots/planar_3r.urdf", "'..'"),
    ("robots/planar_3r.urdf", "not under assets/"),
    ("~/robot.urdf", "absolute path"),
    ("assets\\..\\x.urdf", "backslash"),
    ("example-robot-data:../../panda", "not a robot name"),
])
def test_robot_sources_stay_in_the_project(tmp_path, capsys, source, why):
    d = base()
    d["robots"][0]["source"] = source
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and "  robots[0].source: " in err and why in err, err


@pytest.mark.parametrize("file", ["/etc/passwd", "assets/../../../etc/passwd", "meshes/tool.stl"])
def test_mesh_files_stay_in_the_project(tmp_path, capsys, file):
    d = base()
    d["objects"][0]["shape"] = {"type": "mesh", "file": file}
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and "  objects[0].shape.file: " in err, err


def test_a_symlink_out_of_assets_is_refused_without_printing_where_it_leads(tmp_path, capsys, monkeypatch):
    project = tmp_path / "project"
    (project / "assets").mkdir(parents=True)
    outside = tmp_path / "secret"
    outside.mkdir()
    shutil.copy(ROOT / "assets" / "robots" / "planar_3r.urdf", outside / "arm.urdf")
    (project / "assets" / "arm.urdf").symlink_to(outside / "arm.urdf")
    shutil.copy(ROOT / "assets" / "meshes" / "wedge.obj", outside / "wedge.obj")
    (project / "assets" / "wedge.obj").symlink_to(outside / "wedge.obj")
    monkeypatch.setattr(assets_mod, "PACKAGE_ROOT", project)
    monkeypatch.setattr(assets_mod, "ASSETS", project / "assets")
    d = task_dict(robots=[{"name": "arm", "source": "assets/arm.urdf"}])
    with pytest.raises(TaskError) as exc:
        compile_task(parse_task(d))
    [issue] = exc.value.issues
    assert issue.path == "robots[0].source" and "leads out of the assets/ folder" in issue.message
    assert str(outside) not in str(exc.value) and str(project) not in str(exc.value)
    # a mesh shape too: refused when the task is read, before anything loads it
    d = task_dict(objects=[{"name": "w", "shape": {"type": "mesh", "file": "assets/wedge.obj"}}])
    with pytest.raises(TaskError) as exc:
        parse_task(d)
    [issue] = exc.value.issues
    assert issue.path == "objects[0].shape.file" and "leads out of the assets/ folder" in issue.message
    assert str(outside) not in str(exc.value)


def test_a_missing_urdf_is_named_as_written(capsys, tmp_path):
    d = base()
    d["robots"][0]["source"] = "assets/robots/nope.urdf"
    code, err = validate(tmp_path, capsys, d)
    assert code == 2 and "'assets/robots/nope.urdf' not found" in err and str(ROOT) not in err, err


# --------------------------------------------------------------------------- the shipped library


def test_shipped_tasks_come_from_the_manifest_and_round_trip(tmp_path):
    files = shipped_tasks()
    assert len(files) >= 6 and all(f.is_file() for f in files)
    for f in files:
        assert dumps(load_task(f)) == f.read_text()
    git = shutil.which("git")
    if git and (ROOT / ".git").exists():
        tracked = subprocess.run([git, "ls-files", "saved_tasks/*.json"], cwd=ROOT, capture_output=True,
                                 text=True).stdout.split()
        # no shipped task left out (templates live in saved_tasks/templates/ and are not tasks)
        tasks = {Path(t).name for t in tracked if Path(t).parent.name == "saved_tasks"}
        assert tasks <= {f.name for f in files}
    (tmp_path / "MANIFEST").write_text("# mine\na.json\n\nb.json  # the second\n")
    (tmp_path / "user_file.json").write_text("{")
    assert [p.name for p in shipped_tasks(tmp_path)] == ["a.json", "b.json"]
