"""The extended Kalman filter (estimator algorithm ``"ekf"``): its two steps
on plain arrays (no task knowledge).

Prediction over one tick:      x <- F x,    P <- F P F^T + Q

Update with m stacked readings y (innovation nu = y - h(x), Jacobian H,
noise variances r):

    S = H P H^T + diag(r),    K = P H^T S^-1
    x <- x + K nu
    P <- (I - K H) P (I - K H)^T + K diag(r) K^T          (Joseph form: stays symmetric PSD)

The iterated EKF (``iterations`` > 1) relinearises h at each new iterate
x_i and takes x_{i+1} = x + K_i (y - h(x_i) - H_i (x - x_i)) with K_i from
the prior P and H_i (Gauss-Newton on the readings; Bell & Cathey 1993); the
last iterate's H_i and linearised innovation make the committed update.

An update is refused (the estimate held at its prediction) when S is not
positive definite or its condition number exceeds 1e12 (Cholesky diagonal
ratio), or when anything is non-finite; the filter is declared diverged
(and frozen) when x or P become non-finite or a standard deviation exceeds
its bound. Nothing here raises: every outcome is an
:class:`~.status.EstimatorStatus`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from .filter import Filter, register_estimator
from .status import EstimatorStatus

_OK, _REJECTED, _DIVERGED = int(EstimatorStatus.OK), int(EstimatorStatus.REJECTED), int(EstimatorStatus.DIVERGED)
MAX_CONDITION = 1e12


@register_estimator
class EKF(Filter):
    """The extended Kalman filter (iterated with ``estimators[].iterations`` > 1)."""

    name = "ekf"

    def __init__(self, x0: np.ndarray, P0: np.ndarray, F: np.ndarray, Q: np.ndarray, max_var: np.ndarray):
        n = len(x0)
        self._I = np.eye(n)
        self._static = bool(np.array_equal(F, np.eye(n)) and not Q.any())
        self._diagonal_F = bool(np.array_equal(F, np.eye(n)))
        super().__init__(x0, P0, F, Q, max_var)

    def predict(self) -> None:
        if self._static or self.frozen:
            return
        if self._diagonal_F:
            self.P = self.P + self.Q
        else:
            F = self.F
            self.x = F @ self.x
            self.P = F @ self.P @ F.T + self.Q
        self.version += 1

    def _bad(self, x: np.ndarray, P: np.ndarray) -> bool:
        """Non-finite, or a variance beyond its bound."""
        return not math.isfinite(float(x.sum()) + float(P.sum())) or bool((P.diagonal() > self.max_var).any())

    def update(self, nu: np.ndarray, H: np.ndarray, r: np.ndarray) -> tuple[int, float]:
        """Fuse the stacked readings; returns (status, normalised innovation squared)."""
        if self.frozen:
            return _DIVERGED, math.nan
        if not math.isfinite(float(nu.sum()) + float(H.sum()) + float(r.sum())):
            return _REJECTED, math.nan
        P = self.P
        PHt = P @ H.T
        S = H @ PHt
        m = len(r)
        S.flat[::m + 1] += r
        if not math.isfinite(float(S.sum())):
            return _REJECTED, math.nan
        L, info = lapack.dpotrf(S, lower=1, clean=1)  # S = L L^T (LAPACK directly: small matrices)
        if info != 0:
            return _REJECTED, math.nan
        d = L.diagonal()
        dmin = d.min()
        if dmin <= 0.0 or (d.max() / dmin) ** 2 > MAX_CONDITION:
            return _REJECTED, math.nan
        Kt, _ = lapack.dpotrs(L, PHt.T, lower=1)  # K^T = S^-1 H P
        Sinu, _ = lapack.dpotrs(L, nu, lower=1)
        nis = float(nu @ Sinu)
        K = Kt.T
        x = self.x + K @ nu
        IKH = self._I - K @ H
        P = IKH @ P @ IKH.T + (K * r) @ Kt
        P = 0.5 * (P + P.T)
        if self._bad(x, P):
            self.frozen = True
            return _DIVERGED, nis
        self.x, self.P = x, P
        self.version += 1
        return _OK, nis

    def step_to(self, nu: np.ndarray, H: np.ndarray, r: np.ndarray) -> np.ndarray | None:
        """x + K nu with the gain at the current P, without changing the filter
        (an iterated update's intermediate iterate); None if S is not usable."""
        PHt = self.P @ H.T
        S = H @ PHt
        S.flat[::len(r) + 1] += r
        if not math.isfinite(float(S.sum())):
            return None
        L, info = lapack.dpotrf(S, lower=1, clean=1)
        if info != 0 or L.diagonal().min() <= 0.0:
            return None
        Sinu, _ = lapack.dpotrs(L, nu, lower=1)
        x = self.x + PHt @ Sinu
        return x if math.isfinite(float(x.sum())) else None

    def check(self) -> int:
        """Diverged (and frozen) if the prediction left the bounds."""
        if self.frozen:
            return _DIVERGED
        if self._static:
            return _OK
        if self._diagonal_F:  # P <- P + Q: only a variance can leave its bound
            if (self.P.diagonal() > self.max_var).any():
                self.frozen = True
                return _DIVERGED
            return _OK
        if self._bad(self.x, self.P):
            self.frozen = True
            return _DIVERGED
        return _OK

    def nees(self, error: np.ndarray) -> float:
        """e^T P^-1 e (normalised estimation error squared), NaN if P is not positive definite."""
        L, info = lapack.dpotrf(self.P, lower=1, clean=1)
        if info != 0:
            return float("nan")
        Pie, _ = lapack.dpotrs(L, error, lower=1)
        return float(error @ Pie)


__all__ = ["EKF", "MAX_CONDITION"]
