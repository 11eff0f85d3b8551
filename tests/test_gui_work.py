"""The GUI without a browser, issue 9's "no work lost" and issue 10's
authoring and status items: refused edits reverted with the reason next to
the field in every tab, confirmation before discarding or overwriting, file
modes and names, undo/redo (drags included), the duration pause after a
Reset, per-tab selection, gizmos on the selection, clicks in the scene, one
step "feature on this link" and "constraint between the selected features",
the live table, warnings that name their joint or constraint, unreachable
targets, the specification analysis, the camera framing, the plots' y axis,
the JSON view.

Tabs are sessions attached to the server's own GUI (``app.attach()``): each
has its own handles, as a browser tab has its own ``client.gui``."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
import viser
from viser._scene_handles import TransformControlsEvent

from conftest import press
from taskspec.app import TaskspecApp
from taskspec.app.diagnostics import Stall, stalled_rows
from taskspec.app.panels.constraints import coordinate_choices, live_rows
from taskspec.app.panels.features import add_feature_on_link, link_object_name
from taskspec.app.panels.plots import label_width
from taskspec.app.camera import framing, project
from taskspec.app.simloop import SimLoop
from taskspec.app.document import EMPTY_TEMPLATE, UNDO_STEPS, check_file_name
from taskspec.solver.spec.taskfile import process_umask
from taskspec.solver.api import dumps, load_task, parse_task

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = ROOT / "saved_tasks"






def message(ui) -> str:
    return ui.sim.message.content


class Event:
    """A click event as viser gives it (client_id None: the test's tab)."""

    client_id = None


def drag(ui, kind: str, name: str, positions, *, start=True, end=True) -> None:
    g = (ui.tab_scene.object_gizmos if kind == "object" else ui.tab_scene.feature_gizmos)[name]
    cb = ui.tab_scene.gizmo_callbacks[(kind, name)]
    if start:
        cb(TransformControlsEvent(client=None, client_id=None, target=g, phase="start"))
    for p in positions:
        g.position = p
        cb(TransformControlsEvent(client=None, client_id=None, target=g, phase="update"))
    if end:
        cb(TransformControlsEvent(client=None, client_id=None, target=g, phase="end"))


def new_empty(ui) -> None:
    ui.task.template.value = EMPTY_TEMPLATE
    press(ui.task.new)
    if ui.modal is not None and not ui.modal.closed:
        press(ui.modal_buttons["Discard"])


# ---------------------------------------------------------------------- refusals


def test_a_refused_edit_is_reverted_in_the_widget_with_the_reason_below_it_in_every_tab(make_app):
    app = make_app()
    a, b = app.ui, app.attach()  # two tabs
    st = app.state
    for ui in (a, b):
        ui.constraints.choose("along_seam_b")
    a.constraints.ptype.value = "sine"
    a.constraints.p["period"].value = 4.0
    period = st.spec.constraints[3].target.period
    assert period == 4.0 and b.constraints.p["period"].value == 4.0
    before = st.spec
    a.constraints.p["period"].value = 0.0  # typed: refused, the reason right below the field
    assert st.spec == before
    assert "constraints[3].target.period" in a.binder.errors()["profile period"]
    assert not b.binder.errors() and b.constraints.p["period"].value == period  # the other tab never saw it
    assert a.constraints.p["period"].value == 0.0  # typing goes on: reverted only when it stops
    a.binder.tick(time.monotonic() + 2.0)
    assert a.constraints.p["period"].value == period
    a.constraints.p["period"].value = 5.0  # a good edit: taken, and the note goes
    assert st.spec.constraints[3].target.period == 5.0 and not a.binder.errors()
    assert b.constraints.p["period"].value == 5.0  # every tab shows the task

    # a choice (dropdown) is reverted at once
    a.features.choose("f2a")
    a.features.object.value = "plane_a"  # f2a is on the tool; features on a plane... the edit is valid
    assert st.spec.features[2].object == "plane_a"
    a.objects.choose("tool")
    press(a.objects.remove)  # refused: f2b still uses it; said in this tab only
    assert "tool" in [o.name for o in st.spec.objects]
    assert "refused" in message(a) and "refused" not in message(b)


def test_an_empty_task_name_or_a_file_name_that_is_only_an_extension_is_refused(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    ui.task.name.value = ""
    assert st.spec.name == "seam_following" and "needs a name" in ui.binder.errors()["task name"]
    ui.binder.tick(time.monotonic() + 2.0)
    assert ui.task.name.value == "seam_following"
    for name in (".json", "", " ", ".hidden.json"):
        ui.task.save_name.value = name
        press(ui.task.save_as)
        assert "not saved" in message(ui), name
    assert not list(st.folder.glob("*.json")) if st.folder.exists() else True
    assert check_file_name("a.json") is None and check_file_name("a") is None


# ---------------------------------------------------------------------- files: ask before losing work


def test_new_and_open_ask_before_discarding_unsaved_changes(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    ui.task.save_name.value = "mine.json"
    press(ui.task.save_as)
    assert not st.dirty
    new_empty(ui)  # nothing unsaved: no question
    assert ui.modal is None and st.spec.robots == []
    ui.task.open_file.value = "mine.json"
    press(ui.task.open)
    assert ui.modal is None and st.filename == "mine.json"

    ui.constraints.choose("perpendicular")
    ui.constraints.gain.value = 3.0
    edited = st.spec
    ui.task.template.value = EMPTY_TEMPLATE
    press(ui.task.new)
    assert ui.modal is not None and not ui.modal.closed and set(ui.modal_buttons) == {"Discard", "Cancel"}
    press(ui.modal_buttons["Cancel"])
    assert ui.modal.closed and st.spec == edited and st.dirty and "cancelled" in message(ui)
    press(ui.task.open)
    press(ui.modal_buttons["Cancel"])
    assert st.spec == edited
    press(ui.task.open)
    press(ui.modal_buttons["Discard"])
    assert st.spec == load_task(st.folder / "mine.json") and not st.dirty


def test_save_as_over_an_existing_file_asks_and_saved_files_are_readable_by_others(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    st.folder.mkdir(parents=True, exist_ok=True)
    other = st.folder / "other.json"
    other.write_text("not mine\n")
    ui.task.save_name.value = "other.json"
    press(ui.task.save_as)
    assert set(ui.modal_buttons) == {"Overwrite", "Cancel"}
    press(ui.modal_buttons["Cancel"])
    assert other.read_text() == "not mine\n"
    press(ui.task.save_as)
    press(ui.modal_buttons["Overwrite"])
    assert load_task(other) == st.spec and st.filename == "other.json"
    assert other.stat().st_mode & 0o777 == 0o666 & ~process_umask()  # 0644 under umask 022, not mkstemp's 0600
    ui.constraints.choose("perpendicular")
    ui.constraints.gain.value = 4.0
    press(ui.task.save)  # Save writes the file it has: no question
    assert ui.modal.closed and load_task(other).constraints[2].gain == 4.0


# ---------------------------------------------------------------------- undo, redo


@pytest.mark.slow
def test_undo_and_redo_every_edit_a_drag_is_one_step_and_at_least_100_steps(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    original = st.spec
    ui.constraints.choose("perpendicular")
    ui.constraints.gain.value = 7.0
    ui.objects.choose("plane_a")
    drag(ui, "object", "plane_a", [(0.30 + 0.01 * k, 0.0, 0.41) for k in range(1, 6)])
    assert st.spec.objects[0].pose.xyz == (0.35, 0.0, 0.41)
    assert len(st.undo_stack) == 2  # the gain, and the whole drag
    ui.sim.press("Undo")
    assert st.spec.objects[0].pose.xyz == (0.3, 0.0, 0.41) and st.spec.constraints[2].gain == 7.0
    ui.sim.press("Undo")
    assert st.spec == original and not st.dirty
    ui.sim.press("Redo")
    ui.sim.press("Redo")
    assert st.spec.objects[0].pose.xyz == (0.35, 0.0, 0.41)
    assert ui.objects.pose.xyz.value == (0.35, 0.0, 0.41)  # the panels follow
    ui.sim.press("Redo")
    assert "nothing to redo" in message(ui)

    # keystrokes into one field are one step; 150 separate edits can all be undone back to 100+
    ui.task.description.value = "a"
    ui.task.description.value = "ab"
    assert st.undo_stack[-1][1] == "task description" and len(st.undo_stack) == 3
    for k in range(150):
        st.edit(f"gain {k}", lambda d, k=k: d["constraints"][2].__setitem__("gain", 1.0 + k))
    assert len(st.undo_stack) == min(153, UNDO_STEPS) >= 100
    for _ in range(100):
        assert st.undo()
    assert st.spec.constraints[2].gain == 50.0
    # Ctrl-Z / Ctrl-Shift-Z: commands with those hotkeys, in every tab
    assert (ui.undo_command.hotkey, ui.undo_command.modifier) == ("Z", "cmd/ctrl")
    assert (ui.redo_command.hotkey, ui.redo_command.modifier) == ("Z", "cmd/ctrl+shift")


def test_a_drag_that_never_moved_changes_nothing_not_even_the_selection(make_app):
    """A right-button press on a gizmo (the page turns it into a camera pan) reaches the server as a
    drag start and end without an update."""
    app = make_app()
    ui, st = app.ui, app.state
    ui.objects.choose("plane_a")
    ui.features.choose("f1a")
    ui.tab_scene.set_all_gizmos(True)
    before = st.spec
    drag(ui, "object", "plane_b", [])
    assert st.spec == before and not st.undo_stack
    assert ui.tab_scene.selection == ("feature", "f1a") and ui.objects.selected == "plane_a"


def test_an_undo_between_a_drags_updates_and_its_late_end_holds(make_app):
    """The page sends a drag's end after its updates; an undo that lands between them is not
    redone by the end, and the gizmo goes back with the task."""
    app = make_app()
    ui, st = app.ui, app.state
    ui.objects.choose("plane_a")
    before = st.spec
    drag(ui, "object", "plane_a", [(0.36, 0.0, 0.41)], end=False)
    assert st.spec.objects[0].pose.xyz == (0.36, 0.0, 0.41)
    ui.sim.press("Undo")
    assert st.spec == before
    drag(ui, "object", "plane_a", [], start=False)  # the end, its handle still where the drag left it
    assert st.spec == before and not st.undo_stack and len(st.redo_stack) == 1
    assert tuple(ui.tab_scene.object_gizmos["plane_a"].position) == pytest.approx(before.objects[0].pose.xyz)


# ---------------------------------------------------------------------- the simulation loop


def test_the_run_pauses_at_control_duration_again_after_reset_and_play(make_app):
    app = make_app()
    st = app.state
    st.edit("duration", lambda d: d["control"].__setitem__("duration", 0.05))
    loop = SimLoop(st)

    def play_until_paused():
        st.set_playing(True)
        for _ in range(200):
            if not st.playing:
                break
            loop._step_until(10.0)
        return st.sim.t

    assert play_until_paused() == pytest.approx(0.05, abs=1e-9)
    assert "paused at control.duration" in st.message.text
    st.set_playing(True)  # Play again runs on past it
    for _ in range(5):
        loop._step_until(10.0)
    assert st.playing and st.sim.t > 0.05
    st.reset()
    assert play_until_paused() == pytest.approx(0.05, abs=1e-9)  # the bug: this ran on


def test_the_status_never_says_0_00x_real_time_while_the_rate_is_unknown(make_app):
    app = make_app()
    ui = app.ui
    app.loop.rate = None
    app.state.set_playing(True)
    text = ui.sim.status_text()
    assert "0.00x" not in text and "running at 1x" in text
    app.loop.rate = 0.998
    assert "running, 1.00x real time" in ui.sim.status_text()


def test_old_messages_are_cleared(make_app):
    app = make_app()
    ui = app.ui
    app.state.say("hello", origin=ui)
    ui.sim.show_message()
    assert message(ui) == "hello"
    ui.sim.show_message(now=time.monotonic() + 60)
    assert message(ui) == "&nbsp;"


# ---------------------------------------------------------------------- tabs, selection, gizmos, clicks


def test_each_tab_has_its_own_selection_and_gizmos_the_task_is_shared(make_app):
    app = make_app()
    a, b = app.ui, app.attach()
    a.features.choose("f1a")
    b.features.choose("f2b")
    assert a.features.selected == "f1a" and b.features.selected == "f2b"
    assert set(a.tab_scene.feature_gizmos) == {"f1a"} and not a.tab_scene.object_gizmos
    assert set(b.tab_scene.feature_gizmos) == {"f2b"}
    a.objects.choose("plane_b")
    assert set(a.tab_scene.object_gizmos) == {"plane_b"} and not a.tab_scene.feature_gizmos
    a.tab_scene.set_all_gizmos(True)
    assert len(a.tab_scene.gizmos) == 7 and len(b.tab_scene.gizmos) == 1
    a.view.toggles["gizmos"].value = False
    assert not a.tab_scene.gizmos
    for key in ("labels", "frames", "lines", "forces", "ghosts", "ellipsoids", "rays", "collision"):
        a.view.toggles[key].value = False
        assert not a.tab_scene.roots[key].visible  # (a browser tab's roots are its own: client-scoped)
    assert {h.name for h in a.tab_scene.roots.values()} == {"/labels", "/frames", "/lines", "/forces", "/ghosts",
                                                            "/ellipsoids", "/rays", "/collision", "/robot_collision"}
    assert all(n.name.startswith("/frames/") for n in app.scene.feature_nodes.values())
    # an edit in one tab shows in the other
    a.constraints.choose("perpendicular")
    b.constraints.choose("perpendicular")
    a.constraints.gain.value = 2.5
    assert b.constraints.gain.value == 2.5


def test_clicking_the_scene_selects_objects_features_and_robot_links(make_app):
    app = make_app()
    ui, sc = app.ui, app.scene
    sc.click_callbacks[("feature", "f2b")](Event())
    assert ui.features.selected == "f2b" and ui.tab_scene.selection == ("feature", "f2b")
    sc.click_callbacks[("object", "plane_b")](Event())
    assert ui.objects.selected == "plane_b" and ui.tab_scene.selection == ("object", "plane_b")
    sc.click_callbacks[("link", "panda/panda_link4")](Event())
    assert ui.features.link.value == "panda/panda_link4" and ui.robots.selected == "panda"
    assert "Add feature on this link" in message(ui)
    assert {k for k, _ in sc.click_callbacks} == {"link", "object", "feature"}


# ---------------------------------------------------------------------- authoring in one step


def test_add_feature_on_this_link_creates_the_object_it_needs_in_one_undo_step(make_app):
    app = make_app(file=None)
    ui, st = app.ui, app.state
    new_empty(ui)
    press(ui.robots.add)
    app.scene.click_callbacks[("link", "panda/panda_hand")](Event())
    press(ui.features.add_on_link)
    assert [(o.name, o.parent) for o in st.spec.objects] == [("panda_hand", "panda/panda_hand")]
    assert [(f.name, f.object) for f in st.spec.features] == [("panda_hand_f", "panda_hand")]
    assert ui.features.selected == "panda_hand_f" and ui.objects.selected == "panda_hand"
    assert ui.tab_scene.selection == ("feature", "panda_hand_f")
    press(ui.features.add_on_link)  # a second one reuses the object
    assert len(st.spec.objects) == 1 and [f.name for f in st.spec.features] == ["panda_hand_f", "panda_hand_f_2"]
    ui.sim.press("Undo")
    ui.sim.press("Undo")
    assert not st.spec.objects and not st.spec.features
    assert link_object_name("ur5/wrist 3") == "wrist_3"
    d = {"objects": [{"name": "x", "parent": "r/l", "pose": {"xyz": [0.1, 0, 0]}}], "features": []}
    assert add_feature_on_link(d, "r/l") == ("l", "l_f")  # an object off the link's origin is not reused


def test_add_constraint_between_the_selected_features_with_described_coordinates(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    form = ui.new_constraint
    choices = coordinate_choices("pose")
    assert "z: distance along f1's z axis (position of f2's origin) [m]" in choices
    assert choices["x, y, z: position of f2's origin in f1 [m]"] == ["x", "y", "z"]
    assert any("singular" in text for text in coordinate_choices("spherical"))
    app.scene.click_callbacks[("feature", "f1b")](Event())
    app.scene.click_callbacks[("feature", "f2b")](Event())
    assert (form.f1.value, form.f2.value) == ("f1b", "f2b")  # the last two selected
    form.coords.value = "z: distance along f1's z axis (position of f2's origin) [m]"
    form.value.value = "0.1"
    press(form.add)
    c = st.spec.constraints[-1]
    assert (c.f1, c.f2, c.coords, c.relation, c.target.type, c.target.value) == ("f1b", "f2b", ["z"], "=", "constant",
                                                                               0.1)
    assert ui.constraints.selected == c.name
    form.chart.value = "cylindrical"
    assert tuple(form.coords.options) == tuple(coordinate_choices("cylindrical"))
    form.value.value = "not a number"
    press(form.add)
    assert "refused" in message(ui) and len(st.spec.constraints) == 5


def test_the_live_table_shows_value_desired_and_error_with_units(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    for _ in range(30):
        app.step_once()
    rec = st.last
    rows = {r[0]: r for r in live_rows(st.task, rec)}
    assert rows["perpendicular.alpha"][4] == "deg" and rows["along_seam_b.x"][4] == "mm"
    assert rows["contact_a.z (force)"][4] == "N"
    c = st.task.constraint("along_seam_b")
    label, value, desired, error, unit = rows["along_seam_b.x"]
    assert float(value) == pytest.approx(rec.z[c.rows][0] * 1000, abs=1e-3)
    assert float(error) == pytest.approx(rec.error[c.rows][0] * 1000, abs=1e-3)
    assert "| along_seam_b.x |" in ui.live.table.content and "| unit |" in ui.live.table.content


# ---------------------------------------------------------------------- warnings that say what they are about


def test_joint_limit_warnings_name_the_joint_and_only_when_it_holds_the_command_back(make_app):
    fresh = {"format": 1, "name": "fresh", "robots": [{"name": "panda", "source": "example-robot-data:panda"}]}
    app = make_app(file=None)
    ui, st = app.ui, app.state
    st._install(parse_task(fresh), None, "fresh panda", None)
    for _ in range(20):
        app.step_once()
    assert st.last.flags & 1  # the core flags a bound at the fingers' limit...
    assert "joint limit" not in ui.sim.status_text() and "no warnings" in ui.sim.status_text()  # ...not binding
    # the rest posture beyond joint 4's upper limit (-0.0698): the limit holds the posture back
    pushed = dict(fresh, posture={"rest": {"panda/panda_joint4": 0.5}, "gain": 5.0})
    st._install(parse_task(pushed), None, "pushed", None)
    for _ in range(1500):
        st.step()
    app.step_once()
    text = ui.sim.status_text()
    assert "joint limit: panda/panda_joint4 (upper)" in text, text
    assert "finger" not in text


def test_an_unreachable_target_is_reported_with_its_constraint_and_residual(make_app):
    far = {"format": 1, "name": "far", "robots": [{"name": "panda", "source": "example-robot-data:panda",
                                                  "locked_joints": ["panda_finger_joint1", "panda_finger_joint2"]}],
           "objects": [{"name": "hand", "parent": "panda/panda_hand"}, {"name": "goal"}],
           "features": [{"name": "h", "object": "hand"}, {"name": "g", "object": "goal"}],
           "constraints": [{"name": "reach", "f1": "g", "f2": "h", "coords": ["x", "y", "z"],
                            "target": {"type": "constant", "value": [1.5, 0.0, 0.3]}}]}
    app = make_app(file=None)
    ui, st = app.ui, app.state
    st._install(parse_task(far), None, "far", None)
    for _ in range(3000):
        st.step()
    app.step_once()
    stalls = stalled_rows(st.history, st.task)
    assert "x" in [s.coord for s in stalls] and stalls[0].constraint == "reach"
    assert stalls[0].residual < -0.5  # the hand stays more than 50 cm short
    text = ui.sim.status_text()
    assert "reach.x not reached" in text and "solver optimal" in text, text
    assert Stall("c", "alpha", 0.1, "rad").text() == "c.alpha not reached (error stays +5.73 deg)"


def test_stalled_rows_needs_a_whole_window_of_a_still_error():
    class Hist:
        def __init__(self, t, e):
            self.t, self.error, self.count = np.asarray(t), np.asarray(e), len(t)

        def window(self):
            return np.arange(self.count)

    class C:
        name, coords, rows, force_slice = "c", ["x"], slice(0, 1), None

        class chart:
            @staticmethod
            def unit(x):
                return "m"

    class Task:
        constraints = [C]

    t = np.arange(0, 2, 0.01)
    assert stalled_rows(Hist(t, np.full((len(t), 1), 0.2)), Task)  # 20 cm, still for 2 s
    assert not stalled_rows(Hist(t[:50], np.full((50, 1), 0.2)), Task)  # only 0.5 s of history
    assert not stalled_rows(Hist(t, (0.2 * np.exp(-t))[:, None]), Task)  # still converging
    assert not stalled_rows(Hist(t, np.full((len(t), 1), 2e-4)), Task)  # reached


# ---------------------------------------------------------------------- the specification analysis


def test_the_analysis_panel_and_the_status_line_say_which_constraint_conflicts(make_app):
    app = make_app(file=LIBRARY / "conflict_priorities.json")
    ui, st = app.ui, app.state
    for _ in range(200):
        st.step()
    app.step_once()
    a = app.diagnostics.now.analysis
    assert a is not None and a.conflicts, a and a.summary()
    names = {d.constraint for d in a.conflicts}
    text = ui.analysis.text.content
    assert "conflict" in text and all(n in text for n in names) and "free:" in text
    assert "analysis:" in ui.sim.status_text()  # what changed, in the status line
    ui.analysis.enabled.value = False
    assert ui.analysis.text.content == "*analysis off*"
    assert app.diagnostics.elapsed_us < 50_000  # cheap enough for twice a second


# ---------------------------------------------------------------------- camera, plots, JSON


def test_the_camera_framing_shows_every_point_in_the_part_the_panel_leaves_free():
    rng = np.random.default_rng(1)
    for _ in range(5):
        pts = rng.uniform(-0.5, 0.5, (40, 3)) + rng.uniform(-1, 1, 3)
        for aspect in (16 / 10, 4 / 3, 1.0):
            position, look_at = framing(pts, aspect=aspect)
            uv = project(pts, position, look_at, aspect=aspect)
            assert np.all(np.isfinite(uv))
            assert uv[:, 0].min() > 0.0 and uv[:, 0].max() < 0.67 and uv[:, 1].min() > 0 and uv[:, 1].max() < 1
            span = max(uv[:, 0].max() - uv[:, 0].min(), uv[:, 1].max() - uv[:, 1].min())
            assert span > 0.3  # and fills the view, not a speck


def test_the_camera_is_framed_after_new_open_and_add_robot_not_after_a_slider(make_app):
    app = make_app()
    ui = app.ui
    ui.camera_target = None
    new_empty(ui)
    ui.camera_target = None
    press(ui.robots.add)
    assert ui.camera_target is not None  # the tab that added the robot
    position, look_at = ui.camera_target
    pts = app.scene.scene_points()
    assert len(pts) > 50 and np.all(np.isfinite(project(pts, position, look_at)))
    ui.camera_target = None
    ui.robots.joint_sliders["panda_joint2"].value = 0.3
    assert ui.camera_target is None


def test_plot_y_labels_get_the_room_they_need():
    assert label_width(-0.5, 0.5) >= 50
    assert label_width(-1000.25, -999.75) >= 16 + 7.5 * len("-1000.25") - 8
    assert label_width(0.0, 10000.0) > label_width(0.0, 10.0)


def test_the_json_view_is_the_file_save_would_write(make_app):
    app = make_app()
    ui, st = app.ui, app.state
    ui.constraints.choose("perpendicular")
    ui.constraints.gain.value = 6.0
    ui.json.update()
    assert ui.json.text == dumps(st.spec)
    assert json.loads(ui.json.text)["constraints"][2]["gain"] == 6.0
    html = ui.json.html.content
    assert "<textarea readonly" in html and "Copy JSON" in html and "clipboard" in html
    assert "&quot;gain&quot;: 6.0" in html  # escaped: the task's text cannot inject markup


def test_the_page_script_is_installed_once_per_tab(make_app):
    app = make_app()
    html = app.ui.script.content
    assert html.startswith("<img") and "onerror=" in html and "__taskspecPointerFix" in html
    assert os.linesep not in html.split("onerror=")[1]
