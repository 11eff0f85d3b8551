"""Robot visual (and collision) geometry for the scene, as GLB bytes placed relative to frames.

The solver builds no visual model (the runner needs none). Placements in a
URDF's geometry model are relative to the parent joint of that robot's
*single* model, which is wrong in the combined model for geometry hanging on
a robot's universe when the robot has a base pose or a mount, and for links
merged away by locked joints. So each robot's URDF geometry is loaded
against its single model here and re-expressed relative to its link
*frame*; the frame exists in the combined model under ``<robot>/<link>``
(``buildReducedModel`` keeps the frames of merged links), so

    world pose of a geometry = oMf[<robot>/<link>] * M_frame_geometry

holds for every base pose, mount and set of locked joints.

Loading meshes costs about 0.5 s for a Panda (trimesh + pycollada for .dae),
so the GLB bytes are cached per file, scale and colour, and the per-URDF
geometry list is cached per URDF path.
"""

from __future__ import annotations

import functools
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import trimesh

from taskspec.solver.inspect import CompiledTask, mesh_within, robot_mesh_roots


@dataclass(frozen=True)
class GeometryPiece:
    """One visual element of a robot link."""

    name: str
    """'<robot>/<geometry name>', unique in the task"""
    frame: str
    """'<robot>/<link frame>' in the combined model"""
    offset: pin.SE3
    """pose of the geometry in its link frame"""
    glb: bytes
    bounds: tuple[tuple[float, float, float], tuple[float, float, float]] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    """axis-aligned box (min, max corner) of the geometry in its own frame (camera framing)"""

    def corners(self) -> np.ndarray:
        """(8, 3) corners of :attr:`bounds`, in the geometry's frame."""
        lo, hi = np.asarray(self.bounds[0]), np.asarray(self.bounds[1])
        return np.array([[(hi if i & 1 else lo)[0], (hi if i & 2 else lo)[1], (hi if i & 4 else lo)[2]]
                         for i in range(8)])


@dataclass(frozen=True)
class _UrdfPiece:
    name: str
    frame: str
    offset: pin.SE3
    mesh: str
    scale: tuple[float, float, float]
    color: tuple[float, float, float, float]
    primitive: tuple | None


COLLISION_COLOR = (1.0, 0.55, 0.1, 0.45)
"""the collision geometry's colour: translucent orange over the visual meshes"""


@functools.cache
def _urdf_pieces(urdf: str, package_dirs: tuple[str, ...], kind: str = "visual") -> tuple[_UrdfPiece, ...]:
    single = pin.buildModelFromUrdf(urdf)
    gtype = pin.GeometryType.COLLISION if kind == "collision" else pin.GeometryType.VISUAL
    geom = pin.buildGeomFromUrdf(single, urdf, gtype, package_dirs=list(package_dirs))
    out = []
    for g in geom.geometryObjects:
        frame = single.frames[g.parentFrame]
        # g.placement is relative to the parent joint; the frame's placement too.
        offset = frame.placement.inverse() * g.placement
        out.append(_UrdfPiece(
            name=g.name, frame=frame.name, offset=offset, mesh=g.meshPath or "",
            scale=tuple(float(s) for s in g.meshScale), color=tuple(float(c) for c in g.meshColor),
            primitive=_primitive(g.geometry),
        ))
    return tuple(out)


def _primitive(shape) -> tuple | None:
    kind = type(shape).__name__
    if kind == "Box":
        return ("box", tuple(2.0 * float(h) for h in shape.halfSide))
    if kind == "Sphere":
        return ("sphere", float(shape.radius))
    if kind in ("Cylinder", "Capsule"):
        return (kind.lower(), float(shape.radius), 2.0 * float(shape.halfLength))
    return None


def _glb(obj) -> bytes:
    with io.BytesIO() as buf:
        obj.export(buf, file_type="glb")
        return buf.getvalue()


def _bounds(obj) -> tuple:
    b = obj.bounds
    if b is None:
        return ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return tuple(float(v) for v in b[0]), tuple(float(v) for v in b[1])


@functools.cache
def _mesh(path: str, scale: tuple[float, float, float], color: tuple[float, float, float, float],
          flat: bool = False) -> tuple:
    """(GLB, bounds) of a mesh file; ``flat``: every face in ``color`` (the collision view), its own
    materials ignored."""
    loaded = trimesh.load(path)
    if flat:
        meshes = list(loaded.dump()) if isinstance(loaded, trimesh.Scene) else [loaded]
        loaded = trimesh.util.concatenate([m for m in meshes if isinstance(m, trimesh.Trimesh)])
        loaded.visual = trimesh.visual.ColorVisuals(loaded, face_colors=np.array(color) * 255)
    if isinstance(loaded, trimesh.Trimesh):
        if not getattr(loaded.visual, "defined", True):
            loaded.visual.face_colors = np.array(color) * 255
        loaded = trimesh.Scene(loaded)
    if scale != (1.0, 1.0, 1.0):
        loaded.apply_transform(np.diag([*scale, 1.0]))
    return _glb(loaded), _bounds(loaded)


def mesh_glb(path: str, scale: tuple[float, float, float], color: tuple[float, float, float, float]) -> bytes:
    """A mesh file as GLB, scaled; meshes without their own material get ``color``."""
    return _mesh(path, scale, color)[0]


def primitive_glb(primitive: tuple, color: tuple[float, float, float, float]) -> bytes:
    return _primitive_mesh(primitive, color)[0]


@functools.cache
def _primitive_mesh(primitive: tuple, color: tuple[float, float, float, float]) -> tuple:
    kind = primitive[0]
    if kind == "box":
        mesh = trimesh.creation.box(extents=primitive[1])
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(radius=primitive[1], subdivisions=2)
    elif kind == "capsule":
        mesh = trimesh.creation.capsule(radius=primitive[1], height=primitive[2])
    else:
        mesh = trimesh.creation.cylinder(radius=primitive[1], height=primitive[2])
    mesh.visual.face_colors = np.array(color) * 255
    return _glb(trimesh.Scene(mesh)), _bounds(mesh)


def robot_geometry(task: CompiledTask, kind: str = "visual") -> list[GeometryPiece]:
    """Every drawable element of every robot of the task: its visual geometry, or (``kind``
    'collision') the collision geometry its URDF gives (what collision constraints and the MuJoCo
    plant use), in :data:`COLLISION_COLOR`."""
    model = task.model
    out: list[GeometryPiece] = []
    flat = kind == "collision"
    for robot in task.system.robot_names:
        urdf, package_dirs = task.system.urdfs[robot]
        roots = robot_mesh_roots(urdf, package_dirs)
        for p in _urdf_pieces(str(urdf), tuple(package_dirs), kind):
            frame = f"{robot}/{p.frame}"
            if not model.existFrame(frame):
                continue
            try:
                # only a mesh inside the robot's allowed folders is read and sent to the tabs (validation
                # refuses the others; this holds for a file changed or linked away since)
                color = COLLISION_COLOR if flat else p.color
                if p.mesh and Path(p.mesh).is_file() and mesh_within(p.mesh, roots):
                    glb, bounds = _mesh(p.mesh, p.scale, color, flat)
                elif p.primitive is not None:
                    glb, bounds = _primitive_mesh(p.primitive, color)
                else:
                    continue
            except Exception:  # an unreadable mesh must not stop the GUI: draw the rest
                continue
            out.append(GeometryPiece(f"{robot}/{p.name}", frame, p.offset, glb, bounds))
    return out
