"""The rows of collision constraints: distances of geometry pairs and their Jacobians, once per tick.

After ``computeJointJacobians`` (the kinematics stage's one call), per tick:

1. broad phase, batched: every geometry's bounding sphere in the world (its joint's placement), and
   for every pair the lower bound ``|c_a - c_b| - r_a - r_b`` on its distance; a pair whose bound is
   at or above its constraint's ``d_influence`` costs nothing more;
2. coal's distance (GJK/EPA on the convex geometry; ``coal.distance``, stateless), one call per
   remaining pair: d, the witness points w_a, w_b (world) and the normal n (w_b - w_a = d n);
3. per constraint, its ``rows`` closest pairs within d_influence become its rows; spare rows go to
   the witness points of the last tick of those pairs, where they moved on their bodies (a polytope's
   face turning against a face: one witness per pair would let the face turn in about it), with the
   value n^T (w_b - w_a) at those material points (>= d, n being the separating direction); every row's
   Jacobian comes from the twist closure at its points

       J_d = n^T (J_p(w_b) - J_p(w_a)),   J_p(w) = J_lin - [w]x J_ang   (the joint's WORLD Jacobian)

   i.e. ``[n, w x n] J_world`` on the joint's support, for every row in one product.

A row without a pair within d_influence has z = d_influence and J = 0 (and no bound: the law leaves
it free). ``pair_of_row`` says which pair each row holds (-1: none), ``witness`` its points.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from ..compile.collision import CompiledCollision


class CollisionDistances:
    """The collision rows of a compiled task (see the module docstring)."""

    def __init__(self, model: pin.Model, cc: CompiledCollision, n_rows: int):
        self.model = model
        self.cc = cc
        self.gm = cc.geometry
        self._geo = [o.geometry for o in self.gm.geometryObjects]
        self._Rg = np.array([o.placement.rotation for o in self.gm.geometryObjects]).reshape(-1, 3, 3)
        self._pg = np.array([o.placement.translation for o in self.gm.geometryObjects]).reshape(-1, 3)
        """each geometry's placement in its joint's frame"""
        self._req = coal.DistanceRequest()
        """one request for every query: coal's default initial guess, no cached guess (each query is a
        function of the two placements alone: pinocchio's GeometryData keeps GJK's guesses and support
        hints from query to query, and a distance then depends on the queries before it, ~1e-10)"""
        self._al, self._bl = cc.pair_a.tolist(), cc.pair_b.tolist()
        used = sorted(set(int(j) for j in cc.joint))
        self._joints = used
        slot = {j: k for k, j in enumerate(used)}
        self._gslot = np.array([slot[int(j)] for j in cc.joint], dtype=int)
        self._H = np.zeros((len(used), 4, 4))
        self._Rj = self._H[:, :3, :3]
        self._pj = self._H[:, :3, 3]
        """the joints' placements (views of their homogeneous matrices)"""
        self._a, self._b = cc.pair_a, cc.pair_b
        self._ja, self._jb = cc.joint[cc.pair_a], cc.joint[cc.pair_b]
        self._jslot = {j: k for k, j in enumerate(used)}
        self._vertices = cc.vertices
        self._infl = np.zeros(cc.n_pairs)
        for g in cc.groups:
            self._infl[g.pairs] = g.d_influence
        self._rad = cc.radius[cc.pair_a] + cc.radius[cc.pair_b]
        nv = model.nv
        support = np.zeros((model.njoints, nv))
        for j in range(1, model.njoints):
            for s in model.supports[j]:
                if s > 0:
                    jm = model.joints[s]
                    support[j, jm.idx_v: jm.idx_v + jm.nv] = 1.0
        self._support = support
        self.rows = np.concatenate([np.arange(g.rows.start, g.rows.stop) for g in cc.groups]) \
            if cc.groups else np.zeros(0, dtype=int)
        self.pair_of_row = np.full(n_rows, -1, dtype=int)
        """per task row: the pair it holds this tick (-1: none, or not a collision row)"""
        self.witness = np.zeros((n_rows, 2, 3))
        """per task row: the witness points w_a, w_b [m, world] of its pair"""
        self.recalled = np.zeros(n_rows, dtype=bool)
        """per task row: it holds last tick's witness points of its pair (not this tick's closest points)"""
        self.d_pairs = np.full(cc.n_pairs, np.inf)
        """every pair's distance at the last update (inf: the broad phase left it out: >= d_influence)"""
        self.n_exact = 0
        """pairs that got an exact distance at the last update"""

    def _support_points(self, k: int, wa, wb, n, d: float, budget: int) -> list:
        """Up to ``budget`` (point on a, point on b, value) rows for the vertices of a face of one body that
        lies against the other (within SUPPORT_BAND of the separating plane, spread over the face, away
        from the witness point): their value d + (n.w_a - n.v) >= d. One witness per pair would let such a
        face turn into the other body about it (d, a minimum over the vertices, has a kink there)."""
        if budget <= 0:
            return []
        out = []
        for side in (0, 1):
            g = self._a[k] if side == 0 else self._b[k]
            V = self._vertices[g]
            if V is None or self.cc.joint[g] == 0:  # round, or fixed in the world: its points all move alike
                continue
            slot = self._jslot[self.cc.joint[g]]
            Vw = V @ self._Rj[slot].T + self._pj[slot]
            w = wa if side == 0 else wb
            gap = (Vw @ n - w @ n) * (1.0 if side == 0 else -1.0)  # <= 0: how far behind the witness point
            near = np.flatnonzero(gap > -SUPPORT_BAND)
            if len(near) < 2:
                continue
            P = Vw[near]
            D = P - w
            dist = np.einsum("ij,ij->i", D, D)  # squared distances to the witness point, then to the chosen
            chosen = []
            while len(chosen) < budget - len(out):
                i = int(np.argmax(dist))
                if dist[i] < 1e-4:  # the rest lies within 1 cm of the witness point or a chosen one
                    break
                chosen.append(i)
                D = P - P[i]
                np.minimum(dist, np.einsum("ij,ij->i", D, D), out=dist)
            for i in chosen:
                v, value = P[i], d - gap[near[i]]  # n.(w_b - v) on a, n.(v - w_a) on b
                out.append((v, wb, value) if side == 0 else (wa, v, value))
            if len(out) >= budget:
                break
        return out

    def update(self, data: pin.Data, z: np.ndarray, J: np.ndarray) -> None:
        """Fill the collision rows of z and J (kinematics at data: after computeJointJacobians)."""
        oMi, Rj, pj = data.oMi, self._Rj, self._pj
        self._H[...] = [oMi[j].homogeneous for j in self._joints]  # one conversion per joint (the cheapest read)
        s = self._gslot
        cw = np.einsum("gij,gj->gi", Rj[s], self.cc.center) + pj[s]
        D = cw[self._a] - cw[self._b]
        lb = np.sqrt(np.einsum("ij,ij->i", D, D)) - self._rad
        cand = np.flatnonzero(lb < self._infl)
        d_pairs = self.d_pairs
        d_pairs.fill(np.inf)
        self.n_exact = len(cand)
        pair_of_row = self.pair_of_row
        results = {}
        if len(cand):
            gs = np.unique(np.concatenate((self._a[cand], self._b[cand])))
            sl = s[gs]
            Rw = np.matmul(Rj[sl], self._Rg[gs])
            pw = np.einsum("nij,nj->ni", Rj[sl], self._pg[gs]) + pj[sl]
            T3 = coal.Transform3s
            tf = {g: T3(Rw[i], pw[i]) for i, g in enumerate(gs.tolist())}
            geo, req, dist, DR, A, B = self._geo, self._req, coal.distance, coal.DistanceResult, self._al, self._bl
            res = []
            for k in cand.tolist():  # coal's free function: a solver of its own per query (no state kept)
                a, b, r = A[k], B[k], DR()
                dist(geo[a], tf[a], geo[b], tf[b], req, r)
                res.append(r)
            d_pairs[cand] = [r.min_distance for r in res]
            results = dict(zip(cand.tolist(), res))
        picked = []
        """(row, pair, w_a, w_b, n, value) of every row held this tick"""
        for g in self.cc.groups:
            z[g.rows] = g.d_influence
            pair_of_row[g.rows] = -1
            self.recalled[g.rows] = False
            dg = d_pairs[g.pairs]
            inside = np.flatnonzero(dg < g.d_influence)
            if not len(inside):
                continue
            n_rows = g.rows.stop - g.rows.start
            order = (inside[np.argsort(dg[inside], kind="stable")][:n_rows] + g.pairs.start).tolist()
            row = g.rows.start
            for k in order:
                if row >= g.rows.stop:
                    break
                res = results[k]
                wa, wb, n = res.getNearestPoint1(), res.getNearestPoint2(), np.asarray(res.normal)
                d = res.min_distance
                picked.append((row, k, wa, wb, n, d))
                row += 1
                budget = min(SUPPORT_ROWS, g.rows.stop - row) if d < g.d_safe + SUPPORT_NEAR else 0
                for va, vb, value in self._support_points(k, wa, wb, n, d, budget):
                    picked.append((row, k, va, vb, n, value))
                    self.recalled[row] = True
                    row += 1
        if self.rows.size:
            J[self.rows] = 0.0
        if not picked:
            return
        rows = [p[0] for p in picked]
        pairs = [p[1] for p in picked]
        wa = np.array([p[2] for p in picked])
        wb = np.array([p[3] for p in picked])
        n = np.array([p[4] for p in picked])
        z[rows] = [p[5] for p in picked]
        pair_of_row[rows] = pairs
        self.witness[rows, 0] = wa
        self.witness[rows, 1] = wb
        J6 = data.J
        rows_b = np.hstack((n, _cross(wb, n))) @ J6
        rows_a = np.hstack((n, _cross(wa, n))) @ J6
        J[rows] = rows_b * self._support[self._jb[pairs]] - rows_a * self._support[self._ja[pairs]]


_I1, _I2 = [1, 2, 0], [2, 0, 1]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (n, 3) arrays (np.cross costs several times more at these sizes)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


SUPPORT_ROWS = 3
"""rows a pair may add for the vertices of a face that lies against the other body (after its own)"""

SUPPORT_NEAR = 0.03
"""[m] a pair adds support rows only this close to d_safe (further away a turning face has time to show
in its own witness points)"""

SUPPORT_BAND = 0.005
"""[m] a vertex this close to a pair's separating plane (beside the witness point) is a support point"""


__all__ = ["CollisionDistances"]
