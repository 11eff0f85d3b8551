"""Force constraints as real compliance (paper VI: the compliance sits in the
contact points, F = k z): every force row's surface is a rigid body of its
own, mounted on a spring of the row's real stiffness k (N/m) at f1, and
touched rigidly by a small sphere (the probe, radius rho) at f2.

Where the surface is, in f1, follows the row's coordinate and the contact
law of the kinematic plant, F = k max(0, sign (z - offset)):

====================================  =========================  ===================  =============
coordinate                            surface                    spring               sign
====================================  =========================  ===================  =============
pose x / y / z, distance ``plane``,   the plane z_k = offset     along its normal     either side
cylindrical ``z``
distance ``point``, spherical ``r``   a sphere of radius offset  x, y, z (isotropic)  -1 (inside)
distance ``line``, cylindrical ``r``  a cylinder of radius       x, y                 -1 (inside)
                                      offset about f1's z
====================================  =========================  ===================  =============

Each surface is drawn back by the probe's radius so that the probe touches
it exactly at z = offset; the spring is then the only compliance in the
contact, and a deflection z of the surface carries F = k z (checked
statically in the tests). An ``opening`` (a hole in a plate) is a real hole
of radius (opening radius + rho), so the probe falls in where the kinematic
plant's force vanishes. The spring's damping is c = 2 zeta sqrt(k m).
Surfaces touch only their own probe (explicit contact pairs), as the
kinematic plant's contacts are those of the features alone; the friction of
a pair is the larger of the two objects' ``friction`` (MuJoCo's own rule).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ...compile.task import CompiledTask
from ...spec.errors import Issue, TaskError
from .robots import quat_wxyz

GROUP_SURFACE, GROUP_PROBE = 3, 4
THICKNESS = 0.04
"""[m] of a flat surface (the probe cannot cross it in one step)"""
CONTACT_SOLIMP = (0.9, 0.95, 1e-3, 0.5, 2.0)
"""MuJoCo's default contact impedance: a probe resting on its surface stays in contact (a rigid one, penetrating
1e-8 m, opens at every micrometre of servo jitter and chatters)"""
HOLE_SECTORS = 32
"""convex pieces around an opening (a multiple of 8: the square's corners are sector boundaries)"""

_PLANE = {("pose", "x"): 0, ("pose", "y"): 1, ("pose", "z"): 2, ("distance", "plane"): 2, ("cylindrical", "z"): 2}
_SPHERE = {("distance", "point"), ("spherical", "r")}
_CYLINDER = {("distance", "line"), ("cylindrical", "r")}


@dataclass
class SurfaceRow:
    """One force row's spring-mounted surface and its probe."""

    row: int
    """the force row (index into F)"""
    constraint: str
    body: str
    geoms: list[str]
    probe: str
    joints: list[str]
    """the spring joints (qpos 0: undeflected)"""


def _where(task: CompiledTask, c, path: str) -> None:
    f1, f2 = task.features[c.f1], task.features[c.f2]
    if f1.joint != 0 or f1.com_root is not None:
        raise TaskError([Issue(f"{path}.f1", f"force constraint '{c.name}': on the MuJoCo plant the contacted surface "
                                             f"(f1 '{f1.name}') must be fixed in the world")])
    if f2.joint == 0 or f2.com_root is not None:
        raise TaskError([Issue(f"{path}.f2", f"force constraint '{c.name}': on the MuJoCo plant f2 ('{f2.name}') must "
                                             "be carried by a robot")])


def _box_piece(body, name: str, half, centre, **kw) -> str:
    body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=centre, **kw)
    return name


def _holed_plate(spec, body, name: str, L: float, zc: float, hole: tuple[float, float, float], **kw) -> list[str]:
    """A plate [x_o +- L] x [y_o +- L] x [zc +- T/2] with a hole of radius r (its polygon circumscribes the circle)
    around (x_o, y_o): four boxes around a square of half-size s, and HOLE_SECTORS convex prisms between the
    square and the hole."""
    xo, yo, r = hole
    s = max(2.0 * r, r + 0.01)
    h = THICKNESS / 2
    names = [
        _box_piece(body, f"{name}#n", ((L), (L - s) / 2, h), (xo, yo + (s + L) / 2, zc), **kw),
        _box_piece(body, f"{name}#s", ((L), (L - s) / 2, h), (xo, yo - (s + L) / 2, zc), **kw),
        _box_piece(body, f"{name}#e", ((L - s) / 2, s, h), (xo + (s + L) / 2, yo, zc), **kw),
        _box_piece(body, f"{name}#w", ((L - s) / 2, s, h), (xo - (s + L) / 2, yo, zc), **kw),
    ]
    n = HOLE_SECTORS
    ri = r / math.cos(math.pi / n)
    for i in range(n):
        pts = []
        for a in (2 * math.pi * i / n, 2 * math.pi * (i + 1) / n):
            c, sn = math.cos(a), math.sin(a)
            pts.append((ri * c, ri * sn))
            k = s / max(abs(c), abs(sn))
            pts.append((k * c, k * sn))
        verts = [(xo + x, yo + y, zc + dz) for x, y in pts for dz in (-h, h)]
        mesh = f"{name}#hole{i}"
        spec.add_mesh(name=mesh, uservert=np.asarray(verts, dtype=float).reshape(-1).tolist())
        body.add_geom(name=mesh, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh, **kw)
        names.append(mesh)
    return names


def _undamped(task: CompiledTask, c, path: str) -> None:
    """Refuse a damped contact (F = k z + c zdot, ``force.damping`` or ``simulation.contacts.<name>.damping``):
    the surface springs here have their own damping ratio (plant.surface_damping)."""
    if c.damping_real is None or not np.any(c.damping_real > 0):
        return
    sim = task.spec.simulation.contacts.get(c.name)
    raise TaskError([Issue(f"simulation.contacts.{c.name}.damping" if sim and sim.damping else f"{path}.force.damping",
                           f"force constraint '{c.name}': a damped contact (F = k z + c zdot) is simulated by the "
                           "kinematic plant only; the MuJoCo plant's surface spring has its own damping ratio "
                           "(plant.surface_damping)")])


def add_surfaces(spec: mujoco.MjSpec, task: CompiledTask, bodies: dict, real_f1: dict, settings, friction
                 ) -> list[SurfaceRow]:
    """Every force row's surface body, spring, geometry, probe and contact pair (see the module docstring).
    ``real_f1``: feature index -> (R, p) its real pose in the world; ``friction(c)``: the pair's coefficient.
    TaskError names a force constraint whose coordinate has no surface here."""
    rho, L, m = settings.probe_radius, settings.surface_extent, settings.surface_mass
    out = []
    names = {c.name: i for i, c in enumerate(task.spec.constraints)}
    for c in task.constraints:
        if c.force_slice is None or c.mount is not None:  # a compliant contact: a rigid face, a mount (.mounts)
            continue
        path = f"constraints[{names[c.name]}]"
        _where(task, c, path)
        _undamped(task, c, path)
        R1, p1 = real_f1[c.f1]
        f2 = task.features[c.f2]
        mu = friction(c)
        for j, (frow, sel) in enumerate(zip(range(c.force_slice.start, c.force_slice.stop), c.sel)):
            coord = c.chart.coords[int(sel)]
            key = (c.chart.name, coord)
            sign, k = float(c.sign[j]), float(c.k_real[j])
            base = f"surface:{c.name}:{coord}"
            body = spec.worldbody.add_body(name=base, pos=p1, quat=quat_wxyz(R1))
            body.explicitinertial = True
            body.mass, body.ipos = m, (0.0, 0.0, 0.0)
            body.fullinertia = [m * 1e-3, m * 1e-3, m * 1e-3, 0.0, 0.0, 0.0]
            body.gravcomp = 1.0  # the spring's rest length carries the surface's weight: F = k z from z = 0
            damping = 2.0 * settings.surface_damping * math.sqrt(k * m)
            kw = dict(group=GROUP_SURFACE, contype=0, conaffinity=0, rgba=(0.5, 0.6, 0.8, 0.6))
            if key in _PLANE:
                axis = _PLANE[key]
                axes = [tuple(float(i == axis) for i in range(3))]
                face = c.offset + sign * rho
                centre = np.zeros(3)
                centre[axis] = face + sign * THICKNESS / 2
                if c.opening is not None and axis == 2:
                    xo, yo, r = c.opening
                    geoms = _holed_plate(spec, body, base, L, float(centre[2]), (xo, yo, r + rho), **kw)
                else:
                    half = [L, L, L]
                    half[axis] = THICKNESS / 2
                    geoms = [_box_piece(body, base, half, centre, **kw)]
            elif key in _SPHERE or key in _CYLINDER:
                if sign > 0:
                    raise TaskError([Issue(f"{path}.force.sign", f"force constraint '{c.name}': a surface pushing "
                                                                 f"outward along '{coord}' (sign +1) has no rigid "
                                                                 "geometry on the MuJoCo plant")])
                radius = c.offset - rho
                if radius <= 0:
                    raise TaskError([Issue(f"{path}", f"force constraint '{c.name}': its surface radius "
                                                      f"(simulation.contacts offset {c.offset:g} m) must exceed the "
                                                      f"probe radius {rho:g} m on the MuJoCo plant")])
                if key in _SPHERE:
                    axes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]
                    body.add_geom(name=base, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(radius, 0, 0), **kw)
                else:
                    axes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]
                    body.add_geom(name=base, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=(radius, L, 0), **kw)
                geoms = [base]
            else:
                raise TaskError([Issue(f"{path}.coords[{j}]", f"force constraint '{c.name}': coordinate '{coord}' "
                                                              f"of the {c.chart.name} chart has no contact surface on "
                                                              "the MuJoCo plant (planes: pose x/y/z, distance plane, "
                                                              "cylindrical z; spheres: distance point, spherical r; "
                                                              "cylinders: distance line, cylindrical r)")])
            joints = []
            for a, axis in enumerate(axes):
                jn = f"{base}#spring{a}"
                body.add_joint(name=jn, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, stiffness=k, damping=damping)
                joints.append(jn)
            probe = f"probe:{c.name}:{coord}"
            bodies[f2.joint].add_geom(name=probe, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=(rho, 0, 0), pos=f2.p_off,
                                      group=GROUP_PROBE, contype=0, conaffinity=0, rgba=(0.9, 0.3, 0.2, 1.0))
            for g in geoms:
                spec.add_pair(name=f"{g}|{probe}", geomname1=g, geomname2=probe, condim=3,
                              friction=(mu, mu, 0.005, 1e-4, 1e-4), solref=(settings.contact_timeconst, 1.0),
                              solimp=CONTACT_SOLIMP)
            out.append(SurfaceRow(frow, c.name, base, geoms, probe, joints))
    return out


def settings_step(spec: mujoco.MjSpec) -> float:
    """The physics step of ``spec`` [s] (a contact's time constant is two of them: as stiff as MuJoCo allows)."""
    return float(spec.option.timestep)


__all__ = ["GROUP_PROBE", "GROUP_SURFACE", "SurfaceRow", "add_surfaces"]
