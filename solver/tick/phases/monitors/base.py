"""Monitors: the conditions that fire a phase transition (a transition's
``when``). A monitor kind is one file: its task-file model (a subclass of
:class:`~taskspec.solver.spec.phases.MonitorSpec` with ``type:
Literal["<type>"]``), and a :class:`MonitorKind` that checks it against the
task (JSON paths), describes it for the log and the GUI, and builds the
closure ``check(ctx) -> bool`` the phase machine calls after every tick's
controller; then :func:`register_monitor`. A transition's ``when`` accepts
the kind from then on.

A closure reads what the tick left in ``ctx`` (``ctx.t``, ``ctx.kin.z``,
``ctx.F_m``) and in :class:`MonitorEnv` (the row targets of the phase's own
controller, the phase clock, the sensing system); :meth:`MonitorEnv.dwell`
turns a raw condition into one that must hold for ``dwell`` seconds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ....spec.errors import Issue
from ....spec.phases import MonitorSpec
from ....spec.registry import MONITORS

Check = Callable[[Any], bool]
"""check(ctx) -> the monitor fires at this tick"""

EPS_T = 1e-9
"""[s] times compare with this slack (a dwell of 0.3 s at dt = 1 ms holds after 300 ticks, not 301)"""


@dataclass
class MonitorEnv:
    """What a monitor's closure may read, for the transitions out of one phase."""

    clock: Any
    """the phase clock: ``clock.t_entry`` [s] is when the active phase was entered"""
    constraints: dict
    """name -> the compiled constraint of that phase's plan (its rows, force rows, coordinates)"""
    out: Any
    """the row targets (z_d, errors, F_d) of that phase's controller: its monitors run only while the
    phase is active, so they read the numbers of the plan that commanded the tick"""
    sensing: Any = None
    """the task's SensingSystem (sensor readings, estimates), or None"""
    state: list = field(default_factory=list)
    """dwell slots (the time since which a condition holds), cleared when the phase is entered"""

    def build(self, m: MonitorSpec) -> Check:
        """The closure of any monitor (combinators build their parts with it)."""
        return MONITORS.lookup(m.type).build(m, self)

    def dwell(self, raw: Check, dwell: float) -> Check:
        """``raw`` held without a break for ``dwell`` seconds [s]."""
        dwell = dwell - EPS_T  # subtracted once: the same double every tick
        state = self.state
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


class MonitorKind:
    """One kind of monitor: its model, its checks, its description and its closure."""

    type: ClassVar[str]
    spec: ClassVar[type[MonitorSpec]]
    nested: ClassVar[tuple[str, ...]] = ()
    """fields of the model that hold monitors (a combinator's ``of``): typed as the union of every kind"""

    def describe(self, m) -> str:
        """One line for the log's events and the GUI (e.g. ``time in phase >= 2 s``)."""
        raise NotImplementedError

    def check(self, m, path: str, task) -> list[Issue]:
        """What ``m`` refers to that pydantic cannot see, with JSON paths (``task``: a
        :class:`MonitorCheck`: the task's constraints and sensing names)."""
        return []

    def build(self, m, env: MonitorEnv) -> Check:
        """The closure ``check(ctx) -> bool`` of monitor ``m`` for the transitions out of one phase."""
        raise NotImplementedError


class Combinator(MonitorKind):
    """A monitor of monitors (``of``): it fires when every one (``every``) or some one fires. Each is
    evaluated every tick, without a short cut, so their dwell clocks run."""

    nested = ("of",)
    every: ClassVar[bool]

    def describe(self, m) -> str:
        return f" {self.type} ".join(f"({describe(s)})" for s in m.of)

    def check(self, m, path: str, task) -> list[Issue]:
        return [i for j, s in enumerate(m.of) for i in task.check(s, f"{path}.of[{j}]")]

    def build(self, m, env: MonitorEnv) -> Check:
        subs = [env.build(s) for s in m.of]
        if self.every:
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


def register_monitor(cls: type[MonitorKind]) -> type[MonitorKind]:
    """Make a monitor kind available to task files by its ``type`` (usable as a class decorator)."""
    spec = getattr(cls, "spec", None)
    if not (isinstance(spec, type) and issubclass(spec, MonitorSpec)):
        raise TypeError(f"{cls.__name__}.spec must be a subclass of MonitorSpec")
    MONITORS.add(cls.type, cls())
    return cls


def describe(m) -> str:
    """The description of any monitor."""
    return MONITORS.lookup(m.type).describe(m)


__all__ = ["Check", "Combinator", "EPS_T", "MONITORS", "MonitorEnv", "MonitorKind", "describe", "register_monitor"]
