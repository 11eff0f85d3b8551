"""Task phases: a state machine of constraint sets, switched by monitors.

Every phase's plan is compiled up front (its active constraints with their
overrides, their priority levels, its laws: one :class:`Controller` each),
so a transition swaps the plan index inside one tick and costs no more than
computing the blend offsets of the new plan's targets.

Timing within a tick: the phases stage runs before the controller and
applies a pending transition; the monitors are evaluated after the
controller, on that tick's fresh errors and forces, and a transition that
fires takes effect from the next tick. So the log's ``phase`` of tick n is
the phase whose plan commanded tick n, and a monitor never reads the stale
errors of a plan that has not run yet.

Continuity (see :mod:`taskspec.solver.spec.phases`): on entering a phase, an
equality target that would jump starts from the previous desired value (the
previous phase's z_d or F_d, or the measured value for a constraint that was
not active) and blends linearly into its profile over the phase's ``blend``
seconds:

    y_d(t) = p(tau) + (y_prev - p(0)) max(0, 1 - tau / blend),   tau = t - t_entry

(the rate gets ``-(y_prev - p(0)) / blend`` while blending). Profiles given
in a phase's overrides run on phase time tau; the constraint's own profile
keeps the task's time t.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ..compile.task import CompiledConstraint, CompiledTask, build_levels
from ..spec.relations import EQ, RANGE
from ..control.controller import Controller
from ..spec.errors import Issue, unique_names
from ..compile.gains import default_kd
from ..control.modes import Mode
from ..compile.poses import wrap_angle
from ..compile.profiles import CompiledProfile, compile_profile
from ..spec.task import TaskSpec
from ..spec.phases import SENSOR_SIGNALS, SIGNALS, UNCERTAINTY_SIGNALS

_EPS_T = 1e-9


class PhaseClock:
    """The entry time of the active phase (shared by that phase's profiles)."""

    __slots__ = ("t_entry",)

    def __init__(self) -> None:
        self.t_entry = 0.0


class PhaseProfile(CompiledProfile):
    """A constraint's profile inside a phase: on phase time (``local``) or
    task time, plus the blend from the previous desired value."""

    constant = False

    def __init__(self, inner: CompiledProfile, clock: PhaseClock, *, local: bool, blend: float):
        self.inner, self.clock, self.local, self.blend = inner, clock, local, blend
        self.offset: np.ndarray | None = None
        self._inner_constant = inner.constant

    @property
    def steady(self) -> bool:
        """A constant inner profile and no blend pending: at(t) returns the inner's own arrays
        until :meth:`PhaseMachine.enter` sets a blend offset."""
        return self.offset is None and self._inner_constant

    def at(self, t):
        tau = t - self.clock.t_entry
        v, d1, d2 = self.inner.at(tau if self.local else t)
        off = self.offset
        if off is not None:
            if tau < self.blend:
                s = 1.0 - tau / self.blend
                return v + off * s, d1 - off / self.blend, d2
            self.offset = None
        return v, d1, d2

    def into(self, t, v, d1, d2):
        if self.offset is None:  # no blend: the inner's values, written by the inner (at(t) without the copies)
            self.inner.into(t - self.clock.t_entry if self.local else t, v, d1, d2)
        else:
            v[...], d1[...], d2[...] = self.at(t)


@dataclasses.dataclass
class PhasePlan:
    index: int
    name: str
    controller: Controller
    constraints: list[CompiledConstraint]
    blended: list[tuple[CompiledConstraint, PhaseProfile, bool]]
    """equality constraints whose target may blend: (constraint, its phase profile, jump)"""
    final: bool
    error: bool
    message: str


Check = Callable[[object], bool]


class PhaseMachine:
    """The phases stage. ``controller`` is the active phase's; ``step(ctx)``
    (before the controller) applies a pending transition and sets ctx.phase;
    ``monitor(ctx)`` (after it) evaluates the transitions out of the phase."""

    def __init__(self, task: CompiledTask, mode: Mode, sensing=None):
        spec = task.spec
        self.task = task
        self.names = [p.name for p in spec.phases]
        self.clock = PhaseClock()
        self.sensing = sensing
        """the task's SensingSystem (monitors on sensor readings and estimates read it), or None"""
        by_name = {c.name: c for c in task.constraints}
        self.plans = [self._plan(i, ph, by_name, mode) for i, ph in enumerate(spec.phases)]
        self.initial = next((i for i, p in enumerate(spec.phases) if p.initial), 0)
        self._out: list[list[tuple[int, Check, list, str]]] = [[] for _ in self.plans]
        for j, tr in enumerate(spec.transitions):
            to = self.names.index(tr.to)
            sources = range(len(self.plans)) if tr.from_ == "*" else [self.names.index(tr.from_)]
            for i in sources:
                if i == to or self.plans[i].final or self.plans[i].error:
                    continue
                state: list = []
                check = self._monitor(tr.when, by_name, state, self.plans[i].controller.out)
                label = tr.name or f"transitions[{j}] ({_describe(tr.when)})"
                self._out[i].append((to, check, state, label))
        self.reset()

    # ---------------------------------------------------------------- set-up

    def _plan(self, i: int, ph, by_name: dict[str, CompiledConstraint], mode: Mode) -> PhasePlan:
        task = self.task
        names = ph.constraints if ph.constraints is not None else list(by_name)
        cs, blended = [], []
        for name in names:
            c = by_name[name]
            ov = ph.overrides.get(name)
            k = len(c.coords)
            changes: dict = {}
            local: dict[str, bool] = {}
            if ov is not None:
                for key in ("target", "lower", "upper"):
                    prof = getattr(ov, key)
                    if prof is not None:
                        changes[key] = compile_profile(prof, k)
                        local[key] = True
                if ov.gain is not None:
                    changes["gain"] = ov.gain
                    changes["gain_d"] = default_kd(ov.gain, ov.gain_d)
                elif ov.gain_d is not None:
                    changes["gain_d"] = ov.gain_d
                if ov.weight is not None:
                    w = np.asarray(ov.weight, dtype=float)
                    changes["weight"] = np.full(k, float(w)) if w.ndim == 0 else w.copy()
                if ov.priority is not None:
                    changes["priority"] = ov.priority
                if ov.max_rate is not None:
                    changes["max_rate"] = ov.max_rate
            slots = ("target",) if c.relation != RANGE else ("lower", "upper")
            for key in slots:
                inner = changes.get(key, getattr(c, key))
                if inner is None:
                    continue
                changes[key] = PhaseProfile(inner, self.clock, local=local.get(key, False), blend=ph.blend)
            pc = dataclasses.replace(c, **changes)
            cs.append(pc)
            if pc.relation == EQ and ph.blend > 0:
                blended.append((pc, pc.target, bool(ov is not None and ov.jump)))
        view = dataclasses.replace(task, constraints=cs, levels=build_levels(cs, task.spec.posture.priority))
        return PhasePlan(i, ph.name, Controller(view, mode), cs, blended, ph.final, ph.error, ph.message)

    def _monitor(self, m, by_name: dict[str, CompiledConstraint], state: list, out) -> Check:
        """A closure ``check(ctx) -> bool`` for one monitor (dwell state in ``state``).

        ``out`` is the row targets (z_d, errors, F_d) of the controller of the phase the transition
        leaves: its monitors run only while that phase is active, so they read that plan's numbers.
        A monitor on one row (a one-row constraint, or an ``index``) compares Python floats: the same
        comparison of the same doubles as ``np.any`` / ``np.all`` on a one-element array (NaN compares
        false either way), without the ~2-4 us those cost per call in the 1 kHz tick."""
        if m.type == "time":
            clock, after = self.clock, m.after - _EPS_T  # subtracted once: the same double every tick

            def check(ctx):
                return ctx.t - clock.t_entry >= after
            return check
        if m.type in ("all", "any"):
            subs = [self._monitor(s, by_name, state, out) for s in m.of]
            if m.type == "all":
                def check(ctx):
                    ok = True
                    for s in subs:  # every one evaluated (no short cut): their dwell clocks run
                        if not s(ctx):
                            ok = False
                    return ok
            else:
                def check(ctx):
                    ok = False
                    for s in subs:
                        if s(ctx):
                            ok = True
                    return ok
            return check
        if m.type == "error_below":
            c = by_name[m.constraint]
            tol = np.broadcast_to(np.asarray(m.tolerance, dtype=float), (len(c.coords),)).copy()
            rows = c.rows
            if len(tol) == 1:
                i, tol_1 = rows.start, float(tol[0])

                def raw(ctx):
                    return abs(out.err.item(i)) < tol_1
            else:
                def raw(ctx):
                    return bool(np.all(np.abs(out.err[rows]) < tol))
        else:
            name, _, qty = m.signal.rpartition("/")
            idx = m.index
            above, below, absolute = m.above, m.below, m.absolute
            one = None if name[:2] in ("S/", "U/") else _row_signal(by_name[name], qty, idx, out)
            if one is not None:  # one row, a float: what np.any(v > above) (or < below) is on one element
                if absolute:
                    if above is not None:
                        def raw(ctx):
                            return abs(one(ctx)) > above
                    else:
                        def raw(ctx):
                            return abs(one(ctx)) < below
                elif above is not None:
                    def raw(ctx):
                        return one(ctx) > above
                else:
                    def raw(ctx):
                        return one(ctx) < below
            else:
                get = self._sensing_signal(name, qty) if name[:2] in ("S/", "U/") else _signal(by_name[name], qty)

                def raw(ctx):
                    v = get(ctx, out)
                    if idx is not None:
                        v = v[idx:idx + 1]
                    if absolute:
                        v = np.abs(v)
                    return bool(np.any(v > above)) if above is not None else bool(np.any(v < below))
        dwell = m.dwell - _EPS_T  # subtracted once, as above
        slot = len(state)
        state.append(None)  # time since which the condition holds

        def check(ctx):
            if not raw(ctx):
                state[slot] = None
                return False
            since = state[slot]
            if since is None:
                since = state[slot] = ctx.t
            return ctx.t - since >= dwell
        return check

    def _sensing_signal(self, name: str, qty: str):
        """A getter for ``S/<sensor>/y`` or ``U/<uncertainty>/<qty>``: read, at
        each check, from the sensing system (its stages run before the
        controller, so a monitor sees this tick's readings and estimates)."""
        kind, item = name.split("/", 1)
        system = self.sensing
        if kind == "S":
            i = system.by_name[item].index

            def get(ctx, out):
                held = system.held.get(i)
                return held if held is not None else _NO_READING
            return get
        key = {"estimate": ("chi", "slice"), "sigma": ("chi_sigma", "slice"),
               "rate": ("rate", "rate_slice"), "rate_sigma": ("rate_sigma", "rate_slice")}[qty]
        vec, rows = getattr(system.record, key[0]), getattr(system.layout.uncertainty(item), key[1])

        def get(ctx, out):
            return vec[rows]
        return get

    # ---------------------------------------------------------------- running

    def reset(self) -> None:
        self.index = self.initial
        self.clock.t_entry = 0.0
        self.pending: tuple[int, str] | None = None
        self.events: list[dict] = []
        """every transition: tick, t, from, to, the monitor that fired"""
        self.finished: tuple[str, str] | None = None
        """('success' | 'failure', message) once a final or error phase is reached"""
        for plan in self.plans:
            for _, prof, _ in plan.blended:
                prof.offset = None
        for outs in self._out:
            for _, _, state, _ in outs:
                state[:] = [None] * len(state)

    @property
    def controller(self) -> Controller:
        return self.plans[self.index].controller

    @property
    def phase(self) -> str:
        return self.names[self.index]

    def step(self, ctx) -> None:
        """The phases stage (before the controller): apply a pending transition."""
        if self.pending is not None:
            to, label = self.pending
            self.pending = None
            self.enter(to, ctx, label)
        ctx.phase = self.index

    def monitor(self, ctx) -> None:
        """After the controller: the first transition out of the phase whose monitor fires."""
        if self.finished is not None:
            return
        for to, check, _, label in self._out[self.index]:
            if check(ctx):
                target = self.plans[to]
                if target.final or target.error:
                    self.events.append({"tick": ctx.n + 1, "t": ctx.t + self.task.dt, "from": self.phase,
                                        "to": target.name, "monitor": label})
                    self.finished = ("failure" if target.error else "success",
                                     target.message or f"reached phase '{target.name}'")
                else:
                    self.pending = (to, label)
                return

    def enter(self, to: int, ctx, label: str = "jump") -> None:
        """Switch to phase ``to`` at this tick (a transition, or the GUI's "jump to phase")."""
        prev = self.plans[self.index]
        plan = self.plans[to]
        self.events.append({"tick": ctx.n, "t": ctx.t, "from": prev.name, "to": plan.name, "monitor": label})
        prev_names = {c.name for c in prev.constraints}
        out_prev = prev.controller.out
        self.clock.t_entry = ctx.t
        for c, prof, jump in plan.blended:
            prof.offset = None
            if jump:
                continue
            new = prof.at(ctx.t)[0]
            if c.kind == "force":
                old = out_prev.F_d[c.force_slice] if c.name in prev_names else ctx.F_m[c.force_slice]
            else:
                old = out_prev.z_d[c.rows] if c.name in prev_names else ctx.kin.z[c.rows]
            off = old - new
            if c.any_angular:
                off = np.where(c.angular, wrap_angle(off), off)
            if np.max(np.abs(off), initial=0.0) > 1e-12:
                prof.offset = off
        for _, _, state, _ in self._out[to]:
            state[:] = [None] * len(state)
        self.index = to


_NO_READING = np.array([math.nan])
"""a sensor without a sample yet: compares false both ways"""


def _row_signal(c: CompiledConstraint, qty: str, idx: int | None, out):
    """A getter ``one(ctx) -> float`` of one row of ``C/<qty>`` (row ``idx``, or the only row), or
    None where the monitor reads several rows (or a row the constraint does not have: check_phases
    reports it, the array path below never fires on it)."""
    k = len(c.coords)
    j = 0 if idx is None and k == 1 else idx
    if j is None or j >= k:
        return None
    if qty in ("z", "z_d", "error"):
        i = c.rows.start + j
        if qty == "z":
            return lambda ctx: ctx.kin.z.item(i)
        if qty == "z_d":
            return lambda ctx: out.z_d.item(i)
        return lambda ctx: out.err.item(i)
    if c.force_slice is None or qty not in ("F", "F_d"):
        return None
    i = c.force_slice.start + j
    if qty == "F":
        return lambda ctx: ctx.F_m.item(i)
    return lambda ctx: out.F_d.item(i)


def _signal(c: CompiledConstraint, qty: str):
    if qty == "z":
        return lambda ctx, out: ctx.kin.z[c.rows]
    if qty == "z_d":
        return lambda ctx, out: out.z_d[c.rows]
    if qty == "error":
        return lambda ctx, out: out.err[c.rows]
    if qty == "F":
        return lambda ctx, out: ctx.F_m[c.force_slice]
    if qty == "F_d":
        return lambda ctx, out: out.F_d[c.force_slice]
    raise KeyError(qty)


def _describe(m) -> str:
    if m.type == "time":
        return f"time in phase >= {m.after:g} s"
    if m.type == "error_below":
        return f"|{m.constraint} error| < {m.tolerance} for {m.dwell:g} s"
    if m.type == "threshold":
        side = f"> {m.above:g}" if m.above is not None else f"< {m.below:g}"
        sig = m.signal + (f"[{m.index}]" if m.index is not None else "")
        return f"{'|' + sig + '|' if m.absolute else sig} {side}" + (f" for {m.dwell:g} s" if m.dwell else "")
    return f" {m.type} ".join(f"({_describe(s)})" for s in m.of)


__all__ = ["PhaseMachine", "PhasePlan", "PhaseProfile"]
