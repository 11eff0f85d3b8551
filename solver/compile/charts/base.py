"""Charts: how the relative pose of two feature frames becomes coordinates z.

A constraint relates feature f2 to feature f1 (paper II.B). A *chart* maps
their relative pose to the coordinates the constraint can name, and gives
their Jacobian J_Z from the twist closure (paper eq. 4): with

    d      = R1^T (p2 - p1)                       position of f2's origin in f1 [m]
    R      = R1^T R2                              orientation of f2 in f1
    d'     = R1^T (v2 - v1 + [p2 - p1]x omega1)   [m/s]
    omega  = R1^T (omega2 - omega1)               angular velocity of f2 w.r.t. f1, in f1 [rad/s]

(v_i the velocity of f_i's origin, omega_i its angular velocity, world
axes), a chart is a function ``z = g(d, R)`` whose rate is
``z' = D_p d' + D_w omega``. Subclasses give ``g``, ``D_p`` and ``D_w`` in
:meth:`Chart.local`; the base class turns them into rows of J_Z for every
pair of features, once per tick. A chart that wants more speed (the pose
chart, used by most tasks) overrides :meth:`Chart.plan` with a pair plan of
its own.

A new chart is one file: subclass :class:`Chart`, call
:func:`register_chart`, and constraints can name it (``"chart": "<name>"``);
the finite-difference Jacobian test runs over every registered chart.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from ...spec.registry import CHARTS

SINGULAR_EPS = 1e-9
"""[m] radii below which a chart's direction is undefined: its rows are
flagged singular and use this radius instead of dividing by zero"""


def skew(p: np.ndarray) -> np.ndarray:
    """[p]x: skew(p) @ w == cross(p, w)."""
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


class PairPlan:
    """The rows of every constraint of one chart on one feature pair (f1, f2),
    with everything that can be decided at compile time.

    ``evaluate`` writes z and J_Z into the task's flat row arrays and returns
    True if a row is at a singular point of the chart."""

    def __init__(self, chart: Chart, f1: int, f2: int, coords: Sequence[int], rows: Sequence[int],
                 world1: bool, world2: bool):
        self.chart = chart
        self.f1, self.f2 = f1, f2
        self.coords = np.asarray(coords, dtype=int)
        self.rows = np.asarray(rows, dtype=int)
        self.world1, self.world2 = world1, world2

    def refresh(self, R: list[np.ndarray], p: list[np.ndarray]) -> None:
        """A world-fixed feature of this pair moved (on-line estimation)."""

    def evaluate(self, R, p, Jv, Jw, z: np.ndarray, J: np.ndarray) -> bool:
        f1, f2 = self.f1, self.f2
        R1t = R[f1].T
        dw = p[f2] - p[f1]
        d = R1t @ dw
        values, Dp, Dw, singular = self.chart.local(d, R1t @ R[f2])
        sel = self.coords
        Dp, Dw = Dp[sel], Dw[sel]
        z[self.rows] = values[sel]
        rows = np.zeros((len(sel), J.shape[1]))
        if Dp.any():
            V = Jv[f2] - Jv[f1] + skew(dw) @ Jw[f1]
            rows += (Dp @ R1t) @ V
        if Dw.any():
            rows += (Dw @ R1t) @ (Jw[f2] - Jw[f1])
        J[self.rows] = rows
        return bool(singular)


class Chart:
    """Coordinates of the pose of f2 relative to f1.

    Class attributes: ``name`` (what a task file writes), ``coords`` (the
    coordinate names, in order), ``angular`` (the coordinates that are angles:
    their errors wrap at +-pi), ``units`` and ``descriptions`` (what the GUI
    and the docs say about each coordinate)."""

    name: ClassVar[str]
    coords: ClassVar[tuple[str, ...]]
    angular: ClassVar[frozenset[str]] = frozenset()
    descriptions: ClassVar[dict[str, str]] = {}

    def unit(self, coord: str) -> str:
        """The unit of a coordinate: 'rad' for the angular ones, else 'm'."""
        return "rad" if coord in self.angular else "m"

    def local(self, d: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """(z, D_p, D_w, singular) at the relative pose (d, R): all of the
        chart's coordinates, and ``z' = D_p d' + D_w omega`` (each len(coords) x 3)."""
        raise NotImplementedError

    def values(self, d: np.ndarray, R: np.ndarray) -> np.ndarray:
        """All coordinates at the relative pose (d, R) (for display and tests)."""
        return self.local(d, R)[0]

    def plan(self, f1: int, f2: int, coords: Sequence[int], rows: Sequence[int], *, world1: bool,
             world2: bool, R: list[np.ndarray], p: list[np.ndarray]) -> PairPlan:
        """A pair plan: ``coords`` are indices into :attr:`coords`, ``rows``
        the flat rows they fill. ``R, p`` are the initial feature poses
        (exact for world-fixed features)."""
        return PairPlan(self, f1, f2, coords, rows, world1, world2)



DEFAULT_CHART = "pose"
"""What a constraint without ``chart`` uses: x y z and ZYX Euler angles (format 1)."""


def register_chart(chart: type[Chart] | Chart) -> Chart:
    """Make a chart available to task files by its ``name`` (usable as a
    class decorator). Registering a name again replaces the chart."""
    inst = chart() if isinstance(chart, type) else chart
    if not getattr(inst, "name", None) or not getattr(inst, "coords", None):
        raise TypeError(f"{type(inst).__name__} needs a name and coords")
    if len(set(inst.coords)) != len(inst.coords):
        raise TypeError(f"chart '{inst.name}': coordinate names must be distinct")
    CHARTS.add(inst.name, inst)
    return chart


def get_chart(name: str) -> Chart:
    """The registered chart ``name`` (KeyError naming the known ones)."""
    return CHARTS.lookup(name)


def safe_radius(r: float) -> tuple[float, bool]:
    """(r, False), or (SINGULAR_EPS, True) where r is too small to divide by."""
    return (r, False) if r > SINGULAR_EPS else (SINGULAR_EPS, True)


__all__ = ["CHARTS", "Chart", "DEFAULT_CHART", "PairPlan", "SINGULAR_EPS", "get_chart", "register_chart",
           "safe_radius", "skew"]
