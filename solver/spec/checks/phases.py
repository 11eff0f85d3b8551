"""The checks of phases, transitions and monitors (JSON paths). What is
particular to a monitor kind is asked of the kind (``MonitorKind.check``), so
a kind a user registers is checked like a built-in one."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import Issue, unique_names
from ..registry import MONITORS
from ..task import TaskSpec
from .profiles import profile_issues, range_issues


@dataclass
class MonitorCheck:
    """What a monitor kind's check may ask of the task."""

    constraints: dict
    """name -> ConstraintSpec"""
    sensing: dict
    """'S' -> sensor -> its number of readings; 'U' -> uncertainty -> coordinates; 'rate' -> those with rates"""

    def check(self, m, path: str) -> list[Issue]:
        """The issues of any monitor at ``path`` (combinators check their parts with it)."""
        return MONITORS.lookup(m.type).check(m, path, self)


def _sensing_names(spec: TaskSpec) -> dict[str, dict[str, int]]:
    return {"S": {s.name: len(s.readings(spec)) for s in spec.sensors},
            "U": {u.name: len(u.coords) for u in spec.uncertainties},
            "rate": {u.name: len(u.coords) for u in spec.uncertainties if u.has_rate}}


def _check_overrides(spec: TaskSpec, i: int, ph, constraints: dict) -> list[Issue]:
    issues = []
    active = ph.constraints if ph.constraints is not None else [c.name for c in spec.constraints if c.enabled]
    for cname, ov in ph.overrides.items():
        p = f"phases[{i}].overrides.{cname}"
        if cname not in constraints:
            issues.append(Issue(p, f"'{cname}' is not a constraint"))
            continue
        if cname not in active:
            issues.append(Issue(p, f"'{cname}' is not active in phase '{ph.name}'"))
        c = constraints[cname]
        for key in ("target", "lower", "upper"):
            prof = getattr(ov, key)
            if prof is None:
                continue
            if (key == "target") == (c.relation == "range"):
                issues.append(Issue(f"{p}.{key}", f"relation '{c.relation}' does not take {key}"))
            issues.extend(profile_issues(prof, c.coords, f"{p}.{key}"))
        if c.relation == "range" and (ov.lower is not None or ov.upper is not None):
            issues.extend(_phase_range(ov, c, p, spec.control.duration))
        if isinstance(ov.weight, list) and len(ov.weight) != len(c.coords):
            issues.append(Issue(f"{p}.weight", f"has {len(ov.weight)} entries for {len(c.coords)} coordinates"))
    return issues


def _phase_range(ov, c, p: str, duration: float) -> list[Issue]:
    """lower <= upper in a phase that overrides one of them (both overridden: on the phase's
    clock; one: where both are constant, the other's time origin being another)."""
    lower = ov.lower if ov.lower is not None else c.lower
    upper = ov.upper if ov.upper is not None else c.upper
    if lower is None or upper is None:
        return []
    same_clock = ov.lower is not None and ov.upper is not None
    if not same_clock and not (lower.type == "constant" and upper.type == "constant"):
        return []
    return range_issues(lower, upper, c.coords, p, duration)


def _check_phase_list(spec: TaskSpec, constraints: dict, issues: list[Issue]) -> dict[str, int]:
    names = unique_names("phases", spec.phases, issues)
    for i, ph in enumerate(spec.phases):
        for j, cname in enumerate(ph.constraints or []):
            if cname not in constraints:
                issues.append(Issue(f"phases[{i}].constraints[{j}]", f"'{cname}' is not a constraint"))
            elif not constraints[cname].enabled:
                issues.append(Issue(f"phases[{i}].constraints[{j}]", f"'{cname}' is disabled (enabled: false)"))
        issues.extend(_check_overrides(spec, i, ph, constraints))
    if sum(ph.initial for ph in spec.phases) > 1:
        issues.append(Issue("phases", "more than one phase is initial"))
    first = next((i for i, p in enumerate(spec.phases) if p.initial), 0)
    if spec.phases[first].final:
        issues.append(Issue("phases", "the initial phase cannot be final"))
    if spec.phases[first].error:
        issues.append(Issue(f"phases[{first}].error", f"the initial phase '{spec.phases[first].name}' is an error "
                                                      "phase: the run would fail before its first tick"))
    return names


def check_phases(spec: TaskSpec) -> list[Issue]:
    """References of phases, transitions and monitors (JSON paths)."""
    issues: list[Issue] = []
    if not spec.phases:
        if spec.transitions:
            issues.append(Issue("transitions", "transitions need phases"))
        return issues
    constraints = {c.name: c for c in spec.constraints}
    names = _check_phase_list(spec, constraints, issues)
    monitors = MonitorCheck(constraints, _sensing_names(spec))
    for j, tr in enumerate(spec.transitions):
        p = f"transitions[{j}]"
        if tr.from_ != "*" and tr.from_ not in names:
            issues.append(Issue(f"{p}.from", f"'{tr.from_}' is not a phase"))
        if tr.to not in names:
            issues.append(Issue(f"{p}.to", f"'{tr.to}' is not a phase"))
        issues.extend(monitors.check(tr.when, f"{p}.when"))
    return issues


__all__ = ["MonitorCheck", "check_phases"]
