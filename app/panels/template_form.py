"""New from template (in the Task tab): a machine operator's form.

A dropdown of the parametric templates (``saved_tasks/templates/``), a form
generated from the chosen template's parameters - a number field for
numbers and integers (the unit in the label, min and max from the
parameter's limits), a dropdown for a choice, a checkbox for a boolean, the
parameter's description and limits as the hint - the task's description
with the values filled in, and Build: the template instantiated with those
values becomes a new, unsaved task in every tab (asking first, like New and
Open, when the current task has unsaved changes). No frames or constraints
to see.

A value the parameter refuses (:meth:`Parameter.check`: out of its limits,
not a whole number) is refused with that message under its field and the
field goes back to the last good value after a moment (at once for a
dropdown or checkbox); Build re-checks every field and builds nothing while
one is bad, so the current task is untouched.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from taskspec.solver import TaskError, load_template, template_parameters
from taskspec.solver.inspect import safe_task_path, template_description

from ..binding import REVERT_DELAY, is_syncing, set_markdown, set_options, set_value
from ..state import AppState

NONE = "—"


def _decimals(x) -> int:
    if x is None or isinstance(x, bool) or not math.isfinite(float(x)):
        return 0
    text = f"{float(x):.10f}".rstrip("0")
    return len(text.split(".")[1]) if "." in text else 0


def number_step(p) -> float:
    """1 for an integer; 1e-3, or finer when the default or a limit has more decimals."""
    if p.type == "integer":
        return 1
    return 10.0 ** -max(3, *(_decimals(x) for x in (p.default, p.min, p.max)))


def field_label(p) -> str:
    return f"{p.name} [{p.unit}]" if p.unit else p.name


def field_hint(p) -> str:
    about = p.description.rstrip(".") if p.description else p.name
    return f"{about} ({p.limits()}; default {p.display(p.default)})"


class TemplateForm:
    def __init__(self, gui, state: AppState, *, origin=None,
                 unless_unsaved: Callable[[str, Callable[[], None]], None] | None = None, fixed: str | None = None):
        """``fixed``: the operator's form of that one template (no choice of template, open, "Apply")."""
        self.gui = gui
        self.state = state
        self.origin = origin
        self.unless_unsaved = unless_unsaved or (lambda what, action: action())
        """asks before discarding unsaved changes (the Task panel's, as New and Open)"""
        self.fixed = fixed
        self.folder = gui.add_folder("Parameters" if fixed else "New from template", expand_by_default=bool(fixed))
        with self.folder:
            names = [fixed] if fixed else (state.parametric_templates() or [NONE])
            self.template = gui.add_dropdown("template", names, hint="the parametric templates in "
                                             f"{state.templates / 'templates'}", visible=not fixed)
            # (the operator's form leaves out the template's description: it is written for task authors)
            self.description = gui.add_markdown("", visible=not fixed)
            self.form = gui.add_folder("parameters")
            if fixed:
                self.build = gui.add_button("Apply", hint="the task with these values, from its start")
            else:
                self.build = gui.add_button("Build task", hint="a new task from the template with these values "
                                            "(asks first if the current task has unsaved changes)")
        self.data: dict | None = None
        self.params: list = []
        self.fields: dict[str, object] = {}
        self.errors: dict[str, object] = {}
        self.values: dict[str, object] = {}
        """the last good value of every parameter"""
        self.revert_at: dict[str, float] = {}
        self._loaded: str | None = None
        self.template.on_update(lambda _: self.load(self.template.value))
        self.build.on_click(lambda _: self.do_build())
        self.load(self.template.value)

    # ------------------------------------------------------------------ the form

    def load(self, name: str) -> None:
        """The form of template ``name`` (rebuilt when another is chosen)."""
        if name == self._loaded:
            return
        self._loaded = name
        for h in [*self.fields.values(), *self.errors.values()]:
            h.remove()
        self.fields, self.errors, self.values, self.revert_at, self.params, self.data = {}, {}, {}, {}, [], None
        if name == NONE:
            set_markdown(self.description, "*no templates in the folder*")
            self.build.disabled = True
            return
        try:
            self.data = load_template(safe_task_path(self.state.templates / "templates", name))
            self.params = template_parameters(self.data)
        except TaskError as e:
            set_markdown(self.description, f"**⛔ cannot use {name}:** {e}")
            self.build.disabled = True
            return
        self.build.disabled = False
        with self.form:
            for p in self.params:
                self.fields[p.name] = self._widget(p)
                self.errors[p.name] = self.gui.add_markdown("", visible=False)
                self.values[p.name] = p.default
        self._describe()

    def _widget(self, p):
        gui, label, hint = self.gui, field_label(p), field_hint(p)
        if p.type == "choice":
            h = gui.add_dropdown(label, p.options, initial_value=p.default, hint=hint)
        elif p.type == "boolean":
            h = gui.add_checkbox(label, bool(p.default), hint=hint)
        else:
            # a float even for an integer: viser would truncate 3.5 to 3 unseen; check() says it is no integer
            h = gui.add_number(label, float(p.default), min=p.min, max=p.max, step=number_step(p), hint=hint)
        h.on_update(lambda _, p=p, h=h: self._changed(p, h))
        return h

    def _describe(self) -> None:
        if self.data is None:
            return
        try:
            text = template_description(self.data, self.values)
        except TaskError as e:
            text = f"⛔ {e}"
        set_markdown(self.description, text or "*(no description)*")

    def _changed(self, p, h) -> None:
        if is_syncing() or h._impl.removed or self.fields.get(p.name) is not h:
            return
        try:
            self.values[p.name] = p.check(h.value)
        except ValueError as e:
            self._refuse(p.name, str(e), immediate=p.type in ("choice", "boolean"))
            return
        self.revert_at.pop(p.name, None)
        self.errors[p.name].visible = False
        self._describe()

    def _refuse(self, name: str, why: str, *, immediate: bool) -> None:
        note = self.errors[name]
        set_markdown(note, f"<span style='color:#c92a2a'>⛔ parameters.{name}: {_html(why)}</span>")
        note.visible = True
        if immediate:
            self.revert(name)
        else:  # typing passes through values that are out of range: revert after the last keystroke
            self.revert_at[name] = time.monotonic() + REVERT_DELAY

    def revert(self, name: str) -> None:
        """Show the parameter's last good value again (its refusal note stays until a good value)."""
        self.revert_at.pop(name, None)
        h = self.fields.get(name)
        if h is not None and not h._impl.removed:
            set_value(h, self.values[name])

    def tick(self, now: float | None = None) -> None:
        """Revert the fields whose refused value has stood long enough (the status rate)."""
        now = time.monotonic() if now is None else now
        for name, at in list(self.revert_at.items()):
            if now >= at:
                self.revert(name)

    # ------------------------------------------------------------------ build

    def current_values(self) -> tuple[dict, dict]:
        """(the values in the fields, checked; the refusals by parameter)."""
        values, bad = {}, {}
        for p in self.params:
            try:
                values[p.name] = p.check(self.fields[p.name].value)
            except ValueError as e:
                bad[p.name] = str(e)
        return values, bad

    def do_build(self) -> bool:
        name = self._loaded
        if self.data is None or name in (None, NONE):
            self.state.say("no template chosen", error=True, origin=self.origin)
            return False
        values, bad = self.current_values()
        if bad:
            for k, why in bad.items():
                self._refuse(k, why, immediate=False)
            self.state.say("not built: " + "; ".join(f"parameters.{k}: {v}" for k, v in bad.items())
                           + " (the task is unchanged)", error=True, origin=self.origin)
            return False
        changed = {k: v for k, v in values.items() if v != next(p.default for p in self.params if p.name == k)}
        self.unless_unsaved(f"Build from template {name}",
                            lambda: self.state.new_from_parameters(name, changed, origin=self.origin))
        return True

    def refresh(self, spec=None) -> None:
        """The list of templates (a file added to the folder appears)."""
        if self.fixed:
            return
        names = self.state.parametric_templates() or [NONE]
        if tuple(names) != tuple(self.template.options):
            set_options(self.template, names, self.template.value if self.template.value in names else names[0])
            self.load(self.template.value)


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
