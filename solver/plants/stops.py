"""Joint stops of the kinematic plant: whatever the command, q never passes
a URDF position limit.

A coordinate that would leave [q_min, q_max] in a tick stops at the limit
and its velocity becomes 0 (an inelastic end stop). One that already lies
beyond a limit (a start there) may move back but not further out: its stop
is where it is. Coordinates without limits (free-flyers, continuous joints)
have no stops. A tick that stays inside changes nothing: the arrays are
returned as they came, so a task that never reaches a stop runs exactly as
without them.
"""

from __future__ import annotations

import numpy as np

from ..compile.task import CompiledTask

SLACK = 1e-12
"""[rad, m] beyond a limit by this much or less is inside (rounding of a step that ends on the limit)"""


class JointStops:
    def __init__(self, task: CompiledTask):
        lim = task.q_index >= 0
        self._v = np.nonzero(lim)[0]
        self._q = task.q_index[lim]
        self._lo = task.q_lower[self._v]
        self._hi = task.q_upper[self._v]
        self._mid = 0.5 * (self._lo + self._hi)
        self._half = 0.5 * (self._hi - self._lo) + SLACK
        n = len(self._q)
        contiguous = n and np.array_equal(self._q, np.arange(self._q[0], self._q[0] + n))
        self._qs = slice(int(self._q[0]), int(self._q[0]) + n) if contiguous else self._q
        """the limited q coordinates as a slice where they are contiguous (a view, not a copy)"""

    def apply(self, q_from: np.ndarray, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, qdot) of a tick from ``q_from``, stopped at the limits."""
        if not len(self._q):
            return q, qdot
        if (np.abs(q[self._qs] - self._mid) <= self._half).all():  # inside every range: the usual tick
            return q, qdot
        qi, q0 = q[self._q], q_from[self._q]
        lo = np.minimum(self._lo, q0)
        hi = np.maximum(self._hi, q0)
        out = (qi > hi + SLACK) | (qi < lo - SLACK)
        if not out.any():
            return q, qdot
        q, qdot = q.copy(), qdot.copy()
        q[self._q[out]] = np.clip(qi[out], lo[out], hi[out])
        qdot[self._v[out]] = 0.0
        return q, qdot


__all__ = ["JointStops"]
