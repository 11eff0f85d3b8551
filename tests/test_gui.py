"""The GUI's logic without a browser: a real viser server on a free port,
driven by assigning handle values, pressing buttons and calling the gizmo
callbacks the way viser does. (The end-to-end browser test is in
test_browser.py.)

The main test authors a shipped task from an empty scene through the panels
and gizmos, saves it, and checks that the saved file is the shipped file and
runs to the same log."""

from __future__ import annotations

import ast
import dataclasses
import math
import re
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import viser
from viser._scene_handles import TransformControlsEvent

from conftest import press
from taskspec.app import TaskspecApp
from taskspec.app.convert import pose_wxyz_xyz, rpy_degrees
from taskspec.app.scene_constraints import error_color
from taskspec.app.document import EMPTY_TEMPLATE
from taskspec.solver import api
from taskspec.solver.api import Flag, Status, TaskSpec, load_task, simulate, to_dict
from taskspec.solver.model import Pose
from taskspec.solver.spec.registry import CHARTS

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = ROOT / "saved_tasks"
T_RE = re.compile(r"t = (\d+\.\d{3}) s")





# ---------------------------------------------------------------------- driving helpers



def drag(app: TaskspecApp, kind: str, name: str, *, position=None, wxyz=None) -> None:
    """A gizmo drag as viser delivers it: start, update(s) with the handle's
    pose set from the client message, end. The gizmo is on the selection
    only: the item is selected first, as a click on it would."""
    (app.ui.objects if kind == "object" else app.ui.features).choose(name)
    gizmos = app.ui.tab_scene.object_gizmos if kind == "object" else app.ui.tab_scene.feature_gizmos
    g = gizmos[name]
    cb = app.ui.tab_scene.gizmo_callbacks[(kind, name)]
    cb(TransformControlsEvent(client=None, client_id=None, target=g, phase="start"))
    if wxyz is not None:
        g.wxyz = wxyz
    if position is not None:
        g.position = position
    cb(TransformControlsEvent(client=None, client_id=None, target=g, phase="update"))
    cb(TransformControlsEvent(client=None, client_id=None, target=g, phase="end"))


def type_pose_rotation(fields, pose: Pose) -> None:
    fields.rpy.value = rpy_degrees(pose)


def author(app: TaskspecApp, target: TaskSpec) -> None:
    """Build ``target`` from an empty scene with the panels and gizmos only:
    world objects are placed with the pose fields, everything else is
    rotated in the panel and moved by dragging its gizmo."""
    press_new_empty(app)
    t = app.ui.task
    t.name.value = target.name
    t.description.value = target.description

    rp = app.ui.robots
    for r in target.robots:
        rp.catalog.value = r.source.split(":", 1)[1]
        press(rp.add)
        if rp.selected != r.name:
            rp.new_name.value = r.name
            press(rp.rename)
        rp.base.value = r.base
        rp.mount.value = r.mount
        rp.reference.value = r.reference or ""
        rp.base_pose.xyz.value = r.base_pose.xyz
        type_pose_rotation(rp.base_pose, r.base_pose)
        for joint, q in r.initial_q.items():
            rp.joint_sliders[joint].value = q
        for joint in r.locked_joints:
            rp.joint_locks[joint].value = True

    op = app.ui.objects
    for o in target.objects:
        press(op.add)
        op.new_name.value = o.name
        press(op.rename)
        op.parent.value = o.parent
        type_pose_rotation(op.pose, o.pose)
        if o.parent == "world":
            op.pose.xyz.value = o.pose.xyz
        else:
            drag(app, "object", o.name, position=o.pose.xyz)
        op.shape.value = o.shape.type if o.shape else "none"
        if o.shape is not None and o.shape.type == "box":
            op.size3.value = o.shape.size
        elif o.shape is not None and o.shape.type == "plane":
            op.size2.value = o.shape.size
        op.color.value = tuple(round(c * 255) for c in o.color)

    fp = app.ui.features
    for f in target.features:
        op.choose(f.object)
        press(fp.add)
        fp.new_name.value = f.name
        press(fp.rename)
        fp.object.value = f.object
        type_pose_rotation(fp.pose, f.pose)
        drag(app, "feature", f.name, position=f.pose.xyz)

    cp = app.ui.constraints
    for c in target.constraints:
        press(cp.add)
        cp.new_name.value = c.name
        press(cp.rename)
        cp.f1.value, cp.f2.value = c.f1, c.f2
        cp.chart.value = c.chart
        for x in c.coords:  # switch the wanted ones on first: never zero coordinates
            cp.coords[x].value = True
        for x in CHARTS[c.chart].coords:
            cp.coords[x].value = x in c.coords
        cp.kind_.value = c.kind
        cp.relation.value = c.relation
        cp.ptype.value = c.target.type
        for field, v in c.target.model_dump().items():
            if field == "type" or field not in cp.p or not cp.p[field].visible:
                continue
            h = cp.p[field]
            h.value = ("" if v is None else str(v)) if isinstance(h.value, str) else v
        cp.gain.value = c.gain
        cp.weight.value = str(c.weight)
        cp.priority.value = c.priority
        cp.max_rate.value = "" if c.max_rate is None else str(c.max_rate)
        if c.force is not None:
            cp.stiffness.value = str(c.force.stiffness)
            cp.sign.value = str(c.force.sign)

    s = app.ui.settings
    s.dt.value = target.control.dt
    s.duration.value = target.control.duration
    app.ui.sim.mode.value = target.control.mode


def press_new_empty(app: TaskspecApp) -> None:
    app.ui.task.template.value = EMPTY_TEMPLATE
    press(app.ui.task.new)
    if app.ui.modal is not None and not app.ui.modal.closed:  # unsaved changes: discard them
        press(app.ui.modal_buttons["Discard"])
    assert app.state.spec.robots == [] and app.state.spec.objects == []


def message(app: TaskspecApp) -> str:
    return app.ui.sim.message.content


# ---------------------------------------------------------------------- tests


# The force seam as a time-scheduled task (tests/data; the shipped seam_following.json is
# written in phases, which the panels do not author yet) and the geometric seam of the library.
@pytest.mark.parametrize("shipped, seconds", [
    pytest.param("../tests/data/seam_following_timed.json", 11.0, marks=pytest.mark.slow),
    ("seam_following_geometric.json", 4.0)])
def test_author_shipped_task_from_empty_scene_runs_like_the_shipped_file(make_app, shipped, seconds):
    target = load_task(LIBRARY / shipped)
    app = make_app(file=None)
    author(app, target)
    assert app.state.dirty
    assert "unsaved" in app.ui.task.file.content

    app.ui.task.save_name.value = "authored"
    press(app.ui.task.save_as)
    saved = app.state.folder / "authored.json"
    assert saved.is_file(), message(app)
    assert not app.state.dirty and "(saved)" in app.ui.task.file.content

    assert to_dict(load_task(saved)) == to_dict(target)
    assert saved.read_bytes() == (LIBRARY / shipped).read_bytes()  # byte for byte the shipped file
    mine, theirs = simulate(load_task(saved), duration=seconds), simulate(target, duration=seconds)
    assert mine.arrays.keys() == theirs.arrays.keys()
    for key in mine.arrays:
        if key != "solver/time_us":
            np.testing.assert_array_equal(mine[key], theirs[key], err_msg=key)


def test_period_zero_is_refused_with_its_path_and_leaves_the_task(make_app):
    app = make_app()
    before = app.state.spec
    cp = app.ui.constraints
    cp.choose("along_seam_b")
    assert cp.ptype.value == "sine" and cp.p["period"].visible
    cp.p["period"].value = 0.0
    assert app.state.spec == before
    assert "constraints[3].target.period" in message(app)
    assert not app.state.dirty
    app.step_once()  # the simulation still runs
    assert app.state.sim.n == 1
    cp.p["period"].value = 5.0  # and a good edit afterwards is taken
    assert app.state.spec.constraints[3].target.period == 5.0
    assert "refused" not in message(app)


def test_removing_an_object_that_features_use_is_refused(make_app):
    app = make_app()
    before = app.state.spec
    app.ui.objects.choose("tool")
    press(app.ui.objects.remove)
    assert app.state.spec == before
    assert "features[2].object" in message(app) and "'tool' is not an object" in message(app)
    assert "tool" in app.scene.object_nodes  # still drawn
    # an object nobody uses can go
    press(app.ui.objects.add)
    assert "object" in [o.name for o in app.state.spec.objects]
    app.ui.objects.choose("object")
    press(app.ui.objects.remove)
    assert "object" not in [o.name for o in app.state.spec.objects]


def test_feature_on_a_removed_object_is_refused(make_app):
    app = make_app()
    before = app.state.spec
    app.ui.features.choose("f2a")
    app.ui.features.object.value = "no_such_object"
    assert app.state.spec == before
    assert "features[2].object" in message(app)


def test_renaming_keeps_references(make_app):
    app = make_app()
    app.ui.features.choose("f1a")
    app.ui.features.new_name.value = "seam_a"
    press(app.ui.features.rename)
    spec = app.state.spec
    assert [c.f1 for c in spec.constraints if c.name in ("contact_a", "perpendicular")] == ["seam_a", "seam_a"]
    assert app.ui.features.selected == "seam_a"
    app.ui.constraints.choose("contact_a")
    app.ui.constraints.new_name.value = "../bad/name"
    press(app.ui.constraints.rename)
    assert "constraints[0].name" in message(app)
    assert app.state.spec.constraints[0].name == "contact_a"


def test_drag_while_running_edits_the_task_and_keeps_time(make_app):
    app = make_app()
    for _ in range(50):
        app.step_once()
    t = app.state.sim.t
    q = app.state.sim.q.copy()
    wxyz, _ = pose_wxyz_xyz(app.state.spec.objects[0].pose)
    drag(app, "object", "plane_a", position=(0.3, 0.05, 0.41), wxyz=wxyz)
    plane = app.state.spec.objects[0]
    assert plane.pose.xyz == (0.3, 0.05, 0.41)
    assert plane.pose.rpy == (0.7853981633974483, 0.0, 0.0)  # a pure move keeps the angles exactly
    assert app.state.sim.t == t and np.array_equal(app.state.sim.q, q)
    assert app.ui.objects.pose.xyz.value == (0.3, 0.05, 0.41)  # the panel follows the gizmo
    assert app.ui.objects.selected == "plane_a"  # grabbing selects
    i = app.state.task.feature_index["f1a"]
    assert np.allclose(app.state.task.features[i].p_off, (0.3, 0.05, 0.41))
    # a rotation by the gizmo is written as roll-pitch-yaw
    c, s = math.cos(math.pi / 8), math.sin(math.pi / 8)
    drag(app, "feature", "f2a", wxyz=(c, 0.0, 0.0, s), position=(0.0, -0.025, 0.0))
    assert app.state.spec.features[2].pose.rpy == pytest.approx((0.0, 0.0, math.pi / 4), abs=1e-9)
    app.step_once()
    assert app.state.sim.t > t


def test_save_open_round_trip_and_unsaved_mark(make_app):
    app = make_app()
    app.ui.constraints.choose("perpendicular")
    app.ui.constraints.gain.value = 7.0
    assert app.state.dirty and "unsaved" in app.ui.task.file.content and "unsaved" in app.ui.sim.status.content
    app.ui.task.save_name.value = "mine.json"
    press(app.ui.task.save_as)
    path = app.state.folder / "mine.json"
    assert path.is_file() and load_task(path).constraints[2].gain == 7.0
    assert not app.state.dirty and "unsaved" not in app.ui.task.file.content
    assert not list(app.state.folder.glob(".*.tmp"))  # atomic: no temporary left behind

    app.ui.constraints.gain.value = 9.0
    press(app.ui.task.save)  # Save writes the current file
    assert load_task(path).constraints[2].gain == 9.0

    app.ui.constraints.gain.value = 1.0
    press_new_empty(app)
    assert app.state.filename is None
    app.ui.task.open_file.value = "mine.json"
    press(app.ui.task.open)
    assert app.state.spec == load_task(path) and app.state.filename == "mine.json"
    assert app.ui.constraints.gain.value == 9.0 or app.ui.constraints.selected != "perpendicular"
    app.ui.constraints.choose("perpendicular")
    assert app.ui.constraints.gain.value == 9.0


@pytest.mark.parametrize("name", ["../x", "../../etc/x.json", "/tmp/abs.json", "sub/dir.json", " x.json"])
def test_names_leaving_the_folder_are_refused(make_app, tmp_path, name):
    app = make_app()
    app.ui.task.save_name.value = name
    press(app.ui.task.save_as)
    assert "not saved" in message(app)
    assert not (tmp_path / "x.json").exists() and not Path("/tmp/abs.json").exists()
    assert app.state.filename == "seam_following_timed.json" and not list(app.state.folder.glob("*.json"))


def test_status_text_and_plots_follow_the_simulation(make_app):
    app = make_app()
    assert T_RE.search(app.ui.sim.status.content).group(1) == "0.000"
    for _ in range(120):
        app.step_once()
    m = T_RE.search(app.ui.sim.status.content)
    assert m and m.group(1) == "0.120"
    assert "solver optimal" in app.ui.sim.status.content and "tick " in app.ui.sim.status.content
    app.ui.plots.select.value = "contact_a"
    app.ui.plots.update(force=True)
    x, *ys = app.ui.plots.z_plot.data
    assert len(ys) == 2 and len(x) > 5 and np.all(np.diff(x) > 0)  # z and z_d, sampled every 10 ms
    assert app.ui.plots.f_plot is not None and len(app.ui.plots.f_plot.data) == 3  # F and F_d
    app.ui.plots.select.value = "perpendicular"
    assert app.ui.plots.f_plot is None and len(app.ui.plots.z_plot.data) == 5  # alpha, beta and their targets


def test_buttons_play_pause_step_reset(make_app):
    app = make_app(start=True)
    app.ui.sim.press("Play")
    deadline = time.time() + 5
    while app.state.sim.t < 0.2 and time.time() < deadline:
        time.sleep(0.02)
    app.ui.sim.press("Pause")
    t = app.state.sim.t
    assert 0.2 <= t
    time.sleep(0.1)
    assert app.state.sim.t == t
    app.ui.sim.press("Step")
    assert app.state.sim.t == pytest.approx(t + app.state.task.dt)
    app.ui.sim.press("Reset")
    assert app.state.sim.t == 0.0 and app.state.sim.n == 0


class _Clock:
    """A wall clock the test moves: the loop's schedule follows it, whatever the machine's load."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def _wait_until(predicate, what, limit=60.0):
    """Wait on state (polling); the limit is only a backstop for a hung loop."""
    end = time.monotonic() + limit
    while not predicate():
        assert time.monotonic() < end, f"never: {what}"
        time.sleep(0.005)


def test_background_loop_paces_simulated_time_by_the_clock(make_app):
    """The loop steps until t_sim = t_anchor + speed * (clock - clock_anchor), and no further: it is
    paced, not run as fast as possible; each round of steps draws a scene frame. With a clock the test
    moves, this is checked exactly, on a loaded machine too (no wall-clock bound)."""
    app = make_app()
    clock = app.loop.clock = _Clock()
    app.start()
    app.ui.sim.speed.value = 2.0
    _wait_until(lambda: app.state.speed == 2.0, "speed 2")  # the widget's callback runs on viser's thread
    app.ui.sim.press("Play")
    _wait_until(lambda: app.state.playing and app.loop.anchor is not None, "playing")
    dt = app.state.task.dt

    def scheduled():
        wall, t = app.loop.anchor  # a late callback may re-anchor: the schedule counts from the last anchor
        return t + 2.0 * (clock.now - wall)

    frames0 = app.scene.updates
    for _ in range(3):
        clock.now += 0.05  # 50 ms of "wall time": 100 ms of sim at speed 2
        _wait_until(lambda: app.state.sim.t >= scheduled() - 0.5 * dt, "t_sim reaches the schedule")
        time.sleep(0.05)  # the clock stands still: the loop must not run on
        assert app.state.sim.t <= scheduled() + 0.5 * dt
    assert app.state.sim.t >= 0.1 - 0.5 * dt and app.scene.updates > frames0  # it moved, and drew frames
    app.ui.sim.press("Pause")


def test_scene_draws_robot_objects_features_constraints_and_forces(make_app):
    app = make_app()
    sc = app.scene
    assert len(sc.robot_nodes) == 11  # the Panda's visual meshes
    assert set(sc.object_nodes) == {"plane_a", "plane_b", "tool"}
    assert set(sc.feature_nodes) == {"f1a", "f1b", "f2a", "f2b"}
    assert set(sc.lines) == {"contact_a", "contact_b", "perpendicular", "along_seam_b"}
    assert set(sc.arrows) == {"contact_a", "contact_b"}
    # the hand's mesh sits where Pinocchio puts the hand frame
    piece, h = next(n for n in sc.robot_nodes if n[0].frame == "panda/panda_hand")
    model = app.state.task.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, app.state.sim.q)
    assert np.allclose(h.position, (data.oMf[model.getFrameId("panda/panda_hand")] * piece.offset).translation)
    # the finger meshes hang below the hand (on the hand side of the tcp), not above it
    finger = next(n for n in sc.robot_nodes if n[0].frame == "panda/panda_leftfinger")
    assert finger[1].position[2] < h.position[2]


def test_adding_a_robot_and_locking_joints(make_app):
    app = make_app(file=None)
    press_new_empty(app)
    app.ui.robots.catalog.value = "ur5"
    press(app.ui.robots.add)
    assert [r.name for r in app.state.spec.robots] == ["ur5"]
    assert len(app.scene.robot_nodes) > 0 and app.state.task.model.nq == 6
    app.ui.robots.joint_locks["wrist_3_joint"].value = True
    assert app.state.spec.robots[0].locked_joints == ["wrist_3_joint"] and app.state.task.model.nq == 5
    app.ui.robots.joint_sliders["shoulder_lift_joint"].value = -1.0
    assert app.state.spec.robots[0].initial_q == {"shoulder_lift_joint": -1.0}
    meshes = [h for _, h in app.scene.robot_nodes]
    app.ui.robots.base_pose.xyz.value = (0.5, 0.0, 0.0)
    base = next(n for n in app.scene.robot_nodes if n[0].frame == "ur5/base_link")
    assert np.allclose(base[1].position, (0.5, 0.0, 0.0))  # the base mesh moves with the base pose
    assert [h for _, h in app.scene.robot_nodes] == meshes  # moved, not re-sent
    app.ui.robots.joint_locks["wrist_3_joint"].value = False
    assert app.state.spec.robots[0].locked_joints == []


def test_changing_dt_restarts_time_instead_of_jumping(make_app):
    app = make_app()
    for _ in range(10):
        app.step_once()
    app.ui.settings.dt.value = 0.002
    assert app.state.spec.control.dt == 0.002 and app.state.sim.t == 0.0
    app.step_once()
    assert app.state.sim.t == pytest.approx(0.002)


def test_error_colours_go_from_green_to_red():
    assert error_color(0.0) == (0, 190, 40)
    assert error_color(1.0) == (255, 0, 40)
    assert error_color(5.0) == error_color(1.0)


def test_every_library_task_opens_as_a_template_and_runs(make_app):
    app = make_app()
    templates = [t for t in app.ui.task.template.options if t != EMPTY_TEMPLATE]
    assert "seam_following.json" in templates and len(templates) == len(list(LIBRARY.glob("*.json")))
    for name in templates:
        app.ui.task.template.value = name
        press(app.ui.task.new)
        assert app.state.filename is None and not app.ui.sim.message.content.startswith("**⛔"), name
        assert app.state.spec == load_task(LIBRARY / name)
        assert len(app.scene.robot_nodes) > 0, name
        assert set(app.scene.object_nodes) == {o.name for o in app.state.spec.objects}, name
        for _ in range(20):
            app.step_once()
        assert app.state.sim.n == 20 and "solver" in app.ui.sim.status.content, name


def test_every_field_of_the_task_model_has_a_widget(make_app):
    """The issue: 'every field of the task model can be edited here'. A new
    field in solver.spec without a widget fails this test."""
    from taskspec.solver import model as S

    app = make_app()
    bound = {f.what for f in app.ui.binder.fields}
    for section, model in (("control", S.ControlSpec), ("posture", S.PostureSpec),
                           ("simulation.force_sensor", S.ForceSensorSim)):
        for field in model.model_fields:
            assert f"{section}.{field}" in bound, f"no widget for {section}.{field}"
    r, o, f, c = app.ui.robots, app.ui.objects, app.ui.features, app.ui.constraints
    ph, tr, sn = app.ui.phases.phases, app.ui.phases.transitions, app.ui.sensing
    widgets = {
        S.TaskSpec: {"format": None, "name": app.ui.task.name, "description": app.ui.task.description, "robots": r.add,
                     "objects": o.add, "features": f.add, "constraints": c.add, "posture": app.ui.settings.posture,
                     "control": app.ui.settings.control, "simulation": c.k_real,
                     "phases": ph.add, "transitions": tr.add, "sensors": sn.sensors.add,
                     "uncertainties": sn.uncertainties.add, "estimators": sn.estimators.add,
                     **app.ui.settings.unpanelled},  # what the model gains: a JSON editor each
        S.Phase: {"name": ph.rename, "description": ph.description, "initial": ph.initial, "constraints": ph.all_active,
                  "overrides": ph.override, "blend": ph.blend, "final": ph.end, "error": ph.end, "message": ph.message},
        S.Transition: {"from_": tr.from_, "to": tr.to, "when": tr.monitor, "name": tr.name},
        S.RobotSpec: {"name": r.rename, "source": r.source, "base": r.base, "mount": r.mount,
                      "base_pose": r.base_pose, "reference": r.reference, "initial_q": r.joint_sliders,
                      "locked_joints": r.joint_locks, **r.extra},
        S.ObjectSpec: {"name": o.rename, "parent": o.parent, "pose": o.pose, "shape": o.shape, "color": o.color,
                       **o.extra},
        S.FeatureSpec: {"name": f.rename, "object": f.object, "pose": f.pose, **f.extra},
        S.ConstraintSpec: {"name": c.rename, "f1": c.f1, "f2": c.f2, "chart": c.chart, "coords": c.coords,
                           "kind": c.kind_,
                           "relation": c.relation, "target": c.ptype, "lower": c.slot, "upper": c.slot,
                           "gain": c.gain, "gain_d": c.gain_d, "weight": c.weight, "priority": c.priority,
                           "max_rate": c.max_rate, "force": c.stiffness, "enabled": c.enabled, **c.extra},
        S.ForceSpec: {"stiffness": c.stiffness, "sign": c.sign, "damping": c.damping, "frame": c.force_frame},
        S.ContactSim: {"stiffness": c.k_real, "damping": c.c_real, "offset": c.surface, "opening": c.opening,
                       "matrix": c.k_matrix},
        S.Opening: {"center": c.opening, "radius": c.opening},
        S.Box: {"type": o.shape, "size": o.size3}, S.Plane: {"type": o.shape, "size": o.size2},
        S.Cylinder: {"type": o.shape, "radius": o.radius, "length": o.length},
        S.Sphere: {"type": o.shape, "radius": o.radius},
        S.Mesh: {"type": o.shape, "file": o.mesh_file, "scale": o.mesh_scale},
        S.Constant: {"type": c.ptype, "value": c.p["value"]},
        S.Ramp: {"type": c.ptype, **{k: c.p[k] for k in ("start", "end", "t0", "duration")}},
        S.Sine: {"type": c.ptype, **{k: c.p[k] for k in ("offset", "amplitude", "period", "phase", "t0", "t1")}},
        S.Waypoints: {"type": c.ptype, "times": c.p["times"], "values": c.p["values"]},
    }
    # fields the model gained after the panels were written get a JSON editor each; at most a few
    assert sum(len(p.extra) for p in (r, o, f, c)) + len(app.ui.settings.unpanelled) <= 10
    for model, fields in widgets.items():
        assert set(model.model_fields) == set(fields), f"{model.__name__}: fields without a widget"
        assert all(v is not None for k, v in fields.items() if k != "format")


# ---------------------------------------------------------------------- core v2: charts, errors, the API only


def test_chart_dropdown_rebuilds_coordinates_and_a_cylindrical_constraint_saves_and_runs(make_app):
    app = make_app()
    cp = app.ui.constraints
    assert set(cp.chart.options) == set(CHARTS) and cp.chart.options[0] == "pose"
    press(cp.add)
    assert cp.selected == "constraint" and cp.chart.value == "pose"
    assert list(cp.coords) == list(CHARTS["pose"].coords)
    pose_boxes = list(cp.coords.values())
    cp.f1.value, cp.f2.value = "f1a", "f2a"
    cp.weight.value = "1, 2, 3"  # per-coordinate: dropped (to its first entry) when the chart changes
    cp.priority.value = 2
    assert app.state.spec.constraints[-1].weight == [1.0, 2.0, 3.0]

    cp.chart.value = "cylindrical"
    chart = CHARTS["cylindrical"]
    c = app.state.spec.constraints[-1]
    assert (c.chart, c.coords, c.weight) == ("cylindrical", ["r"], 1.0)  # the chart's first coordinate
    assert list(cp.coords) == ["r", "theta", "z"]  # rebuilt: the chart's coordinates, with its descriptions
    assert [cp.coords[x].hint for x in chart.coords] == [chart.descriptions[x] for x in chart.coords]
    assert all(h._impl.removed for h in pose_boxes) and not any(h._impl.removed for h in cp.coords.values())
    assert [cp.coords[x].value for x in chart.coords] == [True, False, False]
    cp.coords["theta"].value = True
    cp.coords["r"].value = False
    cp.relation.value = "<="
    cp.p["value"].value = "3.0"
    c = app.state.spec.constraints[-1]
    assert (c.coords, c.relation, c.target.value) == (["theta"], "<=", 3.0)
    assert "refused" not in message(app)

    app.ui.constraints.choose("contact_a")  # another constraint: the pose chart's boxes again
    assert list(cp.coords) == list(CHARTS["pose"].coords) and cp.coords["z"].value and not cp.coords["x"].value
    cp.choose("constraint")
    assert list(cp.coords) == ["r", "theta", "z"] and cp.coords["theta"].value

    app.ui.task.save_name.value = "cyl.json"
    press(app.ui.task.save_as)
    path = app.state.folder / "cyl.json"
    assert '"chart": "cylindrical"' in path.read_text()
    assert '"chart": "pose"' not in path.read_text()  # the default is not written
    spec = load_task(path)
    assert spec == app.state.spec and spec.constraints[-1].chart == "cylindrical"
    log = simulate(spec, duration=0.3)
    assert log["constraint/z"].shape == (300, 1) and np.all(np.isfinite(log["constraint/z"]))
    assert not np.any(log["solver/status"] == Status.ERROR)
    for _ in range(20):
        app.step_once()
    assert app.state.last.status != Status.ERROR and "simulation stopped" not in message(app)

    cp.chart.value = "pose"  # and back
    assert app.state.spec.constraints[-1].coords == ["x"] and list(cp.coords) == list(CHARTS["pose"].coords)


def _line_color(app, name: str) -> tuple[int, ...]:
    return tuple(int(v) for v in np.asarray(app.scene.lines[name].colors).reshape(-1, 3)[0])


def test_line_colour_and_geometry_come_from_the_tick_record(make_app):
    app = make_app()
    sc, st = app.scene, app.state
    task = st.task
    # before the first tick: lines at the simulation's feature poses, grey
    poses = st.sim.feature_poses()
    c = task.constraint("perpendicular")
    assert np.allclose(sc.lines[c.name].points, [[poses[c.f1][1], poses[c.f2][1]]])
    assert _line_color(app, c.name) == (128, 128, 128)
    for _ in range(5):
        app.step_once()
    rec = st.last
    assert np.allclose(sc.lines[c.name].points, [[rec.feature_p[c.f1], rec.feature_p[c.f2]]])

    def shown_with(name, rows_error):
        err = np.zeros_like(rec.error)
        err[task.constraint(name).rows] = rows_error
        st.last = dataclasses.replace(rec, error=err)
        sc.update(force=True)
        return _line_color(app, name)

    # 0.05 rad is half of the angle tolerance, 5 mm half of the position one; any row counts
    assert shown_with("perpendicular", [0.0, -0.05]) == error_color(0.5)
    assert shown_with("perpendicular", [0.0, 0.0]) == error_color(0.0)
    assert shown_with("perpendicular", [0.2, 0.0]) == error_color(1.0)
    seam = task.constraint("along_seam_b")
    assert not seam.any_angular and shown_with("along_seam_b", [0.005] * len(seam.coords)) == error_color(0.5)
    # force rows: relative to the desired force (at least 1 N): 0.1 N off at F_d = 0 is 50 % of the 20 %
    fc = task.constraint("contact_a")
    assert np.all(rec.F_d[fc.force_slice] == 0.0)
    assert shown_with("contact_a", [0.1]) == error_color(0.5)

    # the force arrow lies along f1's z axis (the constrained coordinate) at f2
    F = np.zeros_like(rec.F)
    F[fc.force_slice] = 20.0
    st.last = dataclasses.replace(rec, F=F)
    sc.update(force=True)
    arrow = sc.arrows["contact_a"]
    (start, end), = np.asarray(arrow.points)
    assert arrow.visible and np.allclose(start, rec.feature_p[fc.f2])
    axis = rec.feature_R[fc.f1][:, 2]
    assert np.linalg.norm(end - start) > 0.01
    assert np.allclose(np.cross((end - start) / np.linalg.norm(end - start), axis), 0.0, atol=1e-6)  # float32


def test_status_line_speaks_status_and_flags(make_app):
    app = make_app()
    app.step_once()
    rec = app.state.last
    app.state.take_tick_stats()
    app.state.last = dataclasses.replace(rec, status=Status.RELAXED, flags=Flag.LIMIT | Flag.QP)
    text = app.ui.sim.status_text()
    # a bound merely touched (no joint is held back: diagnostics name none) is not a warning
    assert "solver relaxed" in text and "joint limit" not in text and "qp" not in text.split("⚠")[1]
    app.state.last = dataclasses.replace(rec, status=Status.OPTIMAL, flags=Flag.QP)
    assert "no warnings" in app.ui.sim.status_text()


def test_the_gui_uses_only_the_core_api():
    """app/ imports the core through its public surfaces only (taskspec.solver, .model, .inspect:
    each name one they export), and computes no kinematics of its own."""
    from taskspec.solver import inspect as ts_inspect, model as ts_model

    surfaces = {"taskspec.solver": api.__all__, "taskspec.solver.model": ts_model.__all__,
                "taskspec.solver.inspect": ts_inspect.__all__}
    app_dir = ROOT / "app"
    sources = sorted(app_dir.rglob("*.py"))
    assert len(sources) > 10 and not (app_dir / "history.py").exists()
    for path in sources:
        text = path.read_text()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("taskspec.solver"):
                assert node.module in surfaces, f"{path}: {node.module}"
                for alias in node.names:
                    assert alias.name in surfaces[node.module], f"{path}: {alias.name}"
            elif isinstance(node, ast.ImportFrom) and node.level > 0:
                assert not (node.module or "").startswith("solver"), f"{path}: relative import of the core"
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    assert not alias.name.startswith("taskspec.solver.") or alias.name in surfaces, \
                        f"{path}: import {alias.name}"
        assert not re.search(r"taskspec\.solver\.(?!(api|model|inspect)\b)\w", text), f"{path} names a core module"
        for word in ("framesForwardKinematics", "oMi", "R_off", "p_off", "lowerPositionLimit"):
            assert word not in text, f"{path} computes {word} itself"


def test_a_contact_opening_is_typed_as_x_y_r_and_a_bad_one_is_refused_and_reverted(make_app):
    """simulation.contacts.<c>.opening from the constraints panel: 'x y r' sets
    it, an empty field removes it (and the contacts entry with it), and a bad
    value is refused with the reason and the field reverted."""
    app = make_app()
    c = app.ui.constraints
    c.choose("contact_a")
    assert c.opening.visible and c.opening.value == ""
    c.opening.value = "0.01 -0.02 0.003"
    op = app.state.spec.simulation.contacts["contact_a"].opening
    assert tuple(op.center) == (0.01, -0.02) and op.radius == 0.003
    c.opening.value = "0.01 0.003"  # two numbers: refused, reverted when the typing stops
    assert "3 numbers" in app.ui.binder.errors()["contact opening"]
    app.ui.binder.tick(time.monotonic() + 2.0)
    assert c.opening.value == "0.01 -0.02 0.003"
    c.opening.value = "0 0 -1"  # a negative radius: the schema's reason, with its JSON path
    assert "simulation.contacts.contact_a.opening.radius" in app.ui.binder.errors()["contact opening"]
    assert app.state.spec.simulation.contacts["contact_a"].opening.radius == 0.003
    c.opening.value = ""
    assert "contact_a" not in app.state.spec.simulation.contacts
    c.choose("perpendicular")
    assert not c.opening.visible


def test_renaming_a_constraint_renames_it_in_the_phases_and_the_monitors(make_app):
    """The phased seam: contact_a is in the approach's overrides and in three
    monitors (two force thresholds, one error_below). Renamed in the panel,
    every reference follows, the task stays valid and runs the same."""
    app = make_app(ROOT / "saved_tasks" / "seam_following.json")
    c = app.ui.constraints
    c.choose("contact_a")
    c.new_name.value = "vertex_a"
    press(c.rename)
    spec = app.state.spec
    assert [x.name for x in spec.constraints].count("vertex_a") == 1
    assert "vertex_a" in spec.phases[0].overrides and "contact_a" not in spec.phases[0].overrides
    text = app.state.spec.model_dump_json()
    assert "contact_a" not in text
    assert text.count('"vertex_a/F"') == 2 and text.count('"constraint":"vertex_a"') == 1
    # removing it: out of the phases' overrides, but the monitors still name it: refused, with the path
    before = app.state.spec
    press(c.remove)
    assert app.state.spec == before and "transitions[0].when.of[0].signal" in message(app)


def test_a_compliant_contacts_matrix_is_edited_in_the_panel_and_a_bad_one_refused(make_app):
    """kind 'compliant': the stiffness field shows the mount's matrix row by row ('a, b; c, d'), an edit
    changes the task, an asymmetric matrix is refused with the reason and the task is left as it was."""
    app = make_app(ROOT / "saved_tasks" / "compliant_wrist.json")
    cp = app.ui.constraints
    cp.choose("press")
    assert cp.stiffness.visible and cp.force_frame.visible and cp.k_matrix.visible and not cp.k_real.visible
    assert cp.force_frame.value == "f2"
    rows = [[float(x) for x in r.split(",")] for r in cp.stiffness.value.split(";")]
    K = app.state.spec.constraints[1].force.stiffness
    assert rows == K
    new = [list(r) for r in K]
    new[2][2] = 6000.0
    cp.stiffness.value = "; ".join(", ".join(repr(x) for x in r) for r in new)
    assert app.state.spec.constraints[1].force.stiffness[2][2] == 6000.0
    before = app.state.spec
    bad = [list(r) for r in new]
    bad[0][4] = 999.0
    cp.stiffness.value = "; ".join(", ".join(repr(x) for x in r) for r in bad)
    assert app.state.spec == before
    assert "symmetric" in (app.state.last_error or "")
    cp.kind_.value = "force"  # back to a force row per coordinate: the matrix's diagonal at the coordinates
    f = app.state.spec.constraints[1].force
    assert f.stiffness == [6000.0, K[4][4], K[5][5]] and f.frame == "coords"  # z, beta, gamma of x y z alpha beta gamma


def test_the_compliant_wrist_runs_in_the_gui_to_its_final_phase(make_app):
    """The GUI's own simulation of the compliant contact: the phases to 'done', the wrench in the live table
    and a frame of the scene and the panels drawn on the way (the contact's forces, the plots)."""
    from taskspec.app.panels.constraints import live_rows

    app = make_app(ROOT / "saved_tasks" / "compliant_wrist.json")
    st = app.state
    last = None
    for k in range(9000):
        rec = st.step()
        if rec is None:  # the run ended in its final phase
            break
        last = rec
        if k % 1500 == 0:
            app._frame()
    assert st.sim.phases.finished is not None and st.sim.phases.finished[0] == "success", st.sim.phases.finished
    app._frame()
    assert abs(last.F_true[0] - 10.0) < 0.2
    rows = {r[0]: r for r in live_rows(st.task, last)}
    assert [rows[f"press.{x} (force)"][4] for x in ("z", "beta", "gamma")] == ["N", "N m", "N m"]
    assert float(rows["press.z (force)"][1]) == pytest.approx(10.0, abs=0.2)
