"""``threshold``: fires when a logged quantity crosses a value and stays
beyond it for ``dwell`` seconds.

Signals: a constraint's ``<C>/z``, ``/z_d``, ``/error``, ``/F``, ``/F_d``
(:data:`SIGNALS`); a sensor's latest sample ``S/<sensor>/y`` (held until the
next one; NaN: no return, never fires); an uncertainty's
``U/<u>/estimate``, ``/sigma`` and, for a process model with rates,
``/rate``, ``/rate_sigma``. ``index`` picks one row (a coordinate, a
reading) of a multi-row signal; without it any row fires.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from ....spec.errors import Issue
from ....spec.phases import MonitorSpec
from ....spec.registry import LAWS
from .base import MonitorKind, register_monitor

SIGNALS = ("z", "z_d", "error", "F", "F_d")
"""quantities of a constraint C a threshold monitor reads: ``C/<quantity>``"""
SENSOR_SIGNALS = ("y",)
"""of a sensor S: ``S/<name>/y``, its latest sample (held until the next one; NaN: no return, never fires)"""
UNCERTAINTY_SIGNALS = ("estimate", "sigma", "rate", "rate_sigma")
"""of an uncertainty U: ``U/<name>/sigma`` (the filter's standard deviations), ... (rates: a process model with rates)"""

_NO_READING = np.array([math.nan])
"""a sensor without a sample yet: compares false both ways"""


class Threshold(MonitorSpec):
    """Fires when a logged quantity (``<constraint>/z``, ``/z_d``, ``/error``,
    ``/F``, ``/F_d``; ``S/<sensor>/y``; ``U/<uncertainty>/estimate``,
    ``/sigma``, ``/rate``, ``/rate_sigma``) crosses a value and stays there
    for ``dwell`` seconds; ``index`` picks a row (a coordinate, a reading) of
    a multi-row signal (default: any row)."""

    type: Literal["threshold"]
    signal: str
    index: int | None = Field(None, ge=0)
    above: float | None = None
    below: float | None = None
    absolute: bool = Field(False, description="compare |signal|")
    dwell: float = Field(0.0, ge=0, description="[s]")

    @model_validator(mode="after")
    def _one_side(self):
        if (self.above is None) == (self.below is None):
            raise ValueError("give exactly one of above and below")
        return self


def _sensing(signal: str) -> bool:
    return signal[:2] in ("S/", "U/") and signal.count("/") == 2


@register_monitor
class ThresholdKind(MonitorKind):
    type = "threshold"
    spec = Threshold

    def describe(self, m):
        side = f"> {m.above:g}" if m.above is not None else f"< {m.below:g}"
        sig = m.signal + (f"[{m.index}]" if m.index is not None else "")
        return f"{'|' + sig + '|' if m.absolute else sig} {side}" + (f" for {m.dwell:g} s" if m.dwell else "")

    # ---------------------------------------------------------------- checks

    def check(self, m, path, task):
        if _sensing(m.signal):
            return self._check_sensing(m, path, task.sensing)
        name, sep, qty = m.signal.rpartition("/")
        c = task.constraints.get(name)
        if not sep or c is None:
            return [Issue(f"{path}.signal", f"'{m.signal}' is not '<constraint>/<{'|'.join(SIGNALS)}>'")]
        if qty not in SIGNALS:
            return [Issue(f"{path}.signal", f"unknown quantity '{qty}'; known: {', '.join(SIGNALS)}")]
        if qty in ("F", "F_d") and not getattr(LAWS.get(c.kind), "force", False):
            return [Issue(f"{path}.signal", f"'{name}' is not a force constraint")]
        if m.index is not None and m.index >= len(c.coords):
            return [Issue(f"{path}.index", f"'{name}' has {len(c.coords)} rows")]
        return []

    @staticmethod
    def _check_sensing(m, path: str, sensing: dict) -> list[Issue]:
        name, _, qty = m.signal.rpartition("/")
        kind, item = name.split("/", 1)
        table, what, known = ((sensing["S"], "a sensor", SENSOR_SIGNALS) if kind == "S"
                              else (sensing["U"], "an uncertainty", UNCERTAINTY_SIGNALS))
        if item not in table:
            have = ", ".join(sorted(table)) or "none in this task"
            return [Issue(f"{path}.signal", f"'{item}' is not {what} (known: {have})")]
        if qty not in known:
            return [Issue(f"{path}.signal", f"unknown {what.split()[1]} quantity '{qty}'; known: {', '.join(known)}")]
        if qty.startswith("rate") and item not in sensing["rate"]:
            return [Issue(f"{path}.signal", f"'{item}' has no rate: its process model does not estimate one")]
        if m.index is not None and m.index >= table[item]:
            return [Issue(f"{path}.index", f"'{m.signal}' has {table[item]} rows")]
        return []

    # ---------------------------------------------------------------- the closure

    def build(self, m, env):
        """A signal of one row (a one-row constraint, or an ``index``) compares Python floats: what
        ``np.any(v > above)`` is on one element, without its cost in the 1 kHz tick."""
        name, _, qty = m.signal.rpartition("/")
        idx, above, below, absolute = m.index, m.above, m.below, m.absolute
        out = env.out
        one = None if name[:2] in ("S/", "U/") else _row_signal(env.constraints[name], qty, idx, out)
        if one is not None:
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
            get = _sensing_signal(env.sensing, name, qty) if name[:2] in ("S/", "U/") \
                else _signal(env.constraints[name], qty)

            def raw(ctx):
                v = get(ctx, out)
                if idx is not None:
                    v = v[idx:idx + 1]
                if absolute:
                    v = np.abs(v)
                return bool(np.any(v > above)) if above is not None else bool(np.any(v < below))
        return env.dwell(raw, m.dwell)


def _row_signal(c, qty: str, idx: int | None, out):
    """A getter ``one(ctx) -> float`` of one row of ``C/<qty>`` (row ``idx``, or the only row), or
    None where the monitor reads several rows (or a row the constraint does not have: the checks
    report it, the array path never fires on it)."""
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


def _signal(c, qty: str):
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


def _sensing_signal(system, name: str, qty: str):
    """A getter for ``S/<sensor>/y`` or ``U/<uncertainty>/<qty>``: read, at each check, from the
    sensing system (its stages run before the controller: a monitor sees this tick's readings)."""
    kind, item = name.split("/", 1)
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


__all__ = ["SENSOR_SIGNALS", "SIGNALS", "Threshold", "ThresholdKind", "UNCERTAINTY_SIGNALS"]
