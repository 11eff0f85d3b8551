"""The checks of the sensing part of a task document: the names and sizes
of truths, sensors, uncertainties, estimators and ``measured_by`` that
pydantic cannot see, with JSON paths."""

from __future__ import annotations

from ..errors import Issue, unique_names
from ..sensing import object_root
from ..task import TaskSpec


def _count(v) -> int | None:
    return len(v) if isinstance(v, list) else None




def _divides(control_rate: float, rate: float) -> bool:
    """rate [Hz] is the control rate divided by a whole number of ticks."""
    ratio = control_rate / rate
    return ratio >= 1.0 - 1e-9 and abs(ratio - round(ratio)) <= 1e-6 * max(1.0, ratio)


def check_sensing(spec: TaskSpec) -> list[Issue]:
    """Problems in names and sizes of truth, sensors, uncertainties,
    estimators and measured_by that pydantic cannot see, with JSON paths."""
    issues: list[Issue] = []
    objects = {o.name: i for i, o in enumerate(spec.objects)}
    features = {f.name: i for i, f in enumerate(spec.features)}
    constraints = {c.name: i for i, c in enumerate(spec.constraints)}

    def unique(kind: str, items) -> dict[str, int]:
        return unique_names(kind, items, issues)

    sensors = unique("sensors", spec.sensors)
    uncertainties = unique("uncertainties", spec.uncertainties)
    unique("estimators", spec.estimators)

    # objects: a parent that is an object must be listed before; truth shape of the same type
    for i, o in enumerate(spec.objects):
        if o.parent in objects:
            if objects[o.parent] >= i:
                issues.append(Issue(f"objects[{i}].parent", f"object '{o.parent}' must be listed before '{o.name}'"))
        if o.truth is not None and o.truth.shape is not None:
            if o.shape is None:
                issues.append(Issue(f"objects[{i}].truth.shape", "the object has no modelled shape"))
            elif o.truth.shape.type != o.shape.type:
                issues.append(Issue(f"objects[{i}].truth.shape", f"a real {o.truth.shape.type} for a modelled "
                                                                 f"{o.shape.type}: the types must match"))

    control_rate = 1.0 / spec.control.dt
    n_force = sum(len(c.coords) for c in spec.constraints if c.kind == "force" and c.enabled)
    force_sensors = [i for i, s in enumerate(spec.sensors) if s.kind == "force"]
    for i, s in enumerate(spec.sensors):
        p = f"sensors[{i}]"
        if s.rate is not None and not _divides(control_rate, s.rate):
            issues.append(Issue(f"{p}.rate", f"{s.rate:g} Hz does not divide the control rate "
                                             f"{control_rate:g} Hz (1/control.dt)"))
        n_sigma = _count(s.sigma)
        if s.kind == "force":
            if not n_force:
                issues.append(Issue(f"{p}.kind", "a force sensor needs force constraints"))
            if n_sigma is not None and n_sigma != n_force:
                issues.append(Issue(f"{p}.sigma", f"has {n_sigma} entries for {n_force} force rows"))
        elif s.kind == "distance":
            if s.feature not in features:
                issues.append(Issue(f"{p}.feature", f"'{s.feature}' is not a feature"))
            if n_sigma is not None and n_sigma != 1:
                issues.append(Issue(f"{p}.sigma", "a distance sensor has one reading: give one number"))
            for j, t in enumerate(s.targets):
                if t not in objects:
                    issues.append(Issue(f"{p}.targets[{j}]", f"'{t}' is not an object"))
                elif spec.objects[objects[t]].shape is None:
                    issues.append(Issue(f"{p}.targets[{j}]", f"object '{t}' has no shape to hit"))
        else:  # pose
            for key in ("f1", "f2"):
                ref = getattr(s, key)
                if ref not in features:
                    issues.append(Issue(f"{p}.{key}", f"'{ref}' is not a feature"))
            if s.f1 == s.f2:
                issues.append(Issue(f"{p}.f2", "f1 and f2 must be different features"))
            if n_sigma is not None and n_sigma != len(s.coords):
                issues.append(Issue(f"{p}.sigma", f"has {n_sigma} entries for {len(s.coords)} coordinates {s.coords}"))
    if len(force_sensors) > 1:
        issues.append(Issue(f"sensors[{force_sensors[1]}].kind", "one force sensor measures every force row; "
                                                                 f"sensors[{force_sensors[0]}] already does"))
    if force_sensors and spec.simulation.force_sensor != type(spec.simulation.force_sensor)():
        issues.append(Issue("simulation.force_sensor", f"sensors[{force_sensors[0]}] is the force sensor: "
                                                       "give its noise and filter there, not here"))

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
        if u.model == "constant_velocity" and "radius" in u.coords:
            issues.append(Issue(f"{p}.model", "a radius does not move: use 'constant' or 'random_walk'"))
    used_objects: dict[str, int] = {}
    for i, u in enumerate(spec.uncertainties):
        if u.object in used_objects:
            issues.append(Issue(f"uncertainties[{i}].object", f"'{u.object}' already has uncertainties"
                                                              f"[{used_objects[u.object]}]: one per object"))
        used_objects.setdefault(u.object, i)

    owner_u: dict[str, int] = {}
    owner_s: dict[str, int] = {}
    for i, e in enumerate(spec.estimators):
        p = f"estimators[{i}]"
        if e.rate is not None and not _divides(control_rate, e.rate):
            issues.append(Issue(f"{p}.rate", f"{e.rate:g} Hz does not divide the control rate {control_rate:g} Hz "
                                             "(1/control.dt)"))
        for j, name in enumerate(e.uncertainties):
            if name not in uncertainties:
                issues.append(Issue(f"{p}.uncertainties[{j}]", f"'{name}' is not an uncertainty"))
            elif name in owner_u:
                issues.append(Issue(f"{p}.uncertainties[{j}]", f"'{name}' is already estimated by "
                                                               f"estimators[{owner_u[name]}]"))
            owner_u.setdefault(name, i)
        for j, name in enumerate(e.sensors):
            if name not in sensors:
                issues.append(Issue(f"{p}.sensors[{j}]", f"'{name}' is not a sensor"))
            elif name in owner_s:
                issues.append(Issue(f"{p}.sensors[{j}]", f"'{name}' already feeds estimators[{owner_s[name]}]"))
            owner_s.setdefault(name, i)

    for i, c in enumerate(spec.constraints):
        if c.measured_by is None:
            continue
        p = f"constraints[{i}].measured_by"
        if c.measured_by not in sensors:
            issues.append(Issue(p, f"'{c.measured_by}' is not a sensor"))
            continue
        s = spec.sensors[sensors[c.measured_by]]
        if c.kind == "force":
            if s.kind != "force":
                issues.append(Issue(p, f"a force constraint is measured by a force sensor, not a {s.kind} sensor"))
        elif s.kind == "distance":
            if len(c.coords) != 1:
                issues.append(Issue(p, f"a distance sensor gives one value; the constraint has {len(c.coords)} "
                                       "coordinates"))
        elif s.kind == "pose":
            if (c.f1, c.f2) != (s.f1, s.f2) or c.chart != "pose":
                issues.append(Issue(p, f"pose sensor '{s.name}' measures the pose chart of {s.f2} in {s.f1}; the "
                                       "constraint must be on the same features and chart"))
            else:
                missing = [x for x in c.coords if x not in s.coords]
                if missing:
                    issues.append(Issue(p, f"pose sensor '{s.name}' does not measure {missing}"))
        else:
            issues.append(Issue(p, f"a {c.kind} constraint cannot be measured by a force sensor"))

    # one way to say where a real surface is: a truth on the object, or simulation.contacts.offset
    truth_objects = {o.name for o in spec.objects if o.truth is not None}
    if truth_objects:
        obj_of = {f.name: f.object for f in spec.features}
        parents = {o.name: o.parent for o in spec.objects}

        def moved(obj: str | None) -> bool:
            seen = set()
            while obj in parents and obj not in seen:
                if obj in truth_objects:
                    return True
                seen.add(obj)
                obj = parents[obj]
            return False

        for name, sim in spec.simulation.contacts.items():
            c = spec.constraints[constraints[name]] if name in constraints else None
            if c is not None and sim.offset != 0.0 and (moved(obj_of.get(c.f1)) or moved(obj_of.get(c.f2))):
                issues.append(Issue(f"simulation.contacts.{name}.offset", "the real surface is given by the truth "
                                                                          "of its object: not also an offset here"))
    return issues


__all__ = ["check_sensing"]
