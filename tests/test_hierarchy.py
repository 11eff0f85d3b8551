"""Unit tests of the pure lexicographic solver :func:`solve_lexicographic`
(``solver/hierarchy.py`` on top of ``solver/qp.py``), on small dense problems.

Every expected value is computed independently of the solver: closed forms
by hand, bound-constrained optima by enumerating active sets (exact for a
strictly convex QP), lexicographic least squares by null-space projection
with numpy's SVD/lstsq.

The tests of relaxation, non-finite data and weakly active bounds pinned
down defects found while writing this file (hard rows and higher levels'
inequalities softened by the relaxation; NaN/inf in H, in a lower level or
in a hard row not reported as error); they are fixed and stay as regressions.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from taskspec.solver.control.hierarchy import BOUND_TOL, QP_BOUND_TOL, Bounds, HardRows, LevelProblem, safe_stop, solve_lexicographic
from taskspec.solver.control.qp import QPBackend
from taskspec.solver.control.status import Flag, Status

INF = np.inf


@pytest.fixture(scope="module")
def be() -> QPBackend:
    return QPBackend("piqp")


def box(n: int, lo: float = -1.0, hi: float = 1.0) -> Bounds:
    return Bounds(np.full(n, lo), np.full(n, hi))


def inside(x: np.ndarray, bounds: Bounds) -> bool:
    return bool(np.all(np.isfinite(x)) and np.all(x >= bounds.lb) and np.all(x <= bounds.ub))


# --------------------------------------------------------------------------- independent references


def box_qp(H: np.ndarray, g: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact argmin 1/2 x'Hx + g'x on lb <= x <= ub (H positive definite) by
    enumerating the 3^n (free / at lb / at ub) patterns and checking KKT.
    Returns (x, gradient H x + g) - the gradient is the bound multiplier."""
    n = len(g)
    for code in itertools.product((0, 1, 2), repeat=n):
        c = np.array(code)
        x = np.where(c == 1, lb, np.where(c == 2, ub, 0.0))
        F = c == 0
        if F.any():
            x[F] = np.linalg.solve(H[np.ix_(F, F)], -(g[F] + H[np.ix_(F, ~F)] @ x[~F]))
        if (x < lb - 1e-12).any() or (x > ub + 1e-12).any():
            continue
        grad = H @ x + g  # at lb the multiplier is grad >= 0, at ub it is -grad >= 0
        if (grad[c == 1] < -1e-12).any() or (grad[c == 2] > 1e-12).any():
            continue
        return x, grad
    raise AssertionError("no KKT point: H not positive definite?")


def ineq_qp(H: np.ndarray, g: np.ndarray, G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Exact argmin 1/2 x'Hx + g'x s.t. G x <= h by enumerating active sets of
    at most n linearly independent rows and checking primal and dual feasibility."""
    n, m = len(g), len(h)
    for k in range(0, n + 1):
        for S in itertools.combinations(range(m), k):
            S = list(S)
            GS = G[S]
            if k and np.linalg.matrix_rank(GS) < k:
                continue
            K = np.block([[H, GS.T], [GS, np.zeros((k, k))]])
            sol = np.linalg.solve(K, np.concatenate([-g, h[S]]))
            x, lam = sol[:n], sol[n:]
            if (lam < -1e-10).any() or (G @ x > h + 1e-10).any():
                continue
            return x
    raise AssertionError("infeasible or no KKT point")


def lex_reference(As: list[np.ndarray], bs: list[np.ndarray], n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Lexicographic least squares by null-space projection: level 0 by lstsq,
    its solution set x = x0 + N0 y, level 1 by lstsq in y, ... Returns the
    minimum-norm point of the final solution set, the residual |A_p x - b_p|
    of every level, and the smallest singular value of the A_p N_{p-1} met
    (how well conditioned the sequence of problems is)."""
    x, N = np.zeros(n), np.eye(n)
    res, smin = [], np.inf
    for A, b in zip(As, bs):
        if N.shape[1]:
            M = A @ N
            _, S, Vt = np.linalg.svd(M)
            smin = min(smin, S[min(M.shape) - 1])
            rank = int((S > 1e-10 * S[0]).sum())
            x = x + N @ np.linalg.lstsq(M, b - A @ x, rcond=None)[0]
            N = N @ Vt[rank:].T  # orthonormal basis of the remaining freedom
        res.append(np.linalg.norm(A @ x - b))
    return x - N @ (N.T @ x), np.array(res), smin


# --------------------------------------------------------------------------- fake backends


class FailingBackend(QPBackend):
    """piqp for the first ``ok_calls`` calls, then "solver failed" (None)."""

    def __init__(self, ok_calls: int = 0) -> None:
        super().__init__("piqp")
        self.ok_calls = ok_calls
        self.calls = 0

    def solve(self, *args):  # noqa: ANN002
        self.calls += 1
        if self.calls > self.ok_calls:
            return None
        return super().solve(*args)


class RaisingBackend(QPBackend):
    def __init__(self) -> None:
        super().__init__("piqp")

    def solve(self, *args):  # noqa: ANN002
        raise RuntimeError("solver exploded")


class NaNBackend(QPBackend):
    def __init__(self) -> None:
        super().__init__("piqp")

    def solve(self, H, *args):  # noqa: ANN001, ANN002
        return np.full(H.shape[0], np.nan)


# --------------------------------------------------------------------------- 1. closed form


def test_closed_form_single_level_no_active_bound(be):
    rng = np.random.default_rng(1)
    M = rng.normal(size=(4, 4))
    H = M @ M.T + 0.5 * np.eye(4)
    g = rng.normal(size=4)
    expected = np.linalg.solve(H, -g)
    bounds = box(4, -10.0, 10.0)
    assert np.abs(expected).max() < 9.0  # the bounds really are inactive

    sol = solve_lexicographic([LevelProblem(H, g)], bounds, backend=be)

    assert sol.status is Status.OPTIMAL
    assert not sol.flags & Flag.QP
    assert not sol.flags & (Flag.LIMIT | Flag.INFEASIBLE)
    np.testing.assert_allclose(sol.x, expected, rtol=0, atol=1e-12)


def test_closed_form_exactly_at_a_bound_sets_limit_without_qp(be):
    # optimum x = (1, 0.25) with ub_0 = 1 exactly: the closed form is feasible
    # (so no QP) and it touches a bound (so LIMIT).
    sol = solve_lexicographic([LevelProblem(np.diag([2.0, 4.0]), np.array([-2.0, -1.0]))], box(2), backend=be)
    assert sol.status is Status.OPTIMAL
    assert sol.flags == Flag.LIMIT
    np.testing.assert_allclose(sol.x, [1.0, 0.25], rtol=0, atol=1e-14)


def test_no_level_stands_still_within_bounds(be):
    bounds = Bounds(np.array([0.5, -1.0, -INF]), np.array([1.0, 1.0, -0.25]))
    sol = solve_lexicographic([], bounds, backend=be)
    assert sol.status is Status.OPTIMAL
    np.testing.assert_array_equal(sol.x, [0.5, 0.0, -0.25])
    assert sol.flags & Flag.LIMIT


# --------------------------------------------------------------------------- 2. active bounds


def test_active_bounds_diagonal_hand_case(be):
    # diagonal H: the bound-constrained optimum is the clipped Newton step
    # -g/d = (5, -2, -0.1) -> (1, -1, -0.1); both active bounds have multipliers
    # 4 and 2, far from degenerate.
    H, g = np.diag([1.0, 2.0, 3.0]), np.array([-5.0, 4.0, 0.3])
    bounds = box(3)
    expected = np.clip(-g / np.diag(H), bounds.lb, bounds.ub)

    sol = solve_lexicographic([LevelProblem(H, g)], bounds, backend=be)

    assert sol.status is Status.OPTIMAL
    assert sol.flags & Flag.QP
    assert sol.flags & Flag.LIMIT
    assert not sol.flags & Flag.INFEASIBLE
    # piqp meets strongly active bounds to ~5e-11 here (observed); 1e-8 leaves margin
    np.testing.assert_allclose(sol.x, expected, rtol=0, atol=1e-8)
    assert inside(sol.x, bounds)


def test_active_bounds_random_against_enumerated_active_set(be):
    """Random dense PD H on the box [-1, 1]^n against the exact enumeration.

    Tolerance 1e-5: piqp (eps_abs 1e-8) stops at a complementarity gap of
    ~1e-8, so an active variable may sit (gap / multiplier) inside its bound
    and the free ones move with it. Degenerate problems (a multiplier < 1e-2,
    or a free variable within 1e-2 of a bound) are skipped, which bounds that
    slack by ~1e-6; the worst error observed over these problems is 1.8e-7
    (2e-6 without the filter). Flag.LIMIT is deliberately not asserted here:
    see test_limit_flag_for_weakly_active_bound (it is missed in 8 of these 80)."""
    rng = np.random.default_rng(20240601)
    checked = 0
    worst = 0.0
    while checked < 80:
        n = int(rng.integers(2, 6))
        M = rng.normal(size=(n, n))
        H = M @ M.T + 0.5 * np.eye(n)
        g = rng.normal(0.0, 3.0, n)
        bounds = box(n)
        xr, grad = box_qp(H, g, bounds.lb, bounds.ub)
        at_bound = np.minimum(xr - bounds.lb, bounds.ub - xr) < 1e-12
        if not at_bound.any():
            continue
        if np.abs(grad[at_bound]).min() < 1e-2 or np.minimum(xr - bounds.lb, bounds.ub - xr)[~at_bound].min(
                initial=INF) < 1e-2:
            continue
        checked += 1

        sol = solve_lexicographic([LevelProblem(H, g)], bounds, backend=be)

        assert sol.status is Status.OPTIMAL
        assert sol.flags & Flag.QP
        assert inside(sol.x, bounds)
        err = np.abs(sol.x - xr).max()
        worst = max(worst, err)
        assert err < 1e-5, (n, H, g, sol.x, xr)
    assert worst > 0.0  # the QP path really was exercised (not bit-exact by accident)


def test_limit_flag_for_weakly_active_bound(be):
    # min 1/2 x^2 - 1.1 x on [-1, 1]: optimum x = 1 (multiplier 0.1). piqp
    # stops ~1e-7 inside the bound (x = 1 - 9.3e-8): after a QP the flag uses
    # the solver's tolerance (QP_BOUND_TOL), and x is not moved (holds stay exact).
    sol = solve_lexicographic([LevelProblem(np.eye(1), np.array([-1.1]))], box(1), backend=be)
    assert sol.flags & Flag.LIMIT
    assert abs(sol.x[0] - 1.0) <= QP_BOUND_TOL


# --------------------------------------------------------------------------- 3. priorities


def _sum_task(target: float = 1.0, eps: float = 1e-9) -> LevelProblem:
    a = np.array([[1.0, 1.0]])
    return LevelProblem(a.T @ a + eps * np.eye(2), -a[0] * target, hold=a)


@pytest.mark.parametrize("shortcut", [True, False])
@pytest.mark.parametrize(("want", "expected"), [((5.0, 5.0), (0.5, 0.5)), ((5.0, 3.0), (1.5, -0.5))])
def test_priority_holds_under_conflict(be, shortcut, want, expected):
    bounds = box(2, -100.0, 100.0)
    lower = LevelProblem(np.eye(2), -np.array(want))
    # sanity: alone, the lower level gets what it wants (the conflict is real)
    alone = solve_lexicographic([lower], bounds, backend=be, shortcut=shortcut)
    np.testing.assert_allclose(alone.x, want, atol=1e-7)

    sol = solve_lexicographic([_sum_task(), lower], bounds, backend=be, shortcut=shortcut)

    assert sol.status is Status.OPTIMAL
    assert abs(sol.x.sum() - 1.0) <= 1e-9  # level 0 holds exactly
    # level 1: projection of `want` onto x0 + x1 = 1 (its best in the null space)
    np.testing.assert_allclose(sol.x, expected, rtol=0, atol=1e-9 if shortcut else 1e-7)
    assert bool(sol.flags & Flag.QP) == (not shortcut)


def test_priority_holds_with_a_bound_active_in_the_null_space(be):
    # level 1 wants (5, 3); in x0 + x1 = 1 that is (1.5, -0.5), but x0 <= 1.2:
    # the best left is (1.2, -0.2).
    bounds = Bounds(np.array([-5.0, -5.0]), np.array([1.2, 5.0]))
    sol = solve_lexicographic([_sum_task(), LevelProblem(np.eye(2), -np.array([5.0, 3.0]))], bounds, backend=be)
    assert sol.status is Status.OPTIMAL
    assert sol.flags & Flag.QP
    # piqp: observed |x0 + x1 - 1| = 5e-10, |x - expected| = 2.3e-9
    assert abs(sol.x.sum() - 1.0) <= 1e-8
    np.testing.assert_allclose(sol.x, [1.2, -0.2], rtol=0, atol=1e-8)
    assert inside(sol.x, bounds)


# --------------------------------------------------------------------------- 4. relaxation


def _contradictory(g=(0.0, -0.5, 0.25)) -> LevelProblem:
    C = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])  # x0 >= 1 and x0 <= -1
    return LevelProblem(np.eye(3), np.array(g), C=C, l=np.array([1.0, -INF]), u=np.array([INF, -1.0]))


def test_relaxed_contradictory_inequalities(be):
    bounds = box(3, -5.0, 5.0)
    sol = solve_lexicographic([_contradictory()], bounds, backend=be)
    assert sol.status is Status.RELAXED
    assert sol.flags & Flag.INFEASIBLE
    assert sol.flags & Flag.QP
    assert inside(sol.x, bounds)
    # least violation: both rows violated by 1 at x0 = 0 (symmetric); x1, x2
    # are untouched by the conflict and take their optimum -g.
    np.testing.assert_allclose(sol.x, [0.0, 0.5, -0.25], rtol=0, atol=1e-6)


def test_relaxed_level_is_not_undone_by_a_lower_level(be):
    # level 1 wants x0 = 3; level 0's rows, widened to include what they reached
    # (x0 = 0), pin x0 there. Status stays the worst of the levels: RELAXED.
    bounds = box(3, -5.0, 5.0)
    level0 = _contradictory()
    l0, u0 = level0.l.copy(), level0.u.copy()
    sol = solve_lexicographic([level0, LevelProblem(np.eye(3), np.array([-3.0, -1.0, -1.0]))], bounds, backend=be)
    assert sol.status is Status.RELAXED
    assert sol.flags & Flag.INFEASIBLE
    assert abs(sol.x[0]) < 1e-6
    np.testing.assert_allclose(sol.x[1:], [1.0, 1.0], atol=1e-6)
    # the widening works on copies: the caller's arrays are unchanged
    np.testing.assert_array_equal(level0.l, l0)
    np.testing.assert_array_equal(level0.u, u0)


def test_relaxation_keeps_the_holds_of_higher_levels(be):
    # level 0 holds x0 at 0.2; level 1 demands x0 >= 1: the inequality is
    # softened, the hold is not.
    H0 = np.outer([1.0, 0, 0], [1.0, 0, 0]) + 1e-9 * np.eye(3)
    level0 = LevelProblem(H0, np.array([-0.2, 0.0, 0.0]), hold=np.array([[1.0, 0.0, 0.0]]))
    level1 = LevelProblem(np.eye(3), np.array([0.0, -1.0, 0.0]), C=np.array([[1.0, 0.0, 0.0]]),
                          l=np.array([1.0]), u=np.array([INF]))
    sol = solve_lexicographic([level0, level1], box(3, -5.0, 5.0), backend=be)
    assert sol.status is Status.RELAXED
    assert abs(sol.x[0] - 0.2) <= 1e-8
    np.testing.assert_allclose(sol.x[1:], [1.0, 0.0], atol=1e-6)


def test_relaxation_does_not_violate_hard_rows(be):
    hard = HardRows(np.array([[1.0, 0.0, 0.0]]), np.array([-INF]), np.array([0.0]))  # x0 <= 0, always
    level = LevelProblem(np.eye(3), np.zeros(3), C=np.array([[1.0, 0.0, 0.0]]), l=np.array([1.0]),
                         u=np.array([INF]))  # this level wants x0 >= 1
    sol = solve_lexicographic([level], box(3, -5.0, 5.0), backend=be, hard=hard)
    assert sol.status is Status.RELAXED
    assert sol.x[0] <= 1e-7


def test_relaxation_does_not_violate_higher_level_inequalities(be):
    level0 = LevelProblem(np.eye(3), np.array([1.0, 0.0, 0.0]), C=np.array([[1.0, 0.0, 0.0]]),
                          l=np.array([-INF]), u=np.array([0.0]))  # x0 <= 0 (reaches x0 = -1)
    level1 = LevelProblem(np.eye(3), np.zeros(3), C=np.array([[1.0, 0.0, 0.0]]), l=np.array([1.0]),
                          u=np.array([INF]))  # x0 >= 1: infeasible together with level 0's row
    sol = solve_lexicographic([level0, level1], box(3, -5.0, 5.0), backend=be)
    assert sol.status is Status.RELAXED
    assert sol.x[0] <= 1e-7


# --------------------------------------------------------------------------- 5. fallback


def test_fallback_single_level_clips_the_closed_form(be):
    backend = FailingBackend()
    H, g = np.diag([1.0, 2.0, 4.0]), np.array([-3.0, 1.0, 2.0])  # closed form (3, -0.5, -0.5): x0 out of [-1, 1]
    bounds = box(3)
    sol = solve_lexicographic([LevelProblem(H, g)], bounds, backend=backend)
    assert backend.calls == 1  # no inequalities: no relaxation attempt
    assert sol.status is Status.FALLBACK
    assert sol.flags & Flag.INFEASIBLE and sol.flags & Flag.QP and sol.flags & Flag.LIMIT
    np.testing.assert_allclose(sol.x, [1.0, -0.5, -0.5], rtol=0, atol=1e-12)
    assert inside(sol.x, bounds)


def test_fallback_tries_the_relaxation_before_giving_up(be):
    backend = FailingBackend()
    level = LevelProblem(np.eye(2), np.array([-3.0, 0.0]), C=np.array([[1.0, 1.0]]), l=np.array([-INF]),
                         u=np.array([0.5]))
    sol = solve_lexicographic([level], box(2), backend=backend)
    assert backend.calls == 2  # the QP, then the QP with slacks
    assert sol.status is Status.FALLBACK
    np.testing.assert_allclose(sol.x, [1.0, 0.0], atol=1e-12)


def test_fallback_keeps_the_upper_closed_form_solution(be):
    backend = FailingBackend()
    H0 = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 1.0]])
    g0 = np.array([-0.5, 0.2, -0.3])
    x_level0 = np.linalg.solve(H0, -g0)  # inside [-1, 1]^3: closed form, no QP
    assert np.abs(x_level0).max() < 0.9
    level0 = LevelProblem(H0, g0, hold=np.array([[1.0, 0.0, 0.0]]))
    level1 = LevelProblem(np.eye(3), np.array([0.0, -7.0, 0.0]))  # pushes x1 to 7: bound active, QP needed

    sol = solve_lexicographic([level0, level1], box(3), backend=backend)

    assert backend.calls == 1
    assert sol.status is Status.FALLBACK
    assert sol.flags & Flag.INFEASIBLE and sol.flags & Flag.QP
    np.testing.assert_allclose(sol.x, x_level0, rtol=0, atol=1e-12)


def test_fallback_keeps_the_upper_qp_solution(be):
    backend = FailingBackend(ok_calls=1)  # level 0's QP succeeds, level 1's fails
    bounds = box(3)
    level0 = LevelProblem(np.diag([1.0, 2.0, 3.0]), np.array([-5.0, 4.0, 0.3]), hold=np.eye(3)[:1])
    level1 = LevelProblem(np.eye(3), np.array([0.0, 0.0, -9.0]))
    upper = solve_lexicographic([level0], bounds, backend=be)

    sol = solve_lexicographic([level0, level1], bounds, backend=backend)

    assert backend.calls == 2
    assert sol.status is Status.FALLBACK
    np.testing.assert_allclose(sol.x, upper.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol.x, [1.0, -1.0, -0.1], atol=1e-8)


# --------------------------------------------------------------------------- 6. error


ERR_BOUNDS = Bounds(np.array([0.5, -1.0, -2.0]), np.array([1.0, 1.0, -0.5]))
"""safe stop inside these: (0.5, 0, -0.5)"""


def _nan_g():
    return [LevelProblem(np.eye(3), np.array([np.nan, 0.0, 0.0]))]


def _inf_g():
    return [LevelProblem(np.eye(3), np.array([INF, 0.0, 0.0]))]


def _nan_H():
    H = np.eye(3)
    H[1, 1] = np.nan
    return [LevelProblem(H, np.zeros(3))]


def _nan_lower_level():
    return [LevelProblem(np.eye(3), np.array([-0.7, 0.0, 1.0]), hold=np.eye(3)[:1]),
            LevelProblem(np.eye(3), np.array([0.0, np.nan, 0.0]))]




@pytest.mark.parametrize(("make", "shortcut"), [
    *[(m, s) for m in (_nan_g, _inf_g, _nan_H) for s in (True, False)],
    (_nan_lower_level, True),
    (_nan_lower_level, False),
])
def test_error_on_non_finite_data(be, make, shortcut):
    sol = solve_lexicographic(make(), ERR_BOUNDS, backend=be, shortcut=shortcut)
    assert sol.status is Status.ERROR
    assert sol.flags & Flag.INFEASIBLE
    assert inside(sol.x, ERR_BOUNDS)
    np.testing.assert_array_equal(sol.x, safe_stop(ERR_BOUNDS.lb, ERR_BOUNDS.ub))
    np.testing.assert_array_equal(sol.x, [0.5, 0.0, -0.5])


def test_error_on_inf_in_H(be):
    H = np.eye(3)
    H[0, 0] = INF
    sol = solve_lexicographic([LevelProblem(H, np.ones(3))], ERR_BOUNDS, backend=be)
    assert sol.status is Status.ERROR


@pytest.mark.parametrize("shortcut", [True, False])
def test_error_on_nan_in_hard_rows(be, shortcut):
    hard = HardRows(np.array([[1.0, 0.0, 0.0]]), np.array([-1.0]), np.array([np.nan]))
    sol = solve_lexicographic([LevelProblem(np.eye(3), np.array([-0.8, 0.0, 0.0]))], ERR_BOUNDS, backend=be,
                              hard=hard, shortcut=shortcut)
    assert sol.status is Status.ERROR


@pytest.mark.parametrize("backend_cls", [RaisingBackend, NaNBackend])
def test_error_when_the_backend_raises_or_returns_garbage(backend_cls):
    level = LevelProblem(np.eye(3), np.array([-9.0, 0.0, 0.0]))  # x0 = 9: out of bounds, the QP is called
    sol = solve_lexicographic([level], ERR_BOUNDS, backend=backend_cls())  # must not raise
    assert sol.status is Status.ERROR
    assert sol.flags & Flag.INFEASIBLE
    assert inside(sol.x, ERR_BOUNDS)
    np.testing.assert_array_equal(sol.x, [0.5, 0.0, -0.5])


# --------------------------------------------------------------------------- 7. hard rows


def test_hard_rows_hold_at_every_level(be):
    rng = np.random.default_rng(3)
    n = 4
    Ch = rng.normal(size=(2, n))  # "torque" rows: |Ch x| <= 1
    hard = HardRows(Ch, -np.ones(2), np.ones(2))
    bounds = box(n, -5.0, 5.0)
    targets = [np.array([3.0, -2.0, 1.0, 0.5]), np.array([-2.0, 4.0, 3.0, -1.0]), np.array([0.0, 0.0, -5.0, 5.0])]
    A0 = np.array([[1.0, 0.0, 0.0, 0.0]])
    levels = [LevelProblem(np.eye(n), -targets[0], hold=A0),
              LevelProblem(np.eye(n), -targets[1], hold=np.array([[0.0, 1.0, 0.0, 0.0]])),
              LevelProblem(np.eye(n), -targets[2])]
    for t in targets:  # every level's cost alone would break a hard row
        assert np.abs(Ch @ np.clip(t, -5, 5)).max() > 1.5

    xs = []
    for k in range(1, len(levels) + 1):  # the solution after level k-1 = the solve of the first k levels
        sol = solve_lexicographic(levels[:k], bounds, backend=be, hard=hard)
        assert sol.status is Status.OPTIMAL
        assert sol.flags & Flag.QP
        Cx = Ch @ sol.x
        assert np.all(Cx >= -1.0 - 1e-7) and np.all(Cx <= 1.0 + 1e-7), (k, Cx)
        assert np.abs(Cx).max() > 1.0 - 1e-6  # a hard row is active: the test is not vacuous
        xs.append(sol.x)

    # level 0 is the constrained optimum (exact enumeration over hard rows and bounds)
    G = np.vstack([Ch, -Ch, np.eye(n), -np.eye(n)])
    h = np.concatenate([np.ones(4), bounds.ub, -bounds.lb])
    np.testing.assert_allclose(xs[0], ineq_qp(np.eye(n), -targets[0], G, h), atol=1e-6)
    # and lower levels kept its hold
    assert abs(xs[1][0] - xs[0][0]) < 1e-8 and abs(xs[2][0] - xs[0][0]) < 1e-8


# --------------------------------------------------------------------------- 8. lexicographic optimality


def _random_lex_problems(rng, count: int, eps: float):
    """Equality tasks min |A_p x - b_p|^2 (n in 3..6, 2-3 levels) as
    H_p = A_p'A_p + eps I, g_p = -A_p'b_p, hold = A_p, with their reference.

    Problems where some A_p N_{p-1} has a singular value below 0.1 are
    redrawn (~10%): there the Tikhonov term's bias, about eps |x| / sigma,
    and split_holds' penalty regime (sigma < 1e-4 sigma_max) would be
    measured instead of the priorities."""
    out = []
    while len(out) < count:
        n = int(rng.integers(3, 7))
        L = int(rng.integers(2, 4))
        As = [rng.normal(size=(int(rng.integers(1, n + 1)), n)) for _ in range(L)]
        bs = [rng.normal(size=len(A)) for A in As]
        x_ref, r_ref, smin = lex_reference(As, bs, n)
        if smin < 0.1:
            continue
        levels = [LevelProblem(A.T @ A + eps * np.eye(n), -A.T @ b, hold=A) for A, b in zip(As, bs)]
        out.append((n, As, bs, levels, x_ref, r_ref))
    return out


@pytest.mark.parametrize("shortcut", [True, False])
def test_lexicographic_optimality_random(be, shortcut):
    """Level by level, |A_p x - b_p| equals the reference's optimum to 1e-6
    relative (1 + r*). Why that is enough slack: with eps = 1e-9 the
    regularisation moves a level's optimum by ~eps |x| / sigma_min <= ~1e-8 |x|
    (sigma_min >= 0.1 by construction, |x| ~ 10), and that shift propagates to
    the levels below through their holds; observed worst gap 2.4e-7 (closed
    form) and 1.5e-7 (piqp). A level worse than the reference is a priority
    violation; a lower level better than it means a higher one paid for it."""
    rng = np.random.default_rng(8 + shortcut)
    worst_gap = worst_x = 0.0
    for n, As, bs, levels, x_ref, r_ref in _random_lex_problems(rng, 220, eps=1e-9):
        sol = solve_lexicographic(levels, box(n, -1e3, 1e3), backend=be, shortcut=shortcut)
        assert sol.status is Status.OPTIMAL
        assert not sol.flags & Flag.LIMIT
        for p, (A, b) in enumerate(zip(As, bs)):
            r = np.linalg.norm(A @ sol.x - b)
            gap = abs(r - r_ref[p]) / (1.0 + r_ref[p])
            worst_gap = max(worst_gap, gap)
            assert gap <= 1e-6, (p, r, r_ref[p], [len(A) for A in As])
        if shortcut:
            # the closed form's last Tikhonov term picks the minimum-norm point
            # of the final solution set. (Not asserted through piqp: in those
            # directions only eps = 1e-9 decides, and piqp's dual tolerance 1e-8
            # leaves them loose by up to ~1e-1.)
            dx = np.abs(sol.x - x_ref).max() / (1.0 + np.abs(x_ref).max())
            worst_x = max(worst_x, dx)
            assert dx <= 1e-6
    assert worst_gap < 1e-6


# --------------------------------------------------------------------------- 9. shortcut on/off


def test_shortcut_off_matches_on_without_active_bounds(be):
    """Well-conditioned levels (H_p = M M'/n + 0.5 I), random holds and
    inactive inequality rows, bounds +-1e3 far away: piqp must land on the
    closed form. Observed difference <= 3.4e-12; asserted to 1e-7 relative."""
    rng = np.random.default_rng(99)
    for _ in range(200):
        n = int(rng.integers(3, 7))
        levels = []
        for _ in range(int(rng.integers(2, 4))):
            M = rng.normal(size=(n, n))
            C = rng.normal(size=(2, n))
            levels.append(LevelProblem(M @ M.T / n + 0.5 * np.eye(n), rng.normal(size=n),
                                       hold=rng.normal(size=(int(rng.integers(1, n)), n)),
                                       C=C, l=np.full(2, -100.0), u=np.full(2, 100.0)))
        bounds = box(n, -1e3, 1e3)
        on = solve_lexicographic(levels, bounds, backend=be, shortcut=True)
        off = solve_lexicographic(levels, bounds, backend=be, shortcut=False)
        assert on.status is Status.OPTIMAL and off.status is Status.OPTIMAL
        assert not on.flags & Flag.QP
        assert off.flags & Flag.QP
        assert np.abs(C @ on.x).max() < 100.0  # the rows really are inactive
        np.testing.assert_allclose(off.x, on.x, rtol=0, atol=1e-7 * (1.0 + np.abs(on.x).max()))
