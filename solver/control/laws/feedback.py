"""The feedback of every law, for both control orders, and the relations.

For a quantity y with desired y_d(t) (and its derivatives from the profile):

    first order   ydot_cmd  = ydot_d + K_P (y_d - y)                          (eqs. 13-15)
    second order  yddot_cmd = yddot_d + K_D (ydot_d - ydot) + K_P (y_d - y)   (eqs. 18-20)

(the law then subtracts the drift Jdot_Z qdot in second order). Errors on
angles take the short way round (wrapped to (-pi, pi]).

Relations: ``=`` gives a target for the row; ``<=`` / ``>=`` / ``range``
give bounds on it, the same feedback towards the bound, so a bound is
approached exponentially and never crossed: e.g. ``y <= b`` gives
``ydot <= bdot + K_P (b - y)``.
"""

from __future__ import annotations

import numpy as np

from ...compile.task import CompiledConstraint
from ...spec.relations import GE, LE
from ...compile.poses import wrap_angle


def feedback(order: int, err, ff1, ff2, ydot, kp, kd, out=None):
    """``ff1 + K_P err`` (first order), ``ff2 + K_D (ff1 - ydot) + K_P err``
    (second order): ff1, ff2 are the target's first and second derivatives.
    ``out`` (first order, arrays): write the rate there instead of a new array."""
    if order == 1:
        if out is not None:  # K_P err + ff1: the same numbers (IEEE addition commutes), no temporaries
            np.multiply(kp, err, out)
            out += ff1
            return out
        return ff1 + kp * err
    return ff2 + kd * (ff1 - ydot) + kp * err


def _err(c: CompiledConstraint, goal: np.ndarray, meas: np.ndarray) -> np.ndarray:
    e = goal - meas
    return np.where(c.angular, wrap_angle(e), e) if c.any_angular else e


def relation_bounds(c: CompiledConstraint, t: float, order: int, meas: np.ndarray, meas_dot, kp: float,
                    kd: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lo, hi, bound) of an inequality constraint in its own quantity: the
    feedback towards each bound (the midpoint for a range is the bound shown)."""
    inf = np.full(len(meas), np.inf)
    lo, hi = -inf, inf
    if c.relation in (LE, GE):
        b, bdot, bddot = c.target.at(t)
        rate = feedback(order, _err(c, b, meas), bdot, bddot, meas_dot, kp, kd)
        if c.relation == LE:
            hi = rate
        else:
            lo = rate
    else:
        bl, bldot, blddot = c.lower.at(t)
        bu, budot, buddot = c.upper.at(t)
        lo = feedback(order, _err(c, bl, meas), bldot, blddot, meas_dot, kp, kd)
        hi = feedback(order, _err(c, bu, meas), budot, buddot, meas_dot, kp, kd)
        b = 0.5 * (bl + bu)
    return lo, hi, b


def violation(c: CompiledConstraint, t: float, meas: np.ndarray) -> np.ndarray:
    """How much an inequality is violated (0 where it holds), angles the short way."""
    if c.relation == LE:
        return np.maximum(-_err(c, c.target.at(t)[0], meas), 0.0)
    if c.relation == GE:
        return np.maximum(_err(c, c.target.at(t)[0], meas), 0.0)
    return np.maximum(_err(c, c.lower.at(t)[0], meas), 0.0) + np.maximum(-_err(c, c.upper.at(t)[0], meas), 0.0)
