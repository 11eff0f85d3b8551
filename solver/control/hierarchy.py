"""Redundancy and conflict resolution by priorities (paper V): a pure
lexicographic solver over typed value objects.

Levels are solved in order (0 first). Level p solves

    min_x   1/2 x^T H_p x + g_p^T x
    s.t.    A x = b              the hold rows of levels < p, at the values they reached
            l <= C x <= u        the hard rows, and the inequalities of levels <= p
                                 (those of higher levels widened to include what they reached)
            lb <= x <= ub        variable bounds (joint limits)

so a lower level can never make a higher one infeasible, and can never
degrade its optimum (its rows are held exactly, or, where they are nearly
dependent, by a stiff penalty: see :func:`taskspec.solver.control.qp.split_holds`).
Each level's QP is solved by :func:`taskspec.solver.control.qp.solve_level`
(closed form first, then a QP solver, then relaxation, then fallback).

The result is projected onto the bounds (solvers meet them to ~1e-9; limits
are hard), and its status is the worst of the levels': optimal, relaxed
(a level's inequalities were infeasible and were softened), fallback (a QP
solver failed; the level above's solution was kept), error (non-finite
data or an exception: the command is :func:`safe_stop`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .qp import QPBackend, solve_level
from .status import Flag, Status


@dataclass(slots=True)
class LevelProblem:
    """One priority level: its cost, the rows lower levels hold, its inequalities."""

    H: np.ndarray
    """(n, n) positive definite Hessian"""
    g: np.ndarray
    """(n,) gradient"""
    hold: np.ndarray | None = None
    """(k, n) rows whose achieved values A x every lower level keeps (this level's equalities)"""
    C: np.ndarray | None = None
    """(m, n) this level's inequality rows, with bounds l <= C x <= u"""
    l: np.ndarray | None = None
    u: np.ndarray | None = None
    trace: float | None = None
    """H's trace when the caller knows it (a constant H, made once): the finiteness check then reads it"""


@dataclass(frozen=True, slots=True)
class Bounds:
    """Variable bounds lb <= x <= ub (joint position, velocity, acceleration limits)."""

    lb: np.ndarray
    ub: np.ndarray


@dataclass(frozen=True, slots=True)
class HardRows:
    """Rows every level must satisfy, l <= C x <= u (e.g. torque limits)."""

    C: np.ndarray
    l: np.ndarray
    u: np.ndarray


@dataclass(frozen=True, slots=True)
class Solution:
    x: np.ndarray
    status: Status
    flags: Flag


_LIMIT, _INFEASIBLE, _QP, _RETRY = Flag.LIMIT.value, Flag.INFEASIBLE.value, Flag.QP.value, Flag.RETRY.value

BOUND_TOL = 1e-9
"""a variable within this of its bound counts as at the bound (Flag.LIMIT)"""
QP_BOUND_TOL = 1e-6
"""the same after a QP solve: interior-point solvers stop up to ~1e-7 inside an active bound"""


def solve_lexicographic(levels: list[LevelProblem], bounds: Bounds, *, backend: QPBackend,
                        hard: HardRows | None = None, shortcut: bool = True) -> Solution:
    """Solve the levels in order; see the module docstring. Never raises for
    an infeasible or failed level: the status says what happened."""
    try:
        x, status, flags = solve_raw(levels, bounds.lb, bounds.ub, backend, hard, shortcut)
    except Exception:  # non-finite data, a solver that raised: report
        x, status, flags = safe_stop(bounds.lb, bounds.ub), int(Status.ERROR), int(Flag.INFEASIBLE)
    return Solution(x, Status(status), Flag(flags))


def safe_stop(lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """x = 0 moved into the bounds (where they are finite): stand still, or the least motion the bounds allow."""
    x = np.zeros(len(lb))
    lo, hi = np.where(np.isfinite(lb), lb, 0.0), np.where(np.isfinite(ub), ub, 0.0)
    return np.minimum(np.maximum(x, lo), np.maximum(hi, lo))


def solve_raw(levels: list[LevelProblem], lb: np.ndarray, ub: np.ndarray, backend: QPBackend,
              hard: HardRows | None, shortcut: bool) -> tuple[np.ndarray, int, int]:
    """:func:`solve_lexicographic` on plain ints (x, status, flags): what the
    control tick calls (enum arithmetic costs a microsecond a time)."""
    A = b = None
    if hard is not None:
        C, l, u = hard.C, hard.l, hard.u
    else:
        C = l = u = None
    x = None
    status = 0
    flags = 0
    last = len(levels) - 1
    for level, lv in enumerate(levels):
        n_in = 0 if lv.C is None else len(lv.C)
        if n_in:
            Ci = lv.C
            C = Ci if C is None else np.vstack((C, Ci))
            # copies: the bounds are widened below, the caller's arrays stay as they are
            l = lv.l.copy() if l is None else np.concatenate((l, lv.l))
            u = lv.u.copy() if u is None else np.concatenate((u, lv.u))
        retries = backend.retries
        x, st, used_qp, slack = solve_level(backend, lv.H, lv.g, A, b, C, l, u, lb, ub, shortcut=shortcut,
                                            x_prev=x, n_soft=n_in, h_trace=lv.trace)
        if used_qp:
            flags |= _QP
            if backend.retries != retries:
                flags |= _RETRY
        if st > status:
            status = st
        if level == last:
            break
        if lv.hold is not None and len(lv.hold):
            Je = lv.hold
            bx = np.dot(Je, x)  # the same BLAS product as `@` (bit-identical), with less call overhead
            A = Je if A is None else np.vstack((A, Je))
            b = bx if b is None else np.concatenate((b, bx))
        if n_in:
            a = Ci @ x
            l[-n_in:] = np.minimum(l[-n_in:], a)
            u[-n_in:] = np.maximum(u[-n_in:], a)
    if x is None:  # no level at all: stand still within the bounds
        x, slack = safe_stop(lb, ub), None
    if status != 0:
        flags |= _INFEASIBLE
    if not len(x):
        return x, status, flags
    if slack is None or status != 0:
        slack = np.minimum(x - lb, ub - x).min()
    if slack != slack or slack == -math.inf:  # NaN or inf in x: never pass it on, never call it optimal
        return safe_stop(lb, ub), 3, flags | _INFEASIBLE
    if slack <= (QP_BOUND_TOL if flags & _QP else BOUND_TOL):
        flags |= _LIMIT
        if slack < 0.0:  # solvers meet bounds to their tolerance: project the last bit
            x = np.minimum(np.maximum(x, lb), ub)
    return x, status, flags


__all__ = ["BOUND_TOL", "Bounds", "HardRows", "LevelProblem", "Solution", "safe_stop", "solve_lexicographic",
           "solve_raw"]
