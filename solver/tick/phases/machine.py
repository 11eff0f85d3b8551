"""Task phases: a state machine of constraint sets, switched by monitors.

Every phase's plan is compiled up front (its active constraints with their
overrides, their priority levels, its laws: one :class:`QPController` each),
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

import numpy as np

from ...compile.collision import self_collision_constraints
from ...compile.gains import default_kd
from ...compile.poses import wrap_angle
from ...compile.profiles import CompiledProfile, compile_profile
from ...compile.task import CompiledConstraint, CompiledTask, build_levels
from ...control.controller import QPController
from ...control.modes import Mode
from ...spec.relations import EQ, RANGE
from .monitors import Check, MonitorEnv, describe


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
    controller: QPController
    constraints: list[CompiledConstraint]
    blended: list[tuple[CompiledConstraint, PhaseProfile, bool]]
    """equality constraints whose target may blend: (constraint, its phase profile, jump)"""
    final: bool
    error: bool
    message: str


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
        self._implied = [c.name for c in self_collision_constraints(spec) if c.name in by_name]
        """the robots' implied self-collision constraints: in every phase, listed or not (a robot's
        ``self_collision: true`` is a property of the robot, not of a phase)"""
        self.plans = [self._plan(i, ph, by_name, mode) for i, ph in enumerate(spec.phases)]
        self.initial = next((i for i, p in enumerate(spec.phases) if p.initial), 0)
        self._out: list[list[tuple[int, Check, list, str]]] = [[] for _ in self.plans]
        for j, tr in enumerate(spec.transitions):
            to = self.names.index(tr.to)
            sources = range(len(self.plans)) if tr.from_ == "*" else [self.names.index(tr.from_)]
            for i in sources:
                if i == to or self.plans[i].final or self.plans[i].error:
                    continue
                env = MonitorEnv(self.clock, by_name, self.plans[i].controller.out, sensing)
                check = env.build(tr.when)
                label = tr.name or f"transitions[{j}] ({describe(tr.when)})"
                self._out[i].append((to, check, env.state, label))
        self.reset()

    # ---------------------------------------------------------------- set-up

    def _plan(self, i: int, ph, by_name: dict[str, CompiledConstraint], mode: Mode) -> PhasePlan:
        task = self.task
        names = ph.constraints if ph.constraints is not None else list(by_name)
        names = list(names) + [n for n in self._implied if n not in names]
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
        return PhasePlan(i, ph.name, QPController(view, mode), cs, blended, ph.final, ph.error, ph.message)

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
    def controller(self) -> QPController:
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

    def jump(self, name: str, ctx, label: str = "user jump") -> dict:
        """Switch into phase ``name`` now, as a transition would (a changed target blends from the
        desired value it had), logged in :attr:`events` with ``label`` as its monitor; ``ctx`` holds
        the state of the last tick (n, t, q, qdot, F_m, kin). A final or error phase ends the run
        as reaching it does (:attr:`finished`); a jump out of an ended run starts the monitors
        again. Returns the event; ValueError names a phase that is not there."""
        if name not in self.names:
            raise ValueError(f"phase: no phase '{name}' (phases: {', '.join(self.names)})")
        to = self.names.index(name)
        plan = self.plans[to]
        self.pending = None
        if plan.final or plan.error:  # what the monitors do: the run ends, the last plan stays in command
            self.events.append({"tick": ctx.n, "t": ctx.t, "from": self.phase, "to": name, "monitor": label})
            self.finished = ("failure" if plan.error else "success", plan.message or f"reached phase '{name}'")
            return self.events[-1]
        self.finished = None
        self.enter(to, ctx, label)
        return self.events[-1]

    def snapshot(self) -> dict:
        """What an edit of the running task must not lose of its phases: the active phase, when it
        was entered, the events, the outcome (for :meth:`resume` on the machine of the edited task)."""
        return {"phase": self.phase, "index": self.index, "count": len(self.names), "t_entry": self.clock.t_entry,
                "events": list(self.events), "finished": self.finished}

    def resume(self, snapshot: dict | None) -> bool:
        """Put this (freshly built) machine back where :meth:`snapshot` saw the old one, when the
        phase is still there (by name; by position if only its name changed). Returns whether it did."""
        if snapshot is None:
            return False
        if snapshot["phase"] in self.names:
            index = self.names.index(snapshot["phase"])
        elif snapshot["count"] == len(self.names):
            index = snapshot["index"]
        else:
            return False
        if self.plans[index].final or self.plans[index].error:
            return False
        self.index = index
        self.clock.t_entry = snapshot["t_entry"]
        self.events[:] = snapshot["events"]
        self.finished = snapshot["finished"]
        return True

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
            if c.force_slice is not None:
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


__all__ = ["PhaseMachine", "PhasePlan", "PhaseProfile"]
