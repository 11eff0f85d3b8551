"""One priority level's QP, and the ways it degrades.

    minimise    1/2 x^T H x + g^T x
    subject to  A x = b              (achieved values of higher levels)
                l <= C x <= u        (inequalities of this and higher levels)
                lb <= x <= ub        (joint position/velocity limits: variable bounds)

``H`` is positive definite (every level carries a Tikhonov term), so the
optimum is unique. Three ways to get it, cheapest first:

1. closed form: solve the equality-constrained problem (KKT system); if that
   point satisfies every inequality and bound it IS the optimum of the full
   problem (it is optimal for a relaxation and feasible) - no QP needed;
2. a QP solver (piqp called directly; any other qpsolvers backend by name);
3. if the QP is infeasible (conflicting hard inequalities): the same QP with
   the inequalities softened by heavily weighted slacks (least violation);
   if even that fails: the closed-form point clipped to the bounds.

Nothing here raises: every outcome carries a status.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from .status import Status

OPTIMAL, RELAXED, FALLBACK = int(Status.OPTIMAL), int(Status.RELAXED), int(Status.FALLBACK)
"""level statuses as plain ints (see :class:`taskspec.solver.control.status.Status`)"""

_FEAS_TOL = 1e-9
_KKT_REG = 1e-14
_SLACK_WEIGHT = 1e6


Array = np.ndarray
OptArray = np.ndarray | None

_min, _max, _sum = np.minimum.reduce, np.maximum.reduce, np.add.reduce
"""``a.min()``, ``a.max()`` without the method's Python wrapper (the same reduction: same value, NaN propagates)"""


_KKT_CORNERS: dict[int, Array] = {}


def _kkt_corner(m: int) -> Array:
    """-_KKT_REG I_m, the (2,2) block of the KKT matrix (made once per size, read-only)."""
    c = _KKT_CORNERS.get(m)
    if c is None:
        c = _KKT_CORNERS[m] = np.zeros((m, m))  # +0.0 off the diagonal, as before (not -reg * eye: -0.0)
        c.flat[:: m + 1] = -_KKT_REG
        c.flags.writeable = False
    return c


def solve_kkt(H: Array, g: Array, A: OptArray, b: OptArray) -> Array:
    """argmin 1/2 x^T H x + g^T x s.t. A x = b (A of full row rank: see
    :func:`split_holds`), through the KKT system; a tiny regularisation
    of its (2,2) block guards against rows that are nearly dependent."""
    # LAPACK directly: numpy.linalg.solve's checks cost 3x the solve at this size.
    if A is None or len(A) == 0:
        # lower=0, overwrite_a=0, overwrite_b=1 positionally: -g is a fresh array, no copy of it is needed
        _, x, info = lapack.dposv(H, -g, 0, 0, 1)
        if info == 0:
            return x
        return np.linalg.lstsq(H, -g, rcond=None)[0]
    n, m = H.shape[0], A.shape[0]
    K = np.empty((n + m, n + m))
    K[:n, :n] = H
    K[:n, n:] = A.T
    K[n:, :n] = A
    K[n:, n:] = _kkt_corner(m)
    rhs = np.concatenate((-g, b))
    _, _, x, info = lapack.dgesv(K, rhs)
    if info == 0:
        return x[:n]
    return np.linalg.lstsq(K, rhs, rcond=None)[0][:n]


def _rows_hold(Cx: Array, l: Array, u: Array, tol: float = _FEAS_TOL) -> bool:
    return not ((Cx < l - tol).any() or (Cx > u + tol).any())


PIQP_PRIMARY = {"eps_abs": 1e-8, "eps_rel": 1e-9, "max_iter": 200}
"""piqp's settings for every level"""
PIQP_RETRY = {"eps_abs": 1e-7, "eps_rel": 1e-8, "max_iter": 1000, "reg_lower_limit": 1e-9}
"""the second try when the first fails: looser tolerances, more iterations, stronger regularisation"""


class QPBackend:
    """Calls the QP solver named in the task, with a second opinion.

    ``solve`` tries the named solver; if it fails, it tries again before the
    level is given up (relaxed or dropped by :func:`solve_level`): piqp with
    :data:`PIQP_RETRY`, then daqp (an active-set solver: a different method,
    so a different failure mode) when it is installed. ``retries`` counts the
    solves that needed the second try; ``retried`` says whether the last one did."""

    def __init__(self, name: str = "piqp") -> None:
        self.name = name
        self.retries = 0
        self.retried = False
        import qpsolvers

        self._qpsolvers = qpsolvers
        if name == "piqp":
            import piqp

            self._piqp = piqp
        elif name not in qpsolvers.available_solvers:
            raise ValueError(f"QP solver '{name}' is not installed; available: {qpsolvers.available_solvers}")
        self.fallbacks = [n for n in ("daqp", "proxqp") if n != name and n in qpsolvers.available_solvers][:1]

    def solve(self, H: Array, g: Array, A: OptArray, b: OptArray, C: OptArray, l: OptArray, u: OptArray,
              lb: Array, ub: Array) -> OptArray:
        """The optimum, or None if every try reports failure or infeasibility."""
        self.retried = False
        if self.name == "piqp":
            x = self._solve_piqp(H, g, A, b, C, l, u, lb, ub, PIQP_PRIMARY)
        else:
            x = self._solve_qpsolvers(self.name, H, g, A, b, C, l, u, lb, ub)
        if x is not None:
            return x
        self.retried = True
        self.retries += 1
        if self.name == "piqp":
            x = self._solve_piqp(H, g, A, b, C, l, u, lb, ub, PIQP_RETRY)
        for other in self.fallbacks:
            if x is not None:
                break
            x = self._solve_qpsolvers(other, H, g, A, b, C, l, u, lb, ub)
        return x

    def _solve_piqp(self, H: Array, g: Array, A: OptArray, b: OptArray, C: OptArray, l: OptArray,
                    u: OptArray, lb: Array, ub: Array, settings: dict) -> OptArray:
        piqp = self._piqp
        s = piqp.DenseSolver()
        s.settings.verbose = False
        for key, value in settings.items():
            setattr(s.settings, key, value)
        has_A = A is not None and len(A) > 0
        has_C = C is not None and len(C) > 0
        try:
            s.setup(
                np.asfortranarray(H), g,
                np.asfortranarray(A) if has_A else None, b if has_A else None,
                np.asfortranarray(C) if has_C else None, l if has_C else None, u if has_C else None,
                lb, ub,
            )
            status = s.solve()
        except (ValueError, RuntimeError):
            return None
        if status != piqp.PIQP_SOLVED:
            # Stalling just above a tight tolerance is common with many active
            # rows; a point that is feasible to 1e-6 is still the answer.
            info = s.result.info
            if status != piqp.PIQP_MAX_ITER_REACHED or not (info.primal_res < 1e-6 and info.dual_res < 1e-6):
                return None
        x = np.array(s.result.x)
        return x if np.all(np.isfinite(x)) else None

    def _solve_qpsolvers(self, name: str, H: Array, g: Array, A: OptArray, b: OptArray, C: OptArray, l: OptArray,
                         u: OptArray, lb: Array, ub: Array) -> OptArray:
        G = h = None
        if C is not None and len(C):
            fin_u, fin_l = np.isfinite(u), np.isfinite(l)
            G = np.vstack([C[fin_u], -C[fin_l]])
            h = np.concatenate([u[fin_u], -l[fin_l]])
        has_A = A is not None and len(A) > 0
        lb_ = np.where(np.isfinite(lb), lb, -1e20)
        ub_ = np.where(np.isfinite(ub), ub, 1e20)
        try:
            x = self._qpsolvers.solve_qp(H, g, G, h, A if has_A else None, b if has_A else None, lb_, ub_,
                                         solver=name)
        except Exception:
            return None
        if x is None or not np.all(np.isfinite(x)):
            return None
        # an answer that breaks the bounds or rows by more than a solver's slack is no answer
        x = np.asarray(x)
        if np.maximum(lb - x, x - ub).max(initial=0.0) > 1e-6:
            return None
        if G is not None and len(G) and (G @ x - h).max() > 1e-6:
            return None
        if has_A and np.abs(A @ x - b).max() > 1e-6:
            return None
        return x


HOLD_RTOL = 1e-4
"""directions of the held rows with singular value below HOLD_RTOL * S_max
are held by a penalty instead of exactly"""
HOLD_PENALTY = 1e10
"""weight of that penalty: sigma^2 * HOLD_PENALTY per direction"""


def split_holds(A: Array, b: Array, H: Array, g: Array) -> tuple[OptArray, OptArray, Array, Array]:
    """Hard rows of full row rank for a consistent A x = b, and the rest as a
    penalty added to (H, g).

    Holds handed down from several levels are often dependent (two levels
    constraining overlapping directions): interior-point solvers stall on
    dependent equality rows, and a direction that is only nearly dependent
    (sigma ~ 1e-6, near a singularity) would make the lower level swing the
    robot to obey it exactly. With A = U S V^T and c = S^-1 U^T b, directions
    with S_i >= HOLD_RTOL S_max are held exactly (V_i^T x = c_i); weaker ones
    contribute HOLD_PENALTY S_i^2 (V_i^T x - c_i)^2, which is what A x = b
    costs in them, scaled. Returns (A', b', H', g').

    Most ticks the holds are well conditioned: a Cholesky factor of A A^T and
    LAPACK's condition estimate tell that for a fraction of an SVD's cost,
    and A, b are then used as they are."""
    m = A.shape[0]
    if m <= A.shape[1]:
        G = np.dot(A, A.T)  # the same BLAS product as `@` (bit-identical), with less call overhead
        c, info = lapack.dpotrf(G, 0, 0)  # lower=0, clean=0, positionally (f2py parses keywords slowly)
        if info == 0:
            # m * max diag(G) bounds the 1-norm of G from above: rcond errs low (safe side).
            rcond, info = lapack.dpocon(c, m * _max(G.diagonal()))
            if info == 0 and rcond > 10.0 * HOLD_RTOL**2:
                return A, b, H, g
    U, S, Vt, info = lapack.dgesdd(A, full_matrices=0)
    if info != 0:
        U, S, Vt = np.linalg.svd(A, full_matrices=False)
    if not len(S) or S[0] <= 0:
        return None, None, H, g
    c = (U.T @ b) / np.where(S > 0, S, 1.0)
    strong = S >= HOLD_RTOL * S[0]
    weak = ~strong & (S > 0)
    if weak.any():
        Vw = Vt[weak]
        wts = HOLD_PENALTY * S[weak] ** 2
        H = H + Vw.T @ (wts[:, None] * Vw)
        g = g - Vw.T @ (wts * c[weak])
    return Vt[strong], c[strong], H, g


class NonFinite(ValueError):
    """A level's data holds NaN or inf where numbers are needed: the tick reports error."""


def check_finite(H: Array, g: Array, C: OptArray, l: OptArray, u: OptArray, trace: float | None = None) -> None:
    """Raise :class:`NonFinite` for NaN/inf in g or on H's diagonal, or in C,
    or NaN in l, u (infinite bounds are legitimate). H is positive
    semidefinite, so an off-diagonal entry is finite where the diagonal is
    (|H_ij| <= sqrt(H_ii H_jj)); one dot product and a trace on the common path
    (``trace``: H.trace() made once by the caller, for a constant H)."""
    # add.reduce of H's diagonal view is what H.trace() computes (PyArray_Trace), without its wrapper
    if not math.isfinite(np.dot(g, g) + (_sum(H.diagonal()) if trace is None else trace)):
        raise NonFinite("non-finite cost (H or g) in a QP level")
    if C is not None and len(C) and (not np.isfinite(C).all() or np.isnan(l).any() or np.isnan(u).any()):
        raise NonFinite("non-finite inequality rows in a QP level")


def solve_level(backend: QPBackend, H: Array, g: Array, A: OptArray, b: OptArray, C: OptArray, l: OptArray,
                u: OptArray, lb: Array, ub: Array, *, shortcut: bool = True,
                x_prev: OptArray = None, n_soft: int | None = None,
                h_trace: float | None = None) -> tuple[Array, int, bool, float | None]:
    """Solve one level; returns (x, status, used_qp, bound slack min(x - lb, ub - x) or None if not computed).

    ``x_prev`` is the solution of the level above (it satisfies every hold
    and bound): if this level's QP fails it is kept, so a failure below can
    never cost a higher priority anything. If the level's inequalities are
    infeasible, only its own rows (the last ``n_soft`` rows of C; all of
    them if None) are softened: hard rows (torque limits) and the rows of
    higher levels never are, nor are the variable bounds.

    ``h_trace``: H.trace() when the caller made it once (a constant H; see :func:`check_finite`).

    Raises :class:`NonFinite` for NaN/inf data (the hierarchy reports error)."""
    check_finite(H, g, C, l, u, h_trace)
    if A is not None and len(A):
        A, b, H, g = split_holds(A, b, H, g)
    x0 = solve_kkt(H, g, A, b)
    if shortcut:
        # bounds first (the slack is returned: the hierarchy's limit flag needs it), then the rows
        slack = _min(np.minimum(x0 - lb, ub - x0)) if len(x0) else np.inf
        if slack >= -_FEAS_TOL and (C is None or not len(C) or _rows_hold(C @ x0, l, u)):
            return x0, OPTIMAL, False, slack
    x = backend.solve(H, g, A, b, C, l, u, lb, ub)
    if x is not None:
        return x, OPTIMAL, True, None
    # Infeasible rows of this level: soften them (slack s, C_own x + s in [l, u]).
    m = 0 if C is None else len(C) if n_soft is None else min(n_soft, len(C))
    if m:
        n, k = H.shape[0], len(C)
        Hs = np.zeros((n + m, n + m))
        Hs[:n, :n] = H
        Hs[n:, n:] = _SLACK_WEIGHT * np.eye(m)
        gs = np.concatenate([g, np.zeros(m)])
        As = np.hstack([A, np.zeros((len(A), m))]) if A is not None and len(A) else None
        Cs = np.zeros((k, n + m))
        Cs[:, :n] = C
        Cs[k - m:, n:] = np.eye(m)
        lbs = np.concatenate([lb, np.full(m, -np.inf)])
        ubs = np.concatenate([ub, np.full(m, np.inf)])
        xs = backend.solve(Hs, gs, As, b, Cs, l, u, lbs, ubs)
        if xs is not None:
            return xs[:n], RELAXED, True, None
    if x_prev is not None:
        return x_prev, FALLBACK, True, None
    return np.clip(x0, lb, ub), FALLBACK, True, None
