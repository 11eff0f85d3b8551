"""One recorder for the runner's log and the GUI's rolling history.

``Recorder(task, capacity)`` keeps every tick (the runner: capacity = the
run's ticks); ``Recorder(task, capacity, period=0.01, ring=True)`` keeps the
last ``capacity`` samples taken every ``period`` seconds of simulated time
(the GUI's plots cover the same stretch of the task at any speed factor).
It is a callable: ``simulation.recorders.append(recorder)``.

Row i of the arrays is one sampled tick: the state q at t = n dt, what the
controller saw (z, F_m) and what it commanded (qdot, or qddot and tau).
"""

from __future__ import annotations

import numpy as np

from ..compile.task import CompiledTask
from .sensing_log import SensingLog
from ..tick.record import TickRecord


class Recorder:
    """The runner's log and the GUI's rolling history: every TickRecord it is given, copied into
    preallocated rows (``capacity`` ticks; a rolling one overwrites the oldest)."""

    def __init__(self, task: CompiledTask, capacity: int, *, period: float | None = None, ring: bool = False):
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.task = task
        self.capacity = int(capacity)
        self.period = period
        self.ring = ring
        nq, nv, nr, nf = task.model.nq, task.nv, task.n_rows, task.n_force
        T = self.capacity
        self.t = np.zeros(T)
        self.q = np.zeros((T, nq))
        self.qdot = np.zeros((T, nv))
        logs = task.mode.logs
        self.qddot = np.zeros((T, nv)) if "qddot" in logs else None
        self.tau = np.zeros((T, nv)) if "tau" in logs else None
        self.z = np.zeros((T, nr))
        self.z_d = np.zeros((T, nr))
        self.error = np.zeros((T, nr))
        self.F = np.zeros((T, nf))
        self.F_true = np.zeros((T, nf))
        self.F_d = np.zeros((T, nf))
        self.mounts = [c for c in task.constraints if c.mount_real is not None]
        """compliant contacts: their mount's deformation is logged (``C/deformation``)"""
        self.deformation = {c.name: np.zeros((T, 6 if c.mount_real.frame == "f2" else len(c.coords)))
                            for c in self.mounts}
        self.time_us = np.zeros(T)
        self.status = np.zeros(T, dtype=np.int8)
        self.flags = np.zeros(T, dtype=np.int8)
        self.phase = np.zeros(T, dtype=np.int16)
        self.sensing = SensingLog(task, T)
        """estimates, sigmas, truth, readings, estimator status (None: no sensing)"""
        measured = {c.name for c in task.spec.constraints if c.measured_by}
        self.unread = np.zeros((T, nr), dtype=bool) \
            if any(c.name in measured and c.force_slice is None for c in task.constraints) else None
        """per sampled tick and constraint row: True where a measured_by row had no reading (TickRecord.unread);
        None without such rows. Kept beside the log arrays, not in them (see :meth:`unread_rows`)"""
        self.messages: list[tuple[float, str]] = []
        self.count = 0
        """samples taken (in a ring, more than capacity once it wrapped)"""
        self.version = 0
        """bumped on every sample and clear: a view redraws only on change"""
        self._next_t = -np.inf

    def clear(self) -> None:
        """Forget every row (a reset of the simulation it records)."""
        self.count = 0
        self._next_t = -np.inf
        self.messages.clear()
        self.version += 1

    def __call__(self, rec: TickRecord) -> None:
        if self.period is not None:
            if rec.t + 1e-12 < self._next_t:
                return
            self._next_t = rec.t + self.period
        if self.count >= self.capacity and not self.ring:
            return
        i = self.count % self.capacity
        self.t[i] = rec.t
        self.q[i] = rec.q
        self.qdot[i] = rec.qdot
        if self.qddot is not None and rec.qddot is not None:
            self.qddot[i] = rec.qddot
        if self.tau is not None:
            self.tau[i] = rec.tau if rec.tau is not None else np.nan
        self.z[i] = rec.z
        self.z_d[i] = rec.z_d
        self.error[i] = rec.error
        if self.F.shape[1]:
            self.F[i] = rec.F
            self.F_true[i] = rec.F_true
            self.F_d[i] = rec.F_d
            for c in self.mounts:  # the real mount under the real wrench, at the record's feature poses
                self.deformation[c.name][i] = c.mount_real.deformation(
                    rec.F_true[c.force_slice], rec.feature_R[c.f1], rec.feature_p[c.f1], rec.feature_R[c.f2],
                    rec.feature_p[c.f2])
        self.time_us[i] = rec.time_us
        self.status[i] = rec.status
        self.flags[i] = rec.flags
        self.phase[i] = rec.phase
        if self.unread is not None and rec.unread is not None:
            self.unread[i] = rec.unread
        if rec.sensing is not None and self.sensing.active:
            self.sensing.store(i, rec.sensing)
        if rec.message and (not self.messages or self.messages[-1][1] != rec.message):
            self.messages.append((rec.t, rec.message))
        self.count += 1
        self.version += 1

    def window(self) -> np.ndarray:
        """Indices of the stored samples, oldest first."""
        n = min(self.count, self.capacity)
        start = self.count - n
        return np.arange(start, self.count) % self.capacity

    def unread_rows(self) -> np.ndarray | None:
        """(samples, rows) bool, oldest first: True where a measured_by row had no reading at that tick
        (its logged z and error are then the target's); None if the task has no measured_by rows."""
        return None if self.unread is None else self.unread[self.window()]

    def arrays(self) -> dict[str, np.ndarray]:
        """The log: ``t``, ``q``, ``qdot`` (``qddot``, ``tau``); per constraint C
        ``C/z``, ``C/z_d``, ``C/error`` (and ``C/F``, ``C/F_true``, ``C/F_d``; a compliant contact's
        ``C/deformation``: its real mount's, dx dy dz rx ry rz in f2's axes [m, rad], or per coordinate),
        in the order of its coordinates; ``solver/time_us|status|flags``. Oldest first."""
        w = self.window()
        out: dict[str, np.ndarray] = {"t": self.t[w], "q": self.q[w], "qdot": self.qdot[w]}
        if self.qddot is not None:
            out["qddot"] = self.qddot[w]
        if self.tau is not None:
            out["tau"] = self.tau[w]
        z, zd, e = self.z[w], self.z_d[w], self.error[w]
        F, Ft, Fd = self.F[w], self.F_true[w], self.F_d[w]
        for c in self.task.constraints:
            out[f"{c.name}/z"] = z[:, c.rows]
            out[f"{c.name}/z_d"] = zd[:, c.rows]
            out[f"{c.name}/error"] = e[:, c.rows]
            if c.force_slice is not None:
                out[f"{c.name}/F"] = F[:, c.force_slice]
                out[f"{c.name}/F_true"] = Ft[:, c.force_slice]
                out[f"{c.name}/F_d"] = Fd[:, c.force_slice]
            if c.name in self.deformation:
                out[f"{c.name}/deformation"] = self.deformation[c.name][w]
        if self.task.spec.phases:
            out["phase"] = self.phase[w]
        if self.sensing.active:
            out.update(self.sensing.arrays(w))
        out["solver/time_us"] = self.time_us[w]
        out["solver/status"] = self.status[w]
        out["solver/flags"] = self.flags[w]
        return out
