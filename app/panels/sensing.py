"""Sensing tab: sensors, uncertainties, estimators and the simulated truth
(De Schutter et al., IJRR 2007: the loop of sensing, estimation and
model-based feedback), every field of the core's sensing models (its
``spec_sensing``) editable; the estimator status line; and the live plots of estimate
against truth with a +-3 sigma band.

Each field is bound through the tab's :class:`Binder`, so an edit goes
through :meth:`AppState.edit` (undo, redo, validation, the refusal shown
under the field with the schema's message and the widget reverted). The
panels only do what the user asked and keep names consistent on a rename
(a sensor renamed in the estimators and in ``measured_by``); anything the
schema refuses (a sigma of 0, a rate that does not divide the control rate,
an estimator on an unknown sensor) is left to the schema, so the GUI says
exactly what ``taskspec validate`` would.

Per-coordinate numbers (a sensor's sigma, an uncertainty's sigma, mean,
process noise, rate sigma and rate mean) are text fields: ``0.01`` for all
coordinates, ``0.01, 0.02`` one each. Toggling a coordinate carries such
lists along (the entries of the kept coordinates stay, a new one gets the
first entry), so that the common edit is never refused for a length.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import EstimatorStatus
from taskspec.solver.model import EstimatorSpec, Pose

from .. import edits
from ..binding import PoseFields, is_syncing, set_markdown, set_options
from ..convert import parse_optional_number
from .common import NONE, ItemPanel

SENSOR_KINDS = ("force", "distance", "pose")
POSE_SENSOR_COORDS = ("x", "y", "z", "alpha", "beta", "gamma")
UNCERTAINTY_COORDS = ("x", "y", "z", "roll", "pitch", "yaw", "radius")
ANGULAR = frozenset({"roll", "pitch", "yaw", "alpha", "beta", "gamma"})
PROCESS_MODELS = ("constant", "random_walk", "constant_velocity")
MOTIONS = ("none", "constant_velocity", "sine")
MODEL_VALUE = "(model)"
"""the measured_by choice 'no sensor: z from the model'"""
REAL_SHAPES = ("as modelled", "differs")
_SENSOR_COMMON = ("name", "kind", "sigma", "rate", "delay", "seed")
_UNCERTAINTY_LISTS = ("sigma", "mean", "process_noise", "rate_sigma", "rate_mean")


# ---------------------------------------------------------------------- edits of the JSON dict


def carry_lists(item: dict, fields, old: list[str], new: list[str]) -> None:
    """Per-coordinate lists of ``item`` re-indexed from coordinates ``old``
    to ``new``: kept coordinates keep their entry, a new one gets the first
    entry (scalars stay scalars)."""
    for key in fields:
        v = item.get(key)
        if not isinstance(v, list) or not v:
            continue
        item[key] = [v[old.index(c)] if c in old and old.index(c) < len(v) else v[0] for c in new]


def set_sensor_coords(s: dict, coords: list[str]) -> None:
    """A pose sensor's coordinates (kept in the pose chart's order) and its sigma list with them."""
    new = [c for c in POSE_SENSOR_COORDS if c in coords]
    carry_lists(s, ("sigma",), list(s.get("coords") or []), new)
    s["coords"] = new


def set_uncertainty_coords(u: dict, coords: list[str]) -> None:
    """An uncertainty's coordinates (in chi's order) and every per-coordinate list with them."""
    new = [c for c in UNCERTAINTY_COORDS if c in coords]
    carry_lists(u, _UNCERTAINTY_LISTS, list(u.get("coords") or []), new)
    u["coords"] = new


def set_pose_feature(s: dict, key: str, feature: str) -> None:
    """Choosing for f1 the feature that is f2 (or the reverse) swaps them, as in the constraints panel:
    picking the pair the other way round is one click, not a refused edit and a second one."""
    other = "f2" if key == "f1" else "f1"
    if s.get(other) == feature and s.get(key) != feature:
        s[other] = s.get(key)
    s[key] = feature


def default_sensor(kind: str, name: str, spec: TaskSpec) -> dict:
    """A new sensor of ``kind`` on the first features of the task (the author picks them next)."""
    feats = [f.name for f in spec.features]
    if kind == "force":
        return {"name": name, "kind": "force", "sigma": 0.1}
    if kind == "distance":
        return {"name": name, "kind": "distance", "feature": (feats or [""])[0], "sigma": 0.0005}
    if kind == "pose":
        f1, f2 = (feats + ["", ""])[:2]
        return {"name": name, "kind": "pose", "f1": f1, "f2": f2, "coords": ["x", "y", "z"], "sigma": 0.002}
    raise ValueError(f"kind: '{kind}' is not a sensor kind ({', '.join(SENSOR_KINDS)})")


def set_sensor_kind(s: dict, kind: str, spec: TaskSpec) -> None:
    """Another kind of sensor under the same name: the common fields (noise,
    rate, delay, seed) stay, the kind's own fields get their defaults."""
    if s.get("kind") == kind:
        return
    new = default_sensor(kind, s["name"], spec)
    for key in _SENSOR_COMMON:
        if key in s and key not in ("kind",):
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


def rename_uncertainty(d: dict, old: str, new: str) -> None:
    edits.find(d["uncertainties"], old)["name"] = new
    for e in d["estimators"]:
        e["uncertainties"] = [new if n == old else n for n in e["uncertainties"]]


def rename_estimator(d: dict, old: str, new: str) -> None:
    edits.find(d["estimators"], old)["name"] = new


def toggle(names: list[str], name: str, on: bool, order) -> list[str]:
    """``names`` with ``name`` in or out, in the order of ``order``."""
    chosen = (set(names) | {name}) if on else (set(names) - {name})
    return [n for n in order if n in chosen]


def _parse_names(text: str) -> list[str]:
    """'a, b' -> ['a', 'b'] (empty: [])."""
    return [n.strip() for n in text.split(",") if n.strip()]


def _same_names(a: str, b: str) -> bool:
    return _parse_names(a) == _parse_names(b)


def _opt(v) -> str:
    return "" if v is None else repr(float(v))


def _same_opt(a: str, b: str) -> bool:
    try:
        return parse_optional_number(a) == parse_optional_number(b)
    except ValueError:
        return False


def _vec(v) -> list[float]:
    return [float(x) for x in v]


# ---------------------------------------------------------------------- sensors


class SensorsPanel(ItemPanel):
    """Every field of every sensor kind: name, kind, sigma, rate, delay,
    seed; force: filter time constant; distance: feature, min and max
    range, targets; pose: f1, f2 and the coordinates it measures."""

    kind = "sensor"
    key = "sensors"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        self.new_kind = gui.add_dropdown("new sensor kind", SENSOR_KINDS, initial_value="distance",
                                         hint="force: the force constraints' sensor; distance: a range sensor along "
                                              "a feature's z axis; pose: a camera seeing one feature from another")
        self.add = gui.add_button("Add sensor", hint="a new sensor of the kind above, on the first features")
        self.add_rename_remove(rename_sensor, lambda d, n: edits.remove(d["sensors"], n))
        gui.add_divider()
        b, item, sdict = binder, self.item, self.item_dict

        def put(field, cast=lambda v: v):
            return lambda d, v: sdict(d).__setitem__(field, cast(v))

        def only(kind, field, wrap=lambda v: v):
            def get(spec):
                s = item(spec)
                return wrap(getattr(s, field)) if s.kind == kind else None
            return get

        self.kind_ = b.bind(gui.add_dropdown("kind", SENSOR_KINDS, hint="changing it keeps sigma, rate, delay, seed"),
                            "sensor kind", lambda s: item(s).kind,
                            lambda d, v: set_sensor_kind(sdict(d), v, self.state.spec))
        self.sigma = b.bind_scalars(
            gui.add_text("sigma [N, m or rad]", "0.001",
                         hint="noise standard deviation per reading (one number, or one per reading); also the "
                              "estimators' measurement noise"),
            "sensor sigma", lambda s: item(s).sigma, put("sigma"))
        self.rate = b.bind(gui.add_text("rate [Hz]", "", hint="a divisor of the control rate 1/dt; empty: every tick"),
                           "sensor rate", lambda s: _opt(item(s).rate), put("rate", parse_optional_number),
                           same=_same_opt)
        self.delay = b.bind(gui.add_number("delay [ticks]", 0, step=1,
                                           hint="a sample taken at tick n is delivered at tick n + delay"),
                            "sensor delay", lambda s: item(s).delay, put("delay", int))
        self.seed = b.bind(gui.add_number("seed", 0, step=1, hint="the noise of tick n is a pure function of "
                                                                   "(seed, name, n)"),
                           "sensor seed", lambda s: item(s).seed, put("seed", int))
        # force
        self.filter = b.bind(gui.add_number("filter time constant [s]", 0.0, step=1e-4, hint="first order; 0: none"),
                             "sensor filter_time_constant", only("force", "filter_time_constant"),
                             put("filter_time_constant", float))
        # distance
        self.feature = b.bind(gui.add_dropdown("feature (beam origin, along +z)", (NONE,)), "sensor feature",
                              only("distance", "feature"), put("feature"))
        self.min_range = b.bind(gui.add_number("min range [m]", 0.0, step=1e-4), "sensor min_range",
                                only("distance", "min_range"), put("min_range", float))
        self.max_range = b.bind(gui.add_number("max range [m]", 2.0, step=1e-4), "sensor max_range",
                                only("distance", "max_range"), put("max_range", float))
        self.targets = b.bind(gui.add_text("targets", "", hint="objects the beam can hit, comma-separated; empty: "
                                                               "every world object with a shape"),
                              "sensor targets", only("distance", "targets", lambda v: ", ".join(v)),
                              put("targets", _parse_names), same=_same_names)
        # pose
        self.f1 = b.bind(gui.add_dropdown("f1 (camera)", (NONE,), hint="choosing f2's feature swaps the two"),
                         "sensor f1", only("pose", "f1"), lambda d, v: set_pose_feature(sdict(d), "f1", v))
        self.f2 = b.bind(gui.add_dropdown("f2 (observed)", (NONE,), hint="choosing f1's feature swaps the two"),
                         "sensor f2", only("pose", "f2"), lambda d, v: set_pose_feature(sdict(d), "f2", v))
        self.coords: dict[str, object] = {}
        self.coords_folder = gui.add_folder("measured coordinates of f2 in f1 (pose chart)")
        with self.coords_folder:
            for x in POSE_SENSOR_COORDS:
                unit = "rad" if x in ANGULAR else "m"
                self.coords[x] = b.bind(
                    gui.add_checkbox(f"{x} [{unit}]", False), f"sensor coordinate {x}",
                    lambda s, x=x: x in item(s).coords if item(s).kind == "pose" else None,
                    lambda d, v, x=x: set_sensor_coords(sdict(d), toggle(sdict(d)["coords"], x, v,
                                                                         POSE_SENSOR_COORDS)))
        self._by_kind = {"force": (self.filter,), "distance": (self.feature, self.min_range, self.max_range,
                                                               self.targets),
                         "pose": (self.f1, self.f2, self.coords_folder)}

        def do_add(_):
            spec = state.spec
            name = edits.unique_name([s.name for s in spec.sensors], self.new_kind.value)
            new = default_sensor(self.new_kind.value, name, spec)
            if binder.edit(f"add sensor {name}", lambda d: d["sensors"].append(new)):
                self.choose(name)

        self.add.on_click(do_add)

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        feats = [f.name for f in spec.features] or [NONE]
        for h in (self.feature, self.f1, self.f2):
            set_options(h, feats)
        try:
            kind = self.item(spec).kind
        except LookupError:
            kind = None
        for k, handles in self._by_kind.items():
            for h in handles:
                h.visible = kind == k
        for h in (self.kind_, self.sigma, self.rate, self.delay, self.seed, self.rename, self.remove):
            h.disabled = kind is None


# ---------------------------------------------------------------------- uncertainties


class UncertaintiesPanel(ItemPanel):
    """An object's uncertainty coordinates chi_u (any of x y z roll pitch
    yaw in its own modelled frame, radius for a cylinder or sphere), the
    Gaussian prior, the process model and its noise."""

    kind = "uncertainty"
    key = "uncertainties"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        self.add = gui.add_button("Add uncertainty", hint="x, y, z of the first world object without one")
        self.add_rename_remove(rename_uncertainty, lambda d, n: edits.remove(d["uncertainties"], n))
        gui.add_divider()
        b, item, udict = binder, self.item, self.item_dict

        def put(field, cast=lambda v: v):
            return lambda d, v: udict(d).__setitem__(field, cast(v))

        self.object = b.bind(gui.add_dropdown("object", (NONE,), hint="a world-anchored object (or one on it)"),
                             "uncertainty object", lambda s: item(s).object, put("object"))
        self.coords: dict[str, object] = {}
        with gui.add_folder("coordinates chi_u (object's modelled frame)"):
            for x in UNCERTAINTY_COORDS:
                unit = "rad" if x in ANGULAR else "m"
                hint = "real minus modelled radius (cylinders, spheres)" if x == "radius" else \
                    f"T_real = T_model * Delta(chi): the {x} of Delta"
                self.coords[x] = b.bind(
                    gui.add_checkbox(f"{x} [{unit}]", False, hint=hint), f"uncertainty coordinate {x}",
                    lambda s, x=x: x in item(s).coords,
                    lambda d, v, x=x: set_uncertainty_coords(udict(d), toggle(udict(d)["coords"], x, v,
                                                                              UNCERTAINTY_COORDS)))
        self.model = b.bind(gui.add_dropdown("process model", PROCESS_MODELS,
                                             hint="constant; random_walk (process noise); constant_velocity (the "
                                                  "rate is estimated too, and fed forward)"),
                            "uncertainty model", lambda s: item(s).model, put("model"))
        scal = b.bind_scalars
        self.sigma = scal(gui.add_text("prior sigma [m, rad]", "0.01"), "uncertainty sigma",
                          lambda s: item(s).sigma, put("sigma"))
        self.mean = scal(gui.add_text("prior mean [m, rad]", "0", hint="where the controller starts"),
                         "uncertainty mean", lambda s: item(s).mean, put("mean"))
        self.process_noise = scal(
            gui.add_text("process noise", "0", hint="[unit/sqrt(s)] random walk, [unit/s/sqrt(s)] constant velocity"),
            "uncertainty process_noise", lambda s: item(s).process_noise, put("process_noise"))
        self.rate_sigma = scal(gui.add_text("rate prior sigma [m/s, rad/s]", "0.1"), "uncertainty rate_sigma",
                               lambda s: item(s).rate_sigma, put("rate_sigma"))
        self.rate_mean = scal(gui.add_text("rate prior mean [m/s, rad/s]", "0"), "uncertainty rate_mean",
                              lambda s: item(s).rate_mean, put("rate_mean"))
        self.add_extra_fields({"name", "object", "coords", "model", *_UNCERTAINTY_LISTS})

        def do_add(_):
            spec = state.spec
            taken = {u.object for u in spec.uncertainties}
            free = [o.name for o in spec.objects if o.parent == "world" and o.name not in taken] or \
                   [o.name for o in spec.objects] or [""]
            name = edits.unique_name([u.name for u in spec.uncertainties], f"{free[0]}_pose" if free[0] else
                                     "uncertainty")
            new = {"name": name, "object": free[0], "coords": ["x", "y", "z"], "sigma": 0.01}
            if binder.edit(f"add uncertainty {name}", lambda d: d["uncertainties"].append(new)):
                self.choose(name)

        self.add.on_click(do_add)

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        set_options(self.object, [o.name for o in spec.objects] or [NONE])
        try:
            u = self.item(spec)
        except LookupError:
            u = None
        cv = u is not None and u.model == "constant_velocity"
        self.rate_sigma.visible = self.rate_mean.visible = cv
        for h in (self.object, self.model, self.sigma, self.mean, self.process_noise, self.rename, self.remove,
                  *self.coords.values()):
            h.disabled = u is None


# ---------------------------------------------------------------------- estimators


class EstimatorsPanel(ItemPanel):
    """An EKF: its uncertainties and sensors (checkboxes rebuilt when the
    task's uncertainties or sensors change), feedforward, enabled, update
    rate, force gate, innovation gate, divergence bound; and its status now."""

    kind = "estimator"
    key = "estimators"

    def __init__(self, gui, state, binder, refresh_all, *, status: Callable[[str], str] | None = None):
        super().__init__(gui, state, binder, refresh_all)
        self.status_of = status
        self.add = gui.add_button("Add estimator", hint="an EKF over the first uncertainty and sensor no estimator "
                                                        "has yet")
        self.add_rename_remove(rename_estimator, lambda d, n: edits.remove(d["estimators"], n))
        self.status = gui.add_markdown("")
        gui.add_divider()
        b, item, edict = binder, self.item, self.item_dict

        def put(field, cast=lambda v: v):
            return lambda d, v: edict(d).__setitem__(field, cast(v))

        self.u_folder = gui.add_folder("uncertainties it estimates")
        self.s_folder = gui.add_folder("sensors it fuses")
        self.u_boxes: dict[str, object] = {}
        self.s_boxes: dict[str, object] = {}
        self._names: dict[str, tuple] = {"uncertainties": (), "sensors": ()}
        self.feedforward = b.bind(gui.add_checkbox("feedforward -J_u chi_u_hat'", True,
                                                   hint="constant-velocity uncertainties: add the estimated motion "
                                                        "to the constraints on them"),
                                  "estimator feedforward", lambda s: item(s).feedforward, put("feedforward", bool))
        self.enabled = b.bind(gui.add_checkbox("enabled", True, hint="off: the objects stay at the prior mean"),
                              "estimator enabled", lambda s: item(s).enabled, put("enabled", bool))
        opt = parse_optional_number
        self.rate = b.bind(gui.add_text("update rate [Hz]", "", hint="a divisor of the control rate; empty: every "
                                                                     "tick (the prediction always runs every tick)"),
                           "estimator rate", lambda s: _opt(item(s).rate), put("rate", opt), same=_same_opt)
        self.force_gate = b.bind(gui.add_text("force gate [N]", "", hint="force readings below are not in contact; "
                                                                         "empty: 5 sigma of the force sensor"),
                                 "estimator force_gate", lambda s: _opt(item(s).force_gate), put("force_gate", opt),
                                 same=_same_opt)
        self.innovation_gate = b.bind(gui.add_text("innovation gate", "", hint="reject a sample whose normalised "
                                                                               "innovation squared exceeds this; "
                                                                               "empty: keep all"),
                                      "estimator innovation_gate", lambda s: _opt(item(s).innovation_gate),
                                      put("innovation_gate", opt), same=_same_opt)
        self.max_sigma_factor = b.bind(gui.add_number("divergence bound [prior sigmas]", 1000.0, step=1e-3,
                                                      hint="diverged when a sigma exceeds this many prior sigmas"),
                                       "estimator max_sigma_factor", lambda s: item(s).max_sigma_factor,
                                       put("max_sigma_factor", float))
        known = {"name", "uncertainties", "sensors", "feedforward", "enabled", "rate", "force_gate",
                 "innovation_gate", "max_sigma_factor"}
        if "iterations" in EstimatorSpec.model_fields:  # the iterated EKF
            info = EstimatorSpec.model_fields["iterations"]
            self.iterations = b.bind(gui.add_number("iterations (iterated EKF)", int(info.default), step=1,
                                                    hint=info.description or ""),
                                     "estimator iterations", lambda s: item(s).iterations, put("iterations", int))
            known.add("iterations")
        self.add_extra_fields(known)

        def do_add(_):
            spec = state.spec
            used_u = {n for e in spec.estimators for n in e.uncertainties}
            used_s = {n for e in spec.estimators for n in e.sensors}
            us = [u.name for u in spec.uncertainties if u.name not in used_u][:1]
            ss = [s.name for s in spec.sensors if s.name not in used_s][:1]
            name = edits.unique_name([e.name for e in spec.estimators], "ekf")
            new = {"name": name, "uncertainties": us, "sensors": ss}
            if binder.edit(f"add estimator {name}", lambda d: d["estimators"].append(new)):
                self.choose(name)

        self.add.on_click(do_add)

    def _rebuild(self, which: str, names: list[str]) -> None:
        """One checkbox per uncertainty (or sensor) of the task: rebuilt only when their names change."""
        if tuple(names) == self._names[which]:
            return
        self._names[which] = tuple(names)
        boxes = self.u_boxes if which == "uncertainties" else self.s_boxes
        folder = self.u_folder if which == "uncertainties" else self.s_folder
        old = list(boxes.values())
        self.binder.unbind(old)
        for h in old:
            h.remove()
        boxes.clear()
        item, edict = self.item, self.item_dict
        with folder:
            for n in names:
                boxes[n] = self.binder.bind(
                    self.gui.add_checkbox(n, False), f"estimator {which} {n}",
                    lambda s, n=n: n in getattr(item(s), which),
                    lambda d, v, n=n: edict(d).__setitem__(
                        which, toggle(edict(d)[which], n, v, names + [x for x in edict(d)[which] if x not in names])))

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        self._rebuild("uncertainties", [u.name for u in spec.uncertainties])
        self._rebuild("sensors", [s.name for s in spec.sensors])
        has = self.selected != NONE
        for h in (self.feedforward, self.enabled, self.rename, self.remove, *self.u_boxes.values(),
                  *self.s_boxes.values()):
            h.disabled = not has
        self.update_status()

    def update_status(self) -> None:
        text = self.status_of(self.selected) if (self.status_of is not None and self.selected != NONE) else ""
        set_markdown(self.status, text)


# ---------------------------------------------------------------------- the simulated truth


class TruthPanel(ItemPanel):
    """Where an object really is: a constant offset (x y z, roll pitch yaw
    in the object's modelled frame), a motion (constant velocity with an
    optional seeded jitter, or a sine), and its real shape. Unknown to the
    controller; contacts and sensors see it."""

    kind = "object"
    key = "objects"

    def __init__(self, gui, state, binder, refresh_all):
        super().__init__(gui, state, binder, refresh_all)
        b, item, odict = binder, self.item, self.item_dict
        self.has = b.bind(gui.add_checkbox("the real object differs from the model", False,
                                           hint="off: the real object is the modelled one (no truth)"),
                          "truth", lambda s: item(s).truth is not None,
                          lambda d, v: odict(d).__setitem__("truth", (odict(d).get("truth") or {}) if v else None))

        def truth(spec):
            t = item(spec).truth
            if t is None:
                raise LookupError("no truth")
            return t

        def tdict(d) -> dict:
            o = odict(d)
            if o.get("truth") is None:
                o["truth"] = {}
            return o["truth"]

        def offset_dict(d) -> dict:
            t = tdict(d)
            if t.get("offset") is None:
                t["offset"] = {"xyz": [0.0, 0.0, 0.0]}
            return t["offset"]

        self.offset_folder = gui.add_folder("offset Delta (object's modelled frame)")
        with self.offset_folder:
            self.offset = PoseFields(gui, b, "truth offset",
                                     lambda s: (truth(s).offset or Pose()), offset_dict)

        def motion(spec, kind):
            m = truth(spec).motion
            return m if (m is not None and m.type == kind) else None

        def mget(kind, field, wrap=lambda v: v):
            def get(spec):
                m = motion(spec, kind)
                return None if m is None else wrap(getattr(m, field))
            return get

        def mput(field, cast=lambda v: v):
            return lambda d, v: tdict(d)["motion"].__setitem__(field, cast(v))

        self.motion_folder = gui.add_folder("motion")
        with self.motion_folder:
            self.motion = b.bind(gui.add_dropdown("motion", MOTIONS, hint="chi(t) = offset + motion(t)"),
                                 "truth motion", lambda s: truth(s).motion.type if truth(s).motion else "none",
                                 lambda d, v: self._set_motion(tdict(d), v))
            tup = tuple
            self.cv = {
                "xyz": b.bind(gui.add_vector3("velocity xyz [m/s]", (0.0, 0.0, 0.0), step=1e-4), "truth motion xyz",
                              mget("constant_velocity", "xyz", tup), mput("xyz", _vec)),
                "rpy": b.bind(gui.add_vector3("rates rpy [rad/s]", (0.0, 0.0, 0.0), step=1e-4), "truth motion rpy",
                              mget("constant_velocity", "rpy", tup), mput("rpy", _vec)),
                "jitter_xyz": b.bind(gui.add_vector3("jitter xyz [m/s^1.5]", (0.0, 0.0, 0.0), step=1e-4),
                                     "truth motion jitter_xyz", mget("constant_velocity", "jitter_xyz", tup),
                                     mput("jitter_xyz", _vec)),
                "jitter_rpy": b.bind(gui.add_vector3("jitter rpy [rad/s^1.5]", (0.0, 0.0, 0.0), step=1e-4),
                                     "truth motion jitter_rpy", mget("constant_velocity", "jitter_rpy", tup),
                                     mput("jitter_rpy", _vec)),
                "seed": b.bind(gui.add_number("jitter seed", 0, step=1), "truth motion seed",
                               mget("constant_velocity", "seed"), mput("seed", int)),
            }
            self.sine = {
                "xyz": b.bind(gui.add_vector3("amplitude xyz [m]", (0.0, 0.0, 0.0), step=1e-4),
                              "truth sine xyz", mget("sine", "xyz", tup), mput("xyz", _vec)),
                "rpy": b.bind(gui.add_vector3("amplitude rpy [rad]", (0.0, 0.0, 0.0), step=1e-4),
                              "truth sine rpy", mget("sine", "rpy", tup), mput("rpy", _vec)),
                "period": b.bind(gui.add_number("period [s]", 1.0, step=1e-3), "truth sine period",
                                 mget("sine", "period"), mput("period", float)),
                "phase": b.bind(gui.add_number("phase [rad]", 0.0, step=1e-3), "truth sine phase",
                                mget("sine", "phase"), mput("phase", float)),
            }

        def sget(types, field, wrap=lambda v: v):
            types = (types,) if isinstance(types, str) else types

            def get(spec):
                sh = truth(spec).shape
                return None if sh is None or sh.type not in types else wrap(getattr(sh, field))
            return get

        def sput(field, cast):
            return lambda d, v: tdict(d)["shape"].__setitem__(field, cast(v))

        self.shape_folder = gui.add_folder("real shape")
        with self.shape_folder:
            self.real_shape = b.bind(gui.add_dropdown("real shape", REAL_SHAPES,
                                                      hint="differs: same type as the modelled shape, "
                                                           "other dimensions"),
                                     "truth shape", lambda s: REAL_SHAPES[truth(s).shape is not None],
                                     lambda d, v: self._set_shape(odict(d), tdict(d), v))
            self.size3 = b.bind(gui.add_vector3("real box size [m]", (0.05, 0.05, 0.05), step=1e-4),
                                "truth box size", sget("box", "size", tuple), sput("size", _vec))
            self.size2 = b.bind(gui.add_vector2("real plane size [m]", (0.4, 0.4), step=1e-4),
                                "truth plane size", sget("plane", "size", tuple), sput("size", _vec))
            self.radius = b.bind(gui.add_number("real radius [m]", 0.02, step=1e-4), "truth shape radius",
                                 sget(("cylinder", "sphere"), "radius"), sput("radius", float))
            self.length = b.bind(gui.add_number("real length [m]", 0.1, step=1e-4), "truth cylinder length",
                                 sget("cylinder", "length"), sput("length", float))
            self.mesh_file = b.bind(gui.add_text("real mesh file", "", hint="path under assets/"), "truth mesh file",
                                    sget("mesh", "file"), sput("file", str))
            self.mesh_scale = b.bind(gui.add_number("real mesh scale", 1.0, step=1e-3), "truth mesh scale",
                                     sget("mesh", "scale"), sput("scale", float))

    @staticmethod
    def _set_motion(t: dict, kind: str) -> None:
        current = t.get("motion")
        if kind == "none":
            t["motion"] = None
        elif not current or current.get("type") != kind:
            t["motion"] = {"type": kind} if kind == "constant_velocity" else {"type": kind, "period": 1.0}

    @staticmethod
    def _set_shape(o: dict, t: dict, choice: str) -> None:
        """'differs' starts from a copy of the modelled shape (refused, with the schema's reason, if there is none)."""
        if choice == REAL_SHAPES[0]:
            t["shape"] = None
        elif t.get("shape") is None:
            if o.get("shape") is None:
                raise ValueError(f"truth.shape: object '{o['name']}' has no modelled shape to differ from")
            t["shape"] = dict(o["shape"])

    def refresh(self, spec: TaskSpec) -> None:
        self.refresh_common(spec)
        try:
            o = self.item(spec)
        except LookupError:
            o = None
        t = o.truth if o is not None else None
        for f in (self.offset_folder, self.motion_folder, self.shape_folder):
            f.visible = t is not None
        mtype = t.motion.type if (t is not None and t.motion is not None) else None
        for h in self.cv.values():
            h.visible = mtype == "constant_velocity"
        for h in self.sine.values():
            h.visible = mtype == "sine"
        kind = t.shape.type if (t is not None and t.shape is not None) else None
        self.size3.visible = kind == "box"
        self.size2.visible = kind == "plane"
        self.radius.visible = kind in ("cylinder", "sphere")
        self.length.visible = kind == "cylinder"
        self.mesh_file.visible = self.mesh_scale.visible = kind == "mesh"
        self.has.disabled = o is None


# ---------------------------------------------------------------------- estimator status


STATUS_TEXT = {
    "rejected": "update rejected (innovation covariance not positive definite or ill-conditioned, or a non-finite "
                "prediction): the estimate is held at its prediction",
    "diverged": "diverged (non-finite, or a sigma beyond its bound): the estimate is held until Reset",
    "error": "failed (an exception inside the estimator): the estimate is held until Reset",
    "disabled": "disabled: the uncertain objects stay at the prior mean",
}
RECENT = 100
"""history samples (1 s at the GUI's 10 ms) in which a passing rejection is still reported"""


def estimator_statuses(state) -> list[tuple[str, EstimatorStatus, int, int]]:
    """(estimator, its status now, not-ok samples among the last RECENT of the history, samples) per
    estimator; [] for a task without estimators (call under the state lock)."""
    sim = state.sim
    system = sim.sensing
    if system is None or not system.estimators:
        return []
    hist = state.history
    recent = None
    if hist.sensing.active and hist.count:
        idx = hist.window()[-RECENT:]
        recent = hist.sensing.arrays(idx)
    out = []
    for e in system.estimators:
        now = EstimatorStatus(int(e.status))
        bad = n = 0
        if recent is not None:
            s = recent.get(f"E/{e.name}/status")
            if s is not None:
                n = len(s)
                bad = int(np.count_nonzero((s != int(EstimatorStatus.OK)) & (s != int(EstimatorStatus.DISABLED))))
        out.append((e.name, now, bad, n))
    return out


def status_line(name: str, status: EstimatorStatus, bad: int, n: int) -> str:
    """What a tab says about one estimator ('' when it is fine)."""
    label = status.label
    if status == EstimatorStatus.OK:
        if not bad:
            return ""
        return f"⚠ estimator **{name}**: updates rejected in {bad} of the last {n} samples (the estimate was held)"
    text = STATUS_TEXT.get(label, label)
    mark = "ℹ" if status == EstimatorStatus.DISABLED else "⚠"
    return f"{mark} estimator **{name}** {label}: {text}"


class SensingStatus:
    """The estimators' status under the simulation's status line: shown
    only when one is not ok (rejected, diverged, failed, disabled: whatever
    the core reports), so a filter that stopped estimating is seen without
    opening the Sensing tab."""

    def __init__(self, gui, state):
        self.state = state
        self.markdown = gui.add_markdown("", visible=False)
        self.lines: list[str] = []

    def describe(self, name: str) -> str:
        with self.state.lock:
            for n, status, bad, count in estimator_statuses(self.state):
                if n == name:
                    return f"status: **{status.label}**" + (f" · {status_line(n, status, bad, count)}"
                                                             if status_line(n, status, bad, count) else "")
        return ""

    def update(self) -> None:
        with self.state.lock:
            lines = [status_line(*s) for s in estimator_statuses(self.state)]
        self.lines = [ln for ln in lines if ln]
        set_markdown(self.markdown, "  \n".join(self.lines))
        self.markdown.visible = bool(self.lines)


# ---------------------------------------------------------------------- the tab


class SensingPanels:
    """The Sensing tab: one folder per section."""

    def __init__(self, gui, state, binder, refresh_all, *, status: SensingStatus | None = None):
        self.status = status
        with gui.add_folder("sensors"):
            self.sensors = SensorsPanel(gui, state, binder, refresh_all)
        with gui.add_folder("uncertainties"):
            self.uncertainties = UncertaintiesPanel(gui, state, binder, refresh_all)
        with gui.add_folder("estimators (EKF)"):
            self.estimators = EstimatorsPanel(gui, state, binder, refresh_all,
                                              status=status.describe if status is not None else None)
        with gui.add_folder("simulated truth (the real world)", expand_by_default=False):
            self.truth = TruthPanel(gui, state, binder, refresh_all)
        self.panels = (self.sensors, self.uncertainties, self.estimators, self.truth)

    def refresh(self, spec: TaskSpec) -> None:
        for p in self.panels:
            p.refresh(spec)
        if self.status is not None:
            self.status.update()

    def update(self) -> None:
        """The status parts (a few times a second)."""
        if self.status is not None:
            self.status.update()
        self.estimators.update_status()


# ---------------------------------------------------------------------- plots of estimate vs truth


BAND_FILL = "rgba(55, 126, 184, 0.18)"
MIN_SPAN = 1.0
"""smallest y span shown [mm or deg]"""


class EstimatePlots:
    """Per coordinate of the chosen uncertainty, one uPlot: the estimate,
    the truth, and the +-3 sigma band around the estimate (from the log
    keys ``U/<name>/estimate``, ``U/<name>/sigma``, ``U/<name>/truth`` of
    the rolling history), in mm and degrees. Made again when the choice or
    its coordinates change, otherwise only the data is replaced."""

    def __init__(self, gui, state):
        self.gui = gui
        self.state = state
        self.select = gui.add_dropdown("plot uncertainty", (NONE,), hint="estimate and truth, +-3 sigma band")
        self.select.on_update(lambda _: None if is_syncing() else self.update(force=True))
        self.folder = gui.add_folder("estimate vs truth (±3σ)", expand_by_default=True)
        self.plots: list = []
        self._key = None
        self._version = -1
        self._ranges: dict[int, tuple[float, float]] = {}

    def refresh(self, spec: TaskSpec) -> None:
        names = [u.name for u in spec.uncertainties] or [NONE]
        set_options(self.select, names, self.select.value if self.select.value in names else names[0])
        self.select.visible = self.folder.visible = bool(spec.uncertainties)

    def update(self, force: bool = False) -> None:
        with self.state.lock:
            st = self.state
            hist = st.history
            u = next((u for u in st.spec.uncertainties if u.name == self.select.value), None)
            key = (id(hist), None if u is None else (u.name, tuple(u.coords)))
            if not force and key == self._key and hist.version == self._version:
                return
            self._version = hist.version
            data = None
            if u is not None and hist.sensing.active:
                idx = hist.window()
                if len(idx):
                    arr = hist.sensing.arrays(idx)
                    t = hist.t[idx]
                    est, sig, tru = (arr[f"U/{u.name}/{k}"] for k in ("estimate", "sigma", "truth"))
                    data = (t, est, sig, tru)
        if key != self._key:
            self._remake(key, u)
        if u is None:
            return
        for i, (c, plot) in enumerate(zip(u.coords, self.plots)):
            k = 180.0 / math.pi if c in ANGULAR else 1000.0
            if data is None:
                t = np.zeros(1)
                cols = [np.zeros(1)] * 4
            else:
                t, est, sig, tru = data
                e, s = est[:, i] * k, sig[:, i] * k
                cols = [e, tru[:, i] * k, e + 3.0 * s, e - 3.0 * s]
            plot.data = (np.ascontiguousarray(t), *(np.ascontiguousarray(x) for x in cols))
            self._range(i, plot, cols)

    def _range(self, i: int, plot, cols) -> None:
        lo = float(min(np.nanmin(x) for x in cols)) if all(np.isfinite(x).any() for x in cols) else -0.5
        hi = float(max(np.nanmax(x) for x in cols)) if all(np.isfinite(x).any() for x in cols) else 0.5
        if hi - lo < MIN_SPAN:
            mid = 0.5 * (lo + hi)
            lo, hi = mid - 0.5 * MIN_SPAN, mid + 0.5 * MIN_SPAN
        cur = self._ranges.get(i)
        if cur is None or lo < cur[0] or hi > cur[1] or (hi - lo) < 0.25 * (cur[1] - cur[0]):
            pad = 0.1 * (hi - lo)
            cur = (lo - pad, hi + pad)
            self._ranges[i] = cur
            plot.scales = {"x": {"time": False}, "y": {"auto": False, "range": cur}}

    def _remake(self, key, u) -> None:
        self._key = key
        self._ranges = {}
        for p in self.plots:
            p.remove()
        self.plots = []
        if u is None:
            return
        with self.folder:
            for c in u.coords:
                unit = "deg" if c in ANGULAR else "mm"
                series = ({"label": "t [s]"},
                          {"label": f"{c} estimate", "stroke": "#377eb8", "width": 1.5},
                          {"label": f"{c} truth", "stroke": "#e41a1c", "width": 1.0, "dash": [6, 4]},
                          {"label": "+3σ", "stroke": "rgba(55, 126, 184, 0.35)", "width": 0.5},
                          {"label": "-3σ", "stroke": "rgba(55, 126, 184, 0.35)", "width": 0.5})
                empty = tuple(np.zeros(1) for _ in range(5))
                self.plots.append(self.gui.add_uplot(
                    empty, series, title=f"{u.name}.{c}: estimate, truth, ±3σ [{unit}]", aspect=1.8,
                    bands=({"series": (3, 4), "fill": BAND_FILL},), scales={"x": {"time": False}}))
