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
    /lines/<constraint>                         world coordinates, every frame (:mod:`app.scene_constraints`)
    /forces/<constraint>
    /forces/contacts/...                        the plant's contact points and forces (:mod:`app.scene_contacts`)
    /collision/segments                         collision constraints' closest points (:mod:`app.scene_collision`)
    /robot_collision/<geometry>                 the robots' collision geometry (made when a tab first shows it)

An anchor is the frame an object tree hangs from ('world', a robot frame, or
'<robot>/@com': the robot's centre of mass with world axes); an object on
an object is a child of its parent's node (``o_<parent>/o_<object>``), so
viser composes parent pose * own pose exactly once. The ghosts, ellipsoids
and rays of sensing and estimation are :mod:`app.scene_sensing`'s.

The anchors are repeated under ``/task``, ``/frames`` and ``/labels`` so
that each tab can hide a whole class of annotations by one node of its own:
a tab's :class:`app.scene_tab.TabScene` adds client-scoped ``/frames``, ``/labels``,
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

from collections.abc import Callable

import numpy as np
import trimesh

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import AnchorPlacer, CompiledTask, asset_file, frame_placements

from .convert import node_name, pose_wxyz_xyz, se3_wxyz
from .geometry import GeometryPiece, robot_geometry
from .scene_constraints import ConstraintMarks
from .scene_collision import CollisionGeometry, CollisionMarks
from .scene_contacts import ContactMarks
from .scene_sensing import SensingScene
from .state import AppState
from .wire import set_position, set_wxyz

MESH_STEP = (4e-4, 4e-4)
"""a robot mesh is sent again when it moved more than 0.4 mm or its quaternion by 4e-4 (0.05 deg)"""
ROOTS = ("/task", "/frames", "/labels")
"""the trees that repeat the anchors"""
TOGGLED = {"frames": "/frames", "labels": "/labels", "lines": "/lines", "forces": "/forces",
           "ghosts": "/ghosts", "ellipsoids": "/ellipsoids", "rays": "/rays", "collision": "/collision",
           "collision_geometry": "/robot_collision"}
"""view toggle -> the root node a tab hides"""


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
        self.click_callbacks: dict[tuple[str, str], Callable] = {}
        """(kind, name) -> the node's click callback (tests call it as viser would)"""
        self.structure = 0
        """bumped when the object/feature nodes are rebuilt (the tabs rebuild their gizmos on it)"""
        self._sig: dict[str, object] = {}
        self._last_key = None
        self._placers: tuple | None = None
        """(task, frames, AnchorPlacer) of the last update"""
        self._sent: dict[object, tuple] = {}
        """robot mesh index, (anchor, root index) -> (handle, wxyz, xyz) last sent"""
        self.updates = 0
        """scene updates pushed (for the measured update rate)"""
        self.scene.set_up_direction("+z")
        # No shadows: they double the render cost, and software WebGL (CI,
        # remote desktops) is slow enough already.
        self.scene.configure_default_lights(enabled=True, cast_shadow=False)
        self.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, shadow_opacity=0.0)
        self.marks = ConstraintMarks(self.scene, self._clickable, MESH_STEP[0])
        """the constraints' lines and force arrows"""
        self.contacts = ContactMarks(self.scene, MESH_STEP[0])
        """the plant's contact points and forces (the robot drawn is the plant's state: ``sim.q``)"""
        self.collision = CollisionMarks(self.scene, MESH_STEP[0])
        """the collision constraints' closest-point segments, coloured by distance"""
        self.collision_geometry = CollisionGeometry(self.scene, self._remove)
        """the robots' collision geometry (built the first time a tab shows it)"""
        self.sensing = SensingScene(self)
        """ghosts of real objects, 3-sigma ellipsoids, range-sensor rays, estimated object poses"""

    @property
    def lines(self) -> dict[str, object]:
        """constraint -> its line"""
        return self.marks.lines

    @property
    def arrows(self) -> dict[str, object]:
        """force constraint -> its arrow"""
        return self.marks.arrows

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
        self.collision_geometry.build(task)

    def set_show_collision(self, flag: bool) -> None:
        """A tab's View toggle asks for the robots' collision geometry: built on first use."""
        with self.state.lock:
            changed = self.collision_geometry.show(flag, self.state.task)
        if changed:
            self.update(force=True)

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
        self._remove(self.marks.nodes())
        self.click_callbacks = {k: v for k, v in self.click_callbacks.items() if k[0] != "constraint"}
        self.marks.build(task)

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
                meshes = [*enumerate(self.robot_nodes), *((("collision", i), n) for i, n in
                                                          enumerate(self.collision_geometry.nodes))]
                for i, (piece, h) in meshes:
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
                self.marks.update(task, R, p, last, force)
                self.contacts.update(st.sim, force)
                self.collision.update(st.sim, force)
                self.sensing.update(force)
            self.updates += 1
            return True

    def _placer(self, task: CompiledTask) -> AnchorPlacer:
        """The placements of the robot meshes' frames and the object trees' anchors, for ``task``
        (made again when the task or the nodes changed: a recompile, a rebuild)."""
        frames = tuple(dict.fromkeys([piece.frame for piece, _ in self.robot_nodes + self.collision_geometry.nodes]
                                     + [a for a in self.anchors if a != "world"]))
        placer = self._placers
        if placer is None or placer[0] is not task or placer[1] != frames:
            placer = self._placers = (task, frames, AnchorPlacer(task, frames))
        return placer[2]

    def _push_mesh(self, i, h, wxyz, xyz, force: bool) -> None:
        """A robot mesh's (or an anchor's, ``i`` its key) pose, if it moved visibly since it was last
        sent (MESH_STEP): a slow motion (seam following at 1 cm/s moves 0.25 mm a frame) sends the
        meshes every other frame, not every frame. The lines and arrows have the same step
        (:class:`ConstraintMarks`): nothing the eye can see is held back more than 0.4 mm."""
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


