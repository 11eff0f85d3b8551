"""The GUI reads and sends only meshes inside a robot's allowed folders
(issue "Reliability 3"): validation refuses a URDF that names one outside,
and the GUI's geometry checks again at drawing time, so a mesh replaced by a
link out of the folder after the task was compiled is not read either."""

from __future__ import annotations

import json
from pathlib import Path

from taskspec.app.geometry import robot_geometry
from taskspec.solver import load_task
from taskspec.solver.inspect import compile_task

ROOT = Path(__file__).resolve().parent.parent
ASSETS = ROOT / "assets"


def _task_with_mesh_on_tool(tmp_path: Path) -> tuple[Path, Path]:
    robot = tmp_path / "tasks" / "robot"
    robot.mkdir(parents=True)
    text = (ASSETS / "robots" / "planar_3r.urdf").read_text()
    geometry = '<visual><geometry><mesh filename="wedge.obj"/></geometry></visual>'
    (robot / "arm.urdf").write_text(text.replace('<link name="tool"/>', f'<link name="tool">{geometry}</link>'))
    mesh = robot / "wedge.obj"
    mesh.write_text((ASSETS / "meshes" / "wedge.obj").read_text())
    d = json.loads((ROOT / "saved_tasks" / "planar_unfold.json").read_text())
    d["robots"][0]["source"] = "robot/arm.urdf"
    f = tmp_path / "tasks" / "task.json"
    f.write_text(json.dumps(d))
    return f, mesh


def test_a_mesh_inside_the_robots_folder_is_drawn(tmp_path):
    f, _ = _task_with_mesh_on_tool(tmp_path)
    pieces = robot_geometry(compile_task(load_task(f)))
    assert any(p.frame.endswith("/tool") for p in pieces)


def test_a_mesh_linked_out_of_the_folder_after_compiling_is_not_read(tmp_path):
    f, mesh = _task_with_mesh_on_tool(tmp_path)
    task = compile_task(load_task(f))
    outside = tmp_path / "elsewhere.obj"
    outside.write_text(mesh.read_text())
    mesh.unlink()
    mesh.symlink_to(outside)  # the same bytes, but outside every allowed folder
    pieces = robot_geometry(task)
    assert not any(p.frame.endswith("/tool") for p in pieces)
