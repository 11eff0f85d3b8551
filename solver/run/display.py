"""What a viewer draws of sensing and estimation, computed by the core (the
GUI never recomputes it): object poses in the modelled, estimated and real
worlds, the 3-sigma ellipsoid of an estimated position, and the beams of
distance sensors.

The ellipsoid of uncertainty U on object j: its translation coordinates
chi_t (a subset of x y z, in j's modelled axes R_A) have covariance
P_t; in world axes the position of j's origin has covariance

    Sigma = R_A S P_t S^T R_A^T     (S: 3 x k, the columns of the estimated axes)

and the ellipsoid {x : (x - c)^T Sigma^+ (x - c) <= 9} has the
eigenvectors of Sigma as axes and 3 sqrt(eigenvalues) as semi-axes [m]
(0 along axes that are not estimated).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sensing.scene import SceneGeometry
from ..spec.sensing import POSE_COORDS


@dataclass
class ObjectPose:
    name: str
    R: np.ndarray
    p: np.ndarray
    radius: float | None
    """the shape's radius in this world (cylinders, spheres), else None"""


@dataclass
class Ellipsoid:
    uncertainty: str
    center: np.ndarray
    """[m] world position of the object's estimated origin"""
    axes: np.ndarray
    """3 x 3, columns: the principal directions (world)"""
    radii: np.ndarray
    """[m] 3 sigma along each column of ``axes``"""


def object_poses(sim, world: str = "estimate") -> dict[str, ObjectPose]:
    """World pose of every object in ``world``: 'model', 'estimate' (what the
    controller uses) or 'truth' (the simulated real world), at the
    simulation's current configuration."""
    if world not in ("model", "estimate", "truth"):
        raise ValueError(f"world is 'model', 'estimate' or 'truth', not {world!r}")
    system = sim.sensing
    kin = sim.kin
    names = [o.name for o in sim.task.spec.objects]
    if system is None or system.scene is None:  # no sensing: every world is the model
        scene = SceneGeometry(sim.task)
        return {n: ObjectPose(n, *scene.model_object_pose(j, kin.data), getattr(scene.objects[j].shape, "radius", None))
                for j, n in enumerate(names)}
    scene = system.scene
    if world == "model":
        view = None
    elif world == "truth":  # the plant's world (a plant that simulates none: the model's)
        real = getattr(sim.plant, "world", None)
        view = real.real_view(kin, sim.t) if real is not None and real.scene is not None else None
    else:
        view = system.estimated_view(kin)
    out = {}
    for j, n in enumerate(names):
        if view is None:
            R, p = scene.model_object_pose(j, kin.data)
            shape = scene.objects[j].shape
        else:
            R, p = view.object_pose(j)
            shape = view.shape(j)
        out[n] = ObjectPose(n, np.array(R), np.array(p), getattr(shape, "radius", None))
    return out


def estimate_ellipsoids(sim) -> list[Ellipsoid]:
    """The 3-sigma ellipsoid of every estimated position (uncertainties with x, y or z)."""
    system = sim.sensing
    if system is None:
        return []
    out = []
    for e in system.estimators:
        P = e.P
        g = e.geometry(e.x)
        for u in e.uncertainties:
            trans = [(k, POSE_COORDS.index(c)) for k, c in enumerate(u.coords) if c in ("x", "y", "z")]
            if not trans:
                continue
            idx = [u.state_pos[k] for k, _ in trans]
            S = np.zeros((3, len(trans)))
            for i, (_, axis) in enumerate(trans):
                S[axis, i] = 1.0
            RA = g.disp.A[u.object][0]
            Sigma = RA @ S @ P[np.ix_(idx, idx)] @ S.T @ RA.T
            w, V = np.linalg.eigh(0.5 * (Sigma + Sigma.T))
            out.append(Ellipsoid(u.name, np.array(g.disp.B[u.object][1]), V, 3.0 * np.sqrt(np.maximum(w, 0.0))))
    return out


def sensor_rays(sim) -> dict[str, tuple[np.ndarray, np.ndarray, bool]]:
    """Per distance sensor: (origin, end, hit) of its real beam at the last
    tick; end is the hit point, or max_range along the beam when nothing was hit."""
    system = sim.sensing  # the plant writes the real beams into the record the controller keeps
    if system is None or system.record is None:
        return {}
    return dict(system.record.rays)


__all__ = ["CollisionSegment", "Ellipsoid", "ObjectPose", "collision_segments", "estimate_ellipsoids", "object_poses",
           "sensor_rays"]


@dataclass
class CollisionSegment:
    """The closest points of one collision constraint's nearest pair, as its last tick saw them."""

    constraint: str
    a: np.ndarray
    """[m] world witness point on the first body"""
    b: np.ndarray
    """[m] world witness point on the second body"""
    distance: float
    """[m] the pair's distance d (negative: penetration)"""
    d_safe: float
    d_influence: float


def collision_segments(sim) -> list[CollisionSegment]:
    """Per collision constraint with a pair within its d_influence at the last tick: the segment between
    the witness points of its nearest pair (the row the velocity damper bounds hardest). Constraints
    whose pairs are all beyond d_influence have no segment (their rows are free)."""
    dist = getattr(sim.kin, "collision", None)
    cc = getattr(sim.task, "collision", None)
    if dist is None or cc is None:
        return []
    out = []
    for g in cc.groups:
        rows = np.arange(g.rows.start, g.rows.stop)
        held = rows[dist.pair_of_row[rows] >= 0]
        if not len(held):
            continue
        # the witness row of the nearest pair: its segment is the shortest (a face's support rows are longer)
        seg = dist.witness[held, 1] - dist.witness[held, 0]
        k = int(held[int(np.argmin(np.einsum("ij,ij->i", seg, seg)))])
        wa, wb = dist.witness[k]
        out.append(CollisionSegment(sim.task.constraints[g.constraint].name, wa.copy(), wb.copy(),
                                    float(dist.d_pairs[dist.pair_of_row[k]]), g.d_safe, g.d_influence))
    return out
