"""What the stages of one tick share: the :class:`TickContext` they read and
write, and the :class:`Stage` they are (see :mod:`.pipeline` for the table of
who reads and writes what)."""

from __future__ import annotations

import numpy as np

from ..control.kinematics import Kinematics

_EMPTY = np.zeros(0)


class TickContext:
    """What the stages of one tick read and write (see the module docstring).
    A plain slotted class: one is made per tick."""

    __slots__ = ("n", "t", "q", "qdot", "kin", "zdot", "drift", "F_true", "F_m", "estimates", "phase", "x", "tau",
                 "status", "flags", "message", "q_next", "qdot_next", "qdot_log", "qddot", "real", "samples", "z_m",
                 "zdot_u")

    def __init__(self, n: int, t: float, q: np.ndarray, qdot: np.ndarray, F_true: np.ndarray = _EMPTY,
                 F_m: np.ndarray = _EMPTY):
        self.n, self.t, self.q, self.qdot = n, t, q, qdot
        self.kin: Kinematics | None = None
        self.zdot: np.ndarray | None = None
        """J_Z qdot per row (second order)"""
        self.drift: np.ndarray | None = None
        """Jdot_Z qdot per row (second order)"""
        self.F_true, self.F_m = F_true, F_m
        self.estimates: dict = {}
        self.phase = 0
        self.x: np.ndarray = _EMPTY
        """the command: joint velocities (first order) or accelerations (second order)"""
        self.tau: np.ndarray | None = None
        self.status = 0
        self.flags = 0
        self.message = ""
        self.q_next = self.qdot_next = self.qdot_log = _EMPTY
        self.qddot: np.ndarray | None = None
        self.real = self.samples = self.z_m = self.zdot_u = None
        """sensing: the real world (a View), the samples delivered this tick, z_m per row
        (measured_by; NaN: no reading), the feedforward J_u chi_hat' per row"""


class Stage:
    name = "stage"

    def reset(self) -> None:
        """Back to the state at t = 0."""

    def step(self, ctx: TickContext) -> None:
        raise NotImplementedError


__all__ = ["Stage", "TickContext"]
