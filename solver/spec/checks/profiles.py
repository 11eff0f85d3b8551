"""The check every target profile of the task gets, wherever it is (a
constraint's target, lower, upper, or a phase's override of them): one
number per constrained coordinate, or one for all."""

from __future__ import annotations

import numpy as np

from ..errors import Issue

_FIELDS = ("value", "start", "end", "offset", "amplitude", "phase")


def _count(v) -> int | None:
    return len(v) if isinstance(v, list) else None


def profile_issues(prof, coords: list[str], path: str) -> list[Issue]:
    """Every list of ``prof`` (at JSON path ``path``) has one entry per coordinate of ``coords``."""
    k = len(coords)
    issues = []
    for field in _FIELDS:
        n = _count(getattr(prof, field, None))
        if n is not None and n != k:
            issues.append(Issue(f"{path}.{field}", f"has {n} entries for {k} coordinates {coords}"))
    for j, v in enumerate(getattr(prof, "values", None) or []):  # waypoints
        n = _count(v)
        if n is not None and n != k:
            issues.append(Issue(f"{path}.values[{j}]", f"has {n} entries for {k} coordinates {coords}"))
    return issues


_SAMPLES = 2001
"""times a range's bounds are compared at over the run (plus every breakpoint of either profile)"""


def _per_coord(v, k: int) -> np.ndarray | None:
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        return np.full(k, float(a))
    return a if a.shape == (k,) else None


def _breakpoints(prof) -> list[float]:
    if prof.type == "ramp":
        return [prof.t0, prof.t0 + prof.duration]
    if prof.type == "sine":
        return [prof.t0] + ([prof.t1] if prof.t1 is not None else [])
    if prof.type == "waypoints":
        return list(prof.times)
    return []


def profile_values(prof, k: int, t: np.ndarray) -> np.ndarray | None:
    """The profile's values at times ``t`` (len(t) x k), as the tick computes them
    (None: a list of the wrong length, reported by :func:`profile_issues`)."""
    t = np.asarray(t, dtype=float)[:, None]
    if prof.type == "constant":
        v = _per_coord(prof.value, k)
        return None if v is None else np.broadcast_to(v, (len(t), k))
    if prof.type == "ramp":
        a, b = _per_coord(prof.start, k), _per_coord(prof.end, k)
        if a is None or b is None:
            return None
        s = np.clip((t - prof.t0) / prof.duration, 0.0, 1.0)
        return a + (b - a) * s
    if prof.type == "sine":
        off, amp, ph = (_per_coord(getattr(prof, f), k) for f in ("offset", "amplitude", "phase"))
        if off is None or amp is None or ph is None:
            return None
        tt = np.clip(t, prof.t0, prof.t1 if prof.t1 is not None else np.inf)
        return off + amp * np.sin(2 * np.pi * (tt - prof.t0) / prof.period + ph)
    if prof.type == "waypoints":
        vals = [_per_coord(v, k) for v in prof.values]
        if any(v is None for v in vals):
            return None
        vals_a = np.array(vals)
        times = np.asarray(prof.times, dtype=float)
        return np.stack([np.interp(t[:, 0], times, vals_a[:, j]) for j in range(k)], axis=1)
    return None  # a profile kind this check does not know: the tick's own checks


def range_issues(lower, upper, coords: list[str], path: str, duration: float) -> list[Issue]:
    """A range whose lower bound lies above its upper bound at some time of the run
    (every tick would have no feasible value and fall back): an issue at ``path.lower``."""
    k = len(coords)
    t = np.unique(np.concatenate([np.linspace(0.0, duration, _SAMPLES),
                                  [x for x in _breakpoints(lower) + _breakpoints(upper) if 0 <= x <= duration]]))
    lo, hi = profile_values(lower, k, t), profile_values(upper, k, t)
    if lo is None or hi is None:
        return []
    bad = np.argwhere(lo > hi + 1e-12)
    if not len(bad):
        return []
    i, j = bad[0]
    return [Issue(f"{path}.lower", f"lower ({lo[i, j]:g}) is above upper ({hi[i, j]:g}) for {coords[j]} at "
                                   f"t = {t[i]:g} s: the range is empty (need lower <= upper)")]


__all__ = ["profile_issues", "profile_values", "range_issues"]
