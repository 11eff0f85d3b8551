"""Collision constraints, compiled: which geometry pairs each one watches.

A collision constraint (kind ``collision``) keeps the distance between two *bodies* at or above
``d_safe``. A body is

    '<robot>'            every collision geometry of the robot (its URDF's ``<collision>`` elements)
    '<robot>/<link>'     the collision geometry of one link (its frame name in the task's model)
    '<object>'           a task object's shape (box, plane, cylinder, sphere, mesh)

f1 == f2 == '<robot>' is the robot's self-collision: every pair of its links but adjacent ones, the
ones on one joint and the ones its SRDF disables (``<disable_collisions>``). ``self_collision: true``
on a robot adds such a constraint, ``<robot>_self_collision`` (:func:`self_collision_constraints`).

The geometry is coal's (through Pinocchio's ``GeometryModel``): robot meshes are replaced by their
convex hulls (coal's GJK on a convex hull is a few microseconds; on the triangle soup a mesh-mesh
BVH query costs 10-100x that), planes are half-spaces (the side below the plane, -z of the object, is
solid), meshes of objects are convex hulls too. Each geometry gets a bounding sphere in its joint's
frame (coal's local AABB centre and radius): the broad phase of :mod:`taskspec.solver.control.distances`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from ..spec.assets import asset_file, task_folder
from ..spec.errors import Issue, TaskError, did_you_mean
from ..spec.task import CollisionSpec, ConstraintSpec, TaskSpec
from .charts import Chart
from .poses import pose_to_se3
from .robots import RobotSystem, resolve_source

SELF_COLLISION_ROWS = 8
"""rows of the constraint ``self_collision: true`` adds (the closest pairs held each tick)"""


class CollisionDistance(Chart):
    """The coordinate of a collision constraint's rows: the distance of a geometry pair [m]. Not a
    registered chart (its value needs the bodies' geometry, not two feature frames): the rows are
    filled by :class:`taskspec.solver.control.distances.CollisionDistances`."""

    name = "collision"
    coords = ("d",)
    descriptions = {"d": "d: distance between the closest geometry pair of the two bodies [m]"}

    def local(self, d, R):
        return np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3)), False


COLLISION_CHART = CollisionDistance()


def row_coords(n: int) -> list[str]:
    """The names of a collision constraint's rows: d (the closest pair), d_2, d_3, ..."""
    return ["d"] + [f"d_{i}" for i in range(2, n + 1)]


@dataclass
class CollisionGroup:
    """The pairs of one collision constraint: its rows, its pairs (a range of the pair arrays)."""

    constraint: int
    """index into the compiled task's constraints"""
    rows: slice
    pairs: slice
    d_safe: float
    d_influence: float


@dataclass
class CompiledCollision:
    """Every geometry pair of every collision constraint of a task."""

    geometry: pin.GeometryModel
    """the robots' convex geometry and the objects' shapes; its collision pairs are ``pair_a``, ``pair_b``"""
    pair_a: np.ndarray
    pair_b: np.ndarray
    joint: np.ndarray
    """parent joint of each geometry"""
    center: np.ndarray
    """(G, 3) bounding-sphere centre of each geometry in its joint's frame"""
    radius: np.ndarray
    groups: list[CollisionGroup] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    """each geometry's name (robots: '<robot>/<link>_<k>', objects: their name)"""
    vertices: list = field(default_factory=list)
    """each geometry's vertices (N, 3) in its joint's frame: a convex hull's points, a box's corners
    (None: a round or unbounded shape)"""

    @property
    def n_pairs(self) -> int:
        return len(self.pair_a)


def self_collision_constraints(spec: TaskSpec) -> list[ConstraintSpec]:
    """The collision constraint ``self_collision`` asks of each robot (priority 0), unless the task
    already has a constraint of that name."""
    taken = {c.name for c in spec.constraints}
    out = []
    for r in spec.robots:
        sc = r.self_collision
        if sc is False or f"{r.name}_self_collision" in taken:
            continue
        settings = sc if isinstance(sc, CollisionSpec) else CollisionSpec(rows=SELF_COLLISION_ROWS)
        out.append(ConstraintSpec(name=f"{r.name}_self_collision", kind="collision", f1=r.name, f2=r.name,
                                  coords=["d"], relation=">=", collision=settings))
    return out


_CONVEX: dict[int, tuple[pin.GeometryModel, list]] = {}
"""id of a robot system's collision model -> (that model, kept alive, and its objects made convex)"""


def _convex(obj: pin.GeometryObject) -> pin.GeometryObject:
    """A copy of a robot's geometry object whose mesh is its convex hull (primitives stay).

    The hull is qhull's on the mesh's vertices (:func:`_points_hull`), not the mesh's own
    ``buildConvexRepresentation``: that one keeps vertices which are not extreme (Talos's gripper
    links: 101 points, of which 67 span the hull), and coal's GJK, whose support function climbs
    from vertex to neighbouring vertex, can then stop at a wrong support point and report a distance
    millimetres too large (7 mm on a gripper pair of ``talos_self_collision.json``, coal 3.0.3: the
    controller let the pair come to 8.9 mm with d_safe 10 mm)."""
    o = obj.copy()
    g = o.geometry
    if isinstance(g, coal.BVHModelBase):
        o.geometry = _points_hull(np.asarray(g.vertices()))
    return o


def _robot_objects(system: RobotSystem) -> list[pin.GeometryObject]:
    gm = system.collision_model()
    hit = _CONVEX.get(id(gm))
    if hit is None or hit[0] is not gm:
        if len(_CONVEX) > 16:
            _CONVEX.clear()
        hit = _CONVEX[id(gm)] = (gm, [_convex(o) for o in gm.geometryObjects])
    return hit[1]


def _points_hull(points: np.ndarray) -> coal.ConvexBase:
    v = coal.StdVec_Vec3s()
    for x in np.asarray(points, dtype=float):
        v.append(x)
    return coal.Convex.convexHull(v, False, None)


def _shape_geometry(spec: TaskSpec, shape, path: str):
    t = shape.type
    if t == "box":
        return coal.Box(*[float(x) for x in shape.size])
    if t == "sphere":
        return coal.Sphere(float(shape.radius))
    if t == "cylinder":
        return coal.Cylinder(float(shape.radius), float(shape.length))
    if t == "plane":
        return coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    import_error = None
    try:
        import trimesh  # third-party, heavy: only for a mesh object (as the ray caster does)

        mesh = trimesh.load(str(asset_file(shape.file, "mesh", task_folder(spec))), force="mesh")
        return _points_hull(np.asarray(mesh.convex_hull.vertices) * float(shape.scale))
    except Exception as e:  # a mesh that does not load or has no volume
        import_error = e
    raise TaskError([Issue(f"{path}.shape.file", f"cannot build the collision geometry of '{shape.file}': "
                                                 f"{str(import_error)[:200]}")])


def _object_placements(spec: TaskSpec, model: pin.Model) -> dict[str, tuple[int, pin.SE3, int]]:
    """object name -> (parent joint, placement in it, index) for objects on the world, a robot frame or
    an object before them (objects on a robot's centre of mass are left out)."""
    out: dict[str, tuple[int, pin.SE3, int]] = {}
    for i, o in enumerate(spec.objects):
        if o.parent in out:
            j, M, _ = out[o.parent]
            out[o.name] = (j, M * pose_to_se3(o.pose), i)
        elif o.parent == "world":
            out[o.name] = (0, pose_to_se3(o.pose), i)
        elif model.existFrame(o.parent):
            f = model.frames[model.getFrameId(o.parent)]
            out[o.name] = (f.parentJoint, f.placement * pose_to_se3(o.pose), i)
    return out


class _Bodies:
    """The geometry objects of a task's collision constraints, added as they are named."""

    def __init__(self, spec: TaskSpec, system: RobotSystem, model: pin.Model):
        self.spec, self.system, self.model = spec, system, model
        self.geometry = pin.GeometryModel()
        self._robot_index: dict[int, int] = {}
        self._object_index: dict[str, int] = {}
        self._objects = None
        self._robot_objs = None
        self.link: list[str] = []
        """the frame name of each geometry's link ('' for an object)"""

    def _robot_objects(self):
        if self._robot_objs is None:
            self._robot_objs = _robot_objects(self.system)
        return self._robot_objs

    def _add(self, obj: pin.GeometryObject, link: str) -> int:
        k = self.geometry.addGeometryObject(obj)
        self.link.append(link)
        return k

    def robot_geoms(self, k: int) -> int:
        if k not in self._robot_index:
            o = self._robot_objects()[k]
            self._robot_index[k] = self._add(o, self.model.frames[o.parentFrame].name)
        return self._robot_index[k]

    def resolve(self, ref: str, path: str) -> list[int]:
        """The geometry indices of body ``ref`` (TaskError at ``path`` if it is none)."""
        spec, model = self.spec, self.model
        robots = {r.name for r in spec.robots}
        objects = {o.name: o for o in spec.objects}
        if ref in objects:
            if ref not in self._object_index:
                o = objects[ref]
                if self._objects is None:
                    self._objects = _object_placements(spec, model)
                if o.shape is None or ref not in self._objects:
                    why = "has no shape" if o.shape is None else "is on a centre of mass (no collision geometry there)"
                    raise TaskError([Issue(path, f"object '{ref}' {why}: a collision body is a robot, a robot link "
                                                 f"or an object with a shape")])
                j, M, i = self._objects[ref]
                geom = _shape_geometry(spec, o.shape, f"objects[{i}]")
                obj = pin.GeometryObject(ref, j, M, geom)
                self._object_index[ref] = self._add(obj, "")
            return [self._object_index[ref]]
        robot = ref.partition("/")[0]
        if robot not in robots:
            known = sorted(robots | set(objects))
            raise TaskError([Issue(path, f"'{ref}' is neither a robot, a robot link ('<robot>/<link>') nor an object "
                                         f"with a shape{did_you_mean(ref, known) or ' (known: ' + ', '.join(known) + ')'}")])
        objs = self._robot_objects()
        if ref == robot:
            ks = [k for k, o in enumerate(objs) if o.name.startswith(robot + "/")]
        else:
            ks = [k for k, o in enumerate(objs) if model.frames[o.parentFrame].name == ref]
            if not ks:
                links = sorted({model.frames[o.parentFrame].name for o in objs if o.name.startswith(robot + "/")})
                raise TaskError([Issue(path, f"'{ref}' is no link of '{robot}' with collision geometry"
                                             f"{did_you_mean(ref, links)}")])
        if not ks:
            raise TaskError([Issue(path, f"robot '{robot}' has no collision geometry")])
        return [self.robot_geoms(k) for k in ks]


def _disabled_pairs(spec: TaskSpec, robot: str) -> set[frozenset[str]]:
    """The link pairs the robot's SRDF disables (``<disable_collisions link1 link2>``), prefixed."""
    r = next(r for r in spec.robots if r.name == robot)
    try:
        _, srdf, _, _ = resolve_source(r.source)
    except TaskError:
        return set()
    if srdf is None or not srdf.is_file():
        return set()
    root = ET.parse(srdf).getroot()
    return {frozenset((f"{robot}/{e.get('link1')}", f"{robot}/{e.get('link2')}"))
            for e in root.iter("disable_collisions")}


def _adjacent(model: pin.Model, j1: int, j2: int) -> bool:
    return j1 == j2 or model.parents[j1] == j2 or model.parents[j2] == j1


def compile_collision(spec: TaskSpec, system: RobotSystem, model: pin.Model,
                      items: list[tuple[int, ConstraintSpec, slice, str]]) -> CompiledCollision:
    """The geometry pairs of the collision constraints ``items``: (compiled constraint index, its spec,
    its rows, its JSON path) each. TaskError names a body that is not there."""
    bodies = _Bodies(spec, system, model)
    pa: list[int] = []
    pb: list[int] = []
    groups = []
    issues = []
    for ci, c, rows, path in items:
        try:
            g1 = bodies.resolve(c.f1, f"{path}.f1")
            g2 = bodies.resolve(c.f2, f"{path}.f2")
        except TaskError as e:
            issues.extend(e.issues)
            continue
        geo = bodies.geometry.geometryObjects
        start = len(pa)
        if c.f1 == c.f2:  # a robot's self-collision
            disabled = _disabled_pairs(spec, c.f1) if "/" not in c.f1 else set()
            for x in range(len(g1)):
                for y in range(x + 1, len(g1)):
                    a, b = g1[x], g1[y]
                    if _adjacent(model, geo[a].parentJoint, geo[b].parentJoint) or \
                            frozenset((bodies.link[a], bodies.link[b])) in disabled:
                        continue
                    pa.append(a)
                    pb.append(b)
        else:
            for a in g1:
                for b in g2:
                    if geo[a].parentJoint != geo[b].parentJoint:  # on one joint: a constant distance
                        pa.append(a)
                        pb.append(b)
        if len(pa) == start:
            issues.append(Issue(f"{path}.f2", f"no geometry pair between '{c.f1}' and '{c.f2}' (one link, or every "
                                              f"pair disabled)"))
            continue
        s = c.collision or CollisionSpec()
        if s.d_safe >= s.d_influence:  # an explicit constraint's law said so already, at its own path
            issues.append(Issue(f"{path}.d_influence", f"must be above d_safe ({s.d_safe:g} m), got {s.d_influence:g} m"))
            continue
        groups.append(CollisionGroup(ci, rows, slice(start, len(pa)), s.d_safe, s.d_influence))
    if issues:
        raise TaskError(issues)
    gm = bodies.geometry
    for a, b in zip(pa, pb):
        gm.addCollisionPair(pin.CollisionPair(a, b))
    n = gm.ngeoms
    center, radius = np.zeros((n, 3)), np.zeros(n)
    for k, o in enumerate(gm.geometryObjects):
        g = o.geometry
        g.computeLocalAABB()
        if isinstance(g, coal.Halfspace):  # unbounded: every pair with it goes past the broad phase
            center[k], radius[k] = o.placement.translation, np.inf
            continue
        center[k] = o.placement.act(np.asarray(g.aabb_center, dtype=float))
        radius[k] = float(g.aabb_radius)
    joint = np.array([o.parentJoint for o in gm.geometryObjects], dtype=int)
    return CompiledCollision(gm, np.array(pa, dtype=int), np.array(pb, dtype=int), joint, center, radius, groups,
                             [o.name for o in gm.geometryObjects], [_vertices(o) for o in gm.geometryObjects])


def _vertices(o: pin.GeometryObject) -> np.ndarray | None:
    """The vertices of a polytope geometry in its joint's frame (None: not a polytope)."""
    g = o.geometry
    if isinstance(g, coal.ConvexBase):
        local = np.array([g.point(i) for i in range(g.num_points)], dtype=float)
    elif isinstance(g, coal.Box):
        h = np.asarray(g.halfSide, dtype=float)
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    else:
        return None
    R, p = o.placement.rotation, o.placement.translation
    return np.ascontiguousarray(local @ R.T + p)


__all__ = ["COLLISION_CHART", "CollisionDistance", "CollisionGroup", "CompiledCollision", "SELF_COLLISION_ROWS",
           "compile_collision", "row_coords", "self_collision_constraints"]
