"""What a stiffness matrix of a task file must be (a compliant contact's, :mod:`taskspec.solver.compile.compliance`):
square of the right size, symmetric, positive definite and invertible."""

from __future__ import annotations

import numpy as np


MAX_CONDITION = 1e12
"""the largest condition number a stiffness matrix may have (beyond it K^-1 is numerically singular)"""


def matrix_issues(K, k: int, frame: str, chart_coords: int) -> list[tuple[str, str]]:
    """What is wrong with a stiffness matrix for a constraint of k coordinates on a chart of
    ``chart_coords`` coordinates: (sub-path, message) pairs, sub-path '' for the matrix as a whole."""
    if not isinstance(K, list) or not K or not all(isinstance(r, list) for r in K):
        return [("", "a compliant contact's stiffness is a matrix: a list of rows")]
    n = 6 if frame == "f2" else k
    if frame == "f2" and chart_coords != 6:
        return [("", f"a 6 x 6 mount stiffness (frame 'f2') needs a chart of six coordinates ('pose', 'pose6'), "
                     f"this one has {chart_coords}")]
    if len(K) != n or any(len(r) != n for r in K):
        shape = f"{len(K)} x {'/'.join(sorted({str(len(r)) for r in K}))}"
        what = "6 x 6 (frame 'f2': the mount at f2)" if frame == "f2" else f"{k} x {k} (one row per coordinate)"
        return [("", f"must be {what}, got {shape}")]
    A = np.array(K, dtype=float)
    if not np.isfinite(A).all():
        return [("", "has a value that is not finite")]
    scale = float(np.abs(A).max())
    asym = float(np.abs(A - A.T).max())
    if asym > 1e-9 * scale:
        i, j = np.unravel_index(int(np.argmax(np.abs(A - A.T))), A.shape)
        return [(f"[{i}][{j}]", f"must be symmetric: K[{i}][{j}] = {A[i, j]:g} but K[{j}][{i}] = {A[j, i]:g}")]
    w = np.linalg.eigvalsh(0.5 * (A + A.T))
    if w[0] <= 0:
        return [("", f"must be positive definite: its smallest eigenvalue is {w[0]:g}")]
    if w[-1] / w[0] > MAX_CONDITION:
        return [("", f"is too ill-conditioned to invert (eigenvalues {w[0]:g} to {w[-1]:g}: condition above "
                     f"{MAX_CONDITION:g})")]
    return []


__all__ = ["MAX_CONDITION", "matrix_issues"]
