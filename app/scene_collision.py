"""The collision constraints in the shared 3D scene (a part of :class:`app.scene.SharedScene`):

    /collision/segments     per collision constraint with a pair inside its d_influence, the segment
                            between the closest points of its nearest pair, coloured by distance:
                            red at d_safe (or closer), through yellow, to green at d_influence

    /robot_collision/<geometry>
                            the robots' collision geometry (the URDFs' collision elements), placed
                            like the visual meshes; built the first time a tab shows it

The points come from the core (:func:`taskspec.solver.inspect.collision_segments`: the controller's
own distance query of the last tick), never recomputed here. Hidden when no pair is inside its
d_influence. Sent again only when a point moved by the scene's step or a colour changed.
"""

from __future__ import annotations

import numpy as np

from taskspec.solver.inspect import collision_segments

from .convert import node_name
from .geometry import robot_geometry

THICKNESS = 0.003
"""[m] the segments' line width"""


def distance_colour(d: float, d_safe: float, d_influence: float) -> tuple[int, int, int]:
    """RGB of a pair at distance d: red at or below d_safe, yellow half way, green at d_influence."""
    span = max(d_influence - d_safe, 1e-9)
    t = min(max((d - d_safe) / span, 0.0), 1.0)
    return (int(round(230 * min(1.0, 2.0 * (1.0 - t)))), int(round(190 * min(1.0, 2.0 * t))), 40)


class CollisionMarks:
    """The closest-point segments of the task's collision constraints in ``scene`` (viser's scene API);
    ``step`` [m] is how far a point moves before it is sent again."""

    def __init__(self, scene, step: float):
        self.scene, self.step = scene, step
        self.handle = None
        """the segments' handle (made with the first segment)"""
        self.shown: list = []
        """the segments drawn at the last update (CollisionSegment)"""
        self._sent = None

    def nodes(self) -> list:
        return [self.handle] if self.handle is not None else []

    def update(self, sim, force: bool = False) -> None:
        """Draw ``sim``'s collision segments now (under the state lock)."""
        segs = collision_segments(sim)
        self.shown = segs
        if segs and self.handle is None:
            self.handle = self.scene.add_line_segments("/collision/segments", np.zeros((1, 2, 3)), (0, 0, 0),
                                                       thickness=THICKNESS)
        if self.handle is None:
            return
        if segs:
            points = np.array([[s.a, s.b] for s in segs])
            colours = np.array([[distance_colour(s.distance, s.d_safe, s.d_influence)] * 2 for s in segs],
                               dtype=np.uint8)
            last = self._sent
            if force or last is None or last[0].shape != points.shape or not np.array_equal(last[1], colours) \
                    or float(np.max(np.abs(points - last[0]))) >= self.step:
                self.handle.points = points
                self.handle.colors = colours
                self._sent = (points, colours)
        if self.handle.visible != bool(segs):
            self.handle.visible = bool(segs)


class CollisionGeometry:
    """The robots' collision geometry as nodes of ``scene`` under /robot_collision: none until a tab asks
    (:meth:`show`), then one per collision element of every robot's URDF. The shared scene places them as
    it places the visual meshes (``nodes``: (GeometryPiece, handle))."""

    def __init__(self, scene, remove):
        self.scene, self._remove = scene, remove
        self.shown = False
        self.nodes: list = []

    def build(self, task) -> None:
        """The nodes for ``task``'s robots (under the state lock; none while not shown)."""
        self._remove(h for _, h in self.nodes)
        self.nodes = []
        if not self.shown:
            return
        for piece in robot_geometry(task, "collision"):
            h = self.scene.add_glb(f"/robot_collision/{node_name(piece.name)}", glb_data=piece.glb,
                                   cast_shadow=False, receive_shadow=False)
            self.nodes.append((piece, h))

    def show(self, flag: bool, task) -> bool:
        """Build (flag) or drop the nodes; True if that changed anything."""
        if bool(flag) == self.shown:
            return False
        self.shown = bool(flag)
        self.build(task)
        return True
