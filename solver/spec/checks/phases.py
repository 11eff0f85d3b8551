"""The checks of phases, transitions and monitors (JSON paths)."""

from __future__ import annotations

from ..errors import Issue, unique_names
from ..phases import SENSOR_SIGNALS, SIGNALS, UNCERTAINTY_SIGNALS
from ..sensing import sensor_labels
from ..task import TaskSpec


def check_phases(spec: TaskSpec) -> list[Issue]:
    """References of phases, transitions and monitors (JSON paths)."""
    issues: list[Issue] = []
    if not spec.phases:
        if spec.transitions:
            issues.append(Issue("transitions", "transitions need phases"))
        return issues
    constraints = {c.name: c for c in spec.constraints}
    names = unique_names("phases", spec.phases, issues)
    for i, ph in enumerate(spec.phases):
        active = ph.constraints if ph.constraints is not None else [c.name for c in spec.constraints if c.enabled]
        for j, cname in enumerate(ph.constraints or []):
            if cname not in constraints:
                issues.append(Issue(f"phases[{i}].constraints[{j}]", f"'{cname}' is not a constraint"))
            elif not constraints[cname].enabled:
                issues.append(Issue(f"phases[{i}].constraints[{j}]", f"'{cname}' is disabled (enabled: false)"))
        for cname, ov in ph.overrides.items():
            p = f"phases[{i}].overrides.{cname}"
            if cname not in constraints:
                issues.append(Issue(p, f"'{cname}' is not a constraint"))
                continue
            if cname not in active:
                issues.append(Issue(p, f"'{cname}' is not active in phase '{ph.name}'"))
            c = constraints[cname]
            k = len(c.coords)
            for key in ("target", "lower", "upper"):
                prof = getattr(ov, key)
                if prof is None:
                    continue
                if (key == "target") == (c.relation == "range"):
                    issues.append(Issue(f"{p}.{key}", f"relation '{c.relation}' does not take {key}"))
                for field in ("value", "start", "end", "offset", "amplitude", "phase"):
                    v = getattr(prof, field, None)
                    if isinstance(v, list) and len(v) != k:
                        issues.append(Issue(f"{p}.{key}.{field}", f"has {len(v)} entries for {k} coordinates {c.coords}"))
            if isinstance(ov.weight, list) and len(ov.weight) != k:
                issues.append(Issue(f"{p}.weight", f"has {len(ov.weight)} entries for {k} coordinates"))
    if sum(ph.initial for ph in spec.phases) > 1:
        issues.append(Issue("phases", "more than one phase is initial"))
    if spec.phases[next((i for i, p in enumerate(spec.phases) if p.initial), 0)].final:
        issues.append(Issue("phases", "the initial phase cannot be final"))
    for j, tr in enumerate(spec.transitions):
        p = f"transitions[{j}]"
        if tr.from_ != "*" and tr.from_ not in names:
            issues.append(Issue(f"{p}.from", f"'{tr.from_}' is not a phase"))
        if tr.to not in names:
            issues.append(Issue(f"{p}.to", f"'{tr.to}' is not a phase"))
        _check_monitor(tr.when, f"{p}.when", constraints, issues, _sensing_names(spec))
    return issues


def _sensing_names(spec: TaskSpec) -> dict[str, dict[str, int]]:
    """'S' -> sensor name -> its readings; 'U' -> uncertainty -> coordinates; 'rate' -> the constant-velocity ones."""
    return {"S": {s.name: len(sensor_labels(spec, s)) for s in spec.sensors},
            "U": {u.name: len(u.coords) for u in spec.uncertainties},
            "rate": {u.name: len(u.coords) for u in spec.uncertainties if u.model == "constant_velocity"}}


def _check_sensing_signal(m, path: str, sensing: dict, issues: list[Issue]) -> None:
    name, _, qty = m.signal.rpartition("/")
    kind, item = name.split("/", 1)
    table, what, known = ((sensing["S"], "a sensor", SENSOR_SIGNALS) if kind == "S"
                          else (sensing["U"], "an uncertainty", UNCERTAINTY_SIGNALS))
    if item not in table:
        have = ", ".join(sorted(table)) or "none in this task"
        issues.append(Issue(f"{path}.signal", f"'{item}' is not {what} (known: {have})"))
    elif qty not in known:
        issues.append(Issue(f"{path}.signal", f"unknown {what.split()[1]} quantity '{qty}'; known: {', '.join(known)}"))
    elif qty.startswith("rate") and item not in sensing["rate"]:
        issues.append(Issue(f"{path}.signal", f"'{item}' has no rate: its model is not constant_velocity"))
    elif m.index is not None and m.index >= table[item]:
        issues.append(Issue(f"{path}.index", f"'{m.signal}' has {table[item]} rows"))


def _check_monitor(m, path: str, constraints: dict, issues: list[Issue], sensing: dict) -> None:
    if m.type in ("all", "any"):
        for i, s in enumerate(m.of):
            _check_monitor(s, f"{path}.of[{i}]", constraints, issues, sensing)
    elif m.type == "error_below":
        c = constraints.get(m.constraint)
        if c is None:
            issues.append(Issue(f"{path}.constraint", f"'{m.constraint}' is not a constraint"))
        elif isinstance(m.tolerance, list) and len(m.tolerance) != len(c.coords):
            issues.append(Issue(f"{path}.tolerance", f"has {len(m.tolerance)} entries for {len(c.coords)} coordinates"))
    elif m.type == "threshold" and m.signal[:2] in ("S/", "U/") and m.signal.count("/") == 2:
        _check_sensing_signal(m, path, sensing, issues)
    elif m.type == "threshold":
        name, sep, qty = m.signal.rpartition("/")
        c = constraints.get(name)
        if not sep or c is None:
            issues.append(Issue(f"{path}.signal", f"'{m.signal}' is not '<constraint>/<{'|'.join(SIGNALS)}>'"))
        elif qty not in SIGNALS:
            issues.append(Issue(f"{path}.signal", f"unknown quantity '{qty}'; known: {', '.join(SIGNALS)}"))
        elif qty in ("F", "F_d") and c.kind != "force":
            issues.append(Issue(f"{path}.signal", f"'{name}' is not a force constraint"))
        elif m.index is not None and m.index >= len(c.coords):
            issues.append(Issue(f"{path}.index", f"'{name}' has {len(c.coords)} rows"))


__all__ = ["check_phases"]
