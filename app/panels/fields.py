"""Widgets generated from a task model's fields (pydantic), one per field,
bound to one item of the task: the fields of a monitor and of a phase's
constraint override (the Phases tab) and a sensor kind's own fields (the
Sensing tab). A kind the core gains gets its widgets without a change here.

Field widgets by type (:func:`field_shape`): a checkbox (bool), a number
(float, int), a dropdown (a ``Literal`` of choices, or a field the caller
gives the task's choices for: the features, the constraints), a text field
for optional numbers ("" = none), for "one number or one per coordinate",
for a list of names ("a, b"), and for profiles (a number or list: a
constant; or the profile as JSON). A field holding a subset of known options
(a sensor's coordinates) is a checkbox per option. With ``json_rest`` any
other field is a JSON text field; without, it is left to a JSON field of the
whole item. ``above`` / ``below`` (one of the two) are one side dropdown and
one value, so switching sides is one edit, not two of which the first would
be refused; choosing for ``f1`` the feature that is ``f2`` (or the reverse)
swaps them.
"""

from __future__ import annotations

import json
import re
import types
import typing
from collections.abc import Callable

from taskspec.solver import TaskSpec

from .. import edits
from ..binding import Binder, set_options
from ..convert import format_scalars, parse_optional_number, parse_scalars
from .common import json_text, put_json, same_json_text

SIDES = ("above", "below")
"""fields of which a model takes exactly one (the threshold's side)"""
SWAPPED = ("f1", "f2")
"""two fields that must differ: choosing one's value for the other swaps them"""


def field_shape(annotation) -> str:
    """How a field is edited: bool, float, int, str, choice (a Literal), names (a list of str), float?,
    int?, scalars, scalars?, json? or other."""
    if annotation in (bool, float, int, str):
        return annotation.__name__
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return "choice"
    if origin is list and typing.get_args(annotation) == (str,):
        return "names"
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(annotation)
        rest = [a for a in args if a is not type(None)]
        opt = "?" if len(rest) < len(args) else ""
        if rest == [float] or rest == [int]:
            return rest[0].__name__ + opt
        if float in rest and any(typing.get_origin(a) is list for a in rest) and len(rest) == 2:
            return "scalars" + opt
        if opt and len(rest) == 1:
            return "json?"
    return "other"


def starting_value(annotation):
    """What a new item writes for a required field of this type (the author edits it next)."""
    shape = field_shape(annotation)
    if shape == "choice":
        return typing.get_args(annotation)[0]
    if shape.startswith("scalars"):
        return 0.001
    if shape.startswith(("float", "int")):
        return 1.0 if shape.startswith("float") else 0
    return {"bool": False, "names": []}.get(shape, "")


def unit_of(description: str | None) -> str:
    """'[s]' from a description that starts with its unit."""
    m = re.match(r"^\s*(\[[^\]]+\])", description or "")
    return m.group(1) if m else ""


def summary(doc: str | None, name: str) -> str:
    """The first clause of a kind's docstring (up to ': ' or the first full stop): what a hint says of it."""
    text = " ".join((doc or name).split())
    return text.split(": ")[0].split(". ")[0]


def show(handle, visible: bool) -> None:
    """Set a widget's visibility only if it changes (viser casts every assigned prop: 25 us each)."""
    if handle.visible != visible:
        handle.visible = visible


def enable(handle, enabled: bool) -> None:
    if handle.disabled == enabled:
        handle.disabled = not enabled


def opt_text(v) -> str:
    """An optional number as a text field shows it ('' = none)."""
    return "" if v is None else repr(float(v)) if not isinstance(v, int) or isinstance(v, bool) else str(v)


def _parse_opt_int(text: str):
    v = parse_optional_number(text)
    if v is None:
        return None
    if not float(v).is_integer():
        raise ValueError(f"'{text}' is not a whole number")
    return int(v)


def _parse_opt_scalars(text: str):
    return None if not text.strip() else parse_scalars(text)


def parse_names(text: str) -> list[str]:
    """'a, b' -> ['a', 'b'] (empty: [])."""
    return [n.strip() for n in text.split(",") if n.strip()]


def profile_text(p) -> str:
    """A profile as the override field shows it: a constant as its number(s), others as JSON."""
    if p is None:
        return ""
    if getattr(p, "type", None) == "constant":
        return format_scalars(p.value)
    return json.dumps(p.model_dump(mode="json", exclude_defaults=True, by_alias=True) | {"type": p.type})


def parse_profile(text: str):
    """'' -> None; '0.01' or '0.01, 0' -> a constant; '{...}' -> that profile (the schema checks it)."""
    s = text.strip()
    if not s:
        return None
    if s.startswith("{"):
        try:
            return json.loads(s)
        except json.JSONDecodeError as e:
            raise ValueError(f"not valid JSON ({e.msg}): a number, numbers per coordinate, or a profile "
                             '{"type": "ramp", ...}') from None
    return {"type": "constant", "value": parse_scalars(s)}


def same_parsed(parse):
    """Whether two texts mean the same value (what a text field compares before it is refreshed)."""
    def same(a, b) -> bool:
        try:
            return parse(a) == parse(b)
        except ValueError:
            return False
    return same


_TEXT = {
    "float?": (parse_optional_number, opt_text, "empty: {empty}"),
    "int?": (_parse_opt_int, opt_text, "a whole number; empty: {empty}"),
    "scalars": (parse_scalars, format_scalars, "one number, or one per coordinate (comma-separated)"),
    "scalars?": (_parse_opt_scalars, format_scalars, "one number, or one per coordinate; empty: {empty}"),
    "names": (parse_names, ", ".join, "comma-separated names"),
    "json?": (parse_profile, profile_text,
              'a number, or one per coordinate (a constant), or a profile as JSON {{"type": "ramp", ...}}; '
              "empty: {empty}"),
}
"""text fields: (parse, show, what to type)"""


class SchemaFields:
    """Widgets for the editable fields of one model, bound to one item of the
    task: ``get(spec)`` is the item (None: absent, the widgets show empty /
    defaults; LookupError: not this model's, e.g. a sensor of another kind),
    ``item_dict(d)`` its dict in the task dict (made if absent), ``done(d)``
    runs after each write (e.g. to drop an item left empty). ``choices``:
    fields that are dropdowns of the task's names; ``subsets``: fields
    holding a subset of known options (option -> its checkbox's label), whose
    per-entry lists ``carry`` follow them (:func:`app.edits.carry_lists`)."""

    def __init__(self, gui, binder: Binder, model, what: str, get: Callable[[TaskSpec], object],
                 item_dict: Callable[[dict], dict], *, done: Callable[[dict], None] | None = None,
                 choices: dict[str, Callable[[TaskSpec], list[str]]] | None = None,
                 subsets: dict[str, dict[str, str]] | None = None, carry: tuple[str, ...] = (),
                 empty: str = "none", skip: tuple[str, ...] = ("type",), json_rest: bool = False):
        self.gui, self.binder, self.model, self.what = gui, binder, model, what
        self.get, self.item_dict, self.done = get, item_dict, done
        self.choices = choices or {}
        self.subsets = subsets or {}
        self.carry = carry
        self.handles: dict[str, object] = {}
        """field -> its widget (a subset's: the folder of its checkboxes)"""
        self.boxes: dict[str, dict[str, object]] = {}
        """subset field -> option -> its checkbox"""
        fields = {k: v for k, v in model.model_fields.items() if k not in skip}
        sides = all(s in fields for s in SIDES)
        self.swaps = all(s in fields for s in SWAPPED)
        for name, info in fields.items():
            if sides and name in SIDES:
                continue
            h = self._add(name, info, empty, json_rest)
            if h is not None:
                self.handles[name] = h
        if sides:
            self._sides()

    # -- access

    def write(self, d: dict, name: str, value) -> None:
        item = self.item_dict(d)
        if self.swaps and name in SWAPPED:
            edits.swap_pair(item, SWAPPED, name, value)
        else:
            if name in self.subsets:
                edits.carry_lists(item, self.carry, list(item.get(name) or []), value)
            item[name] = value
        if self.done is not None:
            self.done(d)

    def getter(self, name: str, show_, default):
        def get_(spec):
            item = self.get(spec)
            return show_(getattr(item, name)) if item is not None else default
        return get_

    # -- widgets

    def _add(self, name: str, info, empty: str, json_rest: bool):
        """The widget of one field (None: a field left to the JSON of the whole item)."""
        gui, b = self.gui, self.binder
        shape = field_shape(info.annotation)
        desc = (info.description or "").strip()
        unit = unit_of(desc)
        label = f"{name} {unit}".strip()
        hint = (desc if desc != unit else "") or None
        key = f"{self.what} {name}"
        default = None if info.is_required() else info.default

        def put(d, v, cast=lambda v: v):
            self.write(d, name, cast(v))

        if name in self.subsets:
            return self._subset(name, label, hint, key)
        if name in self.choices or shape == "choice":
            options = typing.get_args(info.annotation) if shape == "choice" else ("—",)
            if self.swaps and name in SWAPPED:
                hint = "; ".join(x for x in (hint, f"choosing the other one's value swaps {' and '.join(SWAPPED)}")
                                 if x)
            return b.bind(gui.add_dropdown(label, options, hint=hint), key, self.getter(name, str, None), put)
        if shape == "bool":
            return b.bind(gui.add_checkbox(label, bool(default), hint=hint), key,
                          self.getter(name, bool, bool(default)), lambda d, v: put(d, v, bool))
        if shape in ("float", "int"):
            cast = float if shape == "float" else int
            return b.bind(gui.add_number(label, cast(default or 0), step=1e-3 if shape == "float" else 1, hint=hint),
                          key, self.getter(name, cast, None), lambda d, v: put(d, v, cast))
        if shape in _TEXT:
            parse, show_, how = _TEXT[shape]
            about = "; ".join(x for x in (hint, how.format(empty=empty)) if x)
            return b.bind(gui.add_text(label, "", hint=about), key, self.getter(name, show_, ""),
                          lambda d, v: put(d, v, parse), same=same_parsed(parse))
        if shape == "str":
            return b.bind(gui.add_text(label, "", hint=hint), key, self.getter(name, str, ""), put)
        if json_rest:
            return b.bind(gui.add_text(label, "", hint=f"{hint or name} (JSON; empty: the default)"), key,
                          self.getter(name, json_text, ""), lambda d, v: put_json(self.item_dict(d), name, v),
                          same=same_json_text)
        return None

    def _subset(self, name: str, label: str, hint: str | None, key: str):
        """A checkbox per option, in a folder: ticking one adds it (in the options' order)."""
        options = self.subsets[name]
        folder = self.gui.add_folder(label)
        boxes = self.boxes[name] = {}
        with folder:
            for x, text in options.items():
                boxes[x] = self.binder.bind(
                    self.gui.add_checkbox(text, False, hint=hint), f"{key} {x}",
                    self.getter(name, lambda v, x=x: x in v, None),
                    lambda d, v, x=x: self.write(d, name, edits.toggle(self.item_dict(d).get(name) or [], x, v,
                                                                       options)))
        return folder

    def _sides(self) -> None:
        """One of ``above`` / ``below``: a side dropdown and one value."""
        lo, hi = SIDES
        get, item_dict, b, gui = self.get, self.item_dict, self.binder, self.gui

        def side(item) -> str:
            return lo if getattr(item, lo) is not None else hi

        def put_side(d, v):
            it = item_dict(d)
            value = it.get(lo) if it.get(lo) is not None else it.get(hi)
            it[lo], it[hi] = (value, None) if v == lo else (None, value)
            self.write(d, v, value)

        def get_value(spec):
            item = get(spec)
            return None if item is None else float(getattr(item, side(item)))

        self.handles["side"] = b.bind(
            gui.add_dropdown("fires when", SIDES, hint="the signal is above or below the threshold"),
            f"{self.what} side", lambda s: None if get(s) is None else side(get(s)), put_side)
        self.handles["value"] = b.bind(
            gui.add_number("threshold", 0.0, step=1e-3, hint="[m, rad, N] the value the signal crosses"),
            f"{self.what} threshold", get_value,
            lambda d, v: self.write(d, lo if item_dict(d).get(lo) is not None else hi, float(v)))

    # -- refresh

    def refresh(self, spec: TaskSpec, visible: bool = True, hide: tuple[str, ...] = ()) -> None:
        """Dropdown options from the task (the current value kept), and visibility (``hide``: fields
        that do not apply)."""
        for name, make in self.choices.items():
            h = self.handles.get(name)
            if h is not None and visible:
                options = list(make(spec))
                extra = [h.value] if h.value not in options and h.value != "—" else []
                set_options(h, options + extra)
        for name, h in self.handles.items():
            show(h, visible and name not in hide)

    def remove(self) -> None:
        """Take the widgets out of the GUI and the binder (a kind that is no longer registered)."""
        handles = [*self.handles.values(), *(h for boxes in self.boxes.values() for h in boxes.values())]
        self.binder.unbind(handles)
        for h in handles[::-1]:  # the checkboxes before their folder
            if not h._impl.removed:
                h.remove()
        self.handles, self.boxes = {}, {}
