"""Ray casting against the shapes of task objects, in the object's frame.

A ray x(t) = o + t u (|u| = 1, t >= 0 [m]) against a shape returns the
first hit ``t`` (inf: none), the outward unit normal ``n`` there and
``radial`` = d(surface displacement along n)/d(radius) (1 on the side of a
cylinder and on a sphere, 0 elsewhere): what the distance sensor's
Jacobian needs (see :mod:`.distance`). If the ray starts inside a solid,
the hit is where it leaves it.

Shapes (:mod:`taskspec.solver.spec.task`): box (edge lengths, centred), plane
(z = 0 of the object, infinite: its size is only for drawing), cylinder
(axis z, centred, with caps), sphere, mesh (triangles of a file under
assets/, Moller-Trumbore over all triangles at once).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..spec.assets import asset_file

Hit = tuple[float, np.ndarray, float]
MISS: Hit = (math.inf, np.zeros(3), 0.0)
_EPS = 1e-12


class RayShape:
    """A shape that rays can hit (cylinders and spheres also have ``radius``)."""

    def intersect(self, o: np.ndarray, u: np.ndarray) -> Hit:
        raise NotImplementedError

    def with_radius(self, radius: float) -> RayShape:
        raise TypeError(f"a {type(self).__name__} has no radius")


@dataclass
class BoxShape(RayShape):
    size: np.ndarray

    def intersect(self, o, u):
        h = 0.5 * np.asarray(self.size, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / u
            t1 = (-h - o) * inv
            t2 = (h - o) * inv
        t1 = np.where(np.isnan(t1), -math.inf, t1)  # u_i = 0 and o_i on a face: treat as inside the slab
        t2 = np.where(np.isnan(t2), math.inf, t2)
        tmin, tmax = np.minimum(t1, t2), np.maximum(t1, t2)
        outside = np.abs(o) > h
        for i in range(3):
            if u[i] == 0.0 and outside[i]:
                return MISS
        t_near, t_far = float(tmin.max()), float(tmax.min())
        if t_near > t_far or t_far < 0.0:
            return MISS
        if t_near >= 0.0:
            axis = int(np.argmax(tmin))
            n = np.zeros(3)
            n[axis] = -math.copysign(1.0, u[axis])
            return t_near, n, 0.0
        axis = int(np.argmin(tmax))  # inside: the exit face
        n = np.zeros(3)
        n[axis] = math.copysign(1.0, u[axis])
        return t_far, n, 0.0


@dataclass
class PlaneShape(RayShape):
    def intersect(self, o, u):
        if abs(u[2]) < _EPS:
            return MISS
        t = -o[2] / u[2]
        if t < 0.0:
            return MISS
        return float(t), np.array([0.0, 0.0, 1.0 if o[2] >= 0.0 else -1.0]), 0.0


@dataclass
class SphereShape(RayShape):
    radius: float

    def with_radius(self, radius):
        return SphereShape(radius)

    def intersect(self, o, u):
        b = float(o @ u)
        c = float(o @ o) - self.radius * self.radius
        disc = b * b - c
        if disc < 0.0:
            return MISS
        s = math.sqrt(disc)
        t = -b - s if -b - s >= 0.0 else -b + s
        if t < 0.0:
            return MISS
        x = o + t * u
        return t, x / self.radius, 1.0


@dataclass
class CylinderShape(RayShape):
    radius: float
    length: float

    def with_radius(self, radius):
        return CylinderShape(radius, self.length)

    def intersect(self, o, u):
        r, hl = self.radius, 0.5 * self.length
        best: Hit = MISS
        a = u[0] * u[0] + u[1] * u[1]
        if a > _EPS:  # the side
            b = o[0] * u[0] + o[1] * u[1]
            c = o[0] * o[0] + o[1] * o[1] - r * r
            disc = b * b - a * c
            if disc >= 0.0:
                s = math.sqrt(disc)
                for t in ((-b - s) / a, (-b + s) / a):
                    if 0.0 <= t < best[0] and abs(o[2] + t * u[2]) <= hl:
                        x = o + t * u
                        best = (t, np.array([x[0] / r, x[1] / r, 0.0]), 1.0)
                        break
        if abs(u[2]) > _EPS:  # the caps
            for zc in (-hl, hl):
                t = (zc - o[2]) / u[2]
                if 0.0 <= t < best[0]:
                    x = o + t * u
                    if x[0] * x[0] + x[1] * x[1] <= r * r:
                        best = (t, np.array([0.0, 0.0, math.copysign(1.0, zc)]), 0.0)
        return best


class MeshShape(RayShape):
    """Triangles (F x 3 x 3 vertices) with outward face normals."""

    def __init__(self, triangles: np.ndarray, normals: np.ndarray):
        self.v0 = np.ascontiguousarray(triangles[:, 0])
        self.e1 = np.ascontiguousarray(triangles[:, 1] - triangles[:, 0])
        self.e2 = np.ascontiguousarray(triangles[:, 2] - triangles[:, 0])
        self.normals = normals

    @classmethod
    def load(cls, path, scale: float = 1.0) -> MeshShape:
        import trimesh

        mesh = trimesh.load(str(path), force="mesh")
        return cls(np.asarray(mesh.triangles, dtype=float) * scale, np.asarray(mesh.face_normals, dtype=float))

    def intersect(self, o, u):
        p = np.cross(u, self.e2)
        det = np.einsum("ij,ij->i", self.e1, p)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - self.v0
        bu = np.einsum("ij,ij->i", s, p) * inv
        qv = np.cross(s, self.e1)
        bv = (qv @ u) * inv
        t = np.einsum("ij,ij->i", self.e2, qv) * inv
        hit = ok & (bu >= 0.0) & (bv >= 0.0) & (bu + bv <= 1.0) & (t >= 0.0)
        if not hit.any():
            return MISS
        idx = np.nonzero(hit)[0]
        k = idx[np.argmin(t[idx])]
        return float(t[k]), self.normals[k].copy(), 0.0


def compile_shape(shape, folder=None) -> RayShape | None:
    """The ray-castable form of a spec shape (None: no shape); a mesh from its
    file, looked up like every file a task names (``spec.assets.asset_file``:
    ``folder``, the task file's, first; then TASKSPEC_ROBOT_PATH, assets/)."""
    if shape is None:
        return None
    if shape.type == "box":
        return BoxShape(np.array(shape.size, dtype=float))
    if shape.type == "plane":
        return PlaneShape()
    if shape.type == "cylinder":
        return CylinderShape(shape.radius, shape.length)
    if shape.type == "sphere":
        return SphereShape(shape.radius)
    if shape.type == "mesh":
        return MeshShape.load(asset_file(shape.file, "mesh", folder), shape.scale)
    raise ValueError(f"unknown shape type {shape.type!r}")


def cast_world(shape: RayShape, R: np.ndarray, p: np.ndarray, o: np.ndarray, u: np.ndarray) -> Hit:
    """Hit of the world ray (o, u) on ``shape`` placed at (R, p); the normal in world axes."""
    t, n, radial = shape.intersect(R.T @ (o - p), R.T @ u)
    if t == math.inf:
        return MISS
    return t, R @ n, radial


__all__ = ["BoxShape", "CylinderShape", "Hit", "MISS", "MeshShape", "PlaneShape", "RayShape", "SphereShape",
           "cast_world", "compile_shape"]
