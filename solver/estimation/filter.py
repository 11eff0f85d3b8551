"""The algorithm of an estimator: a Gaussian estimate (x, P) of its state,
predicted every tick by the process model (F, Q) and updated with every
tick's readings, stacked and linearised by the estimator: innovation
nu = y - h(x), Jacobian H = dh/dx, noise variances r.

An algorithm is one file: subclass :class:`Filter` with a ``name``,
implement its methods, :func:`register_estimator`, and
``estimators[].algorithm`` can name it. The built-in one is the extended
Kalman filter (:mod:`.ekf`, ``"ekf"``). An algorithm never raises: every
outcome is an :class:`~.status.EstimatorStatus`, and a non-finite or
out-of-bounds estimate freezes it (``frozen``) until :meth:`reset`.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..spec.registry import ESTIMATORS


class Filter:
    """An estimator algorithm (a subclass per algorithm; see the module docstring)."""

    name: ClassVar[str]

    def __init__(self, x0: np.ndarray, P0: np.ndarray, F: np.ndarray, Q: np.ndarray, max_var: np.ndarray):
        """Prior N(x0, P0), process x <- F x + w with E[w w^T] = Q per tick, and the largest variance per
        state entry before the estimate counts as diverged."""
        self.x0, self.P0 = np.array(x0, dtype=float), np.array(P0, dtype=float)
        self.F, self.Q = F, Q
        self.max_var = max_var
        self.reset()

    def reset(self) -> None:
        """Back to the prior: x = x0, P = P0, not frozen; ``version`` 0."""
        self.x = self.x0.copy()
        self.P = self.P0.copy()
        self.frozen = False
        self.version = 0
        """bumped whenever x or P change (callers cache what they derive from them)"""

    def predict(self) -> None:
        """Over one tick (nothing once frozen)."""
        raise NotImplementedError

    def check(self) -> int:
        """After :meth:`predict`: the status (diverged, and frozen, if the prediction left the bounds)."""
        raise NotImplementedError

    def update(self, nu: np.ndarray, H: np.ndarray, r: np.ndarray) -> tuple[int, float]:
        """Fuse the stacked readings; (status, normalised innovation squared)."""
        raise NotImplementedError

    def step_to(self, nu: np.ndarray, H: np.ndarray, r: np.ndarray) -> np.ndarray | None:
        """The estimate :meth:`update` would reach, without changing the filter (an iterated update's
        intermediate iterate); None if it cannot be formed."""
        raise NotImplementedError

    def nees(self, error: np.ndarray) -> float:
        """e^T P^-1 e, the normalised estimation error squared (NaN if P is not positive definite)."""
        raise NotImplementedError


def register_estimator(cls: type[Filter]) -> type[Filter]:
    """Make an estimator algorithm available to task files by its ``name`` (usable as a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Filter)):
        raise TypeError(f"{cls!r} is not a Filter")
    ESTIMATORS.add(cls.name, cls)
    return cls


__all__ = ["ESTIMATORS", "Filter", "register_estimator"]
