"""What ``summary.json`` says of a run, and the outcome it ends with.

The outcome (:func:`verdict`), the same in the console, in ``summary.json``
and in the exit code of ``taskspec run``:

====================  =========  ==============================================================
outcome               exit code  when
====================  =========  ==============================================================
``ok``                0          a final phase was reached; or a run without phases (or one that
                                 reached neither a final nor an error phase) ran its duration
``failure``           3          the run ended in an error phase (its name and message are said)
``error``             2          stopped by a non-finite command or state (the tick, t and cause)
``interrupted``       128 + N    stopped by signal N: 130 SIGINT, 143 SIGTERM, 129 SIGHUP
====================  =========  ==============================================================

Per constraint, the final and max absolute errors are taken over the ticks
where the error is a real one: the constraint active (a phase activates it;
always, without phases) and, for a ``measured_by`` constraint, its sensor
holding a reading (before the first one, or while its latest sample has no
value, the controller holds the target and the logged error is 0, which is
no measurement). ``status`` says ``ok``, ``no reading`` (no such tick: its
sensor never delivered a value while it was active) or ``never active``
(no phase visited activates it); ``final_abs_error`` and ``max_abs_error``
are then null. ``final_t`` is given when the final error is not the last
tick's.

A run with many transitions lists the first and the last
:data:`MAX_LISTED` // 2 transitions and visits, with the count left out,
and the time spent in each phase.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.status import Flag, Status
from .report import summarize_sensing
from .signals import signal_name

MAX_LISTED = 200
"""transitions (and phase visits) listed in summary.json at most: the first and the last half of them"""

EXIT_CODES = {"ok": 0, "error": 2, "failure": 3}
"""the exit code of each outcome but 'interrupted' (128 + the signal)"""


def phase_visits(log) -> list[dict]:
    """Every phase visit in order: phase, t0, duration_s ([] without phases)."""
    if not log.task.spec.phases:
        return []
    names = [p.name for p in log.task.spec.phases]
    ph = log.arrays["phase"]
    t = log.arrays["t"]
    if not len(ph):
        return []
    starts = np.concatenate([[0], np.flatnonzero(ph[1:] != ph[:-1]) + 1])
    ends = np.concatenate([starts[1:], [len(ph)]])
    dt = log.task.dt
    return [{"phase": names[int(ph[s])], "t0": float(t[s]), "duration_s": float((e - s) * dt)}
            for s, e in zip(starts.tolist(), ends.tolist())]


def _capped(items: list, key: str) -> dict:
    """``{key: the first and last MAX_LISTED // 2 items}`` and, if some were left out, how many."""
    if len(items) <= MAX_LISTED:
        return {key: items}
    half = MAX_LISTED // 2
    return {key: items[:half] + items[-half:], f"{key}_total": len(items), f"{key}_left_out": len(items) - 2 * half,
            f"{key}_note": f"{len(items)} {key}: the first {half} and the last {half} are listed"}


def phase_summary(log) -> dict:
    """The phases visited in order with their durations, the transitions and the outcome (lists capped
    at :data:`MAX_LISTED`, see the module docstring)."""
    visits = phase_visits(log)
    outcome, message = log.finished if log.finished else ("incomplete", "the run ended before a final phase")
    out: dict = {}
    out.update(_capped(visits, "visited"))
    out.update(_capped(list(log.events), "events"))
    time_in: dict[str, dict] = {}
    for v in visits:
        e = time_in.setdefault(v["phase"], {"visits": 0, "duration_s": 0.0})
        e["visits"] += 1
        e["duration_s"] += v["duration_s"]
    out.update({"time_in_phase": time_in, "outcome": outcome, "message": message})
    return out


def _end_phase(log) -> tuple[str, float, str]:
    """The phase the run ended in, when it was entered, and the transition that led there ('' if none)."""
    if log.events:
        e = log.events[-1]
        return e["to"], float(e["t"]), str(e.get("monitor") or "")
    spec = log.task.spec
    ph = log.arrays.get("phase")
    if ph is not None and len(ph):
        return spec.phases[int(ph[-1])].name, 0.0, ""
    return next((p.name for p in spec.phases if p.initial), spec.phases[0].name), 0.0, ""


def verdict(log) -> tuple[str, int, str]:
    """(outcome, exit code, the outcome line) of a run (see the module docstring)."""
    T = len(log.arrays["t"])
    dt = log.task.dt
    if log.outcome == "interrupted":
        signum = getattr(log, "signal", None) or 2
        return "interrupted", 128 + signum, log.reason
    if log.outcome == "error":
        return "error", EXIT_CODES["error"], log.reason
    done = f"{T} ticks ({T * dt:.6g} s simulated)"
    if log.finished is not None:
        kind, message = log.finished
        phase, t, by = _end_phase(log)
        by = f" (transition: {by})" if by else ""
        if kind == "failure":
            return "failure", EXIT_CODES["failure"], (f"the run ended in error phase '{phase}' at t = {t:.6g} s"
                                                      f"{by}: {message}")
        return "ok", 0, f"the run ended in final phase '{phase}' at t = {t:.6g} s{by}: {message}"
    if log.task.spec.phases:
        phase, _, _ = _end_phase(log)
        return "ok", 0, f"{done}; the run ended in phase '{phase}', before any final or error phase"
    return "ok", 0, done


def _activity(log) -> np.ndarray | None:
    """(T, constraints) bool: which constraint each tick's phase activates (None: no phases, all active)."""
    spec = log.task.spec
    if not spec.phases:
        return None
    names = [c.name for c in log.task.constraints]
    table = np.array([[ph.constraints is None or n in ph.constraints for n in names] for ph in spec.phases],
                     dtype=bool)
    return table[log.arrays["phase"].astype(int)]


def _errors(c, a: dict, valid: np.ndarray) -> dict:
    """final and max |error| of one constraint over its valid ticks (T, k), per coordinate."""
    e = np.abs(a[f"{c.name}/error"])
    T = len(e)
    any_valid = valid.any(axis=0)
    final, mx, final_t = [], [], None
    for j in range(e.shape[1]):
        if not any_valid[j]:
            final.append(None)
            mx.append(None)
            continue
        rows = np.flatnonzero(valid[:, j])
        last = int(rows[-1])
        final.append(float(e[last, j]))
        mx.append(float(e[rows, j].max()))
        if last != T - 1:
            final_t = float(a["t"][last]) if final_t is None else max(final_t, float(a["t"][last]))
    out = {"final_abs_error": final, "max_abs_error": mx}
    if final_t is not None:
        out["final_t"] = final_t
    return out


def constraint_summary(log) -> dict:
    """Per constraint: coords, kind, status, final and max |error| over the ticks it means something
    (see the module docstring), forces."""
    task, a = log.task, log.arrays
    T = len(a["t"])
    active = _activity(log)
    unread = getattr(log, "unread", None)
    measured = {c.name: c.measured_by for c in task.spec.constraints if c.measured_by}
    out = {}
    for i, c in enumerate(task.constraints):
        k = len(c.coords)
        entry: dict = {"coords": c.coords, "kind": c.kind}
        act = np.ones(T, dtype=bool) if active is None else active[:, i]
        valid = np.repeat(act[:, None], k, axis=1)
        is_measured = c.name in measured and c.force_slice is None and unread is not None
        if is_measured:
            reading = ~unread[:, c.rows]
            valid &= reading
            entry["measured_by"] = measured[c.name]
            entry["reading_ticks"] = int(np.count_nonzero((reading & act[:, None]).all(axis=1)))
        if active is not None:
            entry["active_ticks"] = int(np.count_nonzero(act))
        if T and active is not None and not act.any():
            entry["status"] = "never active"
            entry["why"] = "no phase the run visited activates it"
        elif T and is_measured and not valid.any():
            entry["status"] = "no reading"
            entry["why"] = f"its sensor '{measured[c.name]}' delivered no reading while it was active"
        else:
            entry["status"] = "ok"
        entry.update(_errors(c, a, valid) if T else {"final_abs_error": None, "max_abs_error": None})
        if c.force_slice is not None and T:
            F, Fd, Ft = a[f"{c.name}/F"], a[f"{c.name}/F_d"], a[f"{c.name}/F_true"]
            entry.update({
                "final_force": Ft[-1].tolist(),
                "max_force": Ft.max(axis=0).tolist(),
                "final_abs_force_error": np.abs(Ft[-1] - Fd[-1]).tolist(),
                "max_abs_measured_force_error": np.abs(F - Fd).max(axis=0).tolist(),
            })
        out[c.name] = entry
    return out


def solver_summary(log) -> dict:
    a = log.arrays
    T = len(a["t"])
    us, st, fl = a["solver/time_us"], a["solver/status"], a["solver/flags"]
    return {
        "name": log.task.spec.control.solver,
        "tick_us_median": float(np.median(us)) if T else None,
        "tick_us_p99": float(np.percentile(us, 99)) if T else None,
        "non_optimal_ticks": int(np.count_nonzero(st != Status.OPTIMAL)),
        "status_counts": {Status(int(s)).label: int(np.count_nonzero(st == s)) for s in np.unique(st)},
        "qp_ticks": int(np.count_nonzero(fl & Flag.QP)),
        "retry_ticks": int(np.count_nonzero(fl & Flag.RETRY)),
        "retry_rescued_ticks": int(np.count_nonzero((fl & Flag.RETRY) & (st == Status.OPTIMAL))),
        "limit_active_ticks": int(np.count_nonzero(fl & Flag.LIMIT)),
        "singular_ticks": int(np.count_nonzero(fl & Flag.SINGULAR)),
        "infeasible_ticks": int(np.count_nonzero(fl & Flag.INFEASIBLE)),
    }


def summarize(log) -> dict:
    """What ``summary.json`` says of a run: outcome (with its exit code and line), per constraint the
    final and max errors and status, forces, solver statistics, real-time factor, phases and estimation."""
    task = log.task
    T = len(log.arrays["t"])
    outcome, code, line = verdict(log)
    out: dict = {"task": task.spec.name, "plant": log.plant, "outcome": outcome, "exit_code": code,
                 "outcome_line": f"{outcome}: {line}", "duration_s": float(T * task.dt), "dt": task.dt,
                 "ticks": int(T)}
    if outcome != "ok":
        out["reason"] = line
    signum = getattr(log, "signal", None)
    if outcome == "interrupted" and signum:
        out["signal"] = signal_name(signum)
    out["constraints"] = constraint_summary(log)
    out["solver"] = solver_summary(log)
    path = getattr(log, "tick_path", None)
    if path is not None:
        out["solver"]["path"] = path
    if task.spec.phases:
        out["phases"] = phase_summary(log)
    sensing = summarize_sensing(log) if T else None
    if sensing is not None:
        out["estimation"] = sensing
    out["wall_s"] = log.wall_s
    out["realtime_factor"] = log.realtime_factor
    if log.messages:
        out["messages"] = [{"t": t, "message": m} for t, m in log.messages[:20]]
        if len(log.messages) > 20:
            out["messages_left_out"] = len(log.messages) - 20
    return out


def json_safe(v):
    """JSON has no NaN or infinity: they become null."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    return v


__all__ = ["EXIT_CODES", "MAX_LISTED", "constraint_summary", "json_safe", "phase_summary", "phase_visits",
           "solver_summary", "summarize", "verdict"]
