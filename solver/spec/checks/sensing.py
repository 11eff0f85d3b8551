"""The checks of the sensing part of a task document: the names and sizes
of truths, sensors, uncertainties, estimators and ``measured_by`` that
pydantic cannot see, with JSON paths. What is particular to a sensor kind or
a process model is asked of it (:meth:`SensorSpec.check`,
:meth:`SensorSpec.check_measured`, ``ProcessModel.check``), so a kind a user
registers is checked like a built-in one."""

from __future__ import annotations

from ..errors import Issue, unique_names
from ..registry import LAWS, PROCESS_MODELS
from ..sensing import object_root
from ..task import TaskSpec


def _count(v) -> int | None:
    return len(v) if isinstance(v, list) else None


def divides(control_rate: float, rate: float) -> bool:
    """rate [Hz] is the control rate divided by a whole number of ticks."""
    ratio = control_rate / rate
    return ratio >= 1.0 - 1e-9 and abs(ratio - round(ratio)) <= 1e-6 * max(1.0, ratio)


def _rate_issue(path: str, rate: float | None, control_rate: float) -> Issue | None:
    if rate is not None and not divides(control_rate, rate):
        return Issue(path, f"{rate:g} Hz does not divide the control rate {control_rate:g} Hz (1/control.dt)")
    return None


def _check_objects(spec: TaskSpec) -> list[Issue]:
    """A parent that is an object is listed before; a real shape has the modelled shape's type."""
    issues = []
    objects = {o.name: i for i, o in enumerate(spec.objects)}
    for i, o in enumerate(spec.objects):
        if o.parent in objects and objects[o.parent] >= i:
            issues.append(Issue(f"objects[{i}].parent", f"object '{o.parent}' must be listed before '{o.name}'"))
        if o.truth is not None and o.truth.shape is not None:
            if o.shape is None:
                issues.append(Issue(f"objects[{i}].truth.shape", "the object has no modelled shape"))
            elif o.truth.shape.type != o.shape.type:
                issues.append(Issue(f"objects[{i}].truth.shape", f"a real {o.truth.shape.type} for a modelled "
                                                                 f"{o.shape.type}: the types must match"))
    return issues


def _check_sensors(spec: TaskSpec) -> list[Issue]:
    control_rate = 1.0 / spec.control.dt
    issues = []
    for i, s in enumerate(spec.sensors):
        bad = _rate_issue(f"sensors[{i}].rate", s.rate, control_rate)
        if bad:
            issues.append(bad)
        issues.extend(s.check(spec, f"sensors[{i}]"))
        ticks = spec.control.duration / spec.control.dt
        if s.delay > ticks:
            issues.append(Issue(f"sensors[{i}].delay", f"{s.delay} ticks ({s.delay * spec.control.dt:.4g} s at dt = "
                                                       f"{spec.control.dt:g} s) is longer than the run "
                                                       f"({spec.control.duration:g} s, {round(ticks)} ticks): no "
                                                       "reading would ever arrive"))
    return issues


def _check_uncertainties(spec: TaskSpec) -> list[Issue]:
    issues = []
    objects = {o.name: i for i, o in enumerate(spec.objects)}
    owner: dict[str, int] = {}
    for i, u in enumerate(spec.uncertainties):
        p = f"uncertainties[{i}]"
        if u.object not in objects:
            issues.append(Issue(f"{p}.object", f"'{u.object}' is not an object"))
        else:
            o = spec.objects[objects[u.object]]
            if object_root(spec, objects[u.object]) != "world":
                issues.append(Issue(f"{p}.object", f"'{u.object}' is carried by a robot: only objects anchored to "
                                                   "the world can be estimated"))
            if "radius" in u.coords and (o.shape is None or o.shape.type not in ("cylinder", "sphere")):
                issues.append(Issue(f"{p}.coords", f"'radius' needs a cylinder or sphere; '{u.object}' has "
                                                   f"{'no shape' if o.shape is None else 'a ' + o.shape.type}"))
        k = len(u.coords)
        for key in ("sigma", "mean", "process_noise", "rate_sigma", "rate_mean"):
            n = _count(getattr(u, key))
            if n is not None and n != k:
                issues.append(Issue(f"{p}.{key}", f"has {n} entries for {k} coordinates {u.coords}"))
        issues.extend(PROCESS_MODELS.lookup(u.model).check(u, p))
        if u.object in owner:
            issues.append(Issue(f"{p}.object", f"'{u.object}' already has uncertainties[{owner[u.object]}]: one per "
                                               "object"))
        owner.setdefault(u.object, i)
    return issues


def _check_estimators(spec: TaskSpec) -> list[Issue]:
    issues = []
    control_rate = 1.0 / spec.control.dt
    uncertainties = {u.name for u in spec.uncertainties}
    sensors = {s.name for s in spec.sensors}
    owner_u: dict[str, int] = {}
    owner_s: dict[str, int] = {}
    for i, e in enumerate(spec.estimators):
        p = f"estimators[{i}]"
        bad = _rate_issue(f"{p}.rate", e.rate, control_rate)
        if bad:
            issues.append(bad)
        for key, names, owner, what in (("uncertainties", uncertainties, owner_u, "an uncertainty"),
                                        ("sensors", sensors, owner_s, "a sensor")):
            for j, name in enumerate(getattr(e, key)):
                if name not in names:
                    issues.append(Issue(f"{p}.{key}[{j}]", f"'{name}' is not {what}"))
                elif name in owner:
                    verb = "is already estimated by" if key == "uncertainties" else "already feeds"
                    issues.append(Issue(f"{p}.{key}[{j}]", f"'{name}' {verb} estimators[{owner[name]}]"))
                owner.setdefault(name, i)
    return issues


def _check_measured_by(spec: TaskSpec) -> list[Issue]:
    issues = []
    sensors = {s.name: s for s in spec.sensors}
    for i, c in enumerate(spec.constraints):
        if c.measured_by is None:
            continue
        p = f"constraints[{i}].measured_by"
        s = sensors.get(c.measured_by)
        if s is None:
            issues.append(Issue(p, f"'{c.measured_by}' is not a sensor"))
        elif getattr(LAWS.get(c.kind), "force", False):
            if not s.measures_force:
                issues.append(Issue(p, f"a force constraint is measured by a force sensor, not a {s.kind} sensor"))
        elif s.measures_force:
            issues.append(Issue(p, f"a {c.kind} constraint cannot be measured by a {s.kind} sensor"))
        else:
            issues.extend(s.check_measured(spec, c, p))
    return issues


def _check_surfaces(spec: TaskSpec) -> list[Issue]:
    """One way to say where a real surface is: a truth on its object, or simulation.contacts.offset."""
    truth_objects = {o.name for o in spec.objects if o.truth is not None}
    if not truth_objects:
        return []
    obj_of = {f.name: f.object for f in spec.features}
    parents = {o.name: o.parent for o in spec.objects}
    constraints = {c.name: c for c in spec.constraints}

    def moved(obj: str | None) -> bool:
        seen = set()
        while obj in parents and obj not in seen:
            if obj in truth_objects:
                return True
            seen.add(obj)
            obj = parents[obj]
        return False

    issues = []
    for name, sim in spec.simulation.contacts.items():
        c = constraints.get(name)
        if c is not None and sim.offset != 0.0 and (moved(obj_of.get(c.f1)) or moved(obj_of.get(c.f2))):
            issues.append(Issue(f"simulation.contacts.{name}.offset", "the real surface is given by the truth of its "
                                                                      "object: not also an offset here"))
    return issues


def check_sensing(spec: TaskSpec) -> list[Issue]:
    """Problems in names and sizes of truth, sensors, uncertainties,
    estimators and measured_by that pydantic cannot see, with JSON paths."""
    issues: list[Issue] = []
    for kind in ("sensors", "uncertainties", "estimators"):
        unique_names(kind, getattr(spec, kind), issues)
    for check in (_check_objects, _check_sensors, _check_uncertainties, _check_estimators, _check_measured_by,
                  _check_surfaces):
        issues.extend(check(spec))
    return issues


__all__ = ["check_sensing", "divides"]
