"""Two-way binding between GUI handles and the task.

A bound field has ``get(spec) -> widget value`` and ``put(data, value)``
(``data`` is the task as a JSON dict). A user's change runs ``put`` through
:meth:`AppState.edit`; after every accepted change all fields are refreshed
from the new task. Each tab has its own :class:`Binder` (its own widgets).

Refreshing assigns ``handle.value``, and viser runs ``on_update`` callbacks
synchronously on such an assignment; a thread-local flag marks those
server-side assignments so they are not taken for user edits (a flag per
thread, because a real user edit may arrive at the same moment in one of
viser's pool threads).

A refused edit is reverted in the widget and the reason is shown right below
the field (a small markdown element created with it). Dropdowns, checkboxes
and colours revert at once; fields one types into (text, numbers, vectors,
sliders) revert :data:`REVERT_DELAY` seconds after the last refused
keystroke, because viser sends every keystroke (typing 0.5 passes through 0,
and reverting at once would make typing impossible). The other tabs never
showed the refused value: their widgets are their own.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from taskspec.solver import TaskSpec
from taskspec.solver.model import Pose

from .convert import format_scalars, parse_scalars, rpy_degrees
from .state import AppState

REVERT_DELAY = 1.2
"""[s] after the last refused keystroke before a typed field shows the task's value again"""
_IMMEDIATE = ("GuiDropdownHandle", "GuiCheckboxHandle", "GuiRgbHandle", "GuiRgbaHandle", "GuiButtonGroupHandle")

_local = threading.local()


@contextmanager
def syncing():
    """Server-side assignments inside this block are not user edits."""
    prev = getattr(_local, "on", False)
    _local.on = True
    try:
        yield
    finally:
        _local.on = prev


def is_syncing() -> bool:
    return getattr(_local, "on", False)


def set_value(handle, value) -> None:
    """Assign a widget's value from the server (not an edit)."""
    with syncing():
        if handle.value != value:
            handle.value = value


def set_options(handle, options, value=None) -> None:
    """Replace a dropdown's options (never empty) and optionally its value."""
    options = tuple(options) or ("—",)
    with syncing():
        if tuple(handle.options) != options:
            handle.options = options
        if value is not None and value in options and handle.value != value:
            handle.value = value


def set_markdown(handle, content: str) -> None:
    if handle.content != content:
        handle.content = content


@dataclass(eq=False)
class Field:
    handle: Any
    what: str
    get: Callable[[TaskSpec], Any]
    put: Callable[[dict, Any], None]
    same: Callable[[Any, Any], bool]
    error: Any = None
    """the markdown below the field that says why an edit was refused"""
    immediate: bool = False
    """revert a refused value at once (not a field one types into)"""
    revert_at: float | None = None
    shown: list = field(default_factory=list)


def _equal(a, b) -> bool:
    return a == b


class Binder:
    def __init__(self, state: AppState, gui=None, *, origin=None):
        self.state = state
        self.gui = gui
        """where the fields' error notes are added (None: no notes, e.g. a test binder)"""
        self.origin = origin
        """the session (tab) the edits come from"""
        self.fields: list[Field] = []

    def edit(self, what: str, change: Callable[[dict], None], *, group=None, merge: float | None = None) -> bool:
        """An edit from this tab (see :meth:`AppState.edit`)."""
        kw = {} if merge is None else {"merge": merge}
        return self.state.edit(what, change, origin=self.origin, group=group, **kw)

    def bind(self, handle, what: str, get: Callable[[TaskSpec], Any], put: Callable[[dict, Any], None],
             *, same: Callable[[Any, Any], bool] = _equal):
        """``get`` returns the widget value for the current task (raise
        LookupError/AttributeError, or return None, when not applicable)."""
        error = None
        if self.gui is not None:
            error = self.gui.add_markdown("", visible=False)
        f = Field(handle, what, get, put, same, error, type(handle).__name__ in _IMMEDIATE)
        self.fields.append(f)

        def on_update(_event) -> None:
            if is_syncing():
                return
            value = handle.value
            if self.edit(what, lambda d: put(d, value), group=("field", id(handle))):
                self._accepted(f)
            else:
                self._refused(f)

        handle.on_update(on_update)
        return handle

    def bind_scalars(self, handle, what: str, get, put):
        """A text field holding a number or a comma-separated list of numbers."""

        def put_text(d, text):
            put(d, parse_scalars(text))

        def same(widget_text, spec_text) -> bool:
            try:
                return parse_scalars(widget_text) == parse_scalars(spec_text)
            except ValueError:
                return False

        return self.bind(handle, what, lambda s: format_scalars(get(s)), put_text, same=same)

    def field_of(self, handle) -> Field | None:
        return next((f for f in self.fields if f.handle is handle), None)

    def unbind(self, handles) -> None:
        ids = {id(h) for h in handles}
        for f in self.fields:
            if id(f.handle) in ids and f.error is not None and not f.error._impl.removed:
                f.error.remove()
        self.fields = [f for f in self.fields if id(f.handle) not in ids]

    # ------------------------------------------------------------------ refusals

    def _refused(self, f: Field) -> None:
        reason = self.state.last_error or "refused"
        if f.error is not None:
            set_markdown(f.error, f"<span style='color:#c92a2a'>⛔ {_html(reason)}</span>")
            f.error.visible = True
        if f.immediate:
            self.revert(f)
        else:
            f.revert_at = time.monotonic() + REVERT_DELAY

    def _accepted(self, f: Field) -> None:
        f.revert_at = None
        self.clear_errors()

    def clear_errors(self) -> None:
        """Hide every field's refusal note (an accepted edit, another selection)."""
        for g in self.fields:
            if g.error is not None and g.error.visible and not g.error._impl.removed:
                g.error.visible = False

    def errors(self) -> dict[str, str]:
        """Field description -> the refusal note shown below it (for tests)."""
        return {f.what: f.error.content for f in self.fields if f.error is not None and f.error.visible}

    def revert(self, f: Field) -> None:
        """Show the task's value in the field again."""
        f.revert_at = None
        if f.handle._impl.removed:
            return
        with self.state.lock:
            try:
                v = f.get(self.state.spec)
            except (LookupError, AttributeError):
                return
        if v is None or f.same(f.handle.value, v):
            return
        with syncing():
            f.handle.value = v

    def tick(self, now: float | None = None) -> None:
        """Revert the typed fields whose refused value has stood long enough."""
        now = time.monotonic() if now is None else now
        for f in self.fields:
            if f.revert_at is not None and now >= f.revert_at:
                self.revert(f)

    def refresh(self, spec: TaskSpec) -> None:
        with syncing():
            for f in self.fields:
                if f.handle._impl.removed:
                    continue
                try:
                    v = f.get(spec)
                except (LookupError, AttributeError):
                    continue
                if v is None or f.same(f.handle.value, v):
                    continue
                f.handle.value = v
                f.revert_at = None


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


class PoseFields:
    """``xyz [m]`` and ``rpy [deg]`` inputs for one pose of the task.

    Degrees on screen, radians in the file: an angle the user did not touch
    is written back exactly as it was (no degrees -> radians round trip)."""

    def __init__(self, gui, binder: Binder, what: str, get_pose: Callable[[TaskSpec], Pose],
                 pose_dict: Callable[[dict], dict]):
        self._shown: tuple[float, ...] = (0.0, 0.0, 0.0)
        self._rad: tuple[float, ...] = (0.0, 0.0, 0.0)
        self.get_pose = get_pose

        def put_xyz(d, v):
            pose_dict(d)["xyz"] = [float(x) for x in v]

        def get_rpy(spec):
            pose = get_pose(spec)
            if pose.quat_xyzw is not None:
                shown = rpy_degrees(pose)
                rad = tuple(math.radians(a) for a in shown)
            else:
                rad = tuple(pose.rpy) if pose.rpy is not None else (0.0, 0.0, 0.0)
                shown = tuple(math.degrees(a) for a in rad)
            self._shown, self._rad = shown, rad
            return shown

        def put_rpy(d, v):
            rad = [r if abs(s - float(x)) < 1e-12 else math.radians(float(x))
                   for x, s, r in zip(v, self._shown, self._rad)]
            p = pose_dict(d)
            p["quat_xyzw"] = None
            p["rpy"] = rad if any(rad) or p.get("rpy") is not None else None

        self.xyz = binder.bind(gui.add_vector3("xyz [m]", (0.0, 0.0, 0.0), step=1e-4), f"{what} xyz",
                               lambda s: tuple(get_pose(s).xyz), put_xyz)
        self.rpy = binder.bind(gui.add_vector3("rpy [deg]", (0.0, 0.0, 0.0), step=1e-3), f"{what} rpy",
                               get_rpy, put_rpy)
