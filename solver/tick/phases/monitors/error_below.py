"""``error_below``: fires when every row's |error| of a constraint stayed
below a tolerance for ``dwell`` seconds."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ....spec.base import Scalars
from ....spec.errors import Issue
from ....spec.phases import MonitorSpec
from .base import MonitorKind, register_monitor


class ErrorBelow(MonitorSpec):
    """Fires when every row's |error| of ``constraint`` stayed below ``tolerance`` for ``dwell`` seconds."""

    type: Literal["error_below"]
    constraint: str
    tolerance: Scalars = Field(description="[m, rad, N] per row or one for all")
    dwell: float = Field(0.0, ge=0, description="[s]")


@register_monitor
class ErrorBelowKind(MonitorKind):
    type = "error_below"
    spec = ErrorBelow

    def describe(self, m):
        return f"|{m.constraint} error| < {m.tolerance} for {m.dwell:g} s"

    def check(self, m, path, task):
        c = task.constraints.get(m.constraint)
        if c is None:
            return [Issue(f"{path}.constraint", f"'{m.constraint}' is not a constraint")]
        if isinstance(m.tolerance, list) and len(m.tolerance) != len(c.coords):
            return [Issue(f"{path}.tolerance", f"has {len(m.tolerance)} entries for {len(c.coords)} coordinates")]
        return []

    def build(self, m, env):
        """One row compares Python floats: the same comparison of the same doubles as ``np.all`` on a
        one-element array (NaN compares false either way), without its ~2-4 us in the 1 kHz tick."""
        c, out = env.constraints[m.constraint], env.out
        tol = np.broadcast_to(np.asarray(m.tolerance, dtype=float), (len(c.coords),)).copy()
        rows = c.rows
        if len(tol) == 1:
            i, tol_1 = rows.start, float(tol[0])

            def raw(ctx):
                return abs(out.err.item(i)) < tol_1
        else:
            def raw(ctx):
                return bool(np.all(np.abs(out.err[rows]) < tol))
        return env.dwell(raw, m.dwell)


__all__ = ["ErrorBelow", "ErrorBelowKind"]
