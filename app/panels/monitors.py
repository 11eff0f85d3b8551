"""The monitor editor of the Phases tab: the ``when`` of a transition.

The monitor kinds are the registered ones (``kinds("monitor")``), so a kind
the core gains (a sensor reading, an estimator's sigma) gets its widgets
(:class:`app.panels.fields.SchemaFields`) without a change here. A kind
whose model has a list of monitors (``all`` / ``any``) is a combinator: the
editor shows its conditions as a list (a dropdown of them, Add / Remove),
each edited with the widgets of its own kind. Deeper nesting is edited in
the JSON field of the whole monitor, which the schema validates like every
other edit. A ``constraint`` field is a dropdown of the task's constraints,
a threshold's ``signal`` a dropdown of the logged quantities.
"""

from __future__ import annotations

import json
import typing
from collections.abc import Callable

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import SENSOR_SIGNALS, SIGNALS, UNCERTAINTY_SIGNALS, kinds

from ..binding import Binder, is_syncing, set_options
from ..convert import format_scalars
from .fields import SIDES, SchemaFields, same_parsed, show, starting_value

SINGLE = "single condition"
FORCE_QUANTITIES = ("F", "F_d")
"""the quantities only a force constraint has"""


# ---------------------------------------------------------------------- the schema


def monitor_models() -> dict[str, type]:
    """Type -> task-file model of every registered monitor kind, in the order they registered."""
    return {t: kind.spec for t, kind in kinds("monitor").items()}


def is_combinator(model) -> bool:
    return "of" in model.model_fields


def signals(spec: TaskSpec) -> list[str]:
    """Every quantity a threshold may watch: '<constraint>/<quantity>' (F, F_d of force constraints
    only), a sensor's reading 'S/<sensor>/y', an uncertainty's 'U/<name>/estimate', '/sigma', ..."""
    out = []
    for c in spec.constraints:
        if c.enabled:
            out += [f"{c.name}/{q}" for q in SIGNALS if c.kind == "force" or q not in FORCE_QUANTITIES]
    out += [f"S/{x.name}/{q}" for x in getattr(spec, "sensors", []) for q in SENSOR_SIGNALS]
    out += [f"U/{x.name}/{q}" for x in getattr(spec, "uncertainties", []) for q in UNCERTAINTY_SIGNALS]
    return out


def _enabled(d: dict) -> list[str]:
    return [c["name"] for c in d["constraints"] if c.get("enabled", True)]


def default_condition(model, d: dict, like: dict | None = None) -> dict:
    """A monitor of ``model``'s kind with its required fields filled in (the first
    constraint of the task; 1 s; a tolerance of 1 mm), keeping the fields of ``like``
    that the kind has too (a dwell time)."""
    tag = typing.get_args(model.model_fields["type"].annotation)[0]
    out: dict = {"type": tag}
    names = _enabled(d) or [""]
    for name, info in model.model_fields.items():
        if name == "type":
            continue
        if like is not None and name in like and name != "of":
            out[name] = like[name]
            continue
        if not info.is_required():
            continue
        if name == "constraint":
            out[name] = names[0]
        elif name == "signal":
            out[name] = f"{names[0]}/error"
        elif name == "of":
            out[name] = [default_condition(monitor_models()["time"], d)]
        else:
            out[name] = starting_value(info.annotation)
    if all(s in model.model_fields for s in SIDES) and all(out.get(s) is None for s in SIDES):
        out[SIDES[0]] = 0.0
    return out


def describe(m) -> str:
    """A monitor in a few words (the condition and transition lists)."""
    t = m.type
    if t == "time":
        return f"after {m.after:g} s"
    if t == "error_below":
        return f"|{m.constraint} error| < {format_scalars(m.tolerance)}" + (f" for {m.dwell:g} s" if m.dwell else "")
    if t == "threshold":
        sig = m.signal + (f"[{m.index}]" if m.index is not None else "")
        sig = f"|{sig}|" if m.absolute else sig
        side = f"> {m.above:g}" if m.above is not None else f"< {m.below:g}"
        return f"{sig} {side}" + (f" for {m.dwell:g} s" if m.dwell else "")
    if hasattr(m, "of"):
        return f" {t} ".join(f"({describe(s)})" for s in m.of)
    fields = m.model_dump(mode="json", exclude_defaults=True)
    return f"{t}: " + ", ".join(f"{k} {v}" for k, v in fields.items() if k != "type")


# ---------------------------------------------------------------------- the monitor editor


class MonitorEditor:
    """The ``when`` of the selected transition: single condition or a
    combinator of conditions, each condition by its kind's widgets, and the
    whole monitor as JSON."""

    def __init__(self, gui, binder: Binder, transition: Callable[[TaskSpec], object],
                 tdict: Callable[[dict], dict], refresh_all: Callable[[], None],
                 label: Callable[[], str] = lambda: "the monitor"):
        self._label = label
        """what the undo list calls the monitor ('transition 3')"""
        self.models = monitor_models()
        self.kinds = [k for k, m in self.models.items() if not is_combinator(m)]
        self.combinators = [k for k, m in self.models.items() if is_combinator(m)]
        self.transition, self.tdict = transition, tdict
        self.index = 0
        """the condition of a combinator being edited"""
        b = binder
        self.combine = b.bind(gui.add_dropdown("monitor", (SINGLE, *self.combinators),
                                               hint="one condition, or several that must all / any hold"),
                              "monitor combine", self._get_combine, self._set_combine)
        self.condition = gui.add_dropdown("condition", ("—",), hint="the condition the fields below edit")
        self.add_condition = gui.add_button("Add condition", hint="a copy of the selected one")
        self.remove_condition = gui.add_button("Remove condition", color="red")
        self.kind = b.bind(gui.add_dropdown("condition kind", tuple(self.kinds),
                                            hint="; ".join(f"{k}: {(m.__doc__ or k).split(chr(10))[0]}"
                                                           for k, m in self.models.items()
                                                           if not is_combinator(m))),
                           "monitor kind", lambda s: self.cond(s).type, self._set_kind)
        constraints = {"constraint": lambda s: [c.name for c in s.constraints if c.enabled]}
        self.fields = {  # a threshold's signal is a constraint's quantity; another kind's may be anything else
            k: SchemaFields(gui, b, self.models[k], f"monitor {k}", self._cond_of(k), self.cond_dict,
                            choices=constraints | ({"signal": signals} if k == "threshold" else {}))
            for k in self.kinds}
        self.json = b.bind(gui.add_text("monitor (JSON)", "{}", multiline=True,
                                        hint="the whole monitor; nested all / any are edited here"),
                           "monitor JSON", lambda s: json.dumps(self.transition(s).when.model_dump(
                               mode="json", exclude_defaults=True) | {"type": self.transition(s).when.type}),
                           lambda d, v: self.tdict(d).__setitem__("when", _parse_object(v, "monitor")),
                           same=same_parsed(lambda t: _parse_object(t, "monitor")))
        self.refresh_all = refresh_all

        def on_condition(_):
            if is_syncing():
                return
            self.index = label_index(self.condition.value)
            refresh_all()

        def do_add(_):
            i = self.index
            if b.edit(f"add a condition to {self._label()}", lambda d: self._of(d).insert(
                    i + 1, json.loads(json.dumps(self._of(d)[i])))):
                self.index = i + 1
                refresh_all()

        def do_remove(_):
            i = self.index
            if b.edit(f"remove condition {i + 1} of {self._label()}", lambda d: self._of(d).pop(i)):
                self.index = max(0, i - 1)
                refresh_all()

        self.condition.on_update(on_condition)
        self.add_condition.on_click(do_add)
        self.remove_condition.on_click(do_remove)

    # -- access

    def _of(self, d: dict) -> list:
        return self.tdict(d)["when"]["of"]

    def cond(self, spec: TaskSpec):
        """The condition being edited (LookupError: none)."""
        w = self.transition(spec).when
        if w.type in self.combinators:
            if not 0 <= self.index < len(w.of):
                raise LookupError(self.index)
            return w.of[self.index]
        return w

    def cond_dict(self, d: dict) -> dict:
        w = self.tdict(d)["when"]
        return w["of"][self.index] if w["type"] in self.combinators else w

    def _cond_of(self, kind: str):
        def get(spec):
            c = self.cond(spec)
            if c.type != kind:
                raise LookupError(kind)
            return c
        return get

    # -- edits

    def _get_combine(self, spec: TaskSpec) -> str:
        t = self.transition(spec).when.type
        return t if t in self.combinators else SINGLE

    def _set_combine(self, d: dict, v: str) -> None:
        t = self.tdict(d)
        w = t["when"]
        current = w["type"] if w["type"] in self.combinators else SINGLE
        if v == current:
            return
        if v == SINGLE:
            t["when"] = w["of"][min(self.index, len(w["of"]) - 1)]  # the condition shown; undo brings the rest back
        elif current == SINGLE:
            t["when"] = {"type": v, "of": [w]}
        else:
            w["type"] = v
        self.index = 0

    def _set_kind(self, d: dict, kind: str) -> None:
        c = self.cond_dict(d)
        if c["type"] == kind:
            return
        new = default_condition(self.models[kind], d, like=c)
        c.clear()
        c.update(new)

    # -- refresh

    def refresh(self, spec: TaskSpec) -> None:
        try:
            w = self.transition(spec).when
        except LookupError:
            w = None
        combined = w is not None and w.type in self.combinators
        if combined:
            self.index = min(self.index, len(w.of) - 1)
            labels = [f"{i + 1}: {describe(c)}" for i, c in enumerate(w.of)]
            set_options(self.condition, labels, labels[self.index])
        for h in (self.condition, self.add_condition, self.remove_condition):
            show(h, combined)
        try:
            c = self.cond(spec)
        except LookupError:
            c = None
        if c is not None:
            set_options(self.kind, self.kinds + ([c.type] if c.type not in self.kinds else []))
        for h in (self.combine, self.kind, self.json):
            show(h, w is not None)
        for k, f in self.fields.items():
            f.refresh(spec, visible=c is not None and c.type == k)


def label_index(label: str) -> int:
    """The position in a list from its label "3: ..." (0 for "—")."""
    try:
        return int(label.split(":", 1)[0]) - 1
    except ValueError:
        return 0


def _parse_object(text: str, what: str) -> dict:
    try:
        v = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{what}: not valid JSON ({e.msg})") from None
    if not isinstance(v, dict):
        raise ValueError(f"{what}: a JSON object {{\"type\": ...}}, got {type(v).__name__}")
    return v
