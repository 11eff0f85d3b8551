"""One browser tab's GUI: its panels, its selection, its gizmos, its camera.

viser gives every connected tab a GUI and a scene API of its own
(``client.gui``, ``client.scene``); a :class:`Session` builds the whole
control panel there, so what one person selects, types (until it is
accepted), clicks or frames never changes another tab. What every tab
shares is the :class:`AppState` (the task and the simulation) and the
:class:`SharedScene` (robots, objects, frames, lines, arrows).

GUI-free tests build a session on the server's own ``gui`` and ``scene``
(:meth:`TaskspecApp.attach`); a browser's tabs get theirs on connect.
"""

from __future__ import annotations

import time

from .binding import Binder, set_options
from .camera import DEFAULT_ASPECT, DEFAULT_FOV, framing
from .client_js import script_html
from .panels.analysis import AnalysisPanel
from .panels.common import NONE
from .panels.constraints import ConstraintsPanel, LiveTable, NewConstraintForm
from .panels.estimators import SensingStatus
from .panels.features import FeaturesPanel
from .panels.json_view import JsonPanel
from .panels.objects import ObjectsPanel
from .panels.phases import PhaseLine, PhasesPanel
from .panels.plots import PlotsPanel
from .panels.robots import RobotsPanel
from .panels.sensing import SensingPanels
from .panels.settings import SettingsPanel
from .panels.sim import SimPanel
from .panels.task import TaskPanel
from .replay.run import ReplayError
from .panels.template_form import TemplateForm
from .panels.view import ViewPanel
from .scene_tab import TabScene

STATUS_EVERY = 4
"""status line every 4th frame (9.5 Hz at server.SCENE_HZ = 38)"""
PLOTS_EVERY = 8
"""plots, live table and JSON every 8th frame (4.75 Hz)"""


class Session:
    def __init__(self, app, gui, scene_api, client=None):
        self.app = app
        self.state = state = app.state
        self.gui = gui
        self.client = client
        self.client_id = None if client is None else client.client_id
        self.binder = binder = Binder(state, gui, origin=self)
        self.modal = None
        self.modal_buttons: dict[str, object] = {}
        self.modal_text = ("", "")
        """(title, text) of the last question asked (tests read it)"""
        self.picked_features: list[str] = []
        """features selected in this tab, oldest first (the last two are the new constraint's f1, f2)"""
        self.closed = False
        self._frame = 0

        self.script = gui.add_html(script_html())
        self.tab_scene = TabScene(scene_api, app.scene, state, origin=self, on_grab=self._grab,
                                  own_scene=client is not None)
        self.sim = SimPanel(gui, state, binder, rate=lambda: app.loop.rate, diagnostics=app.diagnostics,
                            origin=self, tick_stats=lambda: app.tick_stats)
        self.sensing_status = SensingStatus(gui, state)  # under the status line: an estimator that is not ok
        self.phase_line = PhaseLine(gui, state)  # under the status line: the current phase (tasks with phases)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Task"):
            self.task = TaskPanel(gui, state, binder, confirm=self.confirm)
            self.task.open_run.on_click(lambda _: self.open_run(self.task.run_folder.value))
            self.task.operator_view.on_click(lambda _: app.switch_view(self, operator=True))
            self.template_form = TemplateForm(gui, state, origin=self, unless_unsaved=self.task._unless_unsaved)
        with tabs.add_tab("Robots"):
            self.robots = RobotsPanel(gui, state, binder, self.refresh_all)
        with tabs.add_tab("Objects"):
            self.objects = ObjectsPanel(gui, state, binder, self.refresh_all)
        with tabs.add_tab("Features"):
            self.features = FeaturesPanel(gui, state, binder, self.refresh_all,
                                          current_object=lambda: self._selected(self.objects),
                                          on_added=self._feature_added)
        with tabs.add_tab("Constraints"):
            self.new_constraint = NewConstraintForm(gui, state, binder, on_added=self._constraint_added)
            self.live = LiveTable(gui, state)
            self.constraints = ConstraintsPanel(gui, state, binder, self.refresh_all)
        with tabs.add_tab("Sensing"):
            self.sensing = SensingPanels(gui, state, binder, self.refresh_all, status=self.sensing_status)
        with tabs.add_tab("Phases"):
            self.phases = PhasesPanel(gui, state, binder, self.refresh_all, origin=self)
        with tabs.add_tab("Settings"):
            self.settings = SettingsPanel(gui, binder)
        with tabs.add_tab("Plots"):
            self.plots = PlotsPanel(gui, state)
        with tabs.add_tab("Analysis"):
            self.analysis = AnalysisPanel(gui, app.diagnostics)
        with tabs.add_tab("View"):
            self.view = ViewPanel(gui, self.tab_scene, frame_camera=self.frame_camera)
        with tabs.add_tab("JSON"):
            self.json = JsonPanel(gui, state)
        self.tabs = tabs
        self.panels = [self.task, self.robots, self.objects, self.features, self.constraints, self.sensing, self.plots,
                       self.new_constraint, self.phases, self.template_form]
        self.objects.on_choose = self._chosen
        self.features.on_choose = self._chosen
        self.constraints.on_choose = self._chosen
        self.undo_command = gui.add_command("Undo", description="undo the last task edit", hotkey="Z",
                                            modifier="cmd/ctrl")
        self.redo_command = gui.add_command("Redo", description="redo the last undone edit", hotkey="Z",
                                            modifier="cmd/ctrl+shift")
        self.undo_command.on_trigger(lambda _: state.undo(origin=self))
        self.redo_command.on_trigger(lambda _: state.redo(origin=self))
        with state.lock:
            self.refresh_all()
            self.tab_scene.sync()
            self.sim.update()

    # ------------------------------------------------------------------ selection

    @staticmethod
    def _selected(panel) -> str:
        return panel.selected if panel.selected != NONE else ""

    def _chosen(self, kind: str, name: str) -> None:
        """A panel's selection changed (a dropdown, a click in the scene, a drag)."""
        self.binder.clear_errors()
        if kind in ("object", "feature"):
            self.tab_scene.select(kind, name)
        if kind == "feature":
            self.picked_features = [f for f in self.picked_features if f != name][-3:] + [name]
            self.new_constraint.picked(self.picked_features)
        if kind == "constraint" and name in tuple(self.plots.select.options):
            set_options(self.plots.select, tuple(self.plots.select.options), name)
            self.plots.update(force=True)

    def _grab(self, kind: str, name: str) -> None:
        (self.objects if kind == "object" else self.features).choose(name)

    def pick(self, kind: str, name: str) -> None:
        """Something was clicked in this tab's 3D view."""
        with self.state.lock:
            if kind == "link":
                robot = name.split("/", 1)[0]
                self.robots.choose(robot)
                self.features.show_link(name)
                self.state.say(f"selected link {name}: Features › 'Add feature on this link' puts a feature "
                               "frame on it", origin=self)
            elif kind == "object":
                self.objects.choose(name)
            elif kind == "feature":
                self.features.choose(name)
            elif kind == "constraint":
                self.constraints.choose(name)

    def _feature_added(self, obj: str, feature: str) -> None:
        self.objects.choose(obj)
        self.features.choose(feature)

    def _constraint_added(self, name: str) -> None:
        self.constraints.choose(name)
        self.state.say(f"added constraint {name}", origin=self)

    # ------------------------------------------------------------------ task changes

    def refresh_all(self) -> None:
        """Every panel from the current task: options and visibility, then values."""
        with self.state.lock:
            spec = self.state.spec
            for p in self.panels:
                p.refresh(spec)
            self.binder.refresh(spec)
            for p in self.panels:  # visibility may depend on values just set
                p.refresh(spec)
            self._keep_selection(spec)

    def _keep_selection(self, spec) -> None:
        """The gizmo's item: the one last chosen while it exists, else the item the Objects panel shows."""
        sel = self.tab_scene.selection
        names = {"object": {o.name for o in spec.objects}, "feature": {f.name for f in spec.features}}
        if sel is None or sel[1] not in names.get(sel[0], ()):
            obj = self._selected(self.objects)
            self.tab_scene.select(*(("object", obj) if obj else (None, None)))

    def on_change(self, what: str, origin) -> None:
        """The shared state changed (under its lock)."""
        if what == "task":
            self.refresh_all()
            self.tab_scene.sync()
            if origin is self:  # this tab's edit was accepted: its refusal notes are history
                self.binder.clear_errors()
            self.sim.update()
        elif what == "message":
            self.sim.show_message()
        elif what == "sim":
            self.sim.update()
            self.phase_line.update()
            self.phases.update()
            self.sensing.update()

    # ------------------------------------------------------------------ camera, modals

    def open_run(self, folder: str) -> str | None:
        """'Open run…': the replay of ``folder`` on a page of its own (:mod:`app.replay.opener`); the link in
        this tab, or why not. Returns the URL."""
        try:
            url = self.app.runs.open(folder)
        except (ReplayError, OSError) as e:
            self.task.run_link.content = ""
            self.state.say(f"not opened: {e}", error=True, origin=self)
            return None
        self.task.run_link.content = f"replay of `{folder}`: [open it]({url}) (a page of its own)"
        self.state.say(f"the run in {folder} is replayed at {url}", origin=self)
        return url

    def frame_camera(self) -> None:
        """Point this tab's camera at the robots and the task's frames."""
        self.camera_target = aim_camera(self.app, self.client)

    def confirm(self, title: str, text: str, yes: str, action) -> None:
        """A modal with ``yes`` (runs ``action``) and Cancel (does nothing)."""
        if self.modal is not None and not self.modal.closed:
            self.modal.close()
        gui = self.gui
        modal = gui.add_modal(title)
        with modal:
            gui.add_markdown(text)
            yes_button = gui.add_button(yes, color="red")
            cancel = gui.add_button("Cancel")

        def do(_):
            if not modal.closed:
                modal.close()
            action()

        def dont(_):
            if not modal.closed:
                modal.close()
            self.state.say(f"{title} - cancelled: nothing changed", origin=self)

        yes_button.on_click(do)
        cancel.on_click(dont)
        self.modal = modal
        self.modal_buttons = {yes: yes_button, "Cancel": cancel}
        self.modal_text = (title, text)

    # ------------------------------------------------------------------ periodic

    def tick(self, frame: int, *, now: float | None = None) -> None:
        """Called every frame (server.SCENE_HZ): the slower parts at their rates."""
        if self.closed:
            return
        now = time.monotonic() if now is None else now
        if frame % STATUS_EVERY == 0:
            self.binder.tick(now)
            self.template_form.tick(now)
            self.sim.update()
            self.phase_line.update()
            self.sensing.update()
            self.analysis.update()
        if frame % PLOTS_EVERY == 0:
            self.plots.update()
            self.phases.update()
            self.live.update()
            self.json.update()

    def close(self) -> None:
        self.closed = True



def aim_camera(app, client) -> tuple:
    """Point ``client``'s camera (the server's initial camera for None) at the robots and the task's
    frames; returns (position, look_at)."""
    points = app.scene.scene_points()
    if client is None:
        position, look_at = framing(points)
        cam = app.server.initial_camera
    else:
        cam = client.camera
        try:
            fov, aspect = float(cam.fov), float(cam.aspect)
        except Exception:  # a camera that has not reported yet
            fov, aspect = DEFAULT_FOV, DEFAULT_ASPECT
        position, look_at = framing(points, fov=fov, aspect=aspect if aspect > 0 else DEFAULT_ASPECT)
    try:
        # viser moves look_at along with position: set position first, then what to look at
        cam.position = position
        cam.look_at = look_at
    except Exception:  # a tab that closed meanwhile
        pass
    return position, look_at
