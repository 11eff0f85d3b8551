"""One tab's part of the 3D scene: the roots that hide a class of
annotations (the View panel's toggles), and the gizmos on the shared
object nodes (see :mod:`app.scene`: a drag edits the task through
:meth:`AppState.edit`, one undo step per drag).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

from taskspec.solver import TaskSpec

from .convert import gizmo_pose, node_name, pose_wxyz_xyz
from .scene import TOGGLED, SharedScene
from .state import AppState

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
                        "ghosts": True, "ellipsoids": True, "rays": True, "collision": True,
                        "collision_geometry": False}
        self.all_gizmos = False
        self.selection: tuple[str, str] | None = None
        """(kind, name) the gizmo is shown on unless all are"""
        self.roots = ({key: scene_api.add_frame(path, show_axes=False) for key, path in TOGGLED.items()}
                      if own_scene else _roots(scene_api))
        for key, root in self.roots.items():  # what a tab starts without (the collision geometry)
            if not self.visible.get(key, True):
                root.visible = False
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
        if what == "collision_geometry" and flag:  # built on first use (loading meshes costs)
            self.shared.set_show_collision(True)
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
            # an end that brings no new pose edits nothing: the updates did (and an undo that
            # came between them and a late end must not be redone by it)
            if event.phase == "update" or (event.phase == "end" and pose_now not in (drag["start"],
                                                                                     drag.get("last"))):
                drag["last"] = pose_now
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
