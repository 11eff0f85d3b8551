"""The 3D scene: robots, objects, feature frames, labels, constraint lines,
force arrows (shared by every tab), and the gizmos (one set per tab).

Shared scene tree (viser composes poses along it, so every local pose below
an anchor is exactly the pose the task file holds):

    /robots/<geometry>                          world pose, every frame; click: the robot link
    /task/<anchor>                              world pose of 'world' or '<robot>/<frame>', every frame
    /task/<anchor>/o_<object>                   object.pose
    /task/<anchor>/o_<object>/shape             click: the object
    /frames/<anchor>/o_<object>/f_<feature>     feature axes at feature.pose; click: the feature
    /labels/<anchor>/o_<object>[/f_<feature>]/label
    /lines/<constraint>                         world coordinates, every frame
    /forces/<constraint>

An anchor is the frame an object tree hangs from ('world', a robot frame, or
'<robot>/@com': the robot's centre of mass with world axes); an object on
an object is a child of its parent's node (``o_<parent>/o_<object>``), so
viser composes parent pose * own pose exactly once. The ghosts, ellipsoids
and rays of sensing and estimation are :mod:`app.scene_sensing`'s.

The anchors are repeated under ``/task``, ``/frames`` and ``/labels`` so
that each tab can hide a whole class of annotations by one node of its own:
a tab's :class:`TabScene` adds client-scoped ``/frames``, ``/labels``,
``/lines`` and ``/forces`` roots (viser lets a client-scoped node shadow the
server's virtual anchor of that name, and the shared children hang from it)
and its gizmos as client-scoped children of the shared object nodes:

    /task/<anchor>/g_o_<object>                 gizmo: object.pose
    /task/<anchor>/o_<object>/g_f_<feature>     gizmo: feature.pose

A drag (``on_update`` with phase start/update/end, run in viser's thread
pool) reads the gizmo's current pose - not the event's, so out-of-order pool
threads cannot apply a stale pose - and edits the task through
:meth:`AppState.edit`, live while the simulation runs; all the updates of
one drag are one undo step. A drag that never moved (a right-button press
that the page turned into a camera pan, see :mod:`app.client_js`) changes
nothing, not even the selection. Poses pushed from the server do not fire
``on_update``; a gizmo being dragged is never pushed to.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Callable

import numpy as np
import trimesh

from taskspec.solver import TaskSpec, TickRecord
from taskspec.solver.inspect import AnchorPlacer, CompiledTask, asset_file, frame_placements

from .convert import gizmo_pose, pose_wxyz_xyz, se3_wxyz
from .geometry import GeometryPiece, robot_geometry
from .scene_sensing import SensingScene
from .state import AppState
from .wire import set_position, set_wxyz

TOLERANCE = {"m": 0.01, "rad": 0.1}
"""errors shown fully red, per unit of the chart's coordinate: 1 cm, 0.1 rad"""
FORCE_TOLERANCE = 0.2
"""force errors shown fully red: 20 % of the desired force (of 1 N at least)"""
FORCE_SCALE = 0.004
"""arrow length per newton [m/N]"""
MAX_ARROW = 0.4
MESH_STEP = (4e-4, 4e-4)
"""a robot mesh is sent again when it moved more than 0.4 mm or its quaternion by 4e-4 (0.05 deg)"""
ROOTS = ("/task", "/frames", "/labels")
"""the trees that repeat the anchors"""
TOGGLED = {"frames": "/frames", "labels": "/labels", "lines": "/lines", "forces": "/forces",
           "ghosts": "/ghosts", "ellipsoids": "/ellipsoids", "rays": "/rays"}
"""view toggle -> the root node a tab hides"""
VIEW_DIRECTION = np.array([0.9, -1.1, 0.55])
"""from the scene's centre towards the camera (front right, above)"""
PANEL_SHARE = 0.33
"""the right part of the canvas the control panel covers (the framing leaves it free)"""
DEFAULT_FOV = math.radians(75.0)
"""viser's (three.js') default vertical field of view"""
DEFAULT_ASPECT = 16 / 10


def node_name(name: str) -> str:
    """Task names may contain '/' (robot frames); scene names use it as a separator."""
    return re.sub(r"[^A-Za-z0-9_.\-]", "__", name)


def error_color(s: float) -> tuple[int, int, int]:
    """0 -> green, 0.5 -> yellow, 1 -> red."""
    s = min(max(s, 0.0), 1.0)
    if s < 0.5:
        return (int(510 * s), 190, 40)
    return (255, int(190 * (2 - 2 * s)), 40)


def object_chain(spec: TaskSpec, name: str) -> list[str]:
    """[anchor, top object, ..., name]: the frame the object's tree hangs
    from ('world', '<robot>/<frame>' or '<robot>/@com', never an object) and
    the objects from there down to ``name``. An object on an object is a
    child node of its parent's node, so viser composes the poses exactly as
    the core does (parent pose * own pose), once."""
    parents = {o.name: o.parent for o in spec.objects}
    chain = [name]
    while parents.get(chain[-1]) in parents and len(chain) <= len(parents):
        chain.append(parents[chain[-1]])
    chain.append(parents.get(chain[-1], "world"))
    return chain[::-1]


def object_path(root: str, chain) -> str:
    """The node of the last object of ``chain`` (see :func:`object_chain`) under ``root``."""
    anchor, *objects = chain
    return f"{root}/{node_name(anchor)}" + "".join(f"/o_{node_name(o)}" for o in objects)


# ---------------------------------------------------------------------- camera framing


def framing(points: np.ndarray, *, fov: float = DEFAULT_FOV, aspect: float = DEFAULT_ASPECT,
            direction: np.ndarray = VIEW_DIRECTION, panel: float = PANEL_SHARE, margin: float = 1.15,
            min_radius: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """(camera position, look-at point) that show every point, looking along
    ``-direction`` with +z up, in the part of the canvas the control panel
    leaves free (the left ``1 - panel``). ``fov`` is the vertical field of
    view [rad], ``aspect`` the canvas' width / height."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if not len(pts):
        pts = np.zeros((1, 3))
    center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    radius = max(min_radius, float(np.max(np.linalg.norm(pts - center, axis=1))))
    half_v = 0.5 * fov
    half_h = math.atan(math.tan(half_v) * aspect * (1.0 - panel))  # the visible part's half-width angle
    distance = margin * radius / math.sin(min(half_v, half_h))
    back = direction / np.linalg.norm(direction)
    position = center + distance * back
    # shift the look-at point to the right so that the centre lands in the middle of the free part
    right = np.cross(-back, np.array([0.0, 0.0, 1.0]))
    right /= np.linalg.norm(right)
    width = 2.0 * distance * math.tan(half_v) * aspect  # at the centre's depth
    shift = 0.5 * panel * width
    return position + shift * right, center + shift * right


def project(points: np.ndarray, position, look_at, *, fov: float = DEFAULT_FOV,
            aspect: float = DEFAULT_ASPECT) -> np.ndarray:
    """Normalised screen coordinates (x right, y down, 0..1; behind: nan) of
    world points seen from a camera at ``position`` looking at ``look_at``,
    +z up (for tests of :func:`framing`)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    fwd = np.asarray(look_at, dtype=float) - np.asarray(position, dtype=float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = pts - np.asarray(position, dtype=float)
    depth = rel @ fwd
    t = math.tan(0.5 * fov)
    x = (rel @ right) / (depth * t * aspect)
    y = (rel @ up) / (depth * t)
    out = np.column_stack((0.5 + 0.5 * x, 0.5 - 0.5 * y))
    out[depth <= 0] = np.nan
    return out


# ---------------------------------------------------------------------- the shared scene


class SharedScene:
    """Everything every tab sees. ``on_pick(client_id, kind, name)`` is called
    when a node is clicked: kind 'link' (name '<robot>/<link frame>'),
    'object', 'feature' or 'constraint'."""

    def __init__(self, server, state: AppState, *, on_pick: Callable[[object, str, str], None] | None = None):
        self.server = server
        self.scene = server.scene
        self.state = state
        self.on_pick = on_pick
        self.robot_nodes: list[tuple[GeometryPiece, object]] = []
        self.anchors: dict[str, list] = {}
        """parent frame ('world' or '<robot>/<frame>') -> its node under each root"""
        self.object_nodes: dict[str, object] = {}
        self.shape_nodes: dict[str, object] = {}
        self.feature_nodes: dict[str, object] = {}
        """feature name -> its axes"""
        self.label_nodes: dict[tuple[str, str], object] = {}
        self.lines: dict[str, object] = {}
        self.arrows: dict[str, object] = {}
        self.click_callbacks: dict[tuple[str, str], Callable] = {}
        """(kind, name) -> the node's click callback (tests call it as viser would)"""
        self.structure = 0
        """bumped when the object/feature nodes are rebuilt (the tabs rebuild their gizmos on it)"""
        self._sig: dict[str, object] = {}
        self._last_key = None
        self._placers: tuple | None = None
        """(task, frames, AnchorPlacer) of the last update"""
        self._sent: dict[object, tuple] = {}
        """robot mesh index, (anchor, root index) -> (handle, wxyz, xyz) last sent; ('line' | 'arrow' |
        'color', constraint) -> (handle, points or colour) last sent"""
        self.updates = 0
        """scene updates pushed (for the measured update rate)"""
        self.scene.set_up_direction("+z")
        # No shadows: they double the render cost, and software WebGL (CI,
        # remote desktops) is slow enough already.
        self.scene.configure_default_lights(enabled=True, cast_shadow=False)
        self.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, shadow_opacity=0.0)
        self.sensing = SensingScene(self)
        """ghosts of real objects, 3-sigma ellipsoids, distance-sensor rays, estimated object poses"""

    # ------------------------------------------------------------------ structure

    def sync(self) -> None:
        """Bring the scene in line with the task (under the state lock)."""
        spec, task = self.state.spec, self.state.task
        # Meshes depend on which links exist, not on poses: moving a base or a
        # joint slider must not re-send megabytes of meshes.
        sig_robots = tuple((r.name, r.source, r.base, tuple(r.locked_joints)) for r in spec.robots)
        if self._sig.get("robots") != sig_robots:
            self._sig["robots"] = sig_robots
            self._build_robots(task)
        sig_objects = (tuple((o.name, o.parent, o.shape, o.color) for o in spec.objects),
                       tuple((f.name, f.object) for f in spec.features))
        if self._sig.get("objects") != sig_objects:
            self._sig["objects"] = sig_objects
            self._build_objects(spec)
        else:
            self._push_poses(spec)
        sig_constraints = tuple((c.name, c.kind, len(c.coords)) for c in task.constraints)
        if self._sig.get("constraints") != sig_constraints:
            self._sig["constraints"] = sig_constraints
            self._build_constraints(task)
        self.sensing.sync(spec)
        self.update(force=True)

    @staticmethod
    def _remove(handles) -> None:
        for h in handles:
            if not h._impl.removed:
                h.remove()

    def _clickable(self, handle, kind: str, name: str) -> None:
        if not hasattr(type(handle), "on_click"):  # lines and labels take no clicks in viser
            return

        def on_click(event) -> None:
            if self.on_pick is not None:
                self.on_pick(getattr(event, "client_id", None), kind, name)

        handle.on_click(on_click)
        self.click_callbacks[(kind, name)] = on_click

    def _build_robots(self, task: CompiledTask) -> None:
        self._remove(h for _, h in self.robot_nodes)
        self.robot_nodes = []
        self.click_callbacks = {k: v for k, v in self.click_callbacks.items() if k[0] != "link"}
        for piece in robot_geometry(task):
            h = self.scene.add_glb(f"/robots/{node_name(piece.name)}", glb_data=piece.glb,
                                   cast_shadow=False, receive_shadow=False)
            self._clickable(h, "link", piece.frame)
            self.robot_nodes.append((piece, h))

    def _build_objects(self, spec: TaskSpec) -> None:
        for root in ROOTS:
            for h in [self._sig.pop(f"root{root}", None)]:
                if h is not None:
                    self._remove([h])
        self.anchors, self.object_nodes, self.shape_nodes, self.feature_nodes, self.label_nodes = {}, {}, {}, {}, {}
        self.click_callbacks = {k: v for k, v in self.click_callbacks.items() if k[0] not in ("object", "feature")}
        for root in ROOTS:
            # one container per root: removing it removes the whole tree (the roots themselves are the tabs')
            self._sig[f"root{root}"] = self.scene.add_frame(f"{root}/all", show_axes=False)
        for o in spec.objects:
            chain = object_chain(spec, o.name)
            if chain[0] not in self.anchors:
                self.anchors[chain[0]] = [self.scene.add_frame(f"{root}/all/{node_name(chain[0])}", show_axes=False)
                                          for root in ROOTS]
            wxyz, xyz = pose_wxyz_xyz(o.pose)
            task_node, frames_node, labels_node = (
                self.scene.add_frame(object_path(f"{root}/all", chain), show_axes=False, wxyz=wxyz,
                                     position=xyz) for root in ROOTS)
            self.object_nodes[o.name] = (task_node, frames_node, labels_node)
            base = object_path("/task/all", chain)
            shape = self._add_shape(f"{base}/shape", o)
            if shape is not None:
                self.shape_nodes[o.name] = shape
                self._clickable(shape, "object", o.name)
            lb = object_path("/labels/all", chain)
            self.label_nodes[("object", o.name)] = self.scene.add_label(
                f"{lb}/label", o.name, font_screen_scale=0.8, anchor="bottom-left")
            for f in spec.features:
                if f.object != o.name:
                    continue
                wxyz, xyz = pose_wxyz_xyz(f.pose)
                fb = f"{object_path('/frames/all', chain)}/f_{node_name(f.name)}"
                axes = self.scene.add_frame(fb, axes_length=0.035, axes_radius=0.0025, origin_radius=0.006,
                                            wxyz=wxyz, position=xyz)
                self.feature_nodes[f.name] = axes
                self._clickable(axes, "feature", f.name)
                fl = self.scene.add_frame(f"{lb}/f_{node_name(f.name)}", show_axes=False, wxyz=wxyz, position=xyz)
                self.label_nodes[("feature", f.name)] = fl
                self.scene.add_label(f"{lb}/f_{node_name(f.name)}/label", f.name, font_screen_scale=0.7,
                                     anchor="top-left")
        self.structure += 1

    def gizmo_parent(self, kind: str, name: str) -> str | None:
        """The shared node a tab's gizmo for (kind, name) hangs from."""
        spec = self.state.spec
        if kind == "object":
            o = next((o for o in spec.objects if o.name == name), None)
            return None if o is None else object_path("/task/all", object_chain(spec, name)[:-1])
        f = next((f for f in spec.features if f.name == name), None)
        o = None if f is None else next((o for o in spec.objects if o.name == f.object), None)
        return None if o is None else object_path("/task/all", object_chain(spec, o.name))

    def _add_shape(self, name: str, o):
        s = o.shape
        if s is None:
            return None
        color = tuple(int(round(c * 255)) for c in o.color)
        if s.type == "box":
            return self.scene.add_box(name, color=color, dimensions=s.size)
        if s.type == "plane":
            return self.scene.add_box(name, color=color, dimensions=(s.size[0], s.size[1], 0.001), opacity=0.75,
                                      side="double", position=(0.0, 0.0, -0.0005))
        if s.type == "cylinder":
            return self.scene.add_cylinder(name, radius=s.radius, height=s.length, color=color)
        if s.type == "sphere":
            return self.scene.add_icosphere(name, radius=s.radius, color=color)
        if s.type == "mesh":
            try:
                mesh = trimesh.load(asset_file(s.file, "mesh"))
                return self.scene.add_mesh_trimesh(
                    name, mesh if isinstance(mesh, trimesh.Trimesh) else mesh.to_mesh(), scale=s.scale)
            except Exception as e:  # a missing mesh is drawn as nothing, and said
                self.state.say(f"objects.{o.name}.shape.file: cannot load {s.file}: {e}", error=True)
        return None

    def _build_constraints(self, task: CompiledTask) -> None:
        self._remove(list(self.lines.values()) + list(self.arrows.values()))
        self.lines, self.arrows = {}, {}
        self.click_callbacks = {k: v for k, v in self.click_callbacks.items() if k[0] != "constraint"}
        for c in task.constraints:
            line = self.scene.add_line_segments(
                f"/lines/all/{node_name(c.name)}", np.zeros((1, 2, 3)), (128, 128, 128), thickness=0.003)
            self.lines[c.name] = line
            self._clickable(line, "constraint", c.name)
            if c.force_slice is not None:
                self.arrows[c.name] = self.scene.add_arrows(
                    f"/forces/all/{node_name(c.name)}", np.zeros((1, 2, 3)), (255, 120, 0),
                    shaft_radius=0.003, head_radius=0.008, head_length=0.015, visible=False)

    def _push_poses(self, spec: TaskSpec) -> None:
        """Object and feature poses (a pose edit that left the structure as it was)."""
        for o in spec.objects:
            nodes = self.object_nodes.get(o.name)
            if nodes is None:
                continue
            wxyz, xyz = pose_wxyz_xyz(o.pose)
            for h in nodes:
                h.wxyz, h.position = wxyz, xyz
        for f in spec.features:
            wxyz, xyz = pose_wxyz_xyz(f.pose)
            for h in (self.feature_nodes.get(f.name), self.label_nodes.get(("feature", f.name))):
                if h is not None:
                    h.wxyz, h.position = wxyz, xyz

    # ------------------------------------------------------------------ every frame

    def update(self, force: bool = False) -> bool:
        """Push robot, anchor, line and arrow poses for the current state.
        Returns False when nothing changed since the last push."""
        st = self.state
        with st.lock:
            task, q, last = st.task, st.sim.q, st.last
            key = (st.revision, st.epoch, q.tobytes(), None if last is None else last.n)
            if not force and key == self._last_key:
                return False
            self._last_key = key
            placed = self._placer(task)(q)  # robot frames and CoM parents
            R, p = st.feature_poses()
            with self.server.atomic():
                for i, (piece, h) in enumerate(self.robot_nodes):
                    M = placed.get(piece.frame)
                    if M is not None:
                        M = M * piece.offset
                        self._push_mesh(i, h, se3_wxyz(M), M.translation, force)
                for parent, nodes in self.anchors.items():
                    M = placed.get(parent)
                    if M is not None:
                        wxyz = se3_wxyz(M)
                        for j, h in enumerate(nodes):
                            self._push_mesh((parent, j), h, wxyz, M.translation, force)
                self._update_constraints(task, R, p, last, force)
                self.sensing.update(force)
            self.updates += 1
            return True

    def _placer(self, task: CompiledTask) -> AnchorPlacer:
        """The placements of the robot meshes' frames and the object trees' anchors, for ``task``
        (made again when the task or the nodes changed: a recompile, a rebuild)."""
        frames = tuple([piece.frame for piece, _ in self.robot_nodes] + [a for a in self.anchors if a != "world"])
        placer = self._placers
        if placer is None or placer[0] is not task or placer[1] != frames:
            placer = self._placers = (task, frames, AnchorPlacer(task, frames))
        return placer[2]

    def _push_mesh(self, i, h, wxyz, xyz, force: bool) -> None:
        """A robot mesh's (or an anchor's, ``i`` its key) pose, if it moved visibly since it was last
        sent (MESH_STEP): a slow motion (seam following at 1 cm/s moves 0.25 mm a frame) sends the
        meshes every other frame, not every frame. The lines and arrows have the same step
        (:meth:`_push_points`): nothing the eye can see is held back more than 0.4 mm."""
        last = self._sent.get(i)
        xyz = (float(xyz[0]), float(xyz[1]), float(xyz[2]))
        if force or last is None or last[0] is not h:
            h.wxyz, h.position = wxyz, xyz
            self._sent[i] = (h, wxyz, xyz)
            return
        # the orientation and the position each when it moved by its step (a translation alone
        # sends one message, not two)
        # (:mod:`app.wire`: viser's setters would compare again, at 4x the cost)
        if max(abs(a - b) for a, b in zip(wxyz, last[1])) >= MESH_STEP[1]:
            set_wxyz(h, wxyz)
            last = self._sent[i] = (h, wxyz, last[2])
        if max(abs(a - b) for a, b in zip(xyz, last[2])) >= MESH_STEP[0]:
            set_position(h, xyz)
            self._sent[i] = (h, last[1], xyz)

    def _push_points(self, key, h, points: np.ndarray, force: bool) -> None:
        """A line's or an arrow's points, if an end moved by MESH_STEP since they were last sent."""
        last = self._sent.get(key)
        if not force and last is not None and last[0] is h and last[1].shape == points.shape \
                and float(np.max(np.abs(points - last[1]))) < MESH_STEP[0]:
            return
        h.points = points
        self._sent[key] = (h, points)

    def _update_constraints(self, task: CompiledTask, R, p, last: TickRecord | None, force: bool = True) -> None:
        """Lines f1 -> f2 coloured by the last tick's errors; force arrows at f2."""
        if len(p) != len(task.features):
            return
        rows_ok = last is not None and len(last.error) == task.n_rows
        forces_ok = last is not None and len(last.F) == task.n_force
        for c in task.constraints:
            line = self.lines.get(c.name)
            if line is None:
                continue
            self._push_points(("line", c.name), line, np.array([[p[c.f1], p[c.f2]]]), force)
            s = error_scale(c, last) if rows_ok else None
            color = (128, 128, 128) if s is None else error_color(s)
            sent = self._sent.get(("color", c.name))
            if force or sent is None or sent[0] is not line or sent[1] != color:
                line.colors = np.array(color, dtype=np.uint8)
                self._sent[("color", c.name)] = (line, color)
            arrow = self.arrows.get(c.name)
            if arrow is not None and forces_ok:
                vec = force_vector(c, last, R) * FORCE_SCALE
                length = float(np.linalg.norm(vec))
                if length > MAX_ARROW:
                    vec *= MAX_ARROW / length
                arrow.visible = length > 1e-4
                if arrow.visible:
                    self._push_points(("arrow", c.name), arrow, np.array([[p[c.f2], p[c.f2] + vec]]), force)

    # ------------------------------------------------------------------ camera

    def scene_points(self) -> np.ndarray:
        """World points the camera should show: the corners of every robot
        mesh, and every object and feature origin."""
        st = self.state
        with st.lock:
            placed = frame_placements(st.task, st.sim.q, [p.frame for p, _ in self.robot_nodes])
            pts = []
            for piece, _ in self.robot_nodes:
                M = placed.get(piece.frame)
                if M is None:
                    continue
                M = M * piece.offset
                pts.append(piece.corners() @ M.rotation.T + M.translation)
            _, fp = st.feature_poses()
            pts.extend(np.asarray(x).reshape(1, 3) for x in fp)
        return np.vstack(pts) if pts else np.zeros((1, 3))


def error_scale(c, rec: TickRecord) -> float:
    """The constraint's error in ``rec`` (the core's ``TickRecord.error``,
    per row) as a fraction of the 'fully red' tolerance: per unit of the
    chart's coordinate (:data:`TOLERANCE`), and relative to the desired force
    for force rows (:data:`FORCE_TOLERANCE`)."""
    e = np.abs(rec.error[c.rows])
    if not len(e):
        return 0.0
    if c.force_slice is not None:
        tol = FORCE_TOLERANCE * np.maximum(1.0, np.abs(rec.F_d[c.force_slice]))
    else:
        tol = np.array([TOLERANCE.get(c.chart.unit(x), TOLERANCE["m"]) for x in c.coords])
    return float(np.max(e / tol))


def force_vector(c, rec: TickRecord, R) -> np.ndarray:
    """[N] the measured force of a force constraint in the world: for the
    pose chart's position rows, along f1's axis of the constrained coordinate
    (``R`` the feature orientations); rows of other coordinates add nothing."""
    force = np.zeros(3)
    if c.force_slice is None or c.chart.name != "pose":
        return force
    for x, sel, Fj, sg in zip(c.coords, c.sel, rec.F[c.force_slice], c.sign):
        if x not in c.chart.angular:
            force += -sg * Fj * R[c.f1][:, int(sel)]
    return force


# ---------------------------------------------------------------------- one tab's part


_drag_ids = itertools.count(1)
_shared_roots: dict[int, tuple[object, dict]] = {}


def _roots(scene_api) -> dict[str, object]:
    """The nodes that hide a class of annotations in the server's own scene:
    one set, shared by the sessions tests attach to it (a browser tab has its
    own, client-scoped)."""
    known = _shared_roots.get(id(scene_api))
    if known is not None and known[0] is scene_api and not any(h._impl.removed for h in known[1].values()):
        return known[1]
    roots = {key: scene_api.add_frame(path, show_axes=False) for key, path in TOGGLED.items()}
    _shared_roots[id(scene_api)] = (scene_api, roots)
    return roots


class TabScene:
    """One tab's part of the scene: the roots that hide annotation classes,
    and the gizmos (on the selection, or on everything), in the tab's own
    scene API (``client.scene``; the server's in GUI-free tests)."""

    def __init__(self, scene_api, shared: SharedScene, state: AppState, *, origin,
                 on_grab: Callable[[str, str], None] | None = None, own_scene: bool = True):
        self.scene = scene_api
        self.shared = shared
        self.state = state
        self.origin = origin
        """the session whose edits the drags are"""
        self.on_grab = on_grab
        self.visible = {"gizmos": True, "frames": True, "labels": True, "lines": True, "forces": True,
                        "ghosts": True, "ellipsoids": True, "rays": True}
        self.all_gizmos = False
        self.selection: tuple[str, str] | None = None
        """(kind, name) the gizmo is shown on unless all are"""
        self.roots = ({key: scene_api.add_frame(path, show_axes=False) for key, path in TOGGLED.items()}
                      if own_scene else _roots(scene_api))
        self.gizmos: dict[tuple[str, str], object] = {}
        self.gizmo_callbacks: dict[tuple[str, str], Callable] = {}
        """(kind, name) -> the gizmo's on_update callback (tests call it as viser would)"""
        self.dragging: dict[tuple[str, str], dict] = {}
        self._built_for: tuple | None = None

    @property
    def object_gizmos(self) -> dict[str, object]:
        return {n: g for (k, n), g in self.gizmos.items() if k == "object"}

    @property
    def feature_gizmos(self) -> dict[str, object]:
        return {n: g for (k, n), g in self.gizmos.items() if k == "feature"}

    def set_visible(self, what: str, flag: bool) -> None:
        self.visible[what] = bool(flag)
        if what in self.roots:
            self.roots[what].visible = bool(flag)
        else:
            self.sync()

    def set_all_gizmos(self, flag: bool) -> None:
        self.all_gizmos = bool(flag)
        self.sync()

    def select(self, kind: str | None, name: str | None) -> None:
        sel = None if kind is None else (kind, name)
        if sel != self.selection:
            self.selection = sel
            self.sync()

    def wanted(self, spec: TaskSpec) -> list[tuple[str, str]]:
        """The gizmos this tab shows for ``spec``."""
        if not self.visible["gizmos"]:
            return []
        items = [("object", o.name) for o in spec.objects] + [("feature", f.name) for f in spec.features]
        if self.all_gizmos:
            return items
        return [self.selection] if self.selection in items else []

    def sync(self) -> None:
        """Gizmos for the current task and selection (all rebuilt when the
        shared structure was; otherwise added and removed as the selection
        asks, and their poses pushed)."""
        with self.state.lock:
            spec = self.state.spec
            wanted = self.wanted(spec)
            rebuilt = self.shared.structure != self._built_for
            self._built_for = self.shared.structure
            for k, g in list(self.gizmos.items()):
                if k in self.dragging:
                    continue
                if rebuilt or k not in wanted:
                    if not g._impl.removed:
                        g.remove()
                    del self.gizmos[k]
                    self.gizmo_callbacks.pop(k, None)
            for kind, name in wanted:
                if (kind, name) not in self.gizmos:
                    self._add_gizmo(spec, kind, name)
            self._push_poses(spec)

    def _item(self, spec: TaskSpec, kind: str, name: str):
        items = spec.objects if kind == "object" else spec.features
        return next((it for it in items if it.name == name), None)

    def _add_gizmo(self, spec: TaskSpec, kind: str, name: str) -> None:
        parent = self.shared.gizmo_parent(kind, name)
        it = self._item(spec, kind, name)
        if parent is None or it is None:
            return
        wxyz, xyz = pose_wxyz_xyz(it.pose)
        prefix = "g_o_" if kind == "object" else "g_f_"
        g = self.scene.add_transform_controls(
            f"{parent}/{prefix}{node_name(name)}", scale=0.14 if kind == "object" else 0.08,
            line_width=2.0 if kind == "object" else 1.5, depth_test=False, wxyz=wxyz, position=xyz)

        def on_update(event) -> None:
            self._on_gizmo(kind, name, event)

        g.on_update(on_update)
        self.gizmos[(kind, name)] = g
        self.gizmo_callbacks[(kind, name)] = on_update

    def _push_poses(self, spec: TaskSpec) -> None:
        for (kind, name), g in self.gizmos.items():
            if (kind, name) in self.dragging or g._impl.removed:
                continue
            it = self._item(spec, kind, name)
            if it is not None:
                wxyz, xyz = pose_wxyz_xyz(it.pose)
                g.wxyz, g.position = wxyz, xyz

    def _on_gizmo(self, kind: str, name: str, event) -> None:
        """A drag of an object or feature gizmo edits that item's pose: one
        undo step per drag; a drag that never moved changes nothing."""
        key = (kind, name)
        g = event.target
        items = "objects" if kind == "object" else "features"
        with self.state.lock:
            if event.phase == "start":
                self.dragging[key] = {"id": next(_drag_ids), "moved": False, "start": (tuple(g.wxyz),
                                                                                       tuple(g.position))}
                return
            drag = self.dragging.get(key)
            if drag is None:  # an update without a start (a test, a reconnect): one drag of its own
                drag = self.dragging[key] = {"id": next(_drag_ids), "moved": False, "start": None}
            pose_now = (tuple(g.wxyz), tuple(g.position))
            if event.phase == "update" or (event.phase == "end" and pose_now != drag["start"]):
                if not drag["moved"]:
                    drag["moved"] = True
                    if self.on_grab is not None:
                        self.on_grab(kind, name)
                current = self._item(self.state.spec, kind, name)
                if current is not None:
                    new_pose = gizmo_pose(g.wxyz, g.position, like=current.pose)

                    def change(d):
                        for it in d[items]:
                            if it["name"] == name:
                                it["pose"] = new_pose

                    self.state.edit(f"drag {kind} {name}", change, origin=self.origin,
                                    group=("drag", drag["id"]), merge=math.inf)
            if event.phase == "end":
                self.dragging.pop(key, None)
                self.state.end_group()
                self._push_poses(self.state.spec)  # a refused (or unmoved) drag snaps back
