"""The check every target profile of the task gets, wherever it is (a
constraint's target, lower, upper, or a phase's override of them): one
number per constrained coordinate, or one for all."""

from __future__ import annotations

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


__all__ = ["profile_issues"]
