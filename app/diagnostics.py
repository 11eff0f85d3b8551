"""What the status line says about the simulation beyond its status: which
joint limit binds, which constraint is singular, which target is not being
reached, and the specification analysis (rank, redundancy, conflicts per
priority level), computed at most :data:`RATE` times a second for every tab
at once.

The analysis is the core's (``analyze(task, kin, out=...)``); it is imported
here and nowhere else in the GUI.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from taskspec.solver import Flag, Simulation, Status, analyze
from taskspec.solver.inspect import binding_limits, singular_constraints

RATE = 2.0
"""[Hz] at most this many diagnoses (and analyses) a second"""
STALL_WINDOW = 1.0
"""[s of sim] an error that has not moved for this long, away from zero, is reported as not reached"""
STALL_TOL = {"m": 1e-3, "rad": 1e-2, "N": 0.5, "N m": 0.05}
"""errors below these count as reached"""
STALL_STILL = 0.02
"""an error 'stays' when it changed by less than this fraction of itself over the window"""
NOTE_SECONDS = 15.0
"""[s] the status line shows what changed in the analysis this long"""


@dataclass(frozen=True)
class Stall:
    """A constrained coordinate whose error stays away from zero."""

    constraint: str
    coord: str
    residual: float
    """[m, rad or N] the error that stays"""
    unit: str
    force: bool = False

    def text(self) -> str:
        k, unit = (1000.0, "mm") if self.unit == "m" else (57.29577951308232, "deg") if self.unit == "rad" \
            else (1.0, self.unit)
        what = "force" if self.force else "error"
        return f"{self.constraint}.{self.coord} not reached ({what} stays {self.residual * k:+.3g} {unit})"


def stalled_rows(hist, task, *, window: float = STALL_WINDOW) -> list[Stall]:
    """The constrained coordinates whose error in the rolling history
    ``hist`` (a core Recorder) has stayed away from zero, and still, for the
    last ``window`` seconds of simulated time: a target the robot cannot
    reach (or an inequality it cannot meet). [] until the history covers the
    window."""
    idx = hist.window()
    if len(idx) < 3:
        return []
    t = hist.t[idx]
    recent = idx[t >= t[-1] - window]
    if t[-1] - hist.t[recent[0]] < 0.9 * window or len(recent) < 3:
        return []
    err = hist.error[recent]
    now = err[-1]
    spread = np.max(np.abs(err - now), axis=0)
    out = []
    for c in task.constraints:
        for i, x in enumerate(c.coords):
            r = c.rows.start + i
            force = c.force_slice is not None
            unit = ("N m" if c.chart.unit(x) == "rad" else "N") if force else c.chart.unit(x)
            e = float(now[r])
            if abs(e) > STALL_TOL[unit] and spread[r] <= STALL_STILL * abs(e) + 0.25 * STALL_TOL[unit]:
                out.append(Stall(c.name, x, e, unit, force))
    return out


def run_analysis(sim: Simulation):
    """The core's analysis of ``sim`` at its last tick (with that tick's
    targets); before the first tick, of one tick of a private copy from the
    same state."""
    return analyze(sim)


@dataclass
class Diagnosis:
    """The latest diagnosis (shared by every tab)."""

    limits: list = field(default_factory=list)
    """LimitHit of the joints whose bound holds the command back"""
    singular: list[str] = field(default_factory=list)
    stalls: list[Stall] = field(default_factory=list)
    analysis: object | None = None
    analysis_error: str = ""
    note: str = ""
    """what changed in the analysis (the status line shows it for NOTE_SECONDS)"""
    note_at: float = -1e9
    key: tuple | None = None


class Diagnostics:
    def __init__(self, state):
        self.state = state
        self.now = Diagnosis()
        self.analysis_on = True
        """the analysis panel is on in at least one tab (else it is not computed)"""
        self._last_at = -1e9
        self._signature = None
        self._lines: list[str] = []
        self.elapsed_us = 0.0
        """what the last diagnosis cost"""

    def update(self, *, force: bool = False, now: float | None = None) -> bool:
        """Diagnose the current state (at most RATE times a second, and only
        when the task or the tick changed). Returns whether it ran."""
        now = time.monotonic() if now is None else now
        if not force and now - self._last_at < 1.0 / RATE:
            return False
        st = self.state
        with st.lock:
            rec = st.last if st.last_revision == st.revision else None
            key = (st.revision, st.epoch, st.sim.n, self.analysis_on)
            if not force and key == self.now.key:
                return False
            self._last_at = now
            t0 = time.perf_counter()
            d = Diagnosis(key=key, note=self.now.note, note_at=self.now.note_at)
            task = st.task
            if rec is not None:
                if rec.flags & Flag.LIMIT:
                    d.limits = binding_limits(st.sim, rec)
                if rec.flags & Flag.SINGULAR:
                    d.singular = singular_constraints(task, rec.feature_R, rec.feature_p)
                d.stalls = stalled_rows(st.history, task)
            if self.analysis_on and task.n_rows:
                try:
                    d.analysis = run_analysis(st.sim)
                except Exception as e:  # the display survives a failing analysis
                    d.analysis_error = f"{type(e).__name__}: {e}"
            self.elapsed_us = (time.perf_counter() - t0) * 1e6
        self._note_changes(d, now)
        self.now = d
        return True

    def _note_changes(self, d: Diagnosis, now: float) -> None:
        a = d.analysis
        if a is None:
            return
        sig = a.signature()
        lines = a.lines()
        if sig != self._signature:
            changed = [ln for ln in lines if ln not in self._lines] or lines
            d.note, d.note_at = "; ".join(changed), now
            self._signature, self._lines = sig, lines

    # ------------------------------------------------------------------ text

    def warnings(self, rec, flags: Flag) -> list[str]:
        """The status line's warnings, each naming the joint or constraint it is about."""
        d = self.now
        out = []
        if d.limits:
            out.append("joint limit: " + ", ".join(f"{h.joint} ({h.side})" for h in d.limits))
        if flags & Flag.SINGULAR:
            out.append("near singularity" + (": " + ", ".join(d.singular) if d.singular else ""))
        if rec is not None and (flags & Flag.INFEASIBLE or rec.status != Status.OPTIMAL):
            conflicts = sorted({x.constraint for x in getattr(d.analysis, "conflicts", ())})
            out.append(f"solver {Status(rec.status).label}" + (" (infeasible level"
                       + (": " + ", ".join(conflicts) + " in conflict" if conflicts else "") + ")"
                       if flags & Flag.INFEASIBLE else ""))
        out.extend(s.text() for s in d.stalls[:3])
        if len(d.stalls) > 3:
            out.append(f"{len(d.stalls) - 3} more coordinates not reached")
        return out

    def note(self, now: float | None = None) -> str:
        now = time.monotonic() if now is None else now
        d = self.now
        return d.note if d.note and now - d.note_at < NOTE_SECONDS else ""
