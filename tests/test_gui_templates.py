"""Every parametric template, built with its defaults from the Task tab's
"New from template" form, opens in the GUI (issue 11: "the robot systems
of these templates render in the GUI"): each robot has its visual meshes in
the scene, each object its node, each feature its frame, and a few ticks
step with finite poses pushed to the scene. GUI-free: a real viser server,
the form's handles driven directly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import viser

from conftest import free_port
from taskspec.app import TaskspecApp
from taskspec.solver.api import instantiate as instantiate_file

ROOT = Path(__file__).resolve().parent.parent
TEMPLATES = sorted(p.name for p in (ROOT / "saved_tasks" / "templates").glob("*.json"))


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    app = TaskspecApp(server, None, tmp_path_factory.mktemp("tasks"), start=False)
    app.attach()
    yield app
    app.stop()
    server.stop()


def test_the_library_has_the_templates_of_the_issue():
    assert len(TEMPLATES) >= 10 and {"seam_following.json", "peg_in_hole.json", "humanoid_reach.json",
                                     "hand_grasp.json", "mobile_manipulation.json"} <= set(TEMPLATES)


@pytest.mark.parametrize("name", TEMPLATES)
def test_template_with_defaults_opens_renders_and_steps(app, name):
    st, ui, scene = app.state, app.ui, app.scene
    form = ui.template_form
    form.template.value = name
    assert list(form.fields) and not any(n.visible for n in form.errors.values())
    loads = st.loads
    form.build.value = True  # a press
    assert st.loads == loads + 1, ui.sim.message.content
    assert st.filename is None and st.spec == instantiate_file(ROOT / "saved_tasks" / "templates" / name)

    for r in st.spec.robots:
        meshes = [h for piece, h in scene.robot_nodes if piece.frame.startswith(f"{r.name}/")]
        assert meshes, f"{name}: no meshes for robot {r.name}"
    assert set(scene.object_nodes) == {o.name for o in st.spec.objects}, name
    assert set(scene.feature_nodes) == {f.name for f in st.spec.features}, name
    assert set(scene.lines) == {c.name for c in st.task.constraints}, name

    q0 = st.sim.q.copy()
    for _ in range(5):
        app.step_once()
    assert st.sim.n == 5 and np.all(np.isfinite(st.sim.q)), name
    assert st.last is not None and np.all(np.isfinite(st.last.z)), name
    for piece, h in scene.robot_nodes:
        assert np.all(np.isfinite(h.position)) and np.all(np.isfinite(h.wxyz)), (name, piece.frame)
        assert abs(np.linalg.norm(h.wxyz) - 1.0) < 1e-5, (name, piece.frame)
    for c, line in scene.lines.items():
        assert np.all(np.isfinite(line.points)), (name, c)
    assert np.all(np.isfinite(scene.scene_points())), name
    assert st.sim.q.shape == q0.shape
