"""Constraints panel: add between any two features; chart and its
coordinates, kind, relation, target profile and its parameters, gains, weight, priority, rate
clamp; for force constraints the stiffness model and the simulated contact.

Numbers that may be one per coordinate (profile values, weights, stiffness)
are text fields: ``0.5`` for all coordinates, ``0.007, 0.035`` for each.

The coordinate checkboxes are the chosen chart's coordinates (each with the
chart's description as its hint): they are rebuilt when the selected
constraint's chart changes.

Above them: :class:`NewConstraintForm` (a constraint between the two
features last selected, its coordinates chosen from a list that says what
each means) and :class:`LiveTable` (every constrained coordinate's value,
desired value and error, live).
"""

from __future__ import annotations

import math

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import DEFAULT_CHART, kinds

from .. import edits
from ..binding import is_syncing, set_markdown, set_options
from ..convert import (format_json, format_opening, format_scalars, parse_float_list, parse_json, parse_opening,
                       parse_optional_number, parse_scalars)
from .common import NONE, ItemPanel
from .fields import SWAPPED

PROFILE_TYPES = ("constant", "ramp", "sine", "waypoints")
MEASURED_BY_MODEL = "(model)"
"""measured_by: none (z from the model)"""
_FIELDS = {
    "constant": {"value"},
    "ramp": {"start", "end", "t0", "duration"},
    "sine": {"offset", "amplitude", "period", "phase", "t0", "t1"},
    "waypoints": {"times", "values"},
}


class ConstraintsPanel(ItemPanel):
    kind = "constraint"
    key = "constraints"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        self.add = gui.add_button("Add constraint", hint="between the first two features; choose f1 and f2 below")
        self.add_rename_remove(edits.rename_constraint, edits.remove_constraint)
        gui.add_divider()
        self._geometry_fields()
        with gui.add_folder("profile z_d(t) (F_d(t) for force) [m, rad, N]"):
            self._profile_fields()
        with gui.add_folder("gains, weight, priority"):
            self._gain_fields()
        self.force_folder = gui.add_folder("force (kind force)")
        with self.force_folder:
            self._force_fields()
        self.add_extra_fields({"name", "f1", "f2", "chart", "coords", "kind", "relation", "target",
                               "lower", "upper", "gain", "gain_d", "weight", "priority", "max_rate",
                               "force", "enabled", "measured_by"})
        # z_m (F_m) from a sensor instead of the model: a dropdown of the task's sensors
        self.measured_by = binder.bind(
            gui.add_dropdown("measured by", (MEASURED_BY_MODEL,),
                             hint=f"a sensor giving z_m (a range, a pose) or F_m (a force); {MEASURED_BY_MODEL}: z "
                                  "from the model"),
            "constraint measured_by", lambda s: self.item(s).measured_by or MEASURED_BY_MODEL,
            self.put("measured_by", lambda v: None if v == MEASURED_BY_MODEL else v))
        self.extra["measured_by"] = self.measured_by

        def do_add(_):
            feats = [f.name for f in state.spec.features]
            name = edits.unique_name([c.name for c in state.spec.constraints], "constraint")
            f1, f2 = (feats + ["", ""])[:2]
            new = {"name": name, "f1": f1, "f2": f2, "coords": ["x", "y", "z"],
                   "target": {"type": "constant", "value": 0.0}}
            if binder.edit(f"add constraint {name}", lambda d: d["constraints"].append(new)):
                self.choose(name)

        self.add.on_click(do_add)

    # ------------------------------------------------------------------ the sections' widgets

    def _geometry_fields(self) -> None:
        """f1, f2, the chart and its coordinates, kind, relation, enabled."""
        gui, b, item, cdict = self.gui, self.binder, self.item, self.item_dict

        def feature(key):
            return lambda d, v: edits.swap_pair(cdict(d), SWAPPED, key, v)

        self.f1 = b.bind(gui.add_dropdown("f1", (NONE,), hint="reference feature: coordinates are of f2 in f1"),
                         "constraint f1", lambda s: item(s).f1, feature("f1"))
        self.f2 = b.bind(gui.add_dropdown("f2", (NONE,), hint="choosing f1's feature swaps the two"),
                         "constraint f2", lambda s: item(s).f2, feature("f2"))
        self.chart = b.bind(gui.add_dropdown("chart", chart_names(), initial_value=DEFAULT_CHART,
                                             hint=_chart_hint()),
                            "constraint chart", lambda s: item(s).chart, lambda d, v: edits.set_chart(cdict(d), v))
        self.coords: dict[str, object] = {}
        """the coordinates of the selected constraint's chart -> their checkboxes"""
        self._coords_chart: str | None = None
        self.coords_folder = gui.add_folder("coordinates of f2 in f1")
        self._rebuild_coords(DEFAULT_CHART)
        self.kind_ = b.bind(gui.add_dropdown("kind", law_names()), "constraint kind",
                            lambda s: item(s).kind, lambda d, v: edits.set_kind(cdict(d), v, d))
        self.relation = b.bind(gui.add_dropdown("relation", ("=", "<=", ">=", "range")), "constraint relation",
                               lambda s: item(s).relation, lambda d, v: edits.set_relation(cdict(d), v))
        self.enabled = b.bind(gui.add_checkbox("enabled", True), "constraint enabled",
                              lambda s: item(s).enabled, self.put("enabled", bool))

    def _profile_fields(self) -> None:
        """The profile slot (target, or lower and upper), its type and every type's parameters."""
        gui, b, pf, pput = self.gui, self.binder, self._profile_field, self._pput
        self.slot = gui.add_dropdown("profile", ("target",), hint="target; lower and upper for a range")
        self.slot.on_update(lambda _: None if is_syncing() else self.refresh_all())
        self.ptype = b.bind(gui.add_dropdown("type", PROFILE_TYPES), "profile type",
                            lambda s: self.profile(s).type,
                            lambda d, v: self._set_profile_type(self.item_dict(d), v))
        self.p = {}
        for name in ("value", "start", "end", "offset", "amplitude"):
            self.p[name] = b.bind_scalars(gui.add_text(name, "0"), f"profile {name}", pf(name), pput(name))
        self.p["period"] = b.bind(gui.add_number("period [s]", 1.0, step=1e-3), "profile period",
                                  pf("period"), pput("period", float))
        self.p["phase"] = b.bind_scalars(gui.add_text("phase [rad]", "0"), "profile phase", pf("phase"),
                                         pput("phase"))
        self.p["t0"] = b.bind(gui.add_number("t0 [s]", 0.0, step=1e-3), "profile t0", pf("t0"), pput("t0", float))
        self.p["duration"] = b.bind(gui.add_number("duration [s]", 1.0, step=1e-3), "profile duration",
                                    pf("duration"), pput("duration", float))
        self.p["t1"] = b.bind(gui.add_text("t1 [s]", "", hint="end of the sine; empty: forever"), "profile t1",
                              lambda s: _opt(pf("t1")(s), self.profile(s).type == "sine"),
                              pput("t1", parse_optional_number), same=_same_opt)
        self.p["times"] = b.bind(gui.add_text("times [s]", "0", hint="comma-separated"), "waypoint times",
                                 lambda s: format_scalars(list(pf("times")(s))) if pf("times")(s) else None,
                                 pput("times", parse_float_list), same=_same_list)
        self.p["values"] = b.bind(gui.add_text("values", "[0]", hint="JSON list: one entry per time"),
                                  "waypoint values",
                                  lambda s: format_json(pf("values")(s)) if pf("values")(s) else None,
                                  pput("values", lambda v: parse_json(v, list, "values")), same=_same_json)

    def _gain_fields(self) -> None:
        gui, b, item, put = self.gui, self.binder, self.item, self.put
        self.gain = b.bind(gui.add_number("gain K_P [1/s]", 10.0, step=1e-3), "constraint gain",
                           lambda s: item(s).gain, put("gain", float))
        self.gain_d = b.bind(gui.add_text("gain K_D [1/s]", "", hint="acceleration mode; empty: 2 sqrt(K_P)"),
                             "constraint gain_d", lambda s: _opt(item(s).gain_d),
                             put("gain_d", parse_optional_number), same=_same_opt)
        self.weight = b.bind_scalars(gui.add_text("weight", "1"), "constraint weight",
                                     lambda s: item(s).weight, put("weight"))
        self.priority = b.bind(gui.add_number("priority", 0, step=1, hint="0 is the highest"),
                               "constraint priority", lambda s: item(s).priority, put("priority", int))
        self.max_rate = b.bind(gui.add_text("max rate", "", hint="clamp on |commanded zdot| [m/s, rad/s]; empty: none"),
                               "constraint max_rate", lambda s: _opt(item(s).max_rate),
                               put("max_rate", parse_optional_number), same=_same_opt)

    def _force_fields(self) -> None:
        """The contact model (k, sign, c) and the simulated contact (k_real, c_real, surface offset, opening)."""
        gui, b, item, cdict, contact = self.gui, self.binder, self.item, self.item_dict, self._contact
        self.stiffness = b.bind_scalars(gui.add_text("stiffness k [N/m]", "1000",
                                                     hint="k per coordinate, or one for all; a compliant contact: "
                                                          "its matrix, rows split by ';'"), "force stiffness",
                                        lambda s: item(s).force.stiffness,
                                        lambda d, v: cdict(d)["force"].__setitem__("stiffness", v))
        self.sign = b.bind(gui.add_dropdown("sign", ("-1", "1"), hint="-1: pushing (decreasing z) increases F"),
                           "force sign", lambda s: str(item(s).force.sign),
                           lambda d, v: cdict(d)["force"].__setitem__("sign", int(v)))
        self.damping = b.bind_scalars(gui.add_text("damping c [N s/m]", "0",
                                                   hint="the contact model F = sign (k z + c zdot); 0: none"),
                                      "force damping", lambda s: item(s).force.damping,
                                      lambda d, v: cdict(d)["force"].__setitem__("damping", v))
        self.k_real = b.bind(gui.add_text("simulated k_real [N/m]", "", hint="the real environment; empty: k"),
                             "contact stiffness", lambda s: _opt(contact(s).stiffness if contact(s) else None),
                             lambda d, v: self._set_contact(d, "stiffness", parse_optional_number(v)),
                             same=_same_opt)
        self.c_real = b.bind(gui.add_text("simulated c_real [N s/m]", "", hint="the real contact's damping; "
                                          "empty: the model's c"),
                             "contact damping", lambda s: _opt(contact(s).damping if contact(s) else None),
                             lambda d, v: self._set_contact(d, "damping", parse_optional_number(v)),
                             same=_same_opt)
        self.surface = b.bind(gui.add_number("simulated surface offset [m]", 0.0, step=1e-4), "contact offset",
                              lambda s: contact(s).offset if contact(s) else 0.0,
                              lambda d, v: self._set_contact(d, "offset", float(v)))
        self.opening = b.bind(gui.add_text("simulated opening x y r [m]", "",
                                           hint="a hole in the real surface (f1's x-y plane): no contact while "
                                                "f2 is within r of (x, y); for a force row on z alone. "
                                                "Empty: none"),
                              "contact opening",
                              lambda s: format_opening(contact(s).opening if contact(s) else None),
                              lambda d, v: self._set_contact(d, "opening", parse_opening(v)))

        self.force_frame = b.bind(gui.add_dropdown("stiffness matrix basis", ("coords", "f2"),
                                                   hint="a compliant contact: 'coords', K in the constraint's "
                                                        "coordinates; 'f2', the mount's 6 x 6 at f2 (v, omega)"),
                                  "force frame", lambda s: item(s).force.frame,
                                  lambda d, v: cdict(d)["force"].__setitem__("frame", v))
        self.k_matrix = b.bind(gui.add_text("simulated mount K_real", "",
                                            hint="a compliant contact's real mount, rows split by ';' (in the "
                                                 "model's basis); empty: the model's"),
                               "contact matrix", lambda s: format_scalars(contact(s).matrix) if contact(s) else "",
                               lambda d, v: self._set_contact(d, "matrix", parse_matrix(v)), same=_same_matrix)

    # ------------------------------------------------------------------ coordinates

    def _rebuild_coords(self, chart_name: str) -> None:
        """One checkbox per coordinate of the chart, its description as the hint
        (rebuilt only when the chart changes)."""
        if chart_name == self._coords_chart or chart_name not in kinds("chart"):
            return
        self._coords_chart = chart_name
        chart = kinds("chart")[chart_name]
        old = list(self.coords.values())
        self.binder.unbind(old)
        for h in old:
            h.remove()
        self.coords = {}
        item, cdict, b = self.item, self.item_dict, self.binder
        with self.coords_folder:
            for x in chart.coords:
                self.coords[x] = b.bind(
                    self.gui.add_checkbox(x, False, hint=coordinate_hint(chart, x)), f"coordinate {x}",
                    lambda s, x=x: x in item(s).coords,
                    lambda d, v, x=x: edits.set_coords(
                        cdict(d), [c for c in cdict(d)["coords"] if c != x] + ([x] if v else [])))

    # ------------------------------------------------------------------ profile helpers

    def profile(self, spec: TaskSpec):
        p = getattr(self.item(spec), self.slot.value, None)
        if p is None:
            raise LookupError(self.slot.value)
        return p

    def _profile_field(self, field):
        def get(spec):
            p = self.profile(spec)
            return getattr(p, field) if field in _FIELDS[p.type] else None

        return get

    def _pput(self, field, cast=lambda v: v):
        return lambda d, v: self.item_dict(d)[self.slot.value].__setitem__(field, cast(v))

    def _set_profile_type(self, c: dict, kind: str) -> None:
        slot = self.slot.value
        if (c.get(slot) or {}).get("type") != kind:
            c[slot] = edits.default_profile(kind, c.get(slot))

    def _contact(self, spec: TaskSpec):
        return spec.simulation.contacts.get(self.selected)

    def _set_contact(self, d: dict, field: str, value) -> None:
        """Edit simulation.contacts of the selected constraint; an entry with
        only defaults is dropped, so files stay as short as the author's."""
        contacts = d["simulation"]["contacts"]
        entry = contacts.setdefault(self.selected, {"stiffness": None, "offset": 0.0})
        entry[field] = value
        if not entry.get("offset") and all(entry.get(k) is None for k in ("stiffness", "damping", "opening", "matrix")):
            contacts.pop(self.selected)

    # ------------------------------------------------------------------ refresh

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        feats = [f.name for f in spec.features] or [NONE]
        set_options(self.f1, feats)
        set_options(self.f2, feats)
        try:
            c = self.item(spec)
        except LookupError:
            c = None
        set_options(self.chart, chart_names())
        set_options(self.kind_, law_names())
        set_options(self.measured_by, (MEASURED_BY_MODEL, *(s.name for s in spec.sensors)))
        self._rebuild_coords(c.chart if c is not None else DEFAULT_CHART)
        slots = ("lower", "upper") if c is not None and c.relation == "range" else ("target",)
        set_options(self.slot, slots)
        try:
            ptype = self.profile(spec).type
        except LookupError:
            ptype = None
        for name, h in self.p.items():
            h.visible = ptype is not None and name in _FIELDS[ptype]
        is_force = c is not None and c.kind == "force"
        compliant = c is not None and c.kind == "compliant"  # a stiffness matrix, a rigid contact: no k_real, opening
        for h in (self.stiffness, self.sign):
            h.visible = is_force or compliant
        for h in (self.force_frame, self.k_matrix):
            h.visible = compliant
        for h in (self.k_real, self.surface, self.opening):
            h.visible = is_force
        for h in (self.f1, self.f2, self.chart, self.kind_, self.relation, self.enabled, self.ptype, self.rename,
                  self.remove, *self.coords.values()):
            h.disabled = c is None


def chart_names() -> tuple[str, ...]:
    """Every registered chart, the default (pose) first."""
    return tuple(sorted(kinds("chart"), key=lambda n: (n != DEFAULT_CHART, n)))


def law_names() -> tuple[str, ...]:
    """Every registered constraint kind: geometric, force, then any others."""
    first = ("geometric", "force")
    return tuple(k for k in first if k in kinds("law")) + tuple(sorted(k for k in kinds("law") if k not in first))


def coordinate_hint(chart, coord: str) -> str:
    """The chart's description of a coordinate, with its unit unless it says one."""
    text = chart.descriptions.get(coord, coord)
    return text if text.rstrip().endswith("]") or f"[{chart.unit(coord)}]" in text else f"{text} [{chart.unit(coord)}]"


def _chart_hint() -> str:
    return "how the pose of f2 in f1 becomes coordinates (changing it starts again from its first coordinate): " \
        + "; ".join(f"{n}: {', '.join(kinds('chart')[n].coords)}" for n in chart_names())


def _opt(v, applicable: bool = True):
    if not applicable:
        return None
    return "" if v is None else repr(float(v))


def _same_list(a: str, b: str) -> bool:
    try:
        return parse_float_list(a) == parse_float_list(b)
    except ValueError:
        return False


def _same_json(a: str, b: str) -> bool:
    try:
        return parse_json(a, list, "") == parse_json(b, list, "")
    except ValueError:
        return False


def parse_matrix(text: str):
    """'' -> None (the model's), else a matrix 'a, b; c, d' (ValueError if it is not one)."""
    if not text.strip():
        return None
    m = parse_scalars(text)
    if not (isinstance(m, list) and m and isinstance(m[0], list)):
        raise ValueError(f"'{text}' is not a matrix: give its rows separated by ';'")
    return m


def _same_matrix(a: str, b: str) -> bool:
    try:
        return parse_matrix(a) == parse_matrix(b)
    except ValueError:
        return False


def _same_opt(a: str, b: str) -> bool:
    try:
        return parse_optional_number(a) == parse_optional_number(b)
    except ValueError:
        return False


# ---------------------------------------------------------------------- a new constraint in one step


def coordinate_choices(chart_name: str) -> dict[str, list[str]]:
    """What the 'coordinates' list of a new constraint offers for a chart:
    each coordinate with the chart's description of it (and its unit), then
    the chart's groups (all positions, all angles, everything)."""
    chart = kinds("chart")[chart_name]
    out = {coordinate_hint(chart, x): [x] for x in chart.coords}
    lin = [x for x in chart.coords if x not in chart.angular]
    ang = [x for x in chart.coords if x in chart.angular]
    if len(lin) > 1 and ang:
        out[f"{', '.join(lin)}: position of f2's origin in f1 [m]"] = lin
    if len(ang) > 1:
        out[f"{', '.join(ang)}: orientation of f2 in f1 [rad]"] = ang
    if len(chart.coords) > 1:
        out[f"{', '.join(chart.coords)}: all of the {chart_name} chart"] = list(chart.coords)
    return out


def new_constraint(d: dict, f1: str, f2: str, chart: str, coords: list[str], relation: str, value) -> str:
    """Append to task dict ``d`` a constraint holding ``coords`` of f2 in f1
    (``relation`` '=', '<=' or '>=') at the constant ``value`` (one number,
    or one per coordinate). Returns its name."""
    base = f"{'_'.join(coords) if len(coords) <= 2 else chart}_{f2}"
    name = edits.unique_name([c["name"] for c in d["constraints"]], base)
    c = {"name": name, "f1": f1, "f2": f2, "coords": list(coords), "relation": relation,
         "target": {"type": "constant", "value": value}}
    if chart != DEFAULT_CHART:
        c["chart"] = chart
    d["constraints"].append(c)
    return name


class NewConstraintForm:
    """'Add constraint between the selected features': f1 and f2 (the last
    two features selected in this tab, in the 3D view or the panels), the
    chart and the coordinates from a list that says what each one is, the
    relation and the value."""

    def __init__(self, gui, state, binder, *, on_added=None):
        self.state = state
        self.binder = binder
        self.on_added = on_added
        self.folder = gui.add_folder("add a constraint between the selected features")
        with self.folder:
            self.f1 = gui.add_dropdown("new: f1", (NONE,), hint="reference feature: the coordinates are of f2 in f1")
            self.f2 = gui.add_dropdown("new: f2", (NONE,), hint="the feature whose pose in f1 is constrained")
            self.chart = gui.add_dropdown("new: chart", chart_names(), initial_value=DEFAULT_CHART,
                                          hint=_chart_hint())
            self.coords = gui.add_dropdown("new: coordinates", tuple(coordinate_choices(DEFAULT_CHART)),
                                           hint="what is held: each entry says what the coordinate means")
            self.relation = gui.add_dropdown("new: relation", ("=", "<=", ">="))
            self.value = gui.add_text("new: value", "0", hint="[m] or [rad] as the coordinate says; one number, "
                                                              "or one per coordinate separated by commas")
            self.add = gui.add_button("Add constraint between the selected features")
        self.chart.on_update(lambda _: None if is_syncing() else self._chart_changed())
        self.add.on_click(lambda _: self.submit())

    def _chart_changed(self) -> None:
        choices = tuple(coordinate_choices(self.chart.value))
        set_options(self.coords, choices, choices[0])

    def picked(self, features: list[str]) -> None:
        """The last two features selected in this tab become f1 and f2 (older first)."""
        opts = tuple(self.f1.options)
        pair = [f for f in features if f in opts][-2:]
        if len(pair) == 2:
            set_options(self.f1, opts, pair[0])
            set_options(self.f2, opts, pair[1])
        elif len(pair) == 1 and self.f2.value != pair[0]:
            set_options(self.f2, opts, pair[0])

    def submit(self) -> bool:
        f1, f2 = self.f1.value, self.f2.value
        origin = self.binder.origin
        if NONE in (f1, f2) or f1 == f2:
            self.state.say("choose two different features f1 and f2 (click them in the 3D view)", error=True,
                           origin=origin)
            return False
        coords = coordinate_choices(self.chart.value).get(self.coords.value)
        if coords is None:
            self.state.say("choose the coordinates", error=True, origin=origin)
            return False
        try:
            value = parse_scalars(self.value.value)
        except ValueError as e:
            self.state.say(f"refused (new constraint value): {e}", error=True, origin=origin)
            return False
        made: list[str] = []
        what = f"add constraint {f2} in {f1}: {', '.join(coords)} {self.relation.value} {self.value.value}"
        if not self.binder.edit(what, lambda d: made.append(
                new_constraint(d, f1, f2, self.chart.value, coords, self.relation.value, value))):
            return False
        if self.on_added is not None:
            self.on_added(made[-1])
        return True

    def refresh(self, spec: TaskSpec) -> None:
        feats = [f.name for f in spec.features] or [NONE]
        for h in (self.f1, self.f2):
            set_options(h, feats, h.value if h.value in feats else feats[-1 if h is self.f2 else 0])
        set_options(self.chart, chart_names())
        if self.coords.value not in coordinate_choices(self.chart.value):
            self._chart_changed()
        self.add.disabled = len(spec.features) < 2


# ---------------------------------------------------------------------- live values


def _display(unit: str) -> tuple[float, str]:
    """Scale and unit shown for a coordinate in ``unit`` (m -> mm, rad -> deg)."""
    return (1000.0, "mm") if unit == "m" else (180.0 / math.pi, "deg") if unit == "rad" else (1.0, unit)


def live_rows(task, rec, z_now=None) -> list[tuple[str, str, str, str, str]]:
    """(row, value, desired, error, unit) of every constrained coordinate: from
    the tick record ``rec`` (its z, z_d, error; F and F_d for force rows),
    or only the values ``z_now`` before the first tick. A row the tick's phase
    does not activate says "inactive", and a ``measured_by`` row whose sensor
    holds no reading says "no reading": their logged error is 0, which is no
    measurement (the same the run's summary says)."""
    out = []
    relation = {c.name: c.relation for c in task.spec.constraints}
    phases = task.spec.phases
    phase = phases[rec.phase] if rec is not None and phases and 0 <= rec.phase < len(phases) else None
    for c in task.constraints:
        kind = relation.get(c.name, "=")
        if phase is not None and phase.constraints is not None and c.name not in phase.constraints:
            out += [(f"{c.name}.{x}" + (" (force)" if c.force_slice is not None else ""), "–", "–",
                     f"inactive in {phase.name}", "") for x in c.coords]
            continue
        rel = {"=": "", "<=": "≤ ", ">=": "≥ "}.get(kind, "")
        for i, x in enumerate(c.coords):
            r = c.rows.start + i
            label = f"{c.name}.{x}"
            if c.force_slice is not None:
                j = c.force_slice.start + i
                fu = "N m" if c.chart.unit(x) == "rad" else "N"  # a force row on an angle is a moment
                if rec is None or len(rec.F) <= j:
                    out.append((label + " (force)", "–", "–", "–", fu))
                else:
                    out.append((label + " (force)", f"{rec.F[j]:.3f}", f"{rel}{rec.F_d[j]:.3f}",
                                f"{rec.error[r]:+.3f}", fu))
                continue
            k, unit = _display(c.chart.unit(x))
            if rec is None or len(rec.z) <= r:
                v = "–" if z_now is None or len(z_now) <= r else f"{z_now[r] * k:.3f}"
                out.append((label, v, "–", "–", unit))
                continue
            desired = f"{rel}{rec.z_d[r] * k:.3f}" if kind != "range" else "(range)"
            if rec.unread is not None and rec.unread[r]:
                out.append((label, "–", desired, "no reading", unit))
                continue
            out.append((label, f"{rec.z[r] * k:.3f}", desired, f"{rec.error[r] * k:+.3f}", unit))
    return out


def live_table(rows) -> str:
    if not rows:
        return "*no constraints yet*"
    lines = ["| coordinate | value | desired | error | unit |", "|:--|--:|--:|--:|:--|"]
    lines += [f"| {a} | {b} | {c} | {d} | {e} |" for a, b, c, d, e in rows]
    return "\n".join(lines)


class LiveTable:
    """The constraints' coordinates now: value, desired value, error, with units."""

    def __init__(self, gui, state):
        self.state = state
        self.folder = gui.add_folder("live: value, desired value, error")
        with self.folder:
            self.table = gui.add_markdown("*no constraints yet*")
        self._key = None

    def update(self) -> None:
        st = self.state
        with st.lock:
            rec = st.last if st.last_revision == st.revision else None
            key = (st.revision, None if rec is None else rec.n, st.epoch)
            if key == self._key:
                return
            self._key = key
            z_now = None if rec is not None else st.sim.kin.z.copy()
            text = live_table(live_rows(st.task, rec, z_now))
        set_markdown(self.table, text)
