"""The checks of a task document that pydantic cannot make: duplicate
names, references to robots, objects, features, charts and kinds that do not
exist, vector lengths that do not match the constrained coordinates. Every
issue names its JSON path (``constraints[2].coords[1]``).

Frames inside a robot are checked when the task is compiled (that needs the
robot model). Charts, constraint kinds (laws) and modes are looked up in
their registries (:mod:`..registry`), and what is particular to a law is
asked of it (``Law.check``), so a user's own chart or law is checked like a
built-in one.
"""

from __future__ import annotations

from ..assets import asset_file, task_folder
from ..errors import Issue, unique_names
from ..registry import CHARTS, LAWS, MODES
from ..stiffness import matrix_issues
from ..task import TaskSpec
from .phases import check_phases
from .profiles import profile_issues, range_issues
from .sensing import check_sensing


class _Names:
    """Name -> index of every list of the task, duplicates reported once."""

    def __init__(self, spec: TaskSpec, issues: list[Issue]):
        self.robots = unique_names("robots", spec.robots, issues)
        self.objects = unique_names("objects", spec.objects, issues)
        self.features = unique_names("features", spec.features, issues)
        self.constraints = unique_names("constraints", spec.constraints, issues)

    def frame(self, path: str, ref: str) -> list[Issue]:
        """'world' or '<robot>/<frame>' of a robot in the task."""
        if ref == "world":
            return []
        robot, sep, frame = ref.partition("/")
        if not sep or not frame:
            return [Issue(path, f"'{ref}' is neither 'world' nor '<robot>/<frame>'")]
        if robot not in self.robots:
            return [Issue(path, f"'{ref}' names robot '{robot}', which is not in robots")]
        return []


def _check_frames(spec: TaskSpec, names: _Names) -> list[Issue]:
    issues = []
    for i, r in enumerate(spec.robots):
        issues.extend(names.frame(f"robots[{i}].mount", r.mount))
        mount = r.mount.partition("/")[0]
        if r.mount != "world" and mount in names.robots and names.robots[mount] >= i:
            issues.append(Issue(f"robots[{i}].mount", f"'{r.mount}' must name a robot listed before '{r.name}'"))
        if r.base != "fixed" and r.mount != "world":
            issues.append(Issue(f"robots[{i}].base", f"a {r.base} base is mounted on the world"))
    for i, o in enumerate(spec.objects):
        if o.parent not in names.objects:  # an object's parent may be another object (sensing checks the order)
            issues.extend(names.frame(f"objects[{i}].parent", o.parent))
    for i, f in enumerate(spec.features):
        if f.object not in names.objects:
            issues.append(Issue(f"features[{i}].object", f"'{f.object}' is not an object"))
    folder = task_folder(spec)
    for i, o in enumerate(spec.objects):  # a mesh the ray casts and the GUI load: it must be there (spec.assets)
        for path, shape in ((f"objects[{i}].shape", o.shape), (f"objects[{i}].truth.shape", o.truth and o.truth.shape)):
            if shape is not None and shape.type == "mesh":
                try:
                    asset_file(shape.file, "mesh", folder)
                except ValueError as e:
                    issues.append(Issue(f"{path}.file", str(e)))
    return issues


def _check_relation(c, p: str, duration: float) -> list[Issue]:
    issues = []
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
        if prof is not None:
            issues.extend(profile_issues(prof, c.coords, f"{p}.{key}"))
    if c.relation == "range" and c.lower is not None and c.upper is not None:
        issues.extend(range_issues(c.lower, c.upper, c.coords, p, duration))
    return issues


def _check_constraint(c, p: str, names: _Names, duration: float) -> list[Issue]:
    law = LAWS.get(c.kind)
    if getattr(law, "bodies", False):  # f1, f2 name bodies, not features: the law checks it all (collision)
        return law.check(c, p)
    issues = []
    for key in ("f1", "f2"):
        ref = getattr(c, key)
        if ref not in names.features:
            issues.append(Issue(f"{p}.{key}", f"'{ref}' is not a feature"))
    if c.f1 == c.f2:
        issues.append(Issue(f"{p}.f2", "f1 and f2 must be different features"))
    chart = CHARTS.get(c.chart)
    if chart is None:
        issues.append(Issue(f"{p}.chart", f"unknown chart '{c.chart}'; known: {', '.join(sorted(CHARTS))}"))
    else:
        for j, x in enumerate(c.coords):
            if x not in chart.coords:
                issues.append(Issue(f"{p}.coords[{j}]", f"chart '{c.chart}' has no coordinate '{x}'; "
                                                        f"its coordinates are {', '.join(chart.coords)}"))
    issues.extend(_check_relation(c, p, duration))
    if isinstance(c.weight, list) and len(c.weight) != len(c.coords):
        issues.append(Issue(f"{p}.weight", f"has {len(c.weight)} entries for {len(c.coords)} coordinates {c.coords}"))
    law = LAWS.get(c.kind)
    if law is None:
        issues.append(Issue(f"{p}.kind", f"unknown kind '{c.kind}'; known: {', '.join(sorted(LAWS))}"))
    else:
        issues.extend(law.check(c, p))
    return issues


def _check_contacts(spec: TaskSpec, names: _Names) -> list[Issue]:
    issues = []
    for name, sim in spec.simulation.contacts.items():
        p = f"simulation.contacts.{name}"
        c = spec.constraints[names.constraints[name]] if name in names.constraints else None
        if c is None:
            issues.append(Issue(p, f"'{name}' is not a constraint"))
        elif not getattr(LAWS.get(c.kind), "force", False):
            issues.append(Issue(p, f"'{name}' is not a force constraint"))
        elif sim.opening is not None and ((c.chart or "pose") != "pose" or list(c.coords) != ["z"]):
            issues.append(Issue(f"{p}.opening", f"an opening is a hole in f1's x-y plane: it needs a force constraint "
                                                f"on the pose chart's z alone (got {c.chart or 'pose'} {list(c.coords)})"))
        elif c.kind == "compliant":
            issues.extend(_check_compliant_contact(c, sim, p))
        elif sim.matrix is not None:
            issues.append(Issue(f"{p}.matrix", f"a stiffness matrix is for a compliant contact (kind 'compliant'); "
                                               f"'{name}' is kind '{c.kind}': give simulation.contacts.{name}.stiffness"))
    return issues


def _check_compliant_contact(c, sim, p: str) -> list[Issue]:
    """A compliant contact's real mount is a matrix like the model's (or the model's itself)."""
    issues = []
    for key in ("stiffness", "damping", "opening"):
        if getattr(sim, key) is not None:
            issues.append(Issue(f"{p}.{key}", f"a compliant contact's real mount is simulation.contacts.{c.name}.matrix "
                                              f"(a rigid contact, no {key})"))
    if sim.matrix is not None:
        chart = CHARTS.get(c.chart or "pose")
        n = len(chart.coords) if chart is not None else 0
        for sub, msg in matrix_issues(sim.matrix, len(c.coords), c.force.frame if c.force else "coords", n):
            issues.append(Issue(f"{p}.matrix{sub}", msg))
    return issues


def _check_posture_and_control(spec: TaskSpec, names: _Names) -> list[Issue]:
    issues = []
    for key in ("rest", "joint_weights"):
        for joint in getattr(spec.posture, key):
            robot, sep, _ = joint.partition("/")
            if not sep or robot not in names.robots:
                issues.append(Issue(f"posture.{key}.{joint}", "expected '<robot>/<joint>' of a robot in robots"))
    for joint, w in spec.posture.joint_weights.items():
        if w < 0:
            issues.append(Issue(f"posture.joint_weights.{joint}", f"must be >= 0 (got {w})"))
    ctl = spec.control
    levels = priority_levels(spec)
    if len(levels) > ctl.max_priority_levels:
        issues.append(Issue("control.max_priority_levels", f"the task uses {len(levels)} distinct priority levels "
                                                           f"(e.g. {', '.join(str(p) for p in sorted(levels)[:5])}, "
                                                           f"...), more than control.max_priority_levels "
                                                           f"({ctl.max_priority_levels}): each level is a QP every "
                                                           "tick; merge levels, or raise control.max_priority_levels"))
    if len(spec.transitions) > ctl.max_transitions:
        issues.append(Issue("transitions", f"{len(spec.transitions)} transitions, more than control.max_transitions "
                                           f"({ctl.max_transitions}): each is a monitor evaluated every tick; raise "
                                           "control.max_transitions if you mean it"))
    ticks = round(ctl.duration / ctl.dt)
    if ticks > ctl.max_ticks:
        issues.append(Issue("control.duration", f"{ctl.duration:g} s at dt = {ctl.dt:g} s is {ticks:.4g} ticks, more "
                                                f"than control.max_ticks ({ctl.max_ticks}): shorten the duration, or "
                                                "raise control.max_ticks (or `taskspec run --max-ticks`)"))
    return issues


def priority_levels(spec: TaskSpec) -> set[int]:
    """Every priority number the task may solve a level for: its enabled constraints', the phase
    overrides' and the posture's."""
    levels = {c.priority for c in spec.constraints if c.enabled}
    levels |= {ov.priority for ph in spec.phases for ov in ph.overrides.values() if ov.priority is not None}
    if spec.posture.priority is not None:
        levels.add(spec.posture.priority)
    return levels


def check_references(spec: TaskSpec) -> list[Issue]:
    """Every problem pydantic cannot see, with its JSON path: names and references
    (robots, objects, features, constraints), charts and kinds, contacts, phases and
    monitors, sensing, posture, the run's length. Empty: the document is consistent."""
    issues: list[Issue] = []
    names = _Names(spec, issues)
    issues.extend(_check_frames(spec, names))
    for i, c in enumerate(spec.constraints):
        issues.extend(_check_constraint(c, f"constraints[{i}]", names, spec.control.duration))
    if spec.control.mode not in MODES:
        issues.append(Issue("control.mode", f"unknown control mode '{spec.control.mode}'; "
                                            f"known: {', '.join(sorted(MODES))}"))
    issues.extend(_check_contacts(spec, names))
    issues.extend(check_phases(spec))
    issues.extend(check_sensing(spec))
    issues.extend(_check_posture_and_control(spec, names))
    return issues


__all__ = ["check_references", "priority_levels"]
