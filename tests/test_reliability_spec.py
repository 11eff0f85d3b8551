"""Issue 21, the task-file side: every reproduction of a defect the hostile
review found in what a task or template file may make taskspec read, accept
or crash on, as a test.

- files: meshes and the meshes a URDF names are read only from the allowed
  folders, after symbolic links;
- templates: the guards of plain task files (depth, integer length, UTF-8,
  size, keys given twice), wherever the ``parameters`` key stands; ``max`` /
  ``min`` of one argument;
- valid means runnable: override lengths and bounds, empty ranges, sensor
  delays, initial_q within the joint limits, no initial error phase, the
  priority-level and transition limits;
- minor: duplicate keys, strict numbers, "did you mean" for keys, frames and
  joints.
"""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import pytest

from conftest import ROOT
from taskspec.cli import main as cli_main
from taskspec.solver import TaskError, instantiate, load_task, parse_task, validate
from taskspec.solver.inspect import mesh_within, robot_mesh_roots
from taskspec.solver.spec.assets import ASSETS, mesh_roots, urdf_mesh_issues
from taskspec.solver.spec.base import MAX_PRIORITY_LEVELS, MAX_TRANSITIONS
from taskspec.solver.spec.errors import nearest_names
from taskspec.solver.spec.taskfile import MAX_DEPTH, MAX_FILE_BYTES

SAVED = ROOT / "saved_tasks"
TEMPLATES = SAVED / "templates"


def _json(name: str) -> dict:
    return json.loads((SAVED / name).read_text(encoding="utf-8"))


def _issues(data, **kw) -> list:
    """The issues validate finds (compile included unless compile=False)."""
    return validate(data, **kw)


def _paths(issues) -> list[str]:
    return [i.path for i in issues]


def _cli(argv, capsys) -> tuple[int, str]:
    code = cli_main(argv)
    out = capsys.readouterr()
    return code, out.out + out.err


# --------------------------------------------------------------------------- files: meshes


def _mesh_task(folder: Path, mesh: str) -> Path:
    d = _json("planar_unfold.json")
    d["objects"][1]["shape"] = {"type": "mesh", "file": mesh}
    f = folder / "task.json"
    f.write_text(json.dumps(d), encoding="utf-8")
    return f


def _outside(tmp_path: Path) -> Path:
    out = tmp_path / "elsewhere"
    out.mkdir()
    (out / "secret.obj").write_text((ASSETS / "meshes" / "wedge.obj").read_text())
    return out


def test_a_mesh_in_the_tasks_folder_is_accepted(tmp_path):
    tasks = tmp_path / "tasks"
    tasks.mkdir()
    (tasks / "part.obj").write_text((ASSETS / "meshes" / "wedge.obj").read_text())
    assert validate(str(_mesh_task(tasks, "part.obj")), compile=False) == []


@pytest.mark.parametrize("how", ["file", "folder", "system file"])
def test_a_mesh_symlinked_out_of_its_folder_is_refused_with_its_path(tmp_path, how):
    tasks = tmp_path / "tasks"
    tasks.mkdir()
    out = _outside(tmp_path)
    if how == "file":
        (tasks / "part.obj").symlink_to(out / "secret.obj")
        name = "part.obj"
    elif how == "folder":
        (tasks / "meshes").symlink_to(out, target_is_directory=True)
        name = "meshes/secret.obj"
    else:
        (tasks / "part.obj").symlink_to("/etc/passwd")
        name = "part.obj"
    issues = validate(str(_mesh_task(tasks, name)), compile=False)
    assert _paths(issues) == ["objects[1].shape.file"], issues
    assert "leads out of" in issues[0].message and name in issues[0].message
    assert str(out) not in issues[0].message  # never says where the link goes


def test_a_mesh_symlinked_out_of_a_robot_path_folder_is_refused(tmp_path, monkeypatch):
    lib = tmp_path / "lib"
    lib.mkdir()
    out = _outside(tmp_path)
    (lib / "part.obj").symlink_to(out / "secret.obj")
    monkeypatch.setenv("TASKSPEC_ROBOT_PATH", str(lib))
    d = _json("planar_unfold.json")
    d["objects"][1]["shape"] = {"type": "mesh", "file": "part.obj"}
    issues = validate(d, compile=False)
    assert _paths(issues) == ["objects[1].shape.file"], issues


def _urdf_with_mesh(folder: Path, filename: str, kind: str = "visual") -> Path:
    text = (ASSETS / "robots" / "planar_3r.urdf").read_text()
    geometry = f'<{kind}><geometry><mesh filename="{filename}"/></geometry></{kind}>'
    text = text.replace('<link name="tool"/>', f'<link name="tool">{geometry}</link>')
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / "arm.urdf"
    f.write_text(text)
    return f


def _urdf_task(tasks: Path, source: str) -> Path:
    d = _json("planar_unfold.json")
    d["robots"][0]["source"] = source
    f = tasks / "task.json"
    f.write_text(json.dumps(d), encoding="utf-8")
    return f


@pytest.mark.parametrize("kind", ["visual", "collision"])
@pytest.mark.parametrize("how", ["absolute", "dotdot", "symlink", "file uri"])
def test_a_urdf_naming_a_mesh_outside_the_allowed_folders_is_refused(tmp_path, how, kind):
    tasks = tmp_path / "tasks"
    out = _outside(tmp_path)
    robot = tasks / "robot"
    robot.mkdir(parents=True)
    if how == "absolute":
        name = str(out / "secret.obj")
    elif how == "dotdot":
        name = "../../elsewhere/secret.obj"
    elif how == "file uri":
        name = f"file://{out / 'secret.obj'}"
    else:
        (robot / "link.obj").symlink_to(out / "secret.obj")
        name = "link.obj"
    _urdf_with_mesh(robot, name, kind)
    issues = validate(str(_urdf_task(tasks, "robot/arm.urdf")))
    assert _paths(issues) == ["robots[0].source"], issues
    assert f"the {kind} mesh" in issues[0].message and "link 'tool'" in issues[0].message


def test_a_urdf_naming_a_system_file_as_mesh_is_refused(tmp_path):
    tasks = tmp_path / "tasks"
    _urdf_with_mesh(tasks / "robot", "/etc/passwd")
    issues = validate(str(_urdf_task(tasks, "robot/arm.urdf")))
    assert _paths(issues) == ["robots[0].source"] and "/etc/passwd" in issues[0].message


def test_a_urdf_with_its_mesh_beside_it_is_accepted(tmp_path):
    tasks = tmp_path / "tasks"
    urdf = _urdf_with_mesh(tasks / "robot", "wedge.obj")
    (urdf.parent / "wedge.obj").write_text((ASSETS / "meshes" / "wedge.obj").read_text())
    assert validate(str(_urdf_task(tasks, "robot/arm.urdf"))) == []


def test_mesh_checks_the_gui_can_call(tmp_path):
    """What the GUI asks before it reads a mesh a URDF names (robot_mesh_roots, mesh_within)."""
    from taskspec.solver.inspect import compile_task

    task = compile_task(load_task(SAVED / "seam_following.json"))
    urdf, dirs = task.system.urdfs["panda"]
    roots = robot_mesh_roots(urdf, dirs)
    assert mesh_within(urdf, roots)
    assert not mesh_within("/etc/passwd", roots)
    assert not mesh_within(tmp_path, roots)
    assert urdf_mesh_issues(urdf, dirs, roots) == []  # every shipped mesh of the Panda is within
    assert mesh_within(ASSETS / "meshes" / "wedge.obj", mesh_roots())


def test_a_template_reads_meshes_from_its_own_folder_and_no_further(tmp_path):
    d = _json("planar_unfold.json")
    d["parameters"] = [{"name": "scale", "type": "number", "default": 1.0, "min": 0.1, "max": 10}]
    d["objects"][1]["shape"] = {"type": "mesh", "file": "part.obj", "scale": "=scale"}
    folder = tmp_path / "templates"
    folder.mkdir()
    (folder / "part.obj").write_text((ASSETS / "meshes" / "wedge.obj").read_text())
    f = folder / "template.json"
    f.write_text(json.dumps(d), encoding="utf-8")
    assert instantiate(f).objects[1].shape.file == "part.obj"
    assert load_task(f) == instantiate(f)
    (folder / "part.obj").unlink()
    (folder / "part.obj").symlink_to(_outside(tmp_path) / "secret.obj")
    with pytest.raises(TaskError) as e:
        instantiate(f)
    assert [i.path for i in e.value.issues] == ["objects[1].shape.file"]


# --------------------------------------------------------------------------- templates: the plain-file guards


def _template_text() -> str:
    return (TEMPLATES / "peg_in_hole.json").read_text(encoding="utf-8")


def _write(tmp_path: Path, data: bytes | str, name: str = "t.json") -> Path:
    f = tmp_path / name
    f.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return f


def _refused(f: Path, capsys, *words: str) -> str:
    code, text = _cli(["validate", str(f)], capsys)
    assert code == 2, text
    assert "Traceback" not in text
    for w in words:
        assert w in text, text
    with pytest.raises(TaskError):
        instantiate(f)
    with pytest.raises(TaskError):
        load_task(f)
    return text


def test_a_deeply_nested_template_is_refused(tmp_path, capsys):
    d = json.loads(_template_text())
    d["description"] = "x"
    text = json.dumps(d)
    deep = "[" * 5000 + "1" + "]" * 5000
    text = text.replace('"description": "x"', f'"description": {deep}')
    _refused(_write(tmp_path, text), capsys, "nested", f"at most {MAX_DEPTH} levels")


def test_a_template_with_a_huge_integer_is_refused_with_its_path(tmp_path, capsys):
    d = json.loads(_template_text())
    text = json.dumps(d).replace('"format": 1', '"format": ' + "7" * 5000, 1)
    _refused(_write(tmp_path, text), capsys, "format: an integer of 5000 digits")


def test_a_template_that_is_not_utf8_is_refused_with_its_position(tmp_path, capsys):
    data = _template_text().encode("utf-8")
    data = data[:100] + b"\xff" + data[100:]
    _refused(_write(tmp_path, data), capsys, "not UTF-8", "byte 0xff")


def test_a_template_larger_than_the_limit_is_refused(tmp_path, capsys):
    d = json.loads(_template_text())
    d["description"] = "x" * (MAX_FILE_BYTES + 10)
    _refused(_write(tmp_path, json.dumps(d)), capsys, "MiB")


def test_a_template_with_a_key_given_twice_is_refused(tmp_path, capsys):
    text = _template_text().replace('"name": "peg_in_hole"', '"name": "a", "name": "peg_in_hole"', 1)
    assert text != _template_text()
    _refused(_write(tmp_path, text), capsys, "name: the key 'name' is given 2 times")


def test_a_template_whose_parameters_start_after_64_kib_is_a_template(tmp_path, capsys):
    d = json.loads(_template_text())
    params = d.pop("parameters")
    d["description"] = d.get("description", "") + " " + "padding " * 10_000
    d["parameters"] = params
    text = json.dumps(d)
    assert text.index('"parameters"') > 1 << 16
    f = _write(tmp_path, text)
    code, out = _cli(["validate", str(f)], capsys)
    assert code == 0, out
    spec = load_task(f)
    assert spec == instantiate(f)
    assert spec.name == instantiate(TEMPLATES / "peg_in_hole.json").name


@pytest.mark.parametrize("expr", ["=max(depth)", "=min(depth)", "=max(1)", "=min()"])
def test_max_and_min_of_one_argument_are_refused_clearly(tmp_path, capsys, expr):
    d = json.loads(_template_text())
    params = [p["name"] for p in d["parameters"] if p["type"] == "number"]
    text = json.dumps(d).replace(f'"={params[0]}"', json.dumps(expr.replace("depth", params[0])), 1)
    assert text != json.dumps(d), "the template has no bare '=<parameter>' to replace"
    text = _refused(_write(tmp_path, text), capsys, "takes two or more arguments")
    assert "TypeError" not in text


def test_a_template_from_code_gets_the_same_guards():
    d = json.loads(_template_text())
    d["description"] = float("nan")
    with pytest.raises(TaskError, match="description"):
        instantiate(d)
    node: list = []
    d["description"] = node
    for _ in range(MAX_DEPTH + 5):
        node.append([])
        node = node[0]
    with pytest.raises(TaskError, match="nested"):
        instantiate(d)


# --------------------------------------------------------------------------- valid means runnable


def _seam() -> dict:
    return _json("seam_following.json")


def _phase(d: dict, name: str) -> dict:
    return next(p for p in d["phases"] if p["name"] == name)


@pytest.mark.parametrize("target, where", [
    ({"type": "waypoints", "times": [0, 1], "values": [[0.0, 1.0], [0.0, 1.0]]}, "target.values[0]"),
    ({"type": "waypoints", "times": [0, 1], "values": [0.0, [0.0, 1.0]]}, "target.values[1]"),
    ({"type": "constant", "value": [0.0, 1.0]}, "target.value"),
    ({"type": "sine", "amplitude": [0.01, 0.02], "period": 1.0}, "target.amplitude"),
])
def test_phase_override_profiles_of_the_wrong_length_are_refused(target, where):
    d = _seam()
    _phase(d, "follow")["overrides"]["along_seam_b"]["target"] = target
    issues = validate(d, compile=False)
    assert f"phases[2].overrides.along_seam_b.{where}" in _paths(issues), issues
    assert "1 coordinates" in str(issues)


def test_phase_override_weights_of_the_wrong_length_are_refused():
    d = _seam()
    _phase(d, "follow")["overrides"]["along_seam_b"]["weight"] = [1.0, 2.0]
    assert _paths(validate(d, compile=False)) == ["phases[2].overrides.along_seam_b.weight"]


def _range(d: dict, lower, upper) -> dict:
    c = d["constraints"][3]
    c.pop("target", None)
    c["relation"] = "range"
    c["lower"], c["upper"] = lower, upper
    _phase(d, "follow")["overrides"].pop("along_seam_b")
    return d


def test_a_range_with_lower_above_upper_is_refused():
    d = _range(_seam(), {"type": "constant", "value": 0.1}, {"type": "constant", "value": -0.1})
    issues = validate(d, compile=False)
    assert _paths(issues) == ["constraints[3].lower"], issues
    assert "0.1" in issues[0].message and "-0.1" in issues[0].message and "empty" in issues[0].message


def test_a_range_whose_bounds_cross_later_is_refused_with_the_time():
    d = _range(_seam(), {"type": "ramp", "start": -0.1, "end": 0.3, "duration": 10.0},
               {"type": "constant", "value": 0.1})
    issues = validate(d, compile=False)
    assert _paths(issues) == ["constraints[3].lower"], issues
    assert "t = 5" in issues[0].message


def test_a_range_with_equal_or_ordered_bounds_is_accepted():
    for lower, upper in ((0.0, 0.0), (-0.1, 0.1)):
        d = _range(_seam(), {"type": "constant", "value": lower}, {"type": "constant", "value": upper})
        assert validate(d, compile=False) == [], (lower, upper)


def test_a_phase_override_making_a_range_empty_is_refused():
    d = _range(_seam(), {"type": "constant", "value": -0.1}, {"type": "constant", "value": 0.1})
    _phase(d, "follow")["overrides"]["along_seam_b"] = {"lower": {"type": "constant", "value": 0.2}}
    issues = validate(d, compile=False)
    assert _paths(issues) == ["phases[2].overrides.along_seam_b.lower"], issues


@pytest.mark.parametrize("key, value", [("weight", 1e300), ("weight", [1e300]), ("gain", 1e300), ("gain_d", 1e300),
                                        ("max_rate", 1e300), ("priority", 2_000_000), ("weight", -1.0)])
def test_phase_override_values_beyond_the_task_bounds_are_refused(key, value):
    d = _seam()
    _phase(d, "follow")["overrides"]["along_seam_b"][key] = value
    issues = validate(d, compile=False)
    assert _paths(issues) == [f"phases[2].overrides.along_seam_b.{key}"], issues


def test_a_blend_beyond_the_time_bound_is_refused():
    d = _seam()
    _phase(d, "follow")["blend"] = 1e300
    assert _paths(validate(d, compile=False)) == ["phases[2].blend"]


def test_a_sensor_delay_longer_than_the_run_is_refused():
    d = _json("contour_following_laser.json")
    d["sensors"][0]["delay"] = 10**9
    issues = validate(d, compile=False)
    assert _paths(issues) == ["sensors[0].delay"], issues
    assert "longer than the run" in issues[0].message
    d["sensors"][0]["delay"] = round(d["control"]["duration"] / d["control"].get("dt", 1e-3))  # the whole run: ok
    assert validate(d, compile=False) == []


def test_an_initial_q_outside_the_joint_limits_is_refused_with_joint_value_and_limits():
    d = _seam()
    d["robots"][0]["initial_q"] = {"panda_joint4": 0.5}  # its limits: [-3.0718, -0.0698]
    issues = validate(d)
    assert _paths(issues) == ["robots[0].initial_q.panda_joint4"], issues
    msg = issues[0].message
    assert "panda_joint4" in msg and "0.5" in msg and "-3.0718" in msg and "-0.0698" in msg and "0.57" in msg


def test_an_initial_q_at_its_limit_within_the_tolerance_is_accepted():
    d = _seam()
    d["robots"][0]["initial_q"] = {"panda_joint4": -0.0698 + 1e-10 - 0.0000000}
    issues = validate(d)
    # the URDF says -0.0698 exactly: 1e-10 past it is rounding, not a start outside
    assert issues == [], issues


def test_an_initial_error_phase_is_refused():
    d = _seam()
    d["phases"][0]["initial"] = False
    _phase(d, "lost_contact")["initial"] = True
    issues = validate(d, compile=False)
    assert _paths(issues) == ["phases[4].error"], issues
    assert "lost_contact" in issues[0].message


def _many_levels(n: int) -> dict:
    d = _json("planar_unfold.json")
    c = d["constraints"][0]
    d["constraints"] = [dict(copy.deepcopy(c), name=f"reach{i}", priority=i) for i in range(n)]
    return d


def test_more_priority_levels_than_the_limit_are_refused_unless_raised():
    assert validate(_many_levels(MAX_PRIORITY_LEVELS - 1), compile=False) == []  # + the posture's level
    d = _many_levels(MAX_PRIORITY_LEVELS + 1)
    issues = validate(d, compile=False)
    assert _paths(issues) == ["control.max_priority_levels"], issues
    assert f"({MAX_PRIORITY_LEVELS})" in issues[0].message and "raise" in issues[0].message
    d["control"]["max_priority_levels"] = 200
    assert validate(d, compile=False) == []


def test_more_transitions_than_the_limit_are_refused_unless_raised():
    d = _seam()
    tr = d["transitions"][0]
    d["transitions"] = [copy.deepcopy(tr) for _ in range(MAX_TRANSITIONS + 1)]
    issues = validate(d, compile=False)
    assert _paths(issues) == ["transitions"], issues
    assert f"({MAX_TRANSITIONS})" in issues[0].message
    d["control"]["max_transitions"] = MAX_TRANSITIONS + 1
    assert validate(d, compile=False) == []


# --------------------------------------------------------------------------- minor


def test_duplicate_keys_are_refused_with_their_path():
    text = json.dumps(_json("planar_unfold.json")).replace('"dt": 0.005', '"dt": 0.005, "dt": 0.001', 1)
    with pytest.raises(TaskError) as e:
        parse_task(text)
    assert [i.path for i in e.value.issues] == ["control.dt"]
    assert "given 2 times" in e.value.issues[0].message


@pytest.mark.parametrize("path, value", [(("constraints", 0, "gain"), "5"), (("constraints", 0, "gain"), True),
                                         (("constraints", 0, "priority"), 1.5), (("control", "dt"), "0.005"),
                                         (("robots", 0, "initial_q", "joint1"), "0.3"),
                                         (("objects", 1, "pose", "xyz"), ["0.4", 0.3, 0.0])])
def test_numbers_are_strict(path, value):
    d = _json("planar_unfold.json")
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    with pytest.raises(TaskError) as e:
        parse_task(d)
    where = ".".join(str(p) for p in path).replace(".0.", "[0].").replace(".1.", "[1].")
    assert any(i.path.startswith(where) for i in e.value.issues), e.value.issues


def test_every_shipped_task_and_template_loads_strictly():
    for f in sorted(SAVED.glob("*.json")):
        load_task(f)
    for f in sorted(TEMPLATES.glob("*.json")):
        instantiate(f)
        load_task(f)  # a template read by the plain loader is instantiated, not taken for a task


@pytest.mark.parametrize("where, key, suggestion", [
    (("constraints", 0), "gian", "gain"),
    (("constraints", 0, "target"), "vlaue", "value"),
    (("control",), "durration", "duration"),
    ((), "constraint", "constraints"),
    (("robots", 0), "intial_q", "initial_q"),
])
def test_unknown_keys_suggest_the_nearest_known_one(where, key, suggestion):
    d = _json("planar_unfold.json")
    node = d
    for k in where:
        node = node[k]
    node[key] = 1
    with pytest.raises(TaskError) as e:
        parse_task(d)
    msgs = [i.message for i in e.value.issues]
    assert f"did you mean '{suggestion}'?" in " ".join(msgs), msgs


def test_frame_suggestions_use_the_part_after_the_robot_prefix():
    d = _seam()
    d["objects"].append({"name": "extra", "parent": "panda/hand"})
    issues = validate(d)
    assert issues and issues[0].path == f"objects[{len(d['objects']) - 1}].parent"
    assert "did you mean 'panda/panda_hand'" in issues[0].message


def test_joint_suggestions_use_the_part_after_the_robot_prefix():
    d = _seam()
    d["robots"][0]["initial_q"] = {"joint4": -1.0}
    issues = validate(d)
    assert "did you mean 'panda_joint4'" in issues[0].message, issues
    d = _seam()
    d["posture"] = {"rest": {"panda/joint4": -1.0}}
    issues = validate(d)
    assert _paths(issues) == ["posture.rest.panda/joint4"] and "'panda/panda_joint4'" in issues[0].message, issues


def test_nearest_names():
    frames = ["panda/panda_link0", "panda/panda_hand", "panda/panda_hand_tcp", "ur/tool0"]
    assert nearest_names("panda/hand", frames)[0] == "panda/panda_hand"
    assert nearest_names("ur/tool", frames) == ["ur/tool0"]
    assert nearest_names("panda/zzz", frames) == []
