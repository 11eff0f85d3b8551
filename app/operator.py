"""The operator's view (``taskspec gui --operator FILE|TEMPLATE``): a
parameterised task run by someone who should not see the formalism.

A tab shows only: the template's parameter form (units, limits and
descriptions; "Apply" builds the task with them), the 3D view of the parts
and the robot (no feature frames, labels, constraint lines, estimates or
gizmos: nothing to drag, and a click selects nothing), Start and Stop, the
current phase in words (its description), a banner when the run ends (success
or failure, with the reason the task's phases give) and the key figures as
large numbers (each force, each constraint's error). No constraint, Jacobian
or chart is shown, and nothing but the template's parameters can be changed:
the session has no other widget that edits the task.

It is a :class:`~app.session.Session` stand-in: the app calls the same
methods on it (``tick``, ``on_change``, ``frame_camera``, ``pick``,
``close``), and its ``sim`` / ``plots`` / ``live`` / ``analysis`` parts
update the operator's panel or nothing.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .binding import set_markdown
from .convert import display_scales
from .panels.template_form import TemplateForm
from .scene_tab import TabScene
from .session import aim_camera

HIDDEN = ("gizmos", "frames", "labels", "lines", "ghosts", "ellipsoids", "rays")
"""the scene's annotation classes an operator does not see (robots, objects and force arrows stay)"""


class _Quiet:
    """A part of the expert's session the operator's has not (the app updates it: nothing happens)."""

    on = False

    def update(self, *_, **__) -> None:
        pass


class OperatorSession:
    def __init__(self, app, gui, scene_api, client=None, *, template: str | None = None, toggle: bool = False):
        """``toggle``: the tab came from the expert's editor (its toggle): a button leads back to it (not in
        ``taskspec gui --operator``, where the operator's view is the whole page)."""
        self.app = app
        self.state = state = app.state
        self.gui = gui
        self.client = client
        self.client_id = None if client is None else client.client_id
        self.closed = False
        self.template = template
        self.tab_scene = TabScene(scene_api, app.scene, state, origin=self, own_scene=client is not None)
        for what in HIDDEN:
            self.tab_scene.set_visible(what, False)
        self.title = gui.add_markdown("")
        self.form = (TemplateForm(gui, state, origin=self, fixed=template) if template else None)
        self.start_button = gui.add_button("Start", hint="run the task from its beginning")
        self.stop_button = gui.add_button("Stop", hint="stop the robot where it is")
        self.start_button.on_click(lambda _: self.start())
        self.stop_button.on_click(lambda _: self.stop())
        self.banner = gui.add_markdown("", visible=False)
        self.phase = gui.add_markdown("")
        self.figures = gui.add_markdown("")
        self.expert = None
        if toggle:
            gui.add_divider()
            self.expert = gui.add_button("Expert view", hint="back to the editor of the task's model")
            self.expert.on_click(lambda _: app.switch_view(self, operator=False))
        self.sim = self  # the app's "status" updates land in update()
        self.plots = self.live = self.analysis = _Quiet()
        self._shown: tuple | None = None
        self.refresh_all()

    # ------------------------------------------------------------------ the run

    def start(self) -> None:
        with self.state.lock:
            self.state.reset(origin=self)
            self.state.set_playing(True, origin=self)
        self.update()

    def stop(self) -> None:
        self.state.set_playing(False, origin=self)
        self.update()

    # ------------------------------------------------------------------ what is shown

    def refresh_all(self) -> None:
        with self.state.lock:
            spec = self.state.spec
            text = f"## {spec.name}"
            if spec.description and not self.template:  # (a template's form shows its own description)
                text += f"\n\n{spec.description}"
        set_markdown(self.title, text)
        self.update()

    def update(self) -> None:
        """The phase in words, the banner and the key figures from the simulation's last tick."""
        st = self.state
        with st.lock:
            sim, rec, spec = st.sim, st.last, st.spec
            key = (st.revision, None if rec is None else rec.n, st.playing, sim.finished)
            if key == self._shown:
                return
            self._shown = key
            phase = self._phase_text(spec, sim)
            banner = self._banner(sim)
            figures = self._figures(st.task, rec)
            playing = st.playing
        set_markdown(self.phase, phase)
        set_markdown(self.banner, banner or "")
        self.banner.visible = bool(banner)
        set_markdown(self.figures, figures)
        self.start_button.disabled = playing
        self.stop_button.disabled = not playing

    @staticmethod
    def _phase_text(spec, sim) -> str:
        m = sim.phases
        if m is None:
            return f"**running** · t = {sim.t:.1f} s" if sim.t > 0 else "**ready**"
        phase = next((p for p in spec.phases if p.name == m.phase), None)
        words = phase.description if phase is not None and phase.description else m.phase
        return f"Now: **{m.phase}**: {words} · t = {sim.t:.1f} s"

    @staticmethod
    def _banner(sim) -> str | None:
        if sim.finished is None:
            return None
        outcome, why = sim.finished
        if outcome == "success":
            return f"## ✅ Done\n{why}"
        return f"## ⛔ Failed\n{why}"

    @staticmethod
    def _figures(task, rec) -> str:
        if rec is None:
            return ""
        lines = []
        for c in task.constraints:
            if c.force_slice is not None:
                F, Fd = rec.F[c.force_slice], rec.F_d[c.force_slice]
                lines.append(f"### {c.name}: {_join(F, '{:.1f}')} N  \n<small>target {_join(Fd, '{:.1f}')} N</small>")
            else:
                e = rec.error[c.rows]
                scales = display_scales(c)
                ang, lin = scales == 180.0 / math.pi, scales == 1000.0
                pos = float(np.linalg.norm(e[lin])) * 1000.0 if lin.any() else None
                rot = float(np.linalg.norm(e[ang])) * 180.0 / math.pi if ang.any() else None
                parts = ([f"{pos:.1f} mm"] if pos is not None else []) + ([f"{rot:.1f}°"] if rot is not None else [])
                lines.append(f"### {c.name}: {' · '.join(parts)} off")
        return "\n".join(lines)

    # ------------------------------------------------------------------ what the app calls

    def tick(self, frame: int, *, now: float | None = None) -> None:
        if self.closed:
            return
        if frame % 4 == 0:
            if self.form is not None:
                self.form.tick(time.monotonic() if now is None else now)
            self.update()

    def on_change(self, what: str, origin) -> None:
        if what == "task":
            self.refresh_all()
            self.tab_scene.sync()
        else:
            self.update()

    def pick(self, kind: str, name: str) -> None:
        """A click in the 3D view: an operator selects nothing."""

    def frame_camera(self) -> None:
        aim_camera(self.app, self.client)

    def close(self) -> None:
        self.closed = True


def _join(values, fmt: str) -> str:
    return ", ".join(fmt.format(float(v)) for v in values)


__all__ = ["OperatorSession"]
