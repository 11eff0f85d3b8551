"""Laws: how a constraint's measured quantity becomes rows of the QP.

Every constraint row i of the task has, after the laws ran:

    rate[i]                  equality rows: the desired J_Z x (first order:
                             zdot_d, second order: zddot_d - Jdot_Z qdot)
    rate_lo[i], rate_hi[i]   inequality rows: bounds on J_Z x
    z_d[i]                   the desired value (for display; force rows: where F_model = F_d)
    err[i]                   the error in the constraint's own quantity (z - z_d [m, rad],
                             F_m - F_d [N]; inequalities: how much they are violated)
    err_z[i]                 equality errors in the row's geometric unit (what LM damping weighs)

A law is built once per task over ALL constraints of its kind and evaluates
them as a batch (no per-constraint Python for the common cases). The
feedback and the relation (=, <=, >=, range) are shared by every law:
:mod:`.feedback`.

A new law is one file: subclass :class:`Law` with a ``kind``,
:func:`register_law`, and constraints can say ``"kind": "<kind>"``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ...spec.errors import Issue
from ...spec.registry import LAWS

if TYPE_CHECKING:
    from ...compile.task import CompiledConstraint, CompiledTask
    from ...tick.pipeline import TickContext


class RowTargets:
    """The per-row arrays every law writes (see the module docstring)."""

    def __init__(self, n_rows: int, n_force: int):
        self.rate = np.zeros(n_rows)
        self.rate_lo = np.full(n_rows, -np.inf)
        self.rate_hi = np.full(n_rows, np.inf)
        self.z_d = np.zeros(n_rows)
        self.err = np.zeros(n_rows)
        self.err_z = np.zeros(n_rows)
        self.F_d = np.zeros(n_force)


class Law:
    """The rows of every constraint of one kind."""

    kind: ClassVar[str]
    force: ClassVar[bool] = False
    """its rows are forces through a stiffness (F = k sign z): the constraint has ``force`` settings,
    a force sensor gives F_m, the environment's contacts push on it"""

    def __init__(self, task: CompiledTask, constraints: list[CompiledConstraint], out: RowTargets):
        self.task = task
        self.constraints = constraints
        self.out = out

    @classmethod
    def check(cls, constraint, path: str) -> list[Issue]:
        """What this law refuses of a constraint of its kind (its JSON path ``path``), beyond the
        checks every constraint gets. A law without forces refuses force settings."""
        if constraint.force is not None and not cls.force:
            return [Issue(f"{path}.force", f"only a force constraint takes force settings (kind '{cls.kind}')")]
        return []

    def evaluate(self, ctx: TickContext, order: int) -> None:
        """Fill ``out`` for this law's rows at ctx.t (kinematics already at ctx.q)."""
        raise NotImplementedError

    def hard_rows(self, ctx: TickContext):
        """Rows l <= C x <= u every priority level must satisfy (after :meth:`evaluate`), or None. The
        controller asks only laws that override this."""
        return None

    def compiled(self) -> tuple | str:
        """For the compiled tick (:mod:`taskspec.solver.native`): ``(targets, rows)`` when this law's
        first-order rows have a compiled twin, ``targets(t)`` the part of :meth:`evaluate` that stays
        in Python (the targets' profiles) and ``rows`` what the native ``NativeLaws`` computes after
        it; else why they stay in Python. A law of its own has none: its ``evaluate`` runs."""
        return f"the {self.kind} law has no compiled twin"


def _rows_index(rows: list[int]):
    """A slice for contiguous increasing rows (indexing gives views), else an index array."""
    if rows and rows == list(range(rows[0], rows[0] + len(rows))):
        return slice(rows[0], rows[0] + len(rows))
    return np.array(rows, dtype=int)


class SineTargets:
    """The targets of several equality constraints that are plain sines
    (``profiles._Sine``, the usual moving target), evaluated for all their rows
    at once.

    ``at(t, z_d, ff, ff2)`` writes what ``c.target.at(t)`` gives each
    constraint into its rows of the three arrays (``ff2`` may be None: first
    order never reads it). The arithmetic per row is exactly ``_Sine.at``'s
    (w (t - t0) + phase, sin, cos, the same products in the same order), so
    the numbers are bit-identical; what it saves is ~10 numpy calls and three
    slice writes per constraint. Outside some constraint's [t0, t1] (the
    clamped ends) it asks each profile."""

    def __init__(self, constraints: list):
        self.constraints = constraints
        profs = [c.target for c in constraints]
        k = [c.rows.stop - c.rows.start for c in constraints]
        per_row = lambda vals: np.concatenate([np.broadcast_to(np.asarray(v, dtype=float), (n,))  # noqa: E731
                                               for v, n in zip(vals, k)])
        self.rows = _rows_index([r for c in constraints for r in range(c.rows.start, c.rows.stop)])
        self.w = per_row([p.w for p in profs])
        t0 = {p.t0 for p in profs}
        self.t0 = t0.pop() if len(t0) == 1 else per_row([p.t0 for p in profs])
        """one start time (the usual 0): t - t0 is then one float subtraction, as in _Sine.at"""
        self.phase, self.off, self.amp = per_row([p.phase for p in profs]), per_row([p.off for p in profs]), \
            per_row([p.amp for p in profs])
        self.aw, self.aw2 = per_row([p.aw for p in profs]), per_row([p.aw2 for p in profs])
        self.t_from, self.t_to = max(p.t0 for p in profs), min(p.t1 for p in profs)
        n = len(self.w)
        self._buf = np.empty(n)
        self._direct = isinstance(self.rows, slice)
        self._views = None
        """(z_d, ff, ff2, and their row views): the law's persistent arrays, sliced once"""

    def compiled(self) -> tuple:
        """Per row, for the compiled laws: (rows, w, t0, t1, phase, offset, amplitude, amplitude w)."""
        per = lambda attr: np.concatenate([np.broadcast_to(np.asarray(getattr(c.target, attr), dtype=float),  # noqa: E731
                                                           (c.rows.stop - c.rows.start,)) for c in self.constraints])
        rows = [r for c in self.constraints for r in range(c.rows.start, c.rows.stop)]
        return rows, self.w, per("t0"), per("t1"), self.phase, self.off, self.amp, self.aw

    def at(self, t: float, z_d: np.ndarray, ff: np.ndarray, ff2: np.ndarray | None) -> None:
        if t < self.t_from or t > self.t_to:  # some sine is clamped at its t0 or t1: each on its own
            for c in self.constraints:
                z_d[c.rows], ff[c.rows], f2 = c.target.at(t)
                if ff2 is not None:
                    ff2[c.rows] = f2
            return
        rows, buf = self.rows, self._buf
        arg = self.w * (t - self.t0)
        np.add(arg, self.phase, arg)
        s = np.sin(arg)
        np.multiply(self.amp, s, buf)
        if self._direct:  # contiguous rows: write into the views (ufunc out given positionally: cheaper)
            v = self._views
            if v is None or v[0] is not z_d or v[1] is not ff or v[2] is not ff2:
                v = self._views = (z_d, ff, ff2, z_d[rows], ff[rows], None if ff2 is None else ff2[rows])
            np.add(self.off, buf, v[3])
            np.cos(arg, buf)
            np.multiply(self.aw, buf, v[4])
            if ff2 is not None:
                np.multiply(self.aw2, s, v[5])
            return
        z_d[rows] = self.off + buf
        np.cos(arg, buf)
        ff[rows] = self.aw * buf
        if ff2 is not None:
            ff2[rows] = self.aw2 * s


class EachTargets:
    """The targets of the equality constraints that are evaluated one at a time (those
    :class:`SineTargets` does not batch), each written into its rows of three arrays: the value
    and its first and second derivatives.

    ``items``: (profile, rows (a slice), value array, rate array, second derivative array) per
    constraint. The profile writes into views of its rows made once (``CompiledProfile.into``:
    the numbers of ``at(t)``, without its temporaries). A profile that is ``steady`` (a phase's
    constant target once its blend is over: ``at(t)`` then gives the same arrays tick after tick)
    is written once and left as it is until it stops being steady (entering its phase again sets
    a blend offset): the same numbers in the rows, without the profile call and three writes
    (~2 us) per constraint and tick. The arrays are the law's own: nothing else writes these rows."""

    def __init__(self, items: list[tuple]):
        if not all(isinstance(i, slice) for _, i, _, _, _ in items):
            raise TypeError("EachTargets needs the rows as slices (their views are written)")
        self.items = [(prof, v[i], d1[i], d2[i]) for prof, i, v, d1, d2 in items]
        self._written = [False] * len(items)
        """per item: its rows hold what at(t) gives while the profile stays steady"""

    def at(self, t: float) -> None:
        written = self._written
        for k, (prof, v, d1, d2) in enumerate(self.items):
            if written[k] and prof.steady:
                continue
            prof.into(t, v, d1, d2)
            written[k] = prof.steady  # after into(): a blend that just ran out leaves the inner's values




def register_law(cls: type[Law]) -> type[Law]:
    """Make a law available to task files by its ``kind`` (usable as a class decorator): constraints
    say ``"kind": "<kind>"``. Registering a kind again replaces it."""
    LAWS.add(cls.kind, cls)
    return cls


def get_law(kind: str) -> type[Law]:
    """The registered law of constraint kind ``kind`` (KeyError naming the known ones)."""
    return LAWS.lookup(kind)


__all__ = ["LAWS", "EachTargets", "Law", "RowTargets", "SineTargets", "get_law", "register_law"]
