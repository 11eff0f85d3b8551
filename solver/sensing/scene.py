"""Objects as a tree of frames, and the world displaced by uncertainty
coordinates (the real world of the truth, or the estimated one).

An object hangs from the world, from a robot frame, or from an object
listed before it. With a displacement Delta_j = Delta(chi_j) on some objects
(:mod:`.frames`), object j's world pose is

    A_j = (pose of its parent, displaced) * pose_j      (the modelled frame, given the parents)
    B_j = A_j * Delta_j                                 (its displaced frame)

and every feature f on object j sits at B_j * pose_f. A feature's pose then
moves with every displaced ancestor: per uncertainty coordinate the columns
of its velocity (V) and angular velocity (W), in world axes, are

    V = V_j + W_j x (p_f - p_Bj),   W = W_j       (V_j, W_j from frames.displacement_twist)

:class:`SceneGeometry` holds the tree; :meth:`SceneGeometry.displaced`
gives the displaced poses of the objects and features below a set of
displaced objects (everything else is where the model puts it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..compile.task import CompiledTask, com_root, resolve_frame
from ..compile.poses import pose_to_se3
from .frames import delta
from .raycast import RayShape, compile_shape
from ..spec.assets import task_folder


_IDENTITY = np.eye(3)


@dataclass
class SceneObject:
    name: str
    index: int
    parent: int | None
    """parent object index, or None if it hangs from a frame"""
    joint: int
    """the joint of the frame the tree hangs from (0: the world)"""
    anchor: pin.SE3
    """that frame's placement in the joint (roots only)"""
    R_local: np.ndarray
    p_local: np.ndarray
    shape: RayShape | None
    world: bool
    """its tree hangs from the world (its modelled pose is constant)"""
    children: list[int] = field(default_factory=list)
    com_root: int | None = None
    """a root on '<robot>/@com': the joint whose subtree's centre of mass it
    follows (world axes, as the core's CoM features)"""


@dataclass
class Displaced:
    """Poses of a displaced world: ``objects[j] = (R, p)`` for the objects
    below a displacement, ``features[f] = (R, p)`` likewise; per displaced
    object j, ``A[j]`` the modelled frame (given its parents) and ``B[j]``
    the displaced one."""

    objects: dict[int, tuple[np.ndarray, np.ndarray]]
    features: dict[int, tuple[np.ndarray, np.ndarray]]
    A: dict[int, tuple[np.ndarray, np.ndarray]]
    B: dict[int, tuple[np.ndarray, np.ndarray]]


class SceneGeometry:
    def __init__(self, task: CompiledTask):
        spec, model = task.spec, task.model
        folder = task_folder(spec)  # where the task's mesh files are looked up first
        self.task = task
        index = {o.name: i for i, o in enumerate(spec.objects)}
        self.index = index
        self.objects: list[SceneObject] = []
        for i, o in enumerate(spec.objects):
            M = pose_to_se3(o.pose)
            if o.parent in index:
                parent = self.objects[index[o.parent]]
                so = SceneObject(o.name, i, parent.index, parent.joint, parent.anchor, M.rotation.copy(),
                                 M.translation.copy(), compile_shape(o.shape, folder), parent.world,
                                 com_root=parent.com_root)
                parent.children.append(i)
            elif (root := com_root(model, o.parent)) is not None:
                so = SceneObject(o.name, i, None, 0, pin.SE3.Identity(), M.rotation.copy(), M.translation.copy(),
                                 compile_shape(o.shape, folder), False, com_root=root)
            else:
                joint, anchor = resolve_frame(model, o.parent)
                so = SceneObject(o.name, i, None, joint, anchor, M.rotation.copy(), M.translation.copy(),
                                 compile_shape(o.shape, folder), o.parent == "world")
            self.objects.append(so)
        self.feature_object = [index[f.object] for f in spec.features]
        self.feature_local = []
        for f in spec.features:
            M = pose_to_se3(f.pose)
            self.feature_local.append((M.rotation.copy(), M.translation.copy()))
        self._model_world = {}
        for so in self.objects:  # modelled poses of world-anchored objects (constant)
            if so.world:
                R, p = self._compose(so, self._model_world)
                self._model_world[so.index] = (R, p)

    # ------------------------------------------------------------------ structure

    def below(self, roots) -> tuple[list[int], list[int]]:
        """(objects, features) at or below the objects ``roots``, objects in tree order."""
        marked = set()
        for j in sorted(roots):
            stack = [j]
            while stack:
                k = stack.pop()
                if k not in marked:
                    marked.add(k)
                    stack.extend(self.objects[k].children)
        objs = sorted(marked)  # parents are listed before children
        feats = [f for f, j in enumerate(self.feature_object) if j in marked]
        return objs, feats

    def ancestors(self, j: int) -> list[int]:
        """j and its parents, j first."""
        out = [j]
        while self.objects[out[-1]].parent is not None:
            out.append(self.objects[out[-1]].parent)
        return out

    # ------------------------------------------------------------------ poses

    def anchor_pose(self, so: SceneObject, data=None) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the frame a root object hangs from (``data``: Pinocchio data after kinematics;
        for a CoM root, ``data.com[root]`` as the kinematics left it: world axes)."""
        if so.com_root is not None:
            return _IDENTITY, data.com[so.com_root].copy()
        if so.joint == 0:
            return so.anchor.rotation, so.anchor.translation
        M = data.oMi[so.joint] * so.anchor
        return M.rotation, M.translation

    def _compose(self, so: SceneObject, known: dict, data=None) -> tuple[np.ndarray, np.ndarray]:
        """The modelled frame A of ``so`` from its parent's pose in ``known`` (or its anchor)."""
        if so.parent is None:
            Ra, pa = self.anchor_pose(so, data)
        else:
            Ra, pa = known[so.parent] if so.parent in known else self.model_object_pose(so.parent, data)
        return Ra @ so.R_local, pa + Ra @ so.p_local

    def model_object_pose(self, j: int, data=None) -> tuple[np.ndarray, np.ndarray]:
        """Where the model puts object j (robot-carried objects need ``data``)."""
        if j in self._model_world:
            return self._model_world[j]
        so = self.objects[j]
        return self._compose(so, {}, data)

    def displaced(self, deltas: dict[int, np.ndarray], objects: list[int], features: list[int],
                  data=None) -> Displaced:
        """Poses with Delta(chi_j) on the objects j of ``deltas`` (chi_j: 6 pose
        coordinates), for ``objects`` (tree order, at and below them) and ``features``."""
        known: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        A, B = {}, {}
        for j in objects:
            so = self.objects[j]
            Ra, pa = self._compose(so, known, data)
            chi = deltas.get(j)
            if chi is not None:
                A[j] = (Ra, pa)
                Rd, pd = delta(chi)
                Ra, pa = Ra @ Rd, pa + Ra @ pd
                B[j] = (Ra, pa)
            known[j] = (Ra, pa)
        feats = {}
        for f in features:
            Ro, po = known[self.feature_object[f]]
            Rl, pl = self.feature_local[f]
            feats[f] = (Ro @ Rl, po + Ro @ pl)
        return Displaced(known, feats, A, B)


__all__ = ["Displaced", "SceneGeometry", "SceneObject"]
