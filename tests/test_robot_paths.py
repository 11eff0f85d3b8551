"""Robot descriptions and meshes from the user's own folders (issue 17).

A robot source that is not ``example-robot-data:<name>`` (and a mesh shape's
file) is a relative path, looked up in the task file's folder, then in each
folder of ``TASKSPEC_ROBOT_PATH`` (``package://`` resolved there, as ROS does),
then in the shipped assets/. Absolute paths, '..' and symbolic links out of a
folder are refused with the folders the task may use; a file found nowhere
names every folder searched. The same relative path in two folders is two
robots: the model cache must not confuse them.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import trimesh

import taskspec.solver as ts
from taskspec.solver.compile.robots import build_system, cache_info, resolve_source
from taskspec.solver.compile.robots.catalog import located_robots
from taskspec.solver.compile.task import compile_task
from taskspec.solver.sensing.raycast import MeshShape, compile_shape
from taskspec.solver.sensing.scene import SceneGeometry
from taskspec.solver.spec.assets import ROBOT_PATH_VAR, task_folder
from taskspec.solver.spec.errors import RobotNotFound, TaskError
from taskspec.solver.spec.taskfile import dumps, load_task, parse_task, save_task

ROOT = Path(__file__).resolve().parents[1]
PLANAR = json.loads((ROOT / "saved_tasks" / "planar_unfold.json").read_text())


@pytest.fixture(autouse=True)
def _no_robot_path(monkeypatch):
    """Every test starts without TASKSPEC_ROBOT_PATH (a developer's own must not leak in)."""
    monkeypatch.delenv(ROBOT_PATH_VAR, raising=False)


def arm_urdf(lengths=(0.3, 0.25, 0.15), mesh: str | None = None) -> str:
    """A planar arm like assets/robots/planar_3r.urdf with these link lengths [m]
    (joints joint1..jointN about z, a 'tool' frame at the tip); ``mesh``: the
    URI of link1's collision mesh."""
    links, joints = ['<link name="base"/>'], []
    parent = "base"
    for i, length in enumerate(lengths, 1):
        collision = (f'<collision><geometry><mesh filename="{mesh}"/></geometry></collision>'
                     if mesh and i == 1 else "")
        links.append(f'<link name="link{i}"><inertial><origin xyz="{length / 2} 0 0"/><mass value="1.0"/>'
                     f'<inertia ixx="0.001" iyy="0.005" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>'
                     f'{collision}</link>')
        offset = lengths[i - 2] if i > 1 else 0.0
        joints.append(f'<joint name="joint{i}" type="revolute"><parent link="{parent}"/><child link="link{i}"/>'
                      f'<origin xyz="{offset} 0 0"/><axis xyz="0 0 1"/>'
                      f'<limit lower="-2.8" upper="2.8" velocity="2.0" effort="50"/></joint>')
        parent = f"link{i}"
    links.append('<link name="tool"/>')
    joints.append(f'<joint name="tool_joint" type="fixed"><parent link="{parent}"/><child link="tool"/>'
                  f'<origin xyz="{lengths[-1]} 0 0"/></joint>')
    return f'<?xml version="1.0"?>\n<robot name="arm">\n{chr(10).join(links + joints)}\n</robot>\n'


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def task_file(folder: Path, source: str, name: str = "task.json", **extra) -> Path:
    """planar_unfold.json with this robot source, written into ``folder``."""
    d = json.loads(json.dumps(PLANAR))
    d["robots"][0]["source"] = source
    d.update(extra)
    return write(folder / name, json.dumps(d, indent=2))


def tip(task) -> np.ndarray:
    """[m] the tool frame's position at q0: tells two arms apart."""
    data = task.model.createData()
    pin.framesForwardKinematics(task.model, data, task.q0)
    return data.oMf[task.model.getFrameId("arm/tool")].translation.copy()


def issue_of(exc: pytest.ExceptionInfo, path: str) -> str:
    [issue] = [i for i in exc.value.issues if i.path == path]
    return issue.message


# --------------------------------------------------------------------------- (a) next to the task file


def test_a_urdf_next_to_the_task_file_loads_from_any_working_folder(tmp_path, monkeypatch):
    project = tmp_path / "project"
    write(project / "robots" / "arm.urdf", arm_urdf())
    path = task_file(project, "robots/arm.urdf")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the folder is the task file's, not the working one
    spec = load_task(path)
    assert task_folder(spec) == project
    sim = ts.Simulation(spec)
    record = sim.step()
    assert record is not None and np.all(np.isfinite(sim.q))
    assert sim.task.system.urdfs["arm"][0] == (project / "robots" / "arm.urdf").resolve()
    # what is saved is the source as written, and the folder is no field of the task
    assert json.loads(dumps(spec))["robots"][0]["source"] == "robots/arm.urdf"
    assert "_taskspec_folder" not in dumps(spec) and spec.robots[0].source == "robots/arm.urdf"
    assert sim.task.spec.robots[0].source == "robots/arm.urdf"


def test_the_folder_is_not_part_of_the_task_s_value(tmp_path):
    project = tmp_path / "project"
    write(project / "arm.urdf", arm_urdf())
    path = task_file(project, "arm.urdf")
    from_file = load_task(path)
    from_text = parse_task(path.read_text())  # no folder
    assert task_folder(from_text) is None and from_file == from_text
    assert task_folder(from_file.model_copy(update={"name": "renamed"})) == project
    # without the folder the same text cannot find the URDF, and says where it looked
    with pytest.raises(RobotNotFound) as exc:
        compile_task(from_text)
    msg = issue_of(exc, "robots[0].source")
    assert "'arm.urdf' not found" in msg and "the task file's folder" not in msg and ROBOT_PATH_VAR in msg


def test_parse_task_takes_the_folder(tmp_path):
    write(tmp_path / "arm.urdf", arm_urdf())
    spec = parse_task({**PLANAR, "robots": [{"name": "arm", "source": "arm.urdf"}]}, folder=tmp_path)
    assert task_folder(spec) == tmp_path and compile_task(spec).model.nq == 3


def test_a_saved_task_finds_its_urdf_from_its_new_folder(tmp_path):
    write(tmp_path / "a" / "arm.urdf", arm_urdf())
    spec = load_task(task_file(tmp_path / "a", "arm.urdf"))
    write(tmp_path / "b" / "arm.urdf", arm_urdf((0.5, 0.4, 0.2)))
    moved = load_task(save_task(spec, tmp_path / "b" / "task.json"))
    assert moved.robots[0].source == "arm.urdf"
    np.testing.assert_allclose(tip(compile_task(moved))[:2], [1.1 * np.cos(0.3), 1.1 * np.sin(0.3)], atol=1e-12)


def test_the_shipped_planar_task_still_loads_from_the_shipped_assets(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = load_task(ROOT / "saved_tasks" / "planar_unfold.json")
    urdf, srdf, dirs, entry = resolve_source(spec.robots[0].source, task_folder(spec))
    assert urdf == (ROOT / "assets" / "robots" / "planar_3r.urdf").resolve() and srdf is None and entry is None
    assert str((ROOT / "assets").resolve()) in dirs
    assert ts.Simulation(spec).step() is not None
    # a copy of it anywhere else finds the shipped URDF the same way
    copy = task_file(tmp_path / "mine", "assets/robots/planar_3r.urdf")
    assert compile_task(load_task(copy)).system.urdfs["arm"][0] == urdf


# --------------------------------------------------------------------------- (b) TASKSPEC_ROBOT_PATH, package://


def _package(ws: Path, name: str = "mypkg", lengths=(0.3, 0.25, 0.15)) -> Path:
    """A ROS-like package <ws>/<name> with urdf/arm.urdf whose link1 collides as package://<name>/meshes/link.stl."""
    urdf = write(ws / name / "urdf" / "arm.urdf", arm_urdf(lengths, mesh=f"package://{name}/meshes/link.stl"))
    (ws / name / "meshes").mkdir(parents=True, exist_ok=True)
    trimesh.creation.box((0.1, 0.2, 0.3)).export(ws / name / "meshes" / "link.stl")
    return urdf


def test_a_package_under_the_robot_path_loads_with_its_package_meshes(tmp_path, monkeypatch):
    ws = tmp_path / "ws"
    urdf = _package(ws)
    path = task_file(tmp_path / "tasks", "mypkg/urdf/arm.urdf")
    spec = load_task(path)
    with pytest.raises(RobotNotFound):  # read when resolving, not at import: not set yet
        compile_task(spec)
    monkeypatch.setenv(ROBOT_PATH_VAR, os.pathsep.join([str(tmp_path / "empty"), str(ws)]))
    task = compile_task(spec)
    found, dirs = task.system.urdfs["arm"]
    assert found == urdf.resolve() and str(ws.resolve()) in dirs
    # the kinematic model ignores meshes; the collision geometry needs package://mypkg/ -> <ws>/mypkg/
    model = pin.buildModelFromUrdf(str(found))
    geom = pin.buildGeomFromUrdf(model, str(found), pin.GeometryType.COLLISION, package_dirs=dirs)
    assert geom.ngeoms == 1
    assert Path(geom.geometryObjects[0].meshPath).resolve() == (ws / "mypkg" / "meshes" / "link.stl").resolve()
    # the same folders from resolve_source directly
    assert resolve_source("mypkg/urdf/arm.urdf")[2] == dirs
    # and without them the mesh is not found: the folders are what makes it load
    with pytest.raises(ValueError):
        pin.buildGeomFromUrdf(model, str(found), pin.GeometryType.COLLISION,
                             package_dirs=[str(found.parent)])
    assert ts.Simulation(spec).step() is not None


def test_a_urdf_next_to_the_task_file_resolves_package_uris_in_its_parents(tmp_path):
    """package://<pkg>/... of a URDF found in the task's folder: <pkg> is a folder of it (or of a parent of the URDF)."""
    project = tmp_path / "project"
    urdf = _package(project, "arm_description")
    spec = load_task(task_file(project, "arm_description/urdf/arm.urdf"))
    found, dirs = compile_task(spec).system.urdfs["arm"]
    assert found == urdf.resolve() and dirs[:3] == [str(p.resolve()) for p in (urdf.parent, urdf.parent.parent,
                                                                                  project)]
    geom = pin.buildGeomFromUrdf(pin.buildModelFromUrdf(str(found)), str(found), pin.GeometryType.COLLISION, package_dirs=dirs)
    assert geom.ngeoms == 1


def test_the_lookup_order_is_task_folder_then_robot_path_then_assets(tmp_path, monkeypatch):
    ws1, ws2, project = tmp_path / "ws1", tmp_path / "ws2", tmp_path / "project"
    write(ws1 / "arm.urdf", arm_urdf((0.5, 0.5, 0.5)))
    write(ws2 / "arm.urdf", arm_urdf((0.7, 0.7, 0.7)))
    write(ws2 / "assets" / "robots" / "planar_3r.urdf", arm_urdf((0.9, 0.9, 0.9)))
    monkeypatch.setenv(ROBOT_PATH_VAR, os.pathsep.join([str(ws1), "", str(ws2)]))
    spec = load_task(task_file(project, "arm.urdf"))
    assert compile_task(spec).system.urdfs["arm"][0] == (ws1 / "arm.urdf").resolve()  # first folder of the path
    write(project / "arm.urdf", arm_urdf())
    assert compile_task(spec).system.urdfs["arm"][0] == (project / "arm.urdf").resolve()  # the task's own first
    # a TASKSPEC_ROBOT_PATH folder comes before the shipped assets/, even for an 'assets/...' path
    shipped = load_task(task_file(project, "assets/robots/planar_3r.urdf", name="shipped.json"))
    assert compile_task(shipped).system.urdfs["arm"][0] == (ws2 / "assets" / "robots" / "planar_3r.urdf").resolve()
    monkeypatch.delenv(ROBOT_PATH_VAR)
    assert compile_task(shipped).system.urdfs["arm"][0] == (ROOT / "assets" / "robots" / "planar_3r.urdf").resolve()


# --------------------------------------------------------------------------- refusals


def _allowed(msg: str, project: Path, ws: Path) -> None:
    """The message lists every folder the task may use."""
    assert f"the task file's folder {project}" in msg, msg
    assert ROBOT_PATH_VAR in msg and str(ws) in msg, msg
    assert "assets/" in msg, msg


@pytest.mark.parametrize("source", ["ABSOLUTE", "~/arm.urdf", "../arm.urdf", "robots/../../arm.urdf"])
def test_absolute_paths_and_dot_dot_are_refused_naming_the_folders_to_use(tmp_path, monkeypatch, source):
    project, ws = tmp_path / "project", tmp_path / "ws"
    ws.mkdir()
    write(tmp_path / "arm.urdf", arm_urdf())  # it is there: refused all the same
    source = str(tmp_path / "arm.urdf") if source == "ABSOLUTE" else source
    monkeypatch.setenv(ROBOT_PATH_VAR, str(ws))
    with pytest.raises(TaskError) as exc:
        load_task(task_file(project, source))
    msg = issue_of(exc, "robots[0].source")
    assert msg.startswith(f"'{source[:40]}") and ("absolute path" in msg or "('..')" in msg), msg  # long: shortened
    _allowed(msg, project, ws)


def test_an_absolute_source_is_refused_by_resolve_source_too(tmp_path):
    urdf = write(tmp_path / "arm.urdf", arm_urdf())
    with pytest.raises(RobotNotFound) as exc:
        resolve_source(str(urdf), tmp_path)
    assert "absolute path" in str(exc.value)


@pytest.mark.parametrize("where", ["task", "robot_path"])
def test_a_symlink_out_of_its_folder_is_refused_without_saying_where_it_leads(tmp_path, monkeypatch, where):
    project, ws, secret = tmp_path / "project", tmp_path / "ws", tmp_path / "secret"
    write(secret / "arm.urdf", arm_urdf())
    link_folder = project if where == "task" else ws
    link_folder.mkdir(parents=True)
    (project if where == "robot_path" else ws).mkdir(parents=True, exist_ok=True)
    (link_folder / "arm.urdf").symlink_to(secret / "arm.urdf")
    monkeypatch.setenv(ROBOT_PATH_VAR, str(ws))
    spec = load_task(task_file(project, "arm.urdf"))
    with pytest.raises(RobotNotFound) as exc:
        compile_task(spec)
    msg = issue_of(exc, "robots[0].source")
    assert "'arm.urdf' leads out of" in msg and str(secret) not in str(exc.value), msg
    _allowed(msg, project, ws)


def test_a_symlink_inside_its_folder_is_fine(tmp_path):
    write(tmp_path / "real" / "arm.urdf", arm_urdf())
    (tmp_path / "robots").symlink_to(tmp_path / "real")
    spec = load_task(task_file(tmp_path, "robots/arm.urdf"))
    assert compile_task(spec).system.urdfs["arm"][0] == (tmp_path / "real" / "arm.urdf").resolve()


def test_a_urdf_found_nowhere_names_every_folder_searched(tmp_path, monkeypatch):
    project, ws1, ws2 = tmp_path / "project", tmp_path / "ws1", tmp_path / "ws2"
    ws1.mkdir()
    monkeypatch.setenv(ROBOT_PATH_VAR, os.pathsep.join([str(ws1), str(ws2)]))
    spec = load_task(task_file(project, "robots/nope.urdf"))
    with pytest.raises(RobotNotFound) as exc:
        compile_task(spec)
    msg = issue_of(exc, "robots[0].source")
    assert "'robots/nope.urdf' not found in" in msg
    assert f"the task file's folder {project}" in msg and str(ws1) in msg and f"{ws2} (no such folder)" in msg
    assert "not under assets/" in msg and str(ROOT) not in msg  # the shipped folder by its name only
    # an 'assets/...' path is also searched in the shipped folder, which is then named too
    spec = load_task(task_file(project, "assets/nope.urdf"))
    with pytest.raises(RobotNotFound) as exc:
        compile_task(spec)
    msg = issue_of(exc, "robots[0].source")
    assert msg.endswith("or the assets/ folder") and str(ROOT) not in msg, msg


def test_a_near_miss_of_a_shipped_file_is_pointed_at():
    with pytest.raises(RobotNotFound) as exc:
        resolve_source("robots/planar_3r.urdf")
    assert "did you mean 'assets/robots/planar_3r.urdf'?" in str(exc.value)


# --------------------------------------------------------------------------- the model cache


def test_the_same_relative_source_in_two_folders_is_two_robots(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write(a / "robots" / "arm.urdf", arm_urdf((0.3, 0.25, 0.15)))
    write(b / "robots" / "arm.urdf", arm_urdf((0.5, 0.4, 0.2)))
    spec_a = load_task(task_file(a, "robots/arm.urdf"))
    spec_b = load_task(task_file(b, "robots/arm.urdf"))
    assert spec_a == spec_b  # the same document...
    expected = {"a": 0.7, "b": 1.1}  # [m] reach of each arm, stretched
    for name in ("a", "b", "a", "b"):  # ... two robots, whatever the cache holds
        spec = spec_a if name == "a" else spec_b
        task = compile_task(spec)
        np.testing.assert_allclose(np.linalg.norm(tip(task)[:2]), expected[name], atol=1e-12)
        assert task.system.urdfs["arm"][0] == (tmp_path / name / "robots" / "arm.urdf").resolve()
        sim = ts.Simulation(spec)
        sim.step()
        data = sim.task.model.createData()
        pin.framesForwardKinematics(sim.task.model, data, sim.task.q0)
        np.testing.assert_allclose(np.linalg.norm(data.oMf[sim.task.model.getFrameId("arm/tool")].translation[:2]),
                                   expected[name], atol=1e-12)


def test_the_cache_still_serves_one_folder_twice(tmp_path):
    write(tmp_path / "arm.urdf", arm_urdf())
    spec = load_task(task_file(tmp_path, "arm.urdf"))
    compile_task(spec)
    before = cache_info()
    compile_task(load_task(tmp_path / "task.json"))
    after = cache_info()
    assert after["hits"] > before["hits"] and after["builds"] == before["builds"]


def test_the_robot_path_changing_between_compiles_is_two_robots(tmp_path, monkeypatch):
    ws1, ws2 = tmp_path / "ws1", tmp_path / "ws2"
    write(ws1 / "arm.urdf", arm_urdf((0.3, 0.25, 0.15)))
    write(ws2 / "arm.urdf", arm_urdf((0.5, 0.4, 0.2)))
    spec = parse_task({**PLANAR, "robots": [{"name": "arm", "source": "arm.urdf", "initial_q": {"joint1": 0.3}}]})
    monkeypatch.setenv(ROBOT_PATH_VAR, str(ws1))
    np.testing.assert_allclose(np.linalg.norm(tip(compile_task(spec))[:2]), 0.7, atol=1e-12)
    monkeypatch.setenv(ROBOT_PATH_VAR, str(ws2))
    np.testing.assert_allclose(np.linalg.norm(tip(compile_task(spec))[:2]), 1.1, atol=1e-12)


def test_located_robots_keep_the_spec_and_make_sources_absolute(tmp_path):
    write(tmp_path / "arm.urdf", arm_urdf())
    d = {**PLANAR, "robots": [{"name": "arm", "source": "arm.urdf"},
                              {"name": "other", "source": "example-robot-data:ur5", "base_pose": {"xyz": [1, 0, 0]}}]}
    spec = parse_task(d, folder=tmp_path)
    robots = located_robots(spec)
    assert robots[0].source == str((tmp_path / "arm.urdf").resolve()) and robots[1] is spec.robots[1]
    assert spec.robots[0].source == "arm.urdf"
    # build_system given the located robots builds them; given the written sources, it cannot know the folder
    assert build_system(robots).model.nq == 3 + 6
    with pytest.raises(RobotNotFound):
        build_system(spec.robots)


# --------------------------------------------------------------------------- object meshes


def _mesh_task(folder: Path, file: str, **kw) -> Path:
    d = json.loads(json.dumps(PLANAR))
    d["objects"][1]["shape"] = {"type": "mesh", "file": file}
    return write(folder / kw.get("name", "task.json"), json.dumps(d))


def test_a_mesh_next_to_the_task_file_loads_for_the_ray_casts(tmp_path):
    project = tmp_path / "project"
    (project / "meshes").mkdir(parents=True)
    trimesh.creation.box((0.02, 0.02, 0.02)).export(project / "meshes" / "goal.stl")
    spec = load_task(_mesh_task(project, "meshes/goal.stl"))
    shape = spec.objects[1].shape
    assert isinstance(compile_shape(shape, task_folder(spec)), MeshShape)
    scene = SceneGeometry(compile_task(spec))
    assert isinstance(scene.objects[1].shape, MeshShape)
    assert ts.Simulation(spec).step() is not None
    # without the folder it is refused when the task is read, naming where it looked
    with pytest.raises(TaskError) as exc:
        parse_task(_mesh_task(project, "meshes/goal.stl").read_text())
    assert "mesh 'meshes/goal.stl' not found" in issue_of(exc, "objects[1].shape.file")


def test_a_mesh_under_the_robot_path_loads(tmp_path, monkeypatch):
    ws = tmp_path / "ws"
    (ws / "props").mkdir(parents=True)
    trimesh.creation.icosphere(radius=0.01).export(ws / "props" / "ball.stl")
    path = _mesh_task(tmp_path / "tasks", "props/ball.stl")
    with pytest.raises(TaskError):
        load_task(path)
    monkeypatch.setenv(ROBOT_PATH_VAR, str(ws))
    spec = load_task(path)
    assert isinstance(compile_shape(spec.objects[1].shape, task_folder(spec)), MeshShape)


@pytest.mark.parametrize("file", ["ABSOLUTE", "../goal.stl", "LINK"])
def test_mesh_files_follow_the_same_refusals(tmp_path, monkeypatch, file):
    project, ws, secret = tmp_path / "project", tmp_path / "ws", tmp_path / "secret"
    project.mkdir()
    ws.mkdir()
    secret.mkdir()
    trimesh.creation.box((0.02, 0.02, 0.02)).export(secret / "goal.stl")
    shutil.copy(secret / "goal.stl", tmp_path / "goal.stl")
    if file == "LINK":
        (project / "goal.stl").symlink_to(secret / "goal.stl")
        file = "goal.stl"
    elif file == "ABSOLUTE":
        file = str(tmp_path / "goal.stl")
    monkeypatch.setenv(ROBOT_PATH_VAR, str(ws))
    with pytest.raises(TaskError) as exc:
        load_task(_mesh_task(project, file))
    msg = issue_of(exc, "objects[1].shape.file")
    assert msg.startswith(f"mesh '{file[:40]}") or msg.startswith(f"'{file[:40]}"), msg
    assert ("absolute path" in msg or "('..')" in msg or "leads out of" in msg), msg
    assert str(secret) not in msg
    _allowed(msg, project, ws)
