"""Simulation panel: Play, Pause, Step, Reset, Undo, Redo, speed, control
mode, and the status line (simulated time as ``t = 12.345 s``, the
solver's tick time and status, warnings that name the joint or constraint
they are about, what changed in the specification analysis) plus the
message line where this tab's actions explain themselves. Messages go away
after :data:`INFO_SECONDS` (errors after :data:`ERROR_SECONDS`, or at the
next accepted edit)."""

from __future__ import annotations

import time
import typing

from taskspec.solver import Flag, Status
from taskspec.solver.inspect import kinds
from taskspec.solver.model import ControlSpec

from ..binding import Binder, is_syncing, set_markdown, set_value
from ..state import AppState

INFO_SECONDS = 8.0
ERROR_SECONDS = 30.0


def control_modes() -> tuple[str, ...]:
    """The modes the task model allows (read from the schema, so new modes
    appear here), or every registered mode if the schema takes any name."""
    allowed = typing.get_args(ControlSpec.model_fields["mode"].annotation)
    return tuple(allowed) or tuple(sorted(kinds("mode"), key=lambda m: (m != "velocity", m))) or ("velocity",)


class SimPanel:
    def __init__(self, gui, state: AppState, binder: Binder, *, rate: typing.Callable[[], float | None],
                 diagnostics=None, origin=None, tick_stats: typing.Callable[[], tuple] | None = None):
        self.state = state
        self.rate = rate
        self.tick_stats = tick_stats or state.take_tick_stats
        """(flags of the ticks since the last status, their mean time [us]): one reading for every tab"""
        self.diagnostics = diagnostics
        self.origin = origin
        self.status = gui.add_markdown("t = 0.000 s")
        self.message = gui.add_markdown("&nbsp;")
        self.controls = gui.add_button_group("simulation", ("Play", "Pause", "Step", "Reset"),
                                             hint="Step: one control tick; Reset: back to t = 0")
        self.edits = gui.add_button_group("task edits", ("Undo", "Redo"),
                                          hint="undo / redo the last task edit (Ctrl-Z / Ctrl-Shift-Z)")
        self.speed = gui.add_slider("speed x real time", min=0.05, max=4.0, step=0.05, initial_value=1.0)
        self.mode = binder.bind(gui.add_dropdown("control mode", control_modes()), "control.mode",
                                lambda s: s.control.mode, lambda d, v: d["control"].__setitem__("mode", v))

        actions = {
            "Play": lambda: state.set_playing(True, origin=origin),
            "Pause": lambda: state.set_playing(False, origin=origin),
            "Step": lambda: state.step_once(origin=origin),
            "Reset": lambda: state.reset(origin=origin),
            "Undo": lambda: state.undo(origin=origin),
            "Redo": lambda: state.redo(origin=origin),
        }
        self.actions = actions
        self.controls.on_click(lambda e: actions[e.target.value]())
        self.edits.on_click(lambda e: actions[e.target.value]())
        self.speed.on_update(lambda _: None if is_syncing() else state.set_speed(self.speed.value))

    def status_text(self) -> str:
        st = self.state
        sim, last = st.sim, st.last
        if st.playing:
            rate = self.rate()
            run = f"running, {rate:.2f}x real time" if rate is not None else f"running at {st.speed:g}x"
        else:
            run = "paused"
        lines = [f"**t = {sim.t:.3f} s** of {st.spec.control.duration:g} s · {run}"
                 + (" · ● unsaved" if st.dirty else "")]
        flags_seen, mean_us = self.tick_stats()
        if last is not None:
            mean_us = last.time_us if mean_us is None else mean_us
            status = Status(last.status).label
            lines.append(f"tick {mean_us / 1000:.3f} ms · solver {status}"
                         + (f" ({last.message})" if last.message else ""))
            flags = Flag(flags_seen | last.flags)
            warnings = self.diagnostics.warnings(last, flags) if self.diagnostics is not None else []
            lines.append("⚠ " + " · ".join(warnings) if warnings else "no warnings")
        else:
            lines.append("tick – · solver – (not started)")
        lines.append(f"analysis: {self._analysis_line()}")
        return "  \n".join(lines)

    def _analysis_line(self) -> str:
        """What changed in the analysis (for a while after it changed), else its short form: the
        status line keeps its four lines, so the panel below it does not jump."""
        d = self.diagnostics
        if d is None:
            return "–"
        note = d.note()
        if note:
            return note
        a = d.now.analysis
        if a is None:
            return "–" if not d.analysis_on else "no constraints"
        found = len(a.conflicts) + len(a.redundant)
        what = f"{len(a.conflicts)} conflict(s), {len(a.redundant)} redundant" if found else "no conflicts"
        return f"{what}; {a.free_dof} of {a.nv} DOF free (Analysis tab)"

    def update(self) -> None:
        set_markdown(self.status, self.status_text())
        if abs(self.speed.value - self.state.speed) > 1e-9:  # set elsewhere (another tab, a test)
            set_value(self.speed, self.state.speed)
        self.show_message()

    def press(self, label: str) -> None:
        """What a click on one of the buttons does (tests): Play, Pause, Step, Reset, Undo, Redo."""
        (self.edits if label in ("Undo", "Redo") else self.controls).value = label

    def current_message(self, now: float | None = None):
        """The message this tab shows: the latest one for it or for every tab, until it is old."""
        msg = self.state.message_for(self.origin)
        return msg if self._still(msg, now) else None

    @staticmethod
    def _still(msg, now) -> bool:
        if msg is None:
            return False
        now = time.monotonic() if now is None else now
        return now - msg.at < (ERROR_SECONDS if msg.error else INFO_SECONDS)

    def show_message(self, now: float | None = None) -> None:
        msg = self.current_message(now)
        text = "&nbsp;" if msg is None else ("**⛔ " + msg.text + "**") if msg.error else msg.text
        set_markdown(self.message, text)
