"""The checks of a task document that pydantic cannot make: duplicate
names, references to robots, objects, features, charts and kinds that do not
exist, vector lengths that do not match the constrained coordinates. Every
issue names its JSON path (``constraints[2].coords[1]``).

Frames inside a robot are checked when the task is compiled (that needs the
robot model). Charts, constraint kinds and modes are looked up in their
registries (:mod:`..registry`), so a user's own chart or law is checked like
a built-in one.
"""

from __future__ import annotations

from ..assets import asset_file
from ..base import MAX_STIFFNESS, MIN_STIFFNESS, short as _short
from ..errors import Issue, unique_names
from ..registry import CHARTS, LAWS, MODES
from ..task import TaskSpec
from .phases import check_phases
from .sensing import check_sensing


def _count(v) -> int | None:
    return len(v) if isinstance(v, list) else None


def check_references(spec: TaskSpec) -> list[Issue]:
    """Problems that pydantic cannot see: duplicate names, references to
    robots, objects and features that do not exist, vector lengths that do
    not match the constrained coordinates. Frames inside a robot are checked
    when the task is compiled (that needs the robot model)."""
    issues: list[Issue] = []

    def unique(kind: str, items) -> dict[str, int]:
        return unique_names(kind, items, issues)

    robots = unique("robots", spec.robots)
    objects = unique("objects", spec.objects)
    features = unique("features", spec.features)
    constraints = unique("constraints", spec.constraints)

    def frame_ref(path: str, ref: str):
        if ref == "world":
            return
        robot, sep, frame = ref.partition("/")
        if not sep or not frame:
            issues.append(Issue(path, f"'{ref}' is neither 'world' nor '<robot>/<frame>'"))
        elif robot not in robots:
            issues.append(Issue(path, f"'{ref}' names robot '{robot}', which is not in robots"))

    for i, r in enumerate(spec.robots):
        frame_ref(f"robots[{i}].mount", r.mount)
        if r.mount != "world" and r.mount.partition("/")[0] in robots and robots[r.mount.partition("/")[0]] >= i:
            issues.append(Issue(f"robots[{i}].mount", f"'{r.mount}' must name a robot listed before '{r.name}'"))
        if r.base != "fixed" and r.mount != "world":
            issues.append(Issue(f"robots[{i}].base", f"a {r.base} base is mounted on the world"))
    for i, o in enumerate(spec.objects):
        if o.parent not in objects:  # an object's parent may be another object (spec_sensing checks the order)
            frame_ref(f"objects[{i}].parent", o.parent)
    for i, f in enumerate(spec.features):
        if f.object not in objects:
            issues.append(Issue(f"features[{i}].object", f"'{f.object}' is not an object"))
    for i, c in enumerate(spec.constraints):
        p = f"constraints[{i}]"
        for key in ("f1", "f2"):
            ref = getattr(c, key)
            if ref not in features:
                issues.append(Issue(f"{p}.{key}", f"'{ref}' is not a feature"))
        if c.f1 == c.f2:
            issues.append(Issue(f"{p}.f2", "f1 and f2 must be different features"))
        if c.kind not in LAWS:
            issues.append(Issue(f"{p}.kind", f"unknown kind '{c.kind}'; known: {', '.join(sorted(LAWS))}"))
        chart = CHARTS.get(c.chart)
        if chart is None:
            issues.append(Issue(f"{p}.chart", f"unknown chart '{c.chart}'; known: {', '.join(sorted(CHARTS))}"))
        else:
            for j, x in enumerate(c.coords):
                if x not in chart.coords:
                    issues.append(Issue(f"{p}.coords[{j}]", f"chart '{c.chart}' has no coordinate '{x}'; "
                                                            f"its coordinates are {', '.join(chart.coords)}"))
        k = len(c.coords)
        if c.relation == "range":
            for key in ("lower", "upper"):
                if getattr(c, key) is None:
                    issues.append(Issue(f"{p}.{key}", "relation 'range' needs lower and upper profiles"))
            if c.target is not None:
                issues.append(Issue(f"{p}.target", "relation 'range' takes lower and upper, not target"))
        else:
            if c.target is None:
                issues.append(Issue(f"{p}.target", f"relation '{c.relation}' needs a target profile"))
            for key in ("lower", "upper"):
                if getattr(c, key) is not None:
                    issues.append(Issue(f"{p}.{key}", f"only relation 'range' takes {key}"))
        for key in ("target", "lower", "upper"):
            prof = getattr(c, key)
            if prof is None:
                continue
            for field in ("value", "start", "end", "offset", "amplitude", "phase"):
                n = _count(getattr(prof, field, None))
                if n is not None and n != k:
                    issues.append(Issue(f"{p}.{key}.{field}", f"has {n} entries for {k} coordinates {c.coords}"))
            if prof.type == "waypoints":
                for j, v in enumerate(prof.values):
                    n = _count(v)
                    if n is not None and n != k:
                        issues.append(Issue(f"{p}.{key}.values[{j}]", f"has {n} entries for {k} coordinates {c.coords}"))
        n = _count(c.weight)
        if n is not None and n != k:
            issues.append(Issue(f"{p}.weight", f"has {n} entries for {k} coordinates {c.coords}"))
        if c.kind == "force":
            if c.force is None:
                issues.append(Issue(f"{p}.force", "a force constraint needs force.stiffness"))
            else:
                n = _count(c.force.stiffness)
                if n is not None and n != k:
                    issues.append(Issue(f"{p}.force.stiffness", f"has {n} entries for {k} coordinates"))
                ks = c.force.stiffness if isinstance(c.force.stiffness, list) else [c.force.stiffness]
                if any(not (s > 0) for s in ks):
                    issues.append(Issue(f"{p}.force.stiffness", f"must be > 0 (got {_short(str(c.force.stiffness))})"))
                elif any(not (MIN_STIFFNESS <= s <= MAX_STIFFNESS) for s in ks):
                    issues.append(Issue(f"{p}.force.stiffness", f"must be between {MIN_STIFFNESS:g} and "
                                                                 f"{MAX_STIFFNESS:g} N/m (got "
                                                                 f"{_short(str(c.force.stiffness))})"))
        elif c.force is not None:
            issues.append(Issue(f"{p}.force", "only a constraint of kind 'force' takes force settings"))
    if spec.control.mode not in MODES:
        issues.append(Issue("control.mode", f"unknown control mode '{spec.control.mode}'; "
                                            f"known: {', '.join(sorted(MODES))}"))
    for i, o in enumerate(spec.objects):  # a mesh the ray casts and the GUI load: it must be there, under assets/
        for path, shape in ((f"objects[{i}].shape", o.shape), (f"objects[{i}].truth.shape", o.truth and o.truth.shape)):
            if shape is not None and shape.type == "mesh":
                try:
                    asset_file(shape.file, "mesh")
                except ValueError as e:
                    issues.append(Issue(f"{path}.file", str(e)))
    for name in spec.simulation.contacts:
        if name not in constraints:
            issues.append(Issue(f"simulation.contacts.{name}", f"'{name}' is not a constraint"))
        elif spec.constraints[constraints[name]].kind != "force":
            issues.append(Issue(f"simulation.contacts.{name}", f"'{name}' is not a force constraint"))
        elif spec.simulation.contacts[name].opening is not None:
            c = spec.constraints[constraints[name]]
            if (c.chart or "pose") != "pose" or list(c.coords) != ["z"]:
                issues.append(Issue(f"simulation.contacts.{name}.opening",
                                    f"an opening is a hole in f1's x-y plane: it needs a force constraint on the "
                                    f"pose chart's z alone (got {c.chart or 'pose'} {list(c.coords)})"))
    issues.extend(check_phases(spec))
    issues.extend(check_sensing(spec))
    for key in ("rest", "joint_weights"):
        for joint in getattr(spec.posture, key):
            robot, sep, _ = joint.partition("/")
            if not sep or robot not in robots:
                issues.append(Issue(f"posture.{key}.{joint}", "expected '<robot>/<joint>' of a robot in robots"))
    for joint, w in spec.posture.joint_weights.items():
        if w < 0:
            issues.append(Issue(f"posture.joint_weights.{joint}", f"must be >= 0 (got {w})"))
    ctl = spec.control
    ticks = round(ctl.duration / ctl.dt)
    if ticks > ctl.max_ticks:
        issues.append(Issue("control.duration", f"{ctl.duration:g} s at dt = {ctl.dt:g} s is {ticks:.4g} ticks, more "
                                                f"than control.max_ticks ({ctl.max_ticks}): shorten the duration, or "
                                                "raise control.max_ticks (or `taskspec run --max-ticks`)"))
    return issues


__all__ = ["check_references"]
