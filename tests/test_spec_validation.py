"""Task files: validation errors name the JSON path and the bad value;
files round-trip exactly; saving is atomic; ``taskspec validate`` and
``taskspec schema``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ROOT, task_dict
from taskspec.cli import main
from taskspec.solver.compile.task import compile_task
from taskspec.solver.spec.errors import SaveError, TaskError
from taskspec.solver.spec.base import COORDINATES
from taskspec.solver.spec.task import TaskSpec
from taskspec.solver.spec.taskfile import dumps, load_task, parse_task, safe_task_path, save_task, shipped_tasks

SAVED_TASKS = shipped_tasks()  # the MANIFEST: a user's own file in saved_tasks/ is not the library


def base() -> dict:
    """A small valid task: a world feature and one on the Panda's hand."""
    return task_dict(
        objects=[{"name": "table", "pose": {"xyz": [0.5, 0.0, 0.0]}},
                 {"name": "tool", "parent": "panda/panda_hand_tcp"}],
        features=[{"name": "w", "object": "table"}, {"name": "ee", "object": "tool"}],
        constraints=[{"name": "c", "f1": "w", "f2": "ee", "coords": ["x", "y"],
                      "target": {"type": "constant", "value": [0.1, 0.2]}}],
    )


def issues_of(d: dict, *, compile: bool = False) -> list:
    """The issues a task raises, from parse_task (and compile_task if asked)."""
    with pytest.raises(TaskError) as exc:
        spec = parse_task(d)
        if compile:
            compile_task(spec)
    return exc.value.issues


def only_issue(d: dict, path: str, *, compile: bool = False):
    issues = issues_of(d, compile=compile)
    assert [i.path for i in issues] == [path], issues
    assert str(issues[0]).startswith(f"{path}: ")
    return issues[0]


def test_base_task_is_valid():
    spec = parse_task(base())
    compile_task(spec)


# --------------------------------------------------------------------------- paths and values in errors


@pytest.mark.parametrize("period", [0, -1.5])
def test_sine_period_must_be_positive(period):
    d = base()
    d["constraints"][0]["target"] = {"type": "sine", "amplitude": 0.1, "period": period}
    issue = only_issue(d, "constraints[0].target.period")
    assert repr(period) in issue.message  # the bad value is shown


def test_nested_path_counts_list_indices():
    d = base()
    d["constraints"].append({"name": "c2", "f1": "w", "f2": "ee", "coords": ["z"],
                             "target": {"type": "ramp", "start": 0.0, "end": 1.0, "duration": 0.0}})
    only_issue(d, "constraints[1].target.duration")


@pytest.mark.parametrize("key", ["f1", "f2"])
def test_missing_feature_reference(key):
    d = base()
    d["constraints"][0][key] = "nope"
    assert "'nope'" in only_issue(d, f"constraints[0].{key}").message


def test_feature_on_missing_object_and_object_on_missing_robot():
    d = base()
    d["features"][1]["object"] = "ghost"
    assert "'ghost'" in only_issue(d, "features[1].object").message
    d = base()
    d["objects"][1]["parent"] = "ur5/tool0"
    assert "ur5" in only_issue(d, "objects[1].parent").message


@pytest.mark.parametrize("where, value, path", [
    ("target.value", [1.0, 2.0, 3.0], "constraints[0].target.value"),
    ("weight", [1.0, 2.0, 3.0], "constraints[0].weight"),
    ("target", {"type": "sine", "amplitude": [0.1], "period": 1.0}, "constraints[0].target.amplitude"),
    ("target", {"type": "waypoints", "times": [0.0, 1.0], "values": [[0.0, 0.0], [1.0]]},
     "constraints[0].target.values[1]"),
])
def test_vector_lengths_must_match_the_constrained_coordinates(where, value, path):
    d = base()
    c = d["constraints"][0]
    if where == "target.value":
        c["target"]["value"] = value
    else:
        c[where] = value
    msg = only_issue(d, path).message
    assert "2 coordinates" in msg


@pytest.mark.parametrize("xyz", [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0]])
def test_pose_vector_of_wrong_length(xyz):
    d = base()
    d["objects"][0]["pose"] = {"xyz": xyz}
    issues = issues_of(d)
    assert issues and all(i.path.startswith("objects[0].pose.xyz") for i in issues), issues


def test_unknown_coordinate():
    d = base()
    d["constraints"][0]["coords"] = ["x", "w"]
    issue = only_issue(d, "constraints[0].coords[1]")
    assert "'w'" in issue.message


def test_repeated_coordinate():
    d = base()
    d["constraints"][0]["coords"] = ["x", "x"]
    only_issue(d, "constraints[0].coords")


@pytest.mark.parametrize("kind, extra", [
    ("features", {"name": "w", "object": "table"}),
    ("objects", {"name": "table"}),
    ("constraints", {"name": "c", "f1": "w", "f2": "ee", "coords": ["z"],
                     "target": {"type": "constant", "value": 0.0}}),
    ("robots", {"name": "panda", "source": "example-robot-data:ur5"}),
])
def test_duplicate_names(kind, extra):
    d = base()
    d[kind].append(extra)
    i = len(d[kind]) - 1
    issue = only_issue(d, f"{kind}[{i}].name")
    assert f"'{extra['name']}'" in issue.message and f"{kind}[0]" in issue.message


def test_quaternion_must_be_unit():
    d = base()
    d["features"][1]["pose"] = {"quat_xyzw": [0.0, 0.0, 0.0, 2.0]}
    issues = issues_of(d)
    assert len(issues) == 1 and issues[0].path.startswith("features[1].pose"), issues
    assert "norm" in issues[0].message and "2" in issues[0].message


def test_pose_with_two_rotations_is_refused():
    d = base()
    d["features"][1]["pose"] = {"rpy": [0.0, 0.0, 0.0], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}
    assert issues_of(d)[0].path.startswith("features[1].pose")


def test_unknown_key_and_unknown_profile_type():
    d = base()
    d["constraints"][0]["gian"] = 3.0
    only_issue(d, "constraints[0].gian")
    d = base()
    d["constraints"][0]["target"] = {"type": "cosine", "value": 1.0}
    assert "cosine" in only_issue(d, "constraints[0].target").message


def test_range_needs_lower_and_upper():
    d = base()
    d["constraints"][0]["relation"] = "range"
    paths = {i.path for i in issues_of(d)}
    assert {"constraints[0].lower", "constraints[0].upper", "constraints[0].target"} == paths


def test_every_problem_is_reported_at_once():
    d = base()
    d["constraints"][0]["target"] = {"type": "sine", "amplitude": 0.1, "period": 0}
    d["features"][1]["pose"] = {"quat_xyzw": [0.0, 0.0, 0.0, 2.0]}
    paths = [i.path for i in issues_of(d)]
    assert "constraints[0].target.period" in paths and any(p.startswith("features[1].pose") for p in paths)


@pytest.mark.parametrize("fmt", [0, 2])
def test_format_version_mismatch(fmt):
    d = base()
    d["format"] = fmt
    issue = only_issue(d, "format")
    assert repr(fmt) in issue.message or str(fmt) in issue.message


def test_format_is_required():
    d = base()
    del d["format"]
    only_issue(d, "format")


def test_not_json_and_not_an_object():
    with pytest.raises(TaskError) as exc:
        parse_task('{"format": 1,')
    assert "line 1" in str(exc.value)
    with pytest.raises(TaskError):
        parse_task("[1, 2]")


@pytest.mark.parametrize("path, setter", [
    ("constraints[0].gain", lambda d: d["constraints"][0].__setitem__("gain", math.inf)),
    ("constraints[0].target.value", lambda d: d["constraints"][0]["target"].__setitem__("value", [math.nan, 0.0])),
    ("control.duration", lambda d: d.__setitem__("control", {"duration": math.inf})),
    ("robots[0].initial_q.panda_joint1", lambda d: d["robots"][0].__setitem__("initial_q", {"panda_joint1": math.nan})),
    ("objects[0].pose.xyz", lambda d: d["objects"][0].__setitem__("pose", {"xyz": [math.inf, 0.0, 0.0]})),
])
def test_non_finite_numbers_are_refused(path, setter):
    """NaN and infinity are not JSON: a task holding them could not be
    written as a standard JSON file, and a NaN target would reach the QP."""
    d = base()
    setter(d)
    issues = issues_of(d)
    assert any(i.path.startswith(path) for i in issues), issues


def test_a_file_with_a_nan_literal_is_refused():
    text = json.dumps(base()).replace("[0.1, 0.2]", "[NaN, 0.2]")
    assert "NaN" in text
    with pytest.raises(TaskError):
        parse_task(text)


# --------------------------------------------------------------------------- references checked at compile time


@pytest.mark.parametrize("mutate, path", [
    (lambda d: d["objects"][1].__setitem__("parent", "panda/no_such_link"), "objects[1].parent"),
    (lambda d: d["robots"][0].__setitem__("initial_q", {"no_joint": 0.1}), "robots[0].initial_q.no_joint"),
    (lambda d: d["robots"][0].__setitem__("locked_joints", ["panda_finger_joint1", "bogus"]),
     "robots[0].locked_joints[1]"),
    (lambda d: d.__setitem__("posture", {"rest": {"panda/bogus": 0.0}}), "posture.rest.panda/bogus"),
    (lambda d: d["robots"].append({"name": "ur5", "source": "example-robot-data:ur5", "mount": "panda/nowhere"}),
     "robots[1].mount"),
])
def test_unknown_robot_frames_and_joints_name_their_path(mutate, path):
    d = base()
    mutate(d)
    issue = only_issue(d, path, compile=True)
    assert issue.message


def test_unknown_object_parent_frame_lists_real_frames():
    d = base()
    d["objects"][1]["parent"] = "panda/panda_hnad"
    msg = only_issue(d, "objects[1].parent", compile=True).message
    assert "panda/panda_hnad" in msg and "panda/" in msg.replace("panda/panda_hnad", "")


@pytest.mark.parametrize("source, bad", [("example-robot-data:kuka", "kuka"),
                                         ("assets/no_such_robot.urdf", "no_such_robot")])
def test_unknown_robot_names_its_path(source, bad):
    """Found by parse_task or by compile_task, the error must point at
    robots[0].source and show the bad name."""
    d = base()
    d["robots"][0]["source"] = source
    with pytest.raises(TaskError) as exc:
        compile_task(parse_task(d))
    issues = exc.value.issues
    assert [i.path for i in issues] == ["robots[0].source"], issues
    assert bad in issues[0].message


def test_robot_source_must_be_erd_or_urdf():
    d = base()
    d["robots"][0]["source"] = "panda.sdf"
    only_issue(d, "robots[0].source")


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("path", SAVED_TASKS, ids=[p.name for p in SAVED_TASKS])
def test_saved_task_round_trips_exactly(path: Path):
    text = path.read_text(encoding="utf-8")
    spec = load_task(path)
    assert dumps(spec) == text
    assert parse_task(dumps(spec)) == spec
    json.loads(text, parse_constant=_no_constants)  # strict JSON


def test_task_library_is_not_empty():
    assert len(SAVED_TASKS) >= 4


def _no_constants(name):
    raise ValueError(f"{name} is not JSON")


FINITE = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
POSITIVE = st.floats(min_value=1e-6, max_value=1e3, allow_nan=False, allow_infinity=False)
NONNEG = st.floats(min_value=0.0, max_value=1e3, allow_nan=False, allow_infinity=False)
NAME = st.from_regex(r"[A-Za-z0-9_.\-]{1,10}", fullmatch=True)
VEC3 = st.lists(FINITE, min_size=3, max_size=3)


@st.composite
def poses(draw):
    kind = draw(st.sampled_from(["none", "xyz", "rpy", "quat"]))
    if kind == "none":
        return None
    p = {"xyz": draw(VEC3)}
    if kind == "rpy":
        p["rpy"] = draw(st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3))
    elif kind == "quat":
        v = draw(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: sum(x * x for x in v) > 0.01))
        n = math.sqrt(sum(x * x for x in v))
        p["quat_xyzw"] = [x / n for x in v]
    return p


def scalars(draw, k):
    return draw(FINITE) if draw(st.booleans()) else draw(st.lists(FINITE, min_size=k, max_size=k))


@st.composite
def profiles(draw, k):
    kind = draw(st.sampled_from(["constant", "ramp", "sine", "waypoints"]))
    if kind == "constant":
        return {"type": "constant", "value": scalars(draw, k)}
    if kind == "ramp":
        return {"type": "ramp", "start": scalars(draw, k), "end": scalars(draw, k), "t0": draw(NONNEG),
                "duration": draw(POSITIVE)}
    if kind == "sine":
        p = {"type": "sine", "amplitude": scalars(draw, k), "period": draw(POSITIVE), "offset": scalars(draw, k),
             "phase": scalars(draw, k), "t0": draw(NONNEG)}
        if draw(st.booleans()):
            p["t1"] = p["t0"] + draw(POSITIVE)
        return p
    times = sorted(draw(st.lists(NONNEG, min_size=1, max_size=4)))
    return {"type": "waypoints", "times": times, "values": [scalars(draw, k) for _ in times]}


SHAPES = st.one_of(
    st.none(),
    st.builds(lambda s: {"type": "box", "size": s}, st.lists(POSITIVE, min_size=3, max_size=3)),
    st.builds(lambda s: {"type": "plane", "size": s}, st.lists(POSITIVE, min_size=2, max_size=2)),
    st.builds(lambda r, h: {"type": "cylinder", "radius": r, "length": h}, POSITIVE, POSITIVE),
    st.builds(lambda r: {"type": "sphere", "radius": r}, POSITIVE),
    st.builds(lambda s: {"type": "mesh", "file": "assets/meshes/wedge.obj", "scale": s}, POSITIVE),
)


def _drop_none(d: dict) -> dict:
    return {k: v for k, v in d.items() if v is not None}


@st.composite
def task_dicts(draw):
    robot_names = draw(st.lists(NAME, max_size=2, unique=True))
    robots = []
    for r in robot_names:
        free = draw(st.booleans())
        robots.append(_drop_none({
            "name": r,
            "source": draw(st.sampled_from(["example-robot-data:panda", "example-robot-data:ur5", "assets/arm.urdf"])),
            "base": "free-flyer" if free else None,
            "base_pose": draw(poses()),
            "initial_q": draw(st.dictionaries(NAME, FINITE, max_size=2)),
            "locked_joints": draw(st.lists(NAME, max_size=2)),
        }))
    parents = ["world"] + [f"{r}/{frame}" for r in robot_names for frame in ("tool0", "link_4")]
    object_names = draw(st.lists(NAME, min_size=1, max_size=3, unique=True))
    objects = [_drop_none({"name": o, "parent": draw(st.sampled_from(parents)), "pose": draw(poses()),
                           "shape": draw(SHAPES),
                           "color": draw(st.none() | st.lists(st.floats(0, 1), min_size=3, max_size=3))})
               for o in object_names]
    feature_names = draw(st.lists(NAME, min_size=2, max_size=4, unique=True))
    features = [_drop_none({"name": f, "object": draw(st.sampled_from(object_names)), "pose": draw(poses())})
                for f in feature_names]
    constraints, contacts = [], {}
    for cname in draw(st.lists(NAME, max_size=3, unique=True)):
        f1, f2 = draw(st.permutations(feature_names))[:2]
        k = draw(st.integers(1, 6))
        coords = list(draw(st.permutations(COORDINATES))[:k])
        relation = draw(st.sampled_from(["=", "<=", ">=", "range"]))
        c = {"name": cname, "f1": f1, "f2": f2, "coords": coords, "relation": relation,
             "gain": draw(NONNEG), "weight": draw(NONNEG | st.lists(NONNEG, min_size=k, max_size=k)),
             "priority": draw(st.integers(0, 5)), "max_rate": draw(st.none() | POSITIVE),
             "enabled": draw(st.booleans()), "gain_d": draw(st.none() | NONNEG)}
        if relation == "range":
            # lower <= upper at every time (an empty range is refused): the same profile for both
            bound = draw(profiles(k))
            c["lower"], c["upper"] = bound, dict(bound)
        else:
            c["target"] = draw(profiles(k))
        if draw(st.booleans()):
            c["kind"] = "force"
            c["force"] = {"stiffness": draw(POSITIVE | st.lists(POSITIVE, min_size=k, max_size=k)),
                          "sign": draw(st.sampled_from([-1, 1]))}
            if draw(st.booleans()):
                contacts[cname] = _drop_none({"stiffness": draw(st.none() | POSITIVE), "offset": draw(FINITE)})
        constraints.append(_drop_none(c))
    joints = [f"{r}/{j}" for r in robot_names for j in ("j1", "j2")]
    posture = _drop_none({
        "weight": draw(NONNEG), "gain": draw(NONNEG),
        "rest": draw(st.dictionaries(st.sampled_from(joints), FINITE, max_size=2)) if joints else None,
        "joint_weights": draw(st.dictionaries(st.sampled_from(joints), NONNEG, max_size=2)) if joints else None,
        "priority": draw(st.none() | st.integers(0, 6)),
    })
    control = {"dt": draw(st.floats(1e-4, 0.1)), "duration": draw(POSITIVE),
               "solver": draw(st.sampled_from(["piqp", "daqp", "osqp"])), "damping": draw(NONNEG),
               "limit_gain": draw(st.floats(0.01, 1.0)), "velocity_scale": draw(st.floats(0.01, 1.0)),
               "shortcut": draw(st.booleans())}
    simulation = {"contacts": contacts,
                  "force_sensor": {"noise_std": draw(NONNEG), "filter_time_constant": draw(NONNEG),
                                   "seed": draw(st.integers(0, 2**31))}}
    return {"format": 1, "name": draw(st.text(max_size=12)), "description": draw(st.text(max_size=40)),
            "robots": robots, "objects": objects, "features": features, "constraints": constraints,
            "posture": posture, "control": control, "simulation": simulation}


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(task_dicts())
def test_generated_specs_round_trip(d):
    spec = parse_task(d)
    text = dumps(spec)
    json.loads(text, parse_constant=_no_constants)
    again = parse_task(text)
    assert again == spec
    assert dumps(again) == text


def test_defaults_are_not_written():
    text = dumps(parse_task(base()))
    assert "damping" not in text and "priority" not in text and '"enabled"' not in text
    assert json.loads(text)["format"] == 1


# --------------------------------------------------------------------------- saving


def _leftovers(folder: Path, keep: str) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != keep)


def test_save_task_writes_the_canonical_text(tmp_path):
    spec = parse_task(base())
    out = save_task(spec, tmp_path / "sub" / "task.json")
    assert out.read_text(encoding="utf-8") == dumps(spec)
    assert load_task(out) == spec
    assert _leftovers(out.parent, "task.json") == []


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_saved_files_get_document_permissions_not_mkstemps_0600(tmp_path, umask):
    """The CLI (instantiate -o) and the GUI write through save_task: a task file
    is a document to share, 0666 less the umask (0644 under the usual 022)."""
    from taskspec.solver.spec.taskfile import process_umask
    old = os.umask(umask)
    try:
        assert process_umask() == umask
        out = save_task(parse_task(base()), tmp_path / f"task{umask:o}.json")
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), RuntimeError("boom")])
def test_failed_save_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch, error):
    target = tmp_path / "task.json"
    old = parse_task(base())
    save_task(old, target)
    before = target.read_text(encoding="utf-8")
    d = base()
    d["name"] = "changed"
    new = parse_task(d)

    def failing_replace(src, dst):
        raise error

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises((SaveError, RuntimeError)) as exc:
        save_task(new, target)
    if isinstance(error, OSError):
        assert exc.type is SaveError and "No space left" in str(exc.value)
    monkeypatch.undo()
    assert target.read_text(encoding="utf-8") == before
    assert _leftovers(tmp_path, "task.json") == []
    assert load_task(target) == old


def test_failed_write_midway_leaves_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "task.json"
    save_task(parse_task(base()), target)
    before = target.read_text(encoding="utf-8")

    def failing_fsync(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "fsync", failing_fsync)
    with pytest.raises(SaveError):
        save_task(parse_task(base()), target)
    monkeypatch.undo()
    assert target.read_text(encoding="utf-8") == before
    assert _leftovers(tmp_path, "task.json") == []


@pytest.mark.parametrize("name", ["../escape.json", "/etc/passwd", "", " padded.json", "a/../../b.json"])
def test_safe_task_path_refuses_names_outside_the_folder(tmp_path, name):
    with pytest.raises(SaveError):
        safe_task_path(tmp_path, name)


def test_safe_task_path_adds_the_suffix(tmp_path):
    assert safe_task_path(tmp_path, "mine") == (tmp_path / "mine.json").resolve()


# --------------------------------------------------------------------------- command line


def _write(tmp_path: Path, name: str, d: dict | str) -> str:
    p = tmp_path / name
    p.write_text(d if isinstance(d, str) else json.dumps(d), encoding="utf-8")
    return str(p)


def test_validate_ok_exits_0(tmp_path, capsys):
    f = _write(tmp_path, "good.json", base())
    assert main(["validate", f]) == 0
    out, err = capsys.readouterr()
    assert "ok" in out and err == ""


def test_validate_saved_tasks_exit_0(capsys):
    assert main(["validate", *map(str, SAVED_TASKS)]) == 0
    assert capsys.readouterr().out.count("ok") == len(SAVED_TASKS)


def test_validate_bad_file_exits_2_and_prints_each_path(tmp_path, capsys):
    d = base()
    d["constraints"][0]["target"] = {"type": "sine", "amplitude": 0.1, "period": 0}
    d["features"][1]["pose"] = {"quat_xyzw": [0.0, 0.0, 0.0, 2.0]}
    f = _write(tmp_path, "bad.json", d)
    assert main(["validate", f]) == 2
    out, err = capsys.readouterr()
    assert "bad.json" in err
    lines = [ln.strip() for ln in err.splitlines()]
    assert any(ln.startswith("constraints[0].target.period: ") and "0" in ln for ln in lines), err
    assert any(ln.startswith("features[1].pose") and "norm" in ln for ln in lines), err
    assert "ok" not in out


def test_validate_reports_reference_errors(tmp_path, capsys):
    d = base()
    d["constraints"][0]["f1"] = "nope"
    assert main(["validate", _write(tmp_path, "bad.json", d)]) == 2
    assert "constraints[0].f1: 'nope' is not a feature" in capsys.readouterr().err


def test_validate_compiles_unless_told_not_to(tmp_path, capsys):
    d = base()
    d["objects"][1]["parent"] = "panda/no_such_link"
    f = _write(tmp_path, "frame.json", d)
    assert main(["validate", f]) == 2
    assert "objects[1].parent: " in capsys.readouterr().err
    assert main(["validate", "--no-compile", f]) == 0


def test_validate_several_files_reports_each(tmp_path, capsys):
    good = _write(tmp_path, "good.json", base())
    bad = _write(tmp_path, "bad.json", "{ not json")
    missing = str(tmp_path / "missing.json")
    assert main(["validate", good, bad, missing]) == 2
    out, err = capsys.readouterr()
    assert "good.json: ok" in out
    assert "bad.json" in err and "not valid JSON" in err
    assert "missing.json" in err and "cannot read" in err


def test_schema_prints_the_json_schema(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == TaskSpec.model_json_schema()
    assert {"format", "robots", "objects", "features", "constraints", "control"} <= set(schema["properties"])
    assert "format" in schema.get("required", [])
    # the schema knows the coordinates and relations of a constraint
    text = json.dumps(schema)
    for word in ("alpha", "beta", "gamma", "range", "waypoints", "quat_xyzw"):
        assert word in text



def test_a_contact_opening_needs_a_force_row_on_the_pose_charts_z_alone():
    """An opening is a hole in f1's x-y plane: on a force constraint over x, or
    over z and x, it means nothing, and the file says so at its JSON path."""
    d = base()
    d["constraints"].append({"name": "press", "f1": "w", "f2": "ee", "coords": ["z", "x"], "kind": "force",
                             "target": {"type": "constant", "value": [5.0, 0.0]}, "force": {"stiffness": 1e4}})
    d["simulation"] = {"contacts": {"press": {"opening": {"center": [0.0, 0.0], "radius": 0.002}}}}
    issue = only_issue(d, "simulation.contacts.press.opening")
    assert "pose chart's z alone" in str(issue) and "['z', 'x']" in str(issue)
    d["simulation"]["contacts"]["press"]["opening"]["radius"] = 0.0
    assert any(i.path.startswith("simulation.contacts.press.opening.radius") for i in issues_of(d))


@pytest.mark.parametrize(("key", "value"), [("sigma", 1.7976931348623157e308), ("rate_sigma", 1e300),
                                            ("process_noise", 1e7)])
def test_a_standard_deviation_too_large_to_square_is_refused_with_its_path(key, value):
    """A prior sigma of 1e300 ran and logged sigma = inf (its square overflows in
    the filter): refused at the file, with the JSON path and the bound."""
    d = json.loads((ROOT / "saved_tasks" / "moving_object_tracking.json").read_text())
    u = d["uncertainties"][0]
    u[key] = [value] + list(u[key][1:]) if isinstance(u.get(key), list) else value
    with pytest.raises(TaskError) as exc:
        parse_task(d)
    assert [i.path.split(".")[1] for i in exc.value.issues] == [key]
    assert all(i.path.startswith("uncertainties[0].") for i in exc.value.issues)
    assert "<= 1e+06" in str(exc.value)


def test_a_truth_motion_of_1e300_is_refused_with_its_path():
    """A conveyor at 1e300 m/s overflowed inside the filter's NEES: refused at the file."""
    d = json.loads((ROOT / "saved_tasks" / "moving_object_tracking.json").read_text())
    d["objects"][0]["truth"]["motion"]["xyz"][1] = 1e300
    with pytest.raises(TaskError) as exc:
        parse_task(d)
    assert len(exc.value.issues) == 1 and exc.value.issues[0].path.startswith("objects[0].truth.motion")
    assert "xyz" in exc.value.issues[0].path and "within +-1e+06" in str(exc.value)


def test_a_mesh_shape_whose_file_is_missing_is_refused_at_validation():
    """It passed validation and crashed the run of a task with sensing (the ray
    casts load it): refused with its path, without the absolute path."""
    d = json.loads((ROOT / "saved_tasks" / "moving_object_tracking.json").read_text())
    d["objects"][0]["shape"] = {"type": "mesh", "file": "assets/nope.stl"}
    issue = only_issue(d, "objects[0].shape.file")
    assert "mesh 'assets/nope.stl' not found in the assets/ folder" in str(issue) and str(ROOT) not in str(issue)
