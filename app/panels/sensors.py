"""Sensing tab, the sensors: every field of every registered sensor kind.

The kinds are the core's registry (``kinds("sensor")``: kind -> SensorModel,
whose ``spec`` is its task-file model). The fields every sensor has (name,
kind, sigma, rate, delay, seed: :class:`SensorSpec`) have widgets of their
own; the fields a kind adds get widgets generated from its model
(:class:`app.panels.fields.SchemaFields`), one set per kind, shown while a
sensor of that kind is selected. Generic rules, by field name: ``feature``,
``f1`` and ``f2`` are dropdowns of the task's features (f1 and f2 swap when
one takes the other's), ``coords`` is a checkbox per coordinate of the pose
chart (a per-reading sigma list follows it). A kind registered later (a
user's file: ``register_sensor`` of ``taskspec.solver``) gets its widgets at
the panel's next refresh.

A new sensor (and a sensor changed to another kind) starts from the kind's
example noise and its required fields filled from the task.
"""

from __future__ import annotations

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import kinds
from taskspec.solver.model import SensorSpec

from .. import edits
from ..binding import set_options
from ..convert import parse_optional_number
from .common import ItemPanel
from .fields import SchemaFields, opt_text, same_parsed, show, starting_value, summary

SHARED = ("kind", *SensorSpec.model_fields)
"""the fields of every sensor kind (their widgets are the panel's own; kind: what the others depend on)"""
FEATURES = ("feature", "f1", "f2")
"""fields naming a feature of the task"""
COORDS = "coords"
"""a field holding coordinates of the pose chart (what a pose sensor measures)"""
EXAMPLE_SIGMA = 1e-3
"""the noise of a new sensor of a kind that gives no example"""


def sensor_kinds() -> tuple[str, ...]:
    """Every registered sensor kind, in the order they registered."""
    return tuple(kinds("sensor"))


def own_fields(model) -> dict:
    """The fields a sensor kind's model adds to those every sensor has."""
    return {k: v for k, v in model.model_fields.items() if k not in SHARED}


def _feature_names(spec: TaskSpec) -> list[str]:
    return [f.name for f in spec.features]


def pose_coordinates() -> dict[str, str]:
    """The pose chart's coordinates -> their checkbox labels with units (x [m], ..., gamma [rad])."""
    chart = kinds("chart")["pose"]
    return {x: f"{x} [{chart.unit(x)}]" for x in chart.coords}


def default_sensor(kind: str, name: str, spec: TaskSpec) -> dict:
    """A new sensor of ``kind``: the noise of the kind's example, and its required fields filled in
    (features of the task in turn, the first three coordinates - the position -, else by type):
    the author picks them next."""
    model = kinds("sensor")[kind]
    try:
        sigma = model.example(name).get("sigma", EXAMPLE_SIGMA)
    except NotImplementedError:
        sigma = EXAMPLE_SIGMA
    new = {"name": name, "kind": kind, "sigma": sigma}
    features = iter(_feature_names(spec))
    for field, info in own_fields(model.spec).items():
        if not info.is_required():
            continue
        if field in FEATURES:
            new[field] = next(features, "")
        elif field == COORDS:
            new[field] = list(pose_coordinates())[:3]
        else:
            new[field] = starting_value(info.annotation)
    return new


def set_sensor_kind(s: dict, kind: str, spec: TaskSpec) -> None:
    """Another kind of sensor under the same name: the shared fields (noise,
    rate, delay, seed) stay, the kind's own fields get their defaults."""
    if s.get("kind") == kind:
        return
    new = default_sensor(kind, s["name"], spec)
    for key in SHARED:
        if key in s and key != "kind":
            new[key] = s[key]
    if isinstance(new.get("sigma"), list):  # a per-row list means nothing for the new kind
        new["sigma"] = new["sigma"][0]
    s.clear()
    s.update(new)


def rename_sensor(d: dict, old: str, new: str) -> None:
    """References follow: the estimators fusing it, the constraints measured by it."""
    edits.find(d["sensors"], old)["name"] = new
    for e in d["estimators"]:
        e["sensors"] = [new if n == old else n for n in e["sensors"]]
    for c in d["constraints"]:
        if c.get("measured_by") == old:
            c["measured_by"] = new


class SensorsPanel(ItemPanel):
    """Every field of every sensor kind: name, kind, sigma, rate, delay,
    seed, and the kind's own (``kind_fields[kind].handles[field]``)."""

    kind = "sensor"
    key = "sensors"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        names = sensor_kinds()
        self.new_kind = gui.add_dropdown("new sensor kind", names, hint=self._kinds_hint())
        self.add = gui.add_button("Add sensor", hint="a new sensor of the kind above, on the first features")
        self.add_rename_remove(rename_sensor, lambda d, n: edits.remove(d["sensors"], n))
        gui.add_divider()
        b, item, sdict, put = binder, self.item, self.item_dict, self.put

        self.kind_ = b.bind(gui.add_dropdown("kind", names, hint="changing it keeps sigma, rate, delay, seed"),
                            "sensor kind", lambda s: item(s).kind,
                            lambda d, v: set_sensor_kind(sdict(d), v, self.state.spec))
        self.sigma = b.bind_scalars(
            gui.add_text("sigma [N, m or rad]", "0.001",
                         hint="noise standard deviation per reading (one number, or one per reading); also the "
                              "estimators' measurement noise"),
            "sensor sigma", lambda s: item(s).sigma, put("sigma"))
        self.rate = b.bind(gui.add_text("rate [Hz]", "", hint="a divisor of the control rate 1/dt; empty: every tick"),
                           "sensor rate", lambda s: opt_text(item(s).rate), put("rate", parse_optional_number),
                           same=same_parsed(parse_optional_number))
        self.delay = b.bind(gui.add_number("delay [ticks]", 0, step=1,
                                           hint="a sample taken at tick n is delivered at tick n + delay"),
                            "sensor delay", lambda s: item(s).delay, put("delay", int))
        self.seed = b.bind(gui.add_number("seed", 0, step=1, hint="the noise of tick n is a pure function of "
                                                                   "(seed, name, n)"),
                           "sensor seed", lambda s: item(s).seed, put("seed", int))
        self.kind_folder = gui.add_folder("the fields of its kind")
        self.kind_fields: dict[str, SchemaFields] = {}
        """sensor kind -> the widgets of its own fields"""
        self._build_kinds()

        def do_add(_):
            spec = state.spec
            name = edits.unique_name([s.name for s in spec.sensors], self.new_kind.value)
            new = default_sensor(self.new_kind.value, name, spec)
            if binder.edit(f"add sensor {name}", lambda d: d["sensors"].append(new)):
                self.choose(name)

        self.add.on_click(do_add)

    @staticmethod
    def _kinds_hint() -> str:
        return "; ".join(f"{k}: {summary(m.spec.__doc__, k)}" for k, m in kinds("sensor").items())

    def _of_kind(self, kind: str):
        """The selected sensor if it is of ``kind`` (LookupError otherwise: its widgets do not apply)."""
        def get(spec):
            s = self.item(spec)
            if s.kind != kind:
                raise LookupError(kind)
            return s
        return get

    def _build_kinds(self) -> None:
        """Widgets for every registered kind that has none (or whose model was registered again);
        those of a kind no longer registered go."""
        registered = {k: m.spec for k, m in kinds("sensor").items()}
        for kind in [k for k, f in self.kind_fields.items() if registered.get(k) is not f.model]:
            self.kind_fields.pop(kind).remove()
        for kind, model in registered.items():
            if kind in self.kind_fields:
                continue
            with self.kind_folder:
                self.kind_fields[kind] = SchemaFields(
                    self.gui, self.binder, model, "sensor", self._of_kind(kind), self.item_dict,
                    choices={f: _feature_names for f in FEATURES if f in model.model_fields},
                    subsets={COORDS: pose_coordinates()} if COORDS in model.model_fields else {},
                    carry=("sigma",), skip=SHARED, json_rest=True)

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        self._build_kinds()
        names = sensor_kinds()
        set_options(self.new_kind, names)
        set_options(self.kind_, names)
        hint = self._kinds_hint()
        if self.new_kind.hint != hint:
            self.new_kind.hint = hint
        try:
            kind = self.item(spec).kind
        except LookupError:
            kind = None
        for k, fields in self.kind_fields.items():
            fields.refresh(spec, visible=kind == k)
        show(self.kind_folder, kind is not None)
        for h in (self.kind_, self.sigma, self.rate, self.delay, self.seed, self.rename, self.remove):
            h.disabled = kind is None
