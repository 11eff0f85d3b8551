"""What the item panels (robots, objects, features, constraints) share: a
selector of the item being edited, and add / rename / remove buttons.

Every field of an item panel reads the selected item at refresh time, so
one set of widgets edits any item of the list. The selection is the tab's
own (each tab has its own panels); ``on_choose(kind, name)`` tells the tab
when it changes (its gizmo follows the selection).
"""

from __future__ import annotations

import json
import typing
from collections.abc import Callable

from taskspec.solver import TaskSpec

from ..binding import Binder, is_syncing, set_options, set_value
from ..edits import find
from ..state import AppState

NONE = "—"


class ItemPanel:
    kind = "item"
    key = "items"
    """the task's list this panel edits (robots, objects, ...)"""

    def __init__(self, gui, state: AppState, binder: Binder, refresh_all: Callable[[], None]):
        self.gui = gui
        self.state = state
        self.binder = binder
        self.refresh_all = refresh_all
        self.select = gui.add_dropdown(self.kind, (NONE,), hint=f"the {self.kind} the fields below edit")
        self.on_choose: Callable[[str, str], None] | None = None

        def on_select(_):
            if not is_syncing():
                refresh_all()
                self._chosen()

        self.select.on_update(on_select)

    def _chosen(self) -> None:
        if self.on_choose is not None and self.selected != NONE:
            self.on_choose(self.kind, self.selected)

    # -- selection

    @property
    def selected(self) -> str:
        return self.select.value

    def item(self, spec: TaskSpec):
        """The selected item of the task (LookupError if none)."""
        for it in getattr(spec, self.key):
            if it.name == self.selected:
                return it
        raise LookupError(self.selected)

    def item_dict(self, d: dict) -> dict:
        return find(d[self.key], self.selected)

    def put(self, field: str, cast: Callable = lambda v: v) -> Callable[[dict, object], None]:
        """A binding's write: ``cast(value)`` into the selected item's ``field``."""
        return lambda d, v: self.item_dict(d).__setitem__(field, cast(v))

    def choose(self, name: str) -> None:
        """Select an item (e.g. the one just added, or the gizmo grabbed)."""
        with self.state.lock:
            names = [it.name for it in getattr(self.state.spec, self.key)]
            if name in names and self.select.value != name:
                set_options(self.select, names, name)
                self.refresh_all()
            if name in names:
                self._chosen()

    def refresh_selector(self, spec: TaskSpec) -> None:
        names = [it.name for it in getattr(spec, self.key)]
        value = self.select.value if self.select.value in names else (names[0] if names else NONE)
        set_options(self.select, names or [NONE], value)

    # -- rename / remove row

    def add_rename_remove(self, rename: Callable[[dict, str, str], None], remove: Callable[[dict, str], None]):
        self.new_name = self.gui.add_text("new name", "", hint=f"rename the selected {self.kind} (references follow)")
        self.rename = self.gui.add_button(f"Rename {self.kind}")
        self.remove = self.gui.add_button(f"Remove {self.kind}", color="red")

        def do_rename(_):
            old, new = self.selected, self.new_name.value.strip()
            if self.binder.edit(f"rename {self.kind} {old} to {new}", lambda d: rename(d, old, new)):
                self.choose(new)

        def do_remove(_):
            name = self.selected
            self.binder.edit(f"remove {self.kind} {name}", lambda d: remove(d, name))

        self.rename.on_click(do_rename)
        self.remove.on_click(do_remove)

    def refresh_common(self, spec: TaskSpec) -> None:
        self.refresh_selector(spec)
        if hasattr(self, "new_name") and self.new_name.value in ("", self._last_selected()):
            set_value(self.new_name, self.selected if self.selected != NONE else "")
        self._shown_selected = self.selected

    def _last_selected(self) -> str:
        return getattr(self, "_shown_selected", "")

    # -- fields the panel has no widget of its own for

    def item_model(self):
        """The task model's class of this panel's items (e.g. ObjectSpec)."""
        return typing.get_args(TaskSpec.model_fields[self.key].annotation)[0]

    def add_extra_fields(self, known: set[str]) -> None:
        """A JSON text field for every field of the item's model that the
        panel does not edit otherwise (what the task model gained
        since the panel was written: e.g. an object's ``truth``); empty means
        the field's default."""
        self.extra: dict[str, object] = {}
        for name, info in self.item_model().model_fields.items():
            if name in known:
                continue
            hint = (info.description or f"the {self.kind}'s '{name}'") + " (JSON; empty: the default)"
            self.extra[name] = self.binder.bind(
                self.gui.add_text(name, "", hint=hint), f"{self.kind} {name}",
                lambda s, name=name: json_text(getattr(self.item(s), name)),
                lambda d, v, name=name: put_json(self.item_dict(d), name, v), same=same_json_text)


def json_text(v) -> str:
    if v is None:
        return ""
    if hasattr(v, "model_dump"):
        v = v.model_dump(mode="json", exclude_defaults=True, by_alias=True)
    return json.dumps(v)


def put_json(item: dict, name: str, text: str) -> None:
    if not text.strip():
        item.pop(name, None)
        return
    try:
        item[name] = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{name}: not valid JSON ({e.msg})") from None


def same_json_text(a: str, b: str) -> bool:
    try:
        return (json.loads(a) if a.strip() else None) == (json.loads(b) if b.strip() else None)
    except ValueError:
        return False
