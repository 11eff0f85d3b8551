"""The GUI draws each collision constraint's closest points (issue 19): the segment between the witness
points of its nearest pair, as the controller's own distance query saw them, coloured by distance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from taskspec.app.scene_collision import distance_colour
from taskspec.solver.inspect import collision_segments

LIBRARY = Path(__file__).resolve().parent.parent / "saved_tasks"


def test_the_colour_runs_from_red_at_d_safe_to_green_at_d_influence():
    assert distance_colour(0.03, 0.03, 0.12) == (230, 0, 40)
    assert distance_colour(-0.01, 0.03, 0.12) == (230, 0, 40)  # penetration: red too
    assert distance_colour(0.075, 0.03, 0.12) == (230, 190, 40)  # half way: yellow
    assert distance_colour(0.12, 0.03, 0.12) == (0, 190, 40)
    assert distance_colour(0.5, 0.03, 0.12) == (0, 190, 40)


def test_obstacle_reach_draws_the_arm_to_box_segment_at_the_distance_it_reports(make_app):
    """The Panda reaching round the box: once the arm is inside d_influence the scene shows one segment,
    the core's witness points; its length is the reported distance (>= d_safe), its colour that distance's.
    A task without collision constraints draws none."""
    app = make_app(LIBRARY / "obstacle_reach.json")
    marks = app.scene.collision
    for _ in range(400):
        app.step_once()
        if marks.shown:
            break
    assert marks.shown, "no pair came inside d_influence"
    for _ in range(300):  # on round the box, the segment following
        app.step_once()
    segs = collision_segments(app.state.sim)
    assert [s.constraint for s in segs] == [s.constraint for s in marks.shown] == ["arm_to_box"]
    s = segs[0]
    assert s.d_safe - 1e-3 <= s.distance < s.d_influence
    assert abs(np.linalg.norm(s.b - s.a) - abs(s.distance)) < 1e-9
    drawn = np.asarray(marks.handle.points)
    assert drawn.shape == (1, 2, 3) and marks.handle.visible
    assert np.allclose(drawn[0], [s.a, s.b], atol=MESH_STEP_M)
    last = marks.shown[0]
    assert tuple(int(c) for c in np.asarray(marks.handle.colors)[0, 0]) == \
        distance_colour(last.distance, last.d_safe, last.d_influence)

    app.ui.view.toggles["collision"].value = False  # the View toggle hides them in this tab
    assert app.ui.tab_scene.roots["collision"].visible is False
    app.ui.view.toggles["collision"].value = True
    assert app.ui.tab_scene.roots["collision"].visible is True

    seam = make_app(LIBRARY / "seam_following.json")
    for _ in range(20):
        seam.step_once()
    assert seam.scene.collision.shown == [] and seam.scene.collision.handle is None


MESH_STEP_M = 4e-4 + 1e-9
"""[m] a segment point is sent again once it moved this far (the scene's MESH_STEP)"""


def test_the_view_toggle_shows_the_robots_collision_geometry_where_the_links_are(make_app):
    """Off in a new tab, and nothing built until a tab asks. On: one translucent node per collision
    element of the robot's URDF (not its visual meshes), each at oMf[link] * its offset at the current q,
    following the arm as it moves; off again hides it in that tab."""
    import pinocchio as pin

    from taskspec.app.geometry import robot_geometry
    from taskspec.app.convert import se3_wxyz

    app = make_app(LIBRARY / "obstacle_reach.json")
    tab, shared = app.ui.tab_scene, app.scene
    assert tab.visible["collision_geometry"] is False and tab.roots["collision_geometry"].visible is False
    assert shared.collision_geometry.nodes == []
    app.ui.view.toggles["collision_geometry"].value = True
    assert tab.roots["collision_geometry"].visible is True
    task = app.state.task
    pieces = robot_geometry(task, "collision")
    visual = robot_geometry(task)
    assert len(shared.collision_geometry.nodes) == len(pieces) > 0
    assert {p.glb for p in pieces}.isdisjoint({p.glb for p in visual})  # other meshes, not the visual ones
    for _ in range(60):
        app.step_once()
    shared.update(force=True)
    model = task.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, app.state.sim.q)
    for piece, h in shared.collision_geometry.nodes:
        M = data.oMf[model.getFrameId(piece.frame)] * piece.offset
        assert np.allclose(np.asarray(h.position), M.translation, atol=MESH_STEP_M)
        assert np.allclose(np.abs(np.dot(np.asarray(h.wxyz), se3_wxyz(M))), 1.0, atol=1e-3)
    app.ui.view.toggles["collision_geometry"].value = False
    assert tab.roots["collision_geometry"].visible is False
