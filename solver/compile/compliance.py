"""A compliant end effector in rigid contact (paper III.B, second case; De Schutter et al. 1997).

The compliance sits in the tool's mount (a compliant wrist, a force sensor's flexure), the contact
is rigid. A constraint of kind ``compliant`` between the contact frame f1 (on the part) and the
tool's frame f2 names the contact's constrained coordinates (``coords``: the wrench space of the
contact, e.g. z, beta, gamma of the pose chart for a flat end held flush on a face) and the mount's
stiffness ``force.stiffness``, a symmetric positive-definite matrix:

- ``force.frame = "coords"``: a k x k block K_c in the constraint's coordinates, F = K_c pen;
- ``force.frame = "f2"``: the mount's full 6 x 6 stiffness K at f2's origin in f2's axes (on the
  twist (v, omega) [m, rad]: K's blocks are [N/m, N/rad; N m/m, N m/rad]); the chart must have six
  coordinates ('pose', 'pose6').

Let the robot's undeformed tool sit at chart coordinates z (the model's kinematics), the contact
at z_c = offset. The rigid contact pins the real tool's constrained coordinates there; the mount
deforms by delta (6, in f1's axes at f2's origin), and in equilibrium its wrench K delta has no
component along the directions the contact leaves free. With the chart's rate rows
G = [D_p D_w] (z' = G (d', omega), :mod:`.charts.base`) and W = G_c^T (6 x k, the constrained
rows: the contact's wrench basis),

    K_1   = B K B^T,   B = diag(R, R),  R = R1^T R2          the mount in f1's axes
    K_c   = (W^T K_1^-1 W)^-1                                  [k x k] the contact's stiffness
    pen   = sign (z_c - offset)                                the undeformed tool's penetration
    F     = K_c pen                                            the contact's wrench in W's basis
    delta = -sign K_1^-1 W F                                   the mount's deformation (coupled:
                                                               not along W, unless K is diagonal)

the minimum of the mount's energy 1/2 delta^T K_1 delta over the deformations that bring the tool
back onto the contact (G_c delta = -sign pen). The force rows are the undeformed tool's chart rows
J_Z, and F' = sign K_c J_Z qdot (the paper's eq. 12 with a full K): force control acts in the
contact's rigid directions, where a flange motion is all deformation (the degenerate modes of the
paper's footnote 5). K_c changes with the relative orientation only (B, G); its rate is not in the
rows (the laws' quasi-static stiffness, as for every force row).
"""

from __future__ import annotations

import numpy as np


class Mount:
    """One compliant contact's stiffness: ``K_c(R1, p1, R2, p2)`` and the deformation.

    ``K``: the matrix as the task file gives it; ``frame``: 'coords' (K is K_c) or 'f2' (the
    mount's 6 x 6 at f2); ``chart``, ``sel``: the constraint's chart and its coordinates' indices;
    ``sign``: the constraint's force.sign."""

    def __init__(self, K: np.ndarray, frame: str, chart, sel: np.ndarray, sign: float):
        self.K = np.asarray(K, dtype=float)
        self.frame = frame
        self.chart, self.sel, self.sign = chart, np.asarray(sel, dtype=int), float(sign)
        self.C = np.linalg.inv(self.K)
        """[m/N, rad/(N m)] the compliance K^-1"""
        self.constant = frame == "coords"

    def chart_compliance(self, R1, p1, R2, p2) -> tuple[np.ndarray, np.ndarray]:
        """(G, C_1) at the features' poses ('f2' mounts): G = [D_p D_w] the chart's rate map (all its
        coordinates), C_1 the mount's compliance in f1's axes at f2's origin."""
        R = R1.T @ R2
        _, Dp, Dw, _ = self.chart.local(R1.T @ (p2 - p1), R)
        C1 = np.zeros((6, 6))
        C = self.C
        C1[:3, :3], C1[:3, 3:] = R @ C[:3, :3] @ R.T, R @ C[:3, 3:] @ R.T
        C1[3:, :3], C1[3:, 3:] = R @ C[3:, :3] @ R.T, R @ C[3:, 3:] @ R.T
        return np.hstack([Dp, Dw]), C1

    def parts(self, R1, p1, R2, p2) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """(K_c, W, C_1) at the features' poses: W (6 x k) the wrench basis in f1's axes, C_1 the
        mount's compliance there (both None for a 'coords' block)."""
        if self.constant:
            return self.K, None, None
        G, C1 = self.chart_compliance(R1, p1, R2, p2)
        W = G[self.sel].T
        Kc = np.linalg.inv(W.T @ C1 @ W)
        return 0.5 * (Kc + Kc.T), W, C1

    def stiffness(self, R1, p1, R2, p2) -> np.ndarray:
        """[k x k] K_c: F = K_c pen."""
        return self.parts(R1, p1, R2, p2)[0]

    def deformation(self, F: np.ndarray, R1, p1, R2, p2) -> np.ndarray:
        """The mount's deformation under the contact wrench F (this constraint's rows, [N, N m]):
        'f2': (dx dy dz [m], rx ry rz [rad]) in f2's axes, of the real tool from the undeformed one;
        'coords': the k coordinates' -sign K_c^-1 F."""
        Kc, W, C1 = self.parts(R1, p1, R2, p2)
        if W is None:
            return -self.sign * np.linalg.solve(Kc, F)
        d1 = -self.sign * (C1 @ (W @ F))
        R = R1.T @ R2
        return np.concatenate([R.T @ d1[:3], R.T @ d1[3:]])


class ModalRows:
    """The rows of the geometric constraints on a compliant contact's free coordinates, made the real
    tool's (the modal decoupling of De Schutter et al. 1997; the paper's footnote 5).

    A geometric constraint between the same features, on the same chart, whose coordinates the contact
    leaves free (``x, y, alpha`` beside a contact on ``z, beta, gamma``) names f2, the real tool. In
    contact (the undeformed tool pressed in along the normal, its force pushing) the real tool is the
    undeformed one moved by the mount's deformation, whose free part follows the constrained one,

        z_f,real = z_f - P z_c,    J_f,real = J_f - P J_c,    P = C_z[f, c] C_z[c, c]^-1,   C_z = G C_1 G^T

    (the chart's compliance C_z: the mount's in the chart's coordinates; z_c - offset with the model's
    contact at 0): the rows control where the tool really is, and a flange motion along them moves
    it without changing the force (the flange twists T of the free modes and K^-1 W of the force
    modes are K-orthogonal). Out of contact P = 0. P's own change with the pose is left out of J, as
    K_c's is of the force rows. Mounts given as a block in the coordinates have no free modes."""

    def __init__(self, task):
        self.items = []
        for c in task.constraints:
            if c.mount is None or c.mount.constant:
                continue
            for g in task.constraints:
                if g.kind == "geometric" and (g.f1, g.f2) == (c.f1, c.f2) and g.chart is c.chart \
                        and not set(int(i) for i in g.sel) & set(int(i) for i in c.sel):
                    self.items.append((c, g))

    def __bool__(self) -> bool:
        return bool(self.items)

    def apply(self, z: np.ndarray, J: np.ndarray, R, p) -> None:
        """Make the free rows the real tool's, in place (after the charts' rows are evaluated)."""
        for c, g in self.items:
            m = c.mount
            zc = z[c.rows]
            pen = m.sign * zc
            if pen[0] <= 0.0:
                continue
            R1, p1, R2, p2 = R[c.f1], p[c.f1], R[c.f2], p[c.f2]
            G, C1 = m.chart_compliance(R1, p1, R2, p2)
            Cz = G @ C1 @ G.T
            cs, fs = np.asarray(c.sel, dtype=int), np.asarray(g.sel, dtype=int)
            Ccc = Cz[np.ix_(cs, cs)]
            if (np.linalg.solve(Ccc, pen))[0] <= 0.0:  # K_c pen: the contact would pull: not pressed
                continue
            P = np.linalg.solve(Ccc, Cz[np.ix_(cs, fs)]).T  # C_fc C_cc^-1 (C_cc symmetric)
            z[g.rows] -= P @ zc
            J[g.rows] -= P @ J[c.rows]


__all__ = ["ModalRows", "Mount"]
