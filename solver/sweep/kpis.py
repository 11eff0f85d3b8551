"""One run of a sweep, reduced to a row of its table: the outcome and the KPIs.

Success: the run finished every tick or ended in a final phase (outcome 'ok'), and, if the task has
final phases, it reached one (a task that should end in 'inserted' and ran out its duration in
'search' did not succeed). Every other outcome is a failure of its kind: 'failure' (an error phase),
'error' (a non-finite state), 'invalid' (the drawn values make a task the schema refuses).

KPIs (``None`` where a run has nothing to say, e.g. a force never active):

- ``peak_force.C`` [N]: max over ticks and coordinates of |F_true| of force constraint C, while it is active;
- ``rms_force.C`` [N]: RMS of F_true over those ticks and coordinates;
- ``final_error.C``, ``max_error.C`` [m or rad]: max over C's coordinates of its summary's final and max
  |error| (the ticks it means something: active, with a reading);
- ``nees.E``: mean NEES of estimator E over its update ticks (consistent: about its state dimension);
- ``time_to_success`` [s]: when the final phase was entered (or the run's end, for a task without one);
- ``non_optimal_ticks``, ``status.<label>``: the solver's tick counts; ``wall_s`` [s] the run's own time.
"""

from __future__ import annotations

import math
import operator
import re

import numpy as np

from ..run.summary import _activity, summarize


def row_of(log, values: dict) -> dict:
    """The table row of a finished run (``log``: a RunLog) with its sampled ``values``."""
    s = summarize(log)
    spec = log.task.spec
    finals = [p.name for p in spec.phases if p.final]
    errors = [p.name for p in spec.phases if p.error]
    phase = _final_phase(log)
    outcome = s["outcome"]
    success = outcome == "ok" and (not finals or phase in finals)
    row: dict = {**values, "success": bool(success), "outcome": outcome,
                 "final_phase": phase, "error_phase": phase if phase in errors else None,
                 "exit_code": int(s["exit_code"]), "message": _message(s, finals, phase),
                 "ticks": int(s["ticks"]), "duration_s": float(s["duration_s"])}
    row["time_to_success"] = (_entered(log, phase) if finals else float(s["duration_s"])) if success else None
    row["non_optimal_ticks"] = int(s["solver"]["non_optimal_ticks"])
    row.update(_force_kpis(log))
    for name, c in s["constraints"].items():
        row[f"final_error.{name}"] = _max(c.get("final_abs_error"))
        row[f"max_error.{name}"] = _max(c.get("max_abs_error"))
    for name, e in (s.get("estimation") or {}).get("estimators", {}).items():
        m = e.get("nees", {}).get("mean")
        row[f"nees.{name}"] = float(m) if m is not None and math.isfinite(m) else None
    for label, n in s["solver"]["status_counts"].items():
        row[f"status.{label}"] = int(n)
    row["wall_s"] = float(log.wall_s)
    return row


OPS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt}
_REQ = re.compile(r"^\s*([A-Za-z0-9_.\-/]+)\s*(<=|>=|<|>)\s*([-+0-9.eE]+)\s*$")


def parse_requirement(text: str) -> tuple[str, str, float]:
    """``peak_force.contact_a <= 30`` -> ('peak_force.contact_a', '<=', 30.0); ValueError says why not."""
    m = _REQ.match(text) if isinstance(text, str) else None
    if not m:
        raise ValueError(f"'{text}' is not a requirement: expected KPI <= VALUE (or <, >=, >), "
                         "e.g. peak_force.contact_a <= 30")
    try:
        v = float(m.group(3))
    except ValueError:
        raise ValueError(f"'{text}': '{m.group(3)}' is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"'{text}': the bound must be finite")
    return m.group(1), m.group(2), v


def apply_requirements(row: dict, require: list[tuple[str, str, float]]) -> dict:
    """Success also asks every requirement of the sweep (a KPI without a value fails it): ``task_success`` keeps
    the task's own verdict, ``unmet`` lists what failed."""
    if not require:
        return row
    unmet = []
    for kpi, op, bound in require:
        v = row.get(kpi)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not OPS[op](v, bound):
            unmet.append(f"{kpi} = {'no value' if v is None else f'{v:.4g}'}, not {op} {bound:g}")
    row["task_success"] = row["success"]
    row["success"] = bool(row["success"] and not unmet)
    row["unmet"] = "; ".join(unmet) if unmet else None
    if unmet and row["task_success"]:
        row["message"] = f"requirement not met: {row['unmet']}"
    return row


def invalid_row(values: dict, why: str) -> dict:
    """The row of a run whose drawn values make a task the schema refuses."""
    return {**values, "success": False, "outcome": "invalid", "final_phase": None, "error_phase": None,
            "exit_code": 2, "message": why, "ticks": 0, "duration_s": 0.0, "time_to_success": None,
            "non_optimal_ticks": 0, "wall_s": 0.0}


def _final_phase(log) -> str | None:
    spec = log.task.spec
    if not spec.phases:
        return None
    if log.events:
        return str(log.events[-1]["to"])
    ph = log.arrays.get("phase")
    if ph is not None and len(ph):
        return spec.phases[int(ph[-1])].name
    return next((p.name for p in spec.phases if p.initial), spec.phases[0].name)


def _entered(log, phase: str) -> float:
    for e in reversed(log.events):
        if e["to"] == phase:
            return float(e["t"])
    return 0.0


def _message(s: dict, finals: list[str], phase: str | None) -> str:
    line = s["outcome_line"]
    if s["outcome"] == "ok" and finals and phase not in finals:
        return f"no final phase reached: {line}"
    return line


def _force_kpis(log) -> dict:
    a = log.arrays
    active = _activity(log)
    out: dict = {}
    for i, c in enumerate(log.task.constraints):
        if c.force_slice is None:
            continue
        F = np.abs(a[f"{c.name}/F_true"]) if len(a["t"]) else np.zeros((0, 1))
        rows = F if active is None else F[active[:, i]]
        ok = len(rows) and np.isfinite(rows).all()
        out[f"peak_force.{c.name}"] = float(rows.max()) if ok else None
        out[f"rms_force.{c.name}"] = float(np.sqrt(np.mean(rows**2))) if ok else None
    return out


def _max(v) -> float | None:
    if not v:
        return None
    x = [float(e) for e in v if e is not None]
    return max(x) if x else None


__all__ = ["OPS", "apply_requirements", "invalid_row", "parse_requirement", "row_of"]
