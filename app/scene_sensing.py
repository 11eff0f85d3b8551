"""Sensing and estimation in the 3D scene, shared by every tab (a part of
:class:`app.scene.SharedScene`, which calls :meth:`SensingScene.sync` when
the task changed and :meth:`SensingScene.update` every scene frame):

    /ghosts/all/o_<object>            the real object at its true pose (world), translucent green
    /ghosts/all/o_<object>/shape      its real shape (the truth's, else the modelled one)
    /ellipsoids/all/u_<uncertainty>   the 3-sigma ellipsoid of an estimated position (world), translucent blue
    /ellipsoids/all/l_<uncertainty>   its semi-axes in mm, a label drawn over everything (the ellipsoid of an
                                      object's origin is inside the object once it is smaller than it)
    /rays/all/s_<sensor>              a range sensor's beam, from the sensor to its hit point (red), or
                                      to max range (grey) when nothing was hit

The modelled object of an estimated uncertainty is drawn where the
controller believes it is, model (+) estimate: the shared scene's nodes of
that object get the estimated pose (its shape, feature frames and labels
follow as children), so the constraint lines, which come from the
TickRecord's feature poses, end on the frames drawn. Its gizmo stays at
the modelled pose (what a drag edits). Its shape is made translucent
(:data:`ESTIMATED_OPACITY`) so that the ellipsoid inside it shows.

Each tab hides a class with a root node of its own (``/ghosts``,
``/ellipsoids``, ``/rays``: the View panel's toggles, see
:data:`app.scene.TOGGLED`). What is drawn is the core's
(``api.object_poses``, ``api.estimate_ellipsoids``, ``api.sensor_rays``):
the GUI never recomputes a truth, a covariance or a ray. Nodes are made
only when the task's sensing structure changes; per frame the poses are
computed once per new tick and pushed only for the nodes that moved (more
than :data:`STEP`), so a converged estimate or a still ghost sends nothing.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
import trimesh

from taskspec.solver import TaskSpec
from taskspec.solver.inspect import asset_file, estimate_ellipsoids, object_poses, sensor_rays

from .convert import node_name
from .wire import set_position, set_wxyz

GHOST_COLOR = (40, 200, 110)
GHOST_OPACITY = 0.35
ELLIPSOID_COLOR = (60, 120, 230)
ELLIPSOID_OPACITY = 0.25
ESTIMATED_OPACITY = 0.6
"""the modelled shape of an estimated object (opaque, it would hide its own ellipsoid)"""
HIT_COLOR = (230, 40, 40)
MISS_COLOR = (150, 150, 150)
STEP = 1e-4
"""a position or scale [m], a quaternion component (1e-4: 0.01 deg) or a ray end is sent again when it
moved more than this: far below what one sees, and each value sent costs 40-60 us of the server's time"""
MIN_RADIUS = 1e-4
"""[m] semi-axis drawn for a direction that is not estimated (a flat ellipsoid stays visible)"""
ROOTS = ("/ghosts", "/ellipsoids", "/rays")


def rotation_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    q = pin.Quaternion(np.asarray(R, dtype=float)).normalized()
    return (float(q.w), float(q.x), float(q.y), float(q.z))


def ellipsoid_pose(axes: np.ndarray, radii: np.ndarray) -> tuple[tuple, tuple]:
    """(wxyz, scale) of a unit sphere that becomes the ellipsoid with semi-axes
    ``radii`` along the columns of ``axes`` (made right-handed: an eigenvector's
    sign is arbitrary)."""
    V = np.array(axes, dtype=float)
    if np.linalg.det(V) < 0:
        V[:, 0] = -V[:, 0]
    return rotation_wxyz(V), tuple(float(max(r, MIN_RADIUS)) for r in radii)


def ellipsoid_text(name: str, radii) -> str:
    """'seam_pose 3σ: 1.2 × 0.31 mm' (the estimated semi-axes, largest first, 2 significant digits: the
    text, and so what is sent, changes only when a figure does)."""
    r = sorted((float(x) for x in radii if x > 1e-9), reverse=True)  # 0 (not estimated) comes as ~1e-22
    return f"{name} 3σ: " + (" × ".join(f"{1000.0 * x:.2g}" for x in r) if r else "0") + " mm"


def _moved(a, b) -> bool:
    return a is None or max(abs(x - y) for x, y in zip(a, b)) > STEP


def world_objects(spec: TaskSpec) -> dict[str, str]:
    """object -> its parent when that is an object (for composing local poses)."""
    names = {o.name for o in spec.objects}
    return {o.name: o.parent for o in spec.objects if o.parent in names}


def ghost_objects(spec: TaskSpec) -> list[str]:
    """Objects whose real pose or shape may differ from the model: those with
    a truth and everything on them (spec order, parents first)."""
    parents = {o.name: o.parent for o in spec.objects}
    truth = {o.name for o in spec.objects if o.truth is not None}
    out = []
    for o in spec.objects:
        n, seen = o.name, set()
        while n in parents and n not in seen:
            if n in truth:
                out.append(o.name)
                break
            seen.add(n)
            n = parents[n]
    return out


class SensingScene:
    def __init__(self, shared):
        self.shared = shared
        self.scene = shared.scene
        self.state = shared.state
        self.ghosts: dict[str, object] = {}
        """object -> its ghost's (world-posed) frame"""
        self.ghost_shapes: dict[str, object] = {}
        self.ellipsoids: dict[str, object] = {}
        """uncertainty -> its unit icosphere, scaled to the 3-sigma semi-axes"""
        self.ellipsoid_labels: dict[str, object] = {}
        self._translucent: dict[str, object] = {}
        """estimated object -> the shape handle made translucent (a rebuilt shape is made so again)"""
        self.rays: dict[str, object] = {}
        """range sensor -> its beam (one line segment)"""
        self.beams: dict[str, tuple[int, float]] = {}
        """range sensor (of any kind whose model has a ``max_range``) -> (its ``feature``'s index, -1 if
        it has none, max_range [m]): a beam drawn from the core's rays"""
        self.estimated: list[tuple[str, str | None]] = []
        """(object, parent object or None) of every estimated object, parents first"""
        self._containers: list = []
        self._sig = None
        self._sent: dict[int, tuple] = {}
        """id(handle) -> (handle, what was last sent)"""
        self._key = None
        self.elapsed_us = 0.0
        """what the last update that computed something cost [us]"""
        self.mean_us = 0.0
        """its running mean (per new tick)"""
        self.updates = 0
        self.error = ""

    # ------------------------------------------------------------------ structure

    def sync(self, spec: TaskSpec) -> None:
        """Nodes for the task's truths, estimated positions and range sensors (under the state lock);
        rebuilt only when those change."""
        ghosts = ghost_objects(spec)
        by_name = {o.name: o for o in spec.objects}
        estimated_u = {n for e in spec.estimators for n in e.uncertainties}
        ellipsoids = [u.name for u in spec.uncertainties if u.name in estimated_u
                      and any(c in ("x", "y", "z") for c in u.coords)]
        est_objects = {u.object for u in spec.uncertainties if u.name in estimated_u}
        features = {f.name: i for i, f in enumerate(spec.features)}
        self.beams = {s.name: (features.get(getattr(s, "feature", None), -1), s.max_range) for s in spec.sensors
                      if "max_range" in type(s).model_fields}
        rays = list(self.beams)
        sig = (tuple((n, by_name[n].shape, by_name[n].truth.shape if by_name[n].truth else None) for n in ghosts),
               tuple(ellipsoids), tuple(rays), tuple(sorted(est_objects)))
        if sig == self._sig:
            return
        self._sig = sig
        for h in self._containers:
            if not h._impl.removed:
                h.remove()
        self._containers, self.ghosts, self.ghost_shapes, self.ellipsoids, self.rays = [], {}, {}, {}, {}
        self.ellipsoid_labels = {}
        self._sent.clear()
        self._key = None
        parents = world_objects(spec)
        self.estimated = [(o.name, parents.get(o.name)) for o in spec.objects if o.name in est_objects]
        if not (ghosts or ellipsoids or rays):
            return
        sc = self.scene
        self._containers = [sc.add_frame(f"{root}/all", show_axes=False) for root in ROOTS]
        for n in ghosts:
            o = by_name[n]
            shape = o.truth.shape if (o.truth is not None and o.truth.shape is not None) else o.shape
            base = f"/ghosts/all/o_{node_name(n)}"
            self.ghosts[n] = sc.add_frame(base, show_axes=shape is None, axes_length=0.05, axes_radius=0.002)
            h = self._add_shape(f"{base}/shape", shape)
            if h is not None:
                self.ghost_shapes[n] = h
            sc.add_label(f"{base}/label", f"{n} (real)", font_screen_scale=0.7, anchor="top-right")
        for n in ellipsoids:
            self.ellipsoids[n] = sc.add_icosphere(f"/ellipsoids/all/u_{node_name(n)}", radius=1.0,
                                                  color=ELLIPSOID_COLOR, subdivisions=2, opacity=ELLIPSOID_OPACITY,
                                                  cast_shadow=False, receive_shadow=False, visible=False)
            self.ellipsoid_labels[n] = sc.add_label(f"/ellipsoids/all/l_{node_name(n)}", "", font_screen_scale=0.65,
                                                    anchor="bottom-right", visible=False)
        for n in rays:
            self.rays[n] = sc.add_line_segments(f"/rays/all/s_{node_name(n)}", np.zeros((1, 2, 3)), MISS_COLOR,
                                                thickness=0.002, visible=False)

    def _add_shape(self, name: str, s):
        sc = self.scene
        kw = dict(color=GHOST_COLOR, opacity=GHOST_OPACITY, cast_shadow=False, receive_shadow=False)
        if s is None:
            return None
        if s.type == "box":
            return sc.add_box(name, dimensions=s.size, **kw)
        if s.type == "plane":
            return sc.add_box(name, dimensions=(s.size[0], s.size[1], 0.001), side="double",
                              position=(0.0, 0.0, -0.0005), **kw)
        if s.type == "cylinder":
            return sc.add_cylinder(name, radius=s.radius, height=s.length, **kw)
        if s.type == "sphere":
            return sc.add_icosphere(name, radius=s.radius, **kw)
        if s.type == "mesh":
            try:
                mesh = trimesh.load(asset_file(s.file, "mesh"))
                mesh = mesh if isinstance(mesh, trimesh.Trimesh) else mesh.to_mesh()
                return sc.add_mesh_simple(name, np.asarray(mesh.vertices), np.asarray(mesh.faces),
                                          scale=s.scale, **kw)
            except Exception:  # the modelled shape already said why it cannot be loaded
                return None
        return None

    # ------------------------------------------------------------------ every frame

    def update(self, force: bool = False) -> None:
        """Push what moved since the last tick (under the state lock, inside the scene's atomic block)."""
        if not (self.ghosts or self.ellipsoids or self.rays or self.estimated):
            return
        st = self.state
        sim = st.sim
        if sim.sensing is None:
            return
        key = (st.revision, st.epoch, sim.n)
        if not force and key == self._key:
            return
        self._key = key
        t0 = time.perf_counter()
        try:
            self._update(sim, force)
            self.error = ""
        except Exception as e:  # the view survives a failing display of sensing, and says it once
            if not self.error:
                self.error = f"{type(e).__name__}: {e}"
                st.say(f"sensing display: {self.error}", error=True)
            return
        self.elapsed_us = (time.perf_counter() - t0) * 1e6
        self.updates += 1
        self.mean_us += (self.elapsed_us - self.mean_us) / min(self.updates, 100)

    def _update(self, sim, force: bool) -> None:
        if self.ghosts:
            truth = object_poses(sim, "truth")
            for n, h in self.ghosts.items():
                op = truth.get(n)
                if op is not None:
                    self._pose(h, rotation_wxyz(op.R), op.p, force)
        if self.estimated:
            self._estimated(object_poses(sim, "estimate"), force)
        if self.ellipsoids:
            seen = set()
            for el in estimate_ellipsoids(sim):
                h = self.ellipsoids.get(el.uncertainty)
                if h is None:
                    continue
                seen.add(el.uncertainty)
                wxyz, scale = ellipsoid_pose(el.axes, el.radii)
                self._pose(h, wxyz, el.center, force)
                last = self._sent.get(("scale", id(h)))
                if force or last is None or _moved(last, scale):
                    h.scale = scale
                    self._sent[("scale", id(h))] = scale
                if not h.visible:
                    h.visible = True
                label = self.ellipsoid_labels.get(el.uncertainty)
                if label is not None:
                    text = ellipsoid_text(el.uncertainty, el.radii)
                    if label.text != text:
                        label.text = text
                    self._pose(label, (1.0, 0.0, 0.0, 0.0), el.center, force)
                    if not label.visible:
                        label.visible = True
            for n, h in self.ellipsoids.items():
                if n not in seen and h.visible:
                    h.visible = False
                    self.ellipsoid_labels[n].visible = False
        if self.rays:
            rays = sensor_rays(sim)
            for n, h in self.rays.items():
                ray = rays.get(n)
                if ray is None:
                    if h.visible:
                        h.visible = False
                    continue
                origin, end, hit = ray
                if not hit:
                    end = self._max_range(sim, n, origin, end)
                sent = (*map(float, origin), *map(float, end))
                last = self._sent.get(id(h))
                fresh = force or last is None or last[0] is not h
                if fresh or _moved(last[1], sent):
                    h.points = np.array([[origin, end]], dtype=float)
                if fresh or last[2] != bool(hit):
                    h.colors = np.array(HIT_COLOR if hit else MISS_COLOR, dtype=np.uint8)
                if fresh or _moved(last[1], sent) or last[2] != bool(hit):
                    self._sent[id(h)] = (h, sent, bool(hit))
                if not h.visible:
                    h.visible = True

    def _max_range(self, sim, name: str, origin, end) -> np.ndarray:
        """No return: the beam drawn to max range. (The core's end is the surface point even when it lies
        beyond max range, or max range along the beam when nothing is there; this is the same beam, cut.)"""
        f, max_range = self.beams.get(name, (-1, 0.0))
        d = np.asarray(end, dtype=float) - np.asarray(origin, dtype=float)
        n = float(np.linalg.norm(d))
        if n > 1e-9:
            u = d / n
        elif 0 <= f < len(sim.kin.R):
            u = np.asarray(sim.kin.R[f])[:, 2]
        else:
            return np.asarray(end, dtype=float)
        return np.asarray(origin, dtype=float) + max_range * u

    def _estimated(self, est: dict, force: bool) -> None:
        """The shared object nodes of estimated objects at model (+) estimate, as local poses under
        their parent's node (an object's parent node is drawn at the parent's estimated pose too)."""
        nodes, shapes = self.shared.object_nodes, self.shared.shape_nodes
        for n, parent in self.estimated:
            op = est.get(n)
            hs = nodes.get(n)
            if op is None or hs is None:
                continue
            R, p = op.R, op.p
            if parent is not None and parent in est:
                Rp, pp = est[parent].R, est[parent].p
                R, p = Rp.T @ R, Rp.T @ (p - pp)
            wxyz = rotation_wxyz(R)
            for h in hs:
                self._pose(h, wxyz, p, force)
            shape = shapes.get(n)
            if shape is not None and self._translucent.get(n) is not shape and hasattr(shape, "opacity"):
                shape.opacity = ESTIMATED_OPACITY
                self._translucent[n] = shape
            if shape is not None and op.radius is not None and hasattr(shape, "radius"):
                last = self._sent.get(("radius", id(shape)))
                if force or last is None or last[0] is not shape or abs(last[1] - op.radius) > STEP:
                    shape.radius = float(op.radius)
                    self._sent[("radius", id(shape))] = (shape, float(op.radius))

    def _pose(self, h, wxyz, xyz, force: bool) -> None:
        """Send the orientation and the position of ``h``, each only if it moved (or ``force``)."""
        xyz = (float(xyz[0]), float(xyz[1]), float(xyz[2]))
        last = self._sent.get(id(h))
        if force or last is None or last[0] is not h:
            h.wxyz, h.position = wxyz, xyz
            self._sent[id(h)] = (h, wxyz, xyz)
            return
        _, sent_q, sent_p = last
        if _moved(sent_q, wxyz):
            set_wxyz(h, wxyz)
            sent_q = wxyz
        if _moved(sent_p, xyz):
            set_position(h, xyz)
            sent_p = xyz
        self._sent[id(h)] = (h, sent_q, sent_p)
